"""``cfframe run SCENE``: evolve a scene and print its headline numbers.

``--print-config`` prints the resolved scene (the preset and ``--set`` applied, as TOML)
and runs nothing; ``--json`` prints the outcome and the headline numbers as one JSON
object on stdout (warnings, progress and errors stay on stderr).
"""

from __future__ import annotations

import json
import math
import sys


def cmd_run(args) -> int:
    from ..evolve import Run, resolve_out_dir
    from ..scene import load_scene

    scene = load_scene(args.scene, args.set or (), preset=args.preset)
    if getattr(args, "print_config", False):
        print(scene.resolved_toml())
        return 0
    out = resolve_out_dir(args.out, scene)
    as_json = getattr(args, "json", False)
    run = Run(scene, out, resume=args.resume, quiet=args.quiet, overwrite=args.overwrite)
    status = run.execute()
    for w in run.warnings:
        print(f"cfframe: warning: {w}", file=sys.stderr)
    if as_json:
        print(json.dumps(_record(run, status, out), indent=2))
        if status != 0:
            print(f"cfframe: {run.message}", file=sys.stderr)
        return status
    if status != 0:
        print(f"cfframe: {run.message}", file=sys.stderr)
        if run.outputs_left:
            print(f"cfframe: output (final snapshot, time series) in {out}", file=sys.stderr)
        else:
            print(f"cfframe: nothing was written (the run failed in its first step); "
                  f"{out} is as it was", file=sys.stderr)
        for k, v in run.headline.items():
            print(f"  {k}: {_fmt(v)}")
        return status
    print(f"{scene.name} ({scene.preset}): {run.step} steps to t = {run.t:.6g} in "
          f"{_wall(run):.1f} s; output in {out}")
    for k, v in run.headline.items():
        print(f"  {k}: {_fmt(v)}")
    return 0


def _wall(run) -> float:
    wall = run.timeseries.arrays().get("wall_time")
    return float(wall[-1]) if wall is not None and len(wall) else 0.0


def _jsonable(v):
    from ..io.provenance import jsonable

    v = jsonable(v)
    if isinstance(v, float) and not math.isfinite(v):
        return None  # JSON has no NaN / inf
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    return v


def _record(run, status: int, out) -> dict:
    """What ``--json`` prints: the scene, the outcome, where it stopped, the headline."""
    return _jsonable({
        "scene": run.scene.name, "preset": run.scene.preset, "source": run.scene.source,
        "status": status, "message": run.message or None, "out": str(out),
        "steps": run.step, "t": run.t, "t_end": run.scene.run.t_end,
        "wall_time": _wall(run), "snapshots": run.snapshot_index,
        "warnings": list(run.warnings), "headline": dict(run.headline)})


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)
