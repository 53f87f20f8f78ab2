"""``cfframe plugins``: the installed components, initial-data kinds, analyses and
lifecycle hook plugins, each loaded and checked: a broken one is listed with the reason
(and a warning on stderr naming its distribution), the others as usual."""

from __future__ import annotations

import json
import sys


def cmd_plugins(args) -> int:
    from ..registry import check_plugins

    infos = check_plugins()
    for i in infos:
        if i.error is not None:
            print(f"cfframe: warning: {i.kind} {i.name!r} (entry point {i.group}:{i.name} "
                  f"of {i.distribution} {i.version}) cannot be used: {i.error}",
                  file=sys.stderr)
    if args.json:
        print(json.dumps([i.as_dict() for i in infos], indent=2))
        return 0
    rows = [("group", "name", "distribution", "version", "object", "status")]
    rows += [(i.group, i.name, i.distribution, i.version, i.value,
              "ok" if i.error is None else "BROKEN (see the warning)") for i in infos]
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    for r in rows:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip())
    return 0
