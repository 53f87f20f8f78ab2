"""``cfframe bench``: the benchmarks of the hot paths (see :mod:`cfframe.bench`)."""

from __future__ import annotations


def cmd_bench(args) -> int:
    from ..bench import main as bench_main

    return bench_main(args.names, as_json=args.json, repeat=args.repeat, list_only=args.list)
