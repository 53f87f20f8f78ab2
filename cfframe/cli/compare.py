"""``cfframe compare PROBLEM --solvers a,b,c``: accuracy against cost of the field solvers.

Progress goes to stderr (also with ``--json``, whose records alone are on stdout); an
output directory that is not empty is refused unless ``--overwrite``; the exit code is 3
when any rung failed (a solver refusing a problem with more bodies than it solves is not
a failure), 0 when every rung ran.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path


def add_parser(sub) -> None:
    sp = sub.add_parser("compare", help="solve a static problem (or run a scene) with several "
                        "field solvers over their resolution ladders; error vs cost")
    sp.add_argument("problem", nargs="?", help="a static problem (see --list) or a built-in "
                    "scene name (a short dynamical run per rung)")
    sp.add_argument("--solvers", default=None, help="comma-separated field solvers "
                    "(default: every installed one except 'flat')")
    sp.add_argument("--ladder", default=None, metavar="COARSE..FINE",
                    help="slice of each solver's resolution ladder by label")
    sp.add_argument("--out", default=None, metavar="DIR", help="output directory "
                    "(default: compare/PROBLEM)")
    sp.add_argument("--json", action="store_true", help="print the records as JSON on "
                    "stdout (progress stays on stderr)")
    sp.add_argument("--overwrite", action="store_true", help="replace the files of an "
                    "earlier comparison in the output directory")
    sp.add_argument("--list", action="store_true", help="list the problems and ladders")
    sp.add_argument("--timeout", type=float, default=900.0, help="seconds per rung (> 0)")
    sp.add_argument("--t-end", type=float, default=10.0, help="simulated time of the "
                    "dynamical runs when PROBLEM is a scene (default 10)")


def run(args) -> int:
    from .. import registry
    from ..compare import PROBLEMS, compare, compare_scene, format_table, write_chart
    from ..errors import SceneError
    from ..scene import builtin_scenes

    if args.list or not args.problem:
        for name, p in PROBLEMS.items():
            print(f"{name:<14} {p.description}")
        print()
        for name in registry.available("field_solver"):
            if name == "flat":
                continue
            try:
                ladder = registry.load("field_solver", name).resolution_ladder()
            except Exception as exc:  # noqa: BLE001 - listing only
                ladder = {f"(cannot load: {exc})": {}}
            print(f"ladder {name:<10} " + ", ".join(ladder))
        return 0 if args.list else 2
    scenes = builtin_scenes()
    if args.problem not in PROBLEMS and args.problem not in scenes:
        raise SceneError(f"unknown problem {args.problem!r}; valid problems: "
                         f"{', '.join(PROBLEMS)}; or a scene: {', '.join(scenes)}")
    installed = registry.available("field_solver")
    solvers = [s for s in (args.solvers.split(",") if args.solvers else installed)
               if s and (args.solvers or s != "flat")]
    for s in solvers:
        if s not in installed:
            raise SceneError(f"--solvers: unknown field_solver {s!r}; installed: "
                             f"{', '.join(installed)}")
    if args.ladder:
        ladders = {s: list(registry.load("field_solver", s).resolution_ladder())
                   for s in solvers}
        known = {label for labels in ladders.values() for label in labels}
        lo, sep, hi = args.ladder.partition("..")
        for end in ((lo, hi) if sep else (lo,)):
            if end and end not in known:
                raise SceneError(f"--ladder: unknown rung {end!r}; the ladders are " + "; ".join(
                    f"{s}: {', '.join(labels)}" for s, labels in ladders.items()))
        if not sep:
            args.ladder = f"{lo}..{lo}"
    for flag, value in (("--timeout", args.timeout), ("--t-end", args.t_end)):
        if not (value > 0 and math.isfinite(value)):
            raise SceneError(f"{flag} {value!r}: out of range, must be a positive number")
    out = Path(args.out) if args.out else Path("compare") / args.problem
    _check_out(out, args.overwrite)

    def progress(msg):
        print(msg, file=sys.stderr, flush=True)

    if args.problem in PROBLEMS:
        records = compare(args.problem, solvers, ladder=args.ladder, timeout=args.timeout,
                          progress=progress)
    else:
        records = compare_scene(args.problem, solvers, ladder=args.ladder, t_end=args.t_end,
                                timeout=args.timeout, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(records, indent=2) + "\n")
    write_chart(records, out / "accuracy_vs_cost.png", args.problem)
    if args.json:
        print(json.dumps(records, indent=2))
    else:
        print(format_table(records))
        print(f"\nwrote {out / 'compare.json'} and {out / 'accuracy_vs_cost.png'}")
    failed = [r for r in records if r.get("failed")
              and not str(r["failed"]).startswith("refused:")]
    for r in failed:
        print(f"cfframe: compare: {r['solver']} {r.get('resolution', '?')} failed: "
              f"{r['failed']}", file=sys.stderr)
    return 3 if failed else 0


def _check_out(out: Path, overwrite: bool) -> None:
    """The output directory: refused if it is a file, or not empty without --overwrite
    (checked before any rung runs)."""
    from ..errors import RunDirectoryError

    if out.exists() and not out.is_dir():
        raise RunDirectoryError(f"--out {str(out)!r} is a file, not a directory")
    if out.is_dir() and not overwrite and any(out.iterdir()):
        raise RunDirectoryError(f"output directory {str(out)!r} is not empty (use "
                                "--overwrite to replace its comparison, or another --out)")
