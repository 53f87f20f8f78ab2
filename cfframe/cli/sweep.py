"""``cfframe sweep SWEEP.toml``: a survey of runs (or quasi-equilibrium sequences) on Dask.

Prints the plan, the Dask cluster and its dashboard address, a progress bar of finished
tasks, every failure as it happens, and at the end the results written.  Exit 0 when every
task finished, 5 when one or more failed (the others finished; each failure is listed, and
recorded in ``tasks/<id>.json``), 2 for bad input (one line naming the key; nothing
written), 130 when interrupted (``--resume`` continues).
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_parser", "run"]

EPILOG = """\
exit codes:
  0    every task finished
  2    bad input: the sweep file (unknown table or key, a swept key a scene refuses, ...),
       an output directory holding another sweep (use --resume or --overwrite), a
       scheduler that cannot be reached; one line naming it, nothing written
  5    one or more tasks failed (listed; the others finished and the results are written)
  130  interrupted (Ctrl-C): --resume continues, finished tasks are not rerun
see docs/sweep.md
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    sp = subparsers.add_parser(
        "sweep", help="a survey of runs or QE sequences over a grid of parameters, on Dask",
        description="Run every point of a sweep file (a base scene or QE sequence and a "
                    "grid of overrides) as its own run directory on a Dask cluster, then "
                    "write the results (NetCDF/HDF5 Dataset, CSV) and figures.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.add_argument("sweep", help="the sweep file (TOML; see docs/sweep.md)")
    sp.add_argument("--out", metavar="DIR", help="output directory "
                    "(default: runs/sweep-NAME)")
    sp.add_argument("--scheduler", metavar="ADDRESS", help="use a running Dask scheduler "
                    "(e.g. tcp://10.0.0.5:8786) instead of a LocalCluster")
    sp.add_argument("--workers", type=int, default=None, metavar="N",
                    help="LocalCluster worker processes (default: the sweep's, else one per "
                         "core)")
    sp.add_argument("--timeout", type=float, default=None, metavar="SECONDS",
                    help="wall-clock limit of one task (default: the sweep's; 0: none)")
    sp.add_argument("--resume", action="store_true", help="continue the sweep in DIR: "
                    "finished tasks are not rerun, stopped ones resume from checkpoints")
    sp.add_argument("--overwrite", action="store_true", help="replace the sweep in DIR")
    sp.add_argument("--list", action="store_true", help="print the tasks and their "
                    "directories, run nothing")
    sp.add_argument("--no-figures", action="store_true", help="write the tables only")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    return sp


def _say(text: str) -> None:
    print(f"cfframe sweep: {text}", file=sys.stderr, flush=True)


def run(args) -> int:
    from ..sweep import default_out_dir, load_sweep, plan, run_sweep

    spec = load_sweep(args.sweep)
    if args.list:
        from pathlib import Path

        out = Path(args.out) if args.out else default_out_dir(spec)
        done = set()
        if (out / "sweep.toml").is_file():
            done = {t.id for t in plan(spec, out)[0]}
        print(f"sweep {spec.name} ({spec.kind}): {len(spec.tasks)} tasks over "
              + (" x ".join(f"{d.name} ({d.size})" for d in spec.dims) or "no dimension"))
        for t in spec.tasks:
            print(f"  {'done ' if t.id in done else 'to do'}  {out / 'tasks' / t.id}  "
                  f"{t.label()}")
        return 0
    result = run_sweep(spec, args.out, scheduler=args.scheduler, workers=args.workers,
                       resume=args.resume, overwrite=args.overwrite, quiet=args.quiet,
                       figures=not args.no_figures, timeout=args.timeout, message=_say)
    for w in result.warnings:
        print(f"cfframe sweep: warning: {w}", file=sys.stderr)
    n = len(result.spec.tasks)
    print(f"sweep {result.spec.name}: {n - len(result.failed)} of {n} tasks finished "
          f"({len(result.skipped)} before this run, {len(result.ran)} run now) in "
          f"{result.wall_time:.1f} s; output in {result.out}")
    print("  results: " + ", ".join(str(p) for p in result.paths.values()))
    if result.figures:
        print(f"  figures: {len(result.figures)} in {result.out / 'figures'}")
    if result.failed:
        print(f"cfframe sweep: error: {len(result.failed)} of {n} tasks failed:",
              file=sys.stderr)
        for tid in result.failed:
            rec = result.records[tid]
            print(f"  {tid} ({result.task(tid).label()}): {rec.get('error')} "
                  f"[log: {result.out / 'tasks' / (tid + '.log')}]", file=sys.stderr)
        print("  cfframe sweep --resume runs them again (finished tasks are kept)",
              file=sys.stderr)
    return result.exit_code
