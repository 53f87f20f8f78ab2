"""``cfframe bench``: each hot path timed beside a baseline measured in the same process.

A benchmark is a :class:`Benchmark` record; plugins contribute theirs through the pluggy
hook ``cfframe_benchmarks`` (return a list), so ``cfframe bench`` covers every installed
plugin.  Timings are medians of ``repeat`` runs after one warm-up call of each (numba
compilation and caches excluded); the ratio to the baseline is what to compare across
machines, since absolute times depend on the load of the machine.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .numerics.threads import thread_limits

__all__ = ["Benchmark", "collect", "time_call", "run_benchmark", "main"]


@dataclass
class Benchmark:
    """One benchmark.

    name : dotted name, e.g. ``"sph.density"``; ``cfframe bench sph`` selects by prefix
    params : parameters shown with the result (e.g. ``{"n": 100000, "threads": 1}``)
    setup : () -> context, called once (not timed)
    run : (context) -> any, the hot path
    baseline : (context) -> any, the same-run reference (a bare loop, a GEMM, a direct solve)
    baseline_name : what the baseline is
    threads : BLAS and numba threads during the timing (None: leave as is)
    """

    name: str
    params: dict[str, Any]
    setup: Callable[[], Any]
    run: Callable[[Any], Any]
    baseline: Callable[[Any], Any] | None = None
    baseline_name: str = ""
    threads: int | None = None
    notes: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def collect() -> list[Benchmark]:
    """All benchmarks registered through the ``cfframe_benchmarks`` hook."""
    from .registry import plugin_manager

    out: list[Benchmark] = []
    for group in plugin_manager().hook.cfframe_benchmarks():
        out.extend(group or [])
    return out


def time_call(fn: Callable[[], Any], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run_benchmark(b: Benchmark, repeat: int = 5) -> dict[str, Any]:
    with thread_limits(b.threads):
        ctx = b.setup()
        b.run(ctx)  # warm-up: compilation, caches
        seconds = time_call(lambda: b.run(ctx), repeat)
        base = None
        if b.baseline is not None:
            b.baseline(ctx)
            base = time_call(lambda: b.baseline(ctx), repeat)
    rec = {"name": b.name, "params": dict(b.params), "seconds": seconds,
           "baseline": b.baseline_name or None, "baseline_seconds": base,
           "ratio": (seconds / base) if base else None}
    if isinstance(ctx, dict) and "extra" in ctx:
        rec["extra"] = ctx["extra"]
    return rec


def _select(benches: list[Benchmark], names: list[str]) -> list[Benchmark]:
    if not names:
        return benches
    out = [b for b in benches if any(b.name == n or b.name.startswith(n + ".")
                                     or b.name.startswith(n) for n in names)]
    return out


def main(names: list[str] | None = None, *, as_json: bool = False, repeat: int = 5,
         list_only: bool = False) -> int:
    from .errors import SceneError

    benches = collect()
    chosen = _select(benches, list(names or []))
    if names and not chosen:
        raise SceneError(f"no benchmark matches {' '.join(names)!r}; registered: "
                         f"{', '.join(b.name for b in benches) or '(none)'}")
    if list_only:
        for b in chosen:
            print(f"{b.name}  {json.dumps(b.params)}  baseline: {b.baseline_name or '-'}")
        return 0
    records = []
    for b in chosen:
        rec = run_benchmark(b, repeat=repeat)
        records.append(rec)
        if not as_json:
            _print_row(rec)
    if as_json:
        print(json.dumps(records, indent=2))
    return 0


def _print_row(rec: dict[str, Any]) -> None:
    params = ", ".join(f"{k}={v}" for k, v in rec["params"].items())
    base = ""
    if rec["baseline_seconds"] is not None:
        base = (f"  baseline {rec['baseline']}: {rec['baseline_seconds'] * 1e3:9.3f} ms"
                f"  ratio {rec['ratio']:6.2f}")
    print(f"{rec['name']:<34} {params:<34} {rec['seconds'] * 1e3:9.3f} ms{base}")
    sys.stdout.flush()
