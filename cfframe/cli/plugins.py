"""``cfframe plugins``: the installed components, initial-data kinds and analyses."""

from __future__ import annotations

import json


def cmd_plugins(args) -> int:
    from ..registry import plugin_info

    infos = plugin_info()
    if args.json:
        print(json.dumps([i.as_dict() for i in infos], indent=2))
        return 0
    rows = [("group", "name", "distribution", "version", "object")]
    rows += [(i.group, i.name, i.distribution, i.version, i.value) for i in infos]
    widths = [max(len(r[c]) for r in rows) for c in range(5)]
    for r in rows:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip())
    return 0
