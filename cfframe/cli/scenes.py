"""``cfframe scenes``: the built-in scenes, one line each, with the file each is read from."""

from __future__ import annotations

import json


def cmd_scenes(args) -> int:
    from ..scene import builtin_scene_path, builtin_scenes

    scenes = builtin_scenes()
    rows = [{"name": name, "description": desc, "path": str(builtin_scene_path(name))}
            for name, desc in scenes.items()]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    w = max((len(r["name"]) for r in rows), default=0)
    wp = max((len(r["path"]) for r in rows), default=0)
    for r in rows:
        print(f"{r['name'].ljust(w)}  {r['path'].ljust(wp)}  {r['description']}".rstrip())
    return 0
