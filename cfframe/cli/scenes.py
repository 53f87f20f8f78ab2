"""``cfframe scenes``: the built-in scenes, one line each."""

from __future__ import annotations

import json


def cmd_scenes(args) -> int:
    from ..scene import builtin_scenes

    scenes = builtin_scenes()
    if args.json:
        print(json.dumps(scenes, indent=2))
        return 0
    w = max((len(n) for n in scenes), default=0)
    for name, desc in scenes.items():
        print(f"{name.ljust(w)}  {desc}")
    return 0
