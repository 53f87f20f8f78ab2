"""Progress of a run on stderr (a lifecycle hook implementation): simulated time, steps
per second, field iterations, ETA.  ``cfframe run --quiet`` turns it off.

On a terminal it is a tqdm bar.  When stderr is not a terminal (a log file, a batch
system, a pipe) it is plain lines instead, one at the end of the first step, then one
whenever another tenth of ``t_end`` is done or ``CFFRAME_PROGRESS_INTERVAL`` seconds
(default 30) have passed, and one at the end::

    ov1: step 12  t=10.3/120 (9%)  dt=0.861  iters=18  13.1 steps/s  ETA 0:01:12

The rate and the ETA are measured from the end of the first step this process took, so
the first step's JIT compilation (numba: seconds) does not enter them; until a second
step has ended the line says how long the first took.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field

from .hookspecs import hookimpl

__all__ = ["Estimate", "format_eta", "plain_line"]

_DISPLAYS: dict[int, _Display] = {}


def format_eta(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds) or seconds < 0:
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


@dataclass
class Estimate:
    """Rate and ETA of a run from the steps after its first one in this process.

    ``start(wall, t, step)`` at the run's start; ``update(wall, t, step)`` at the end of
    each step.  The first update marks the reference point (its cost, JIT compilation
    included, is ``first_step_seconds``); later ones measure ``steps_per_second`` and the
    simulated time per wall second that gives ``eta(t_end)``."""

    wall0: float = 0.0
    t0: float = 0.0
    step0: int = 0
    first: tuple[float, float, int] | None = None
    last: tuple[float, float, int] | None = None
    first_step_seconds: float | None = None

    def start(self, wall: float, t: float, step: int) -> None:
        self.wall0, self.t0, self.step0 = wall, t, step
        self.first = self.last = None

    def update(self, wall: float, t: float, step: int) -> None:
        if self.first is None:
            self.first = (wall, t, step)
            self.first_step_seconds = wall - self.wall0
        self.last = (wall, t, step)

    @property
    def measured(self) -> bool:
        return self.first is not None and self.last is not None \
            and self.last[2] > self.first[2] and self.last[0] > self.first[0]

    @property
    def steps_per_second(self) -> float | None:
        if not self.measured:
            return None
        return (self.last[2] - self.first[2]) / (self.last[0] - self.first[0])

    def eta(self, t_end: float) -> float | None:
        if not self.measured:
            return None
        speed = (self.last[1] - self.first[1]) / (self.last[0] - self.first[0])
        if not speed > 0:
            return None
        return max(t_end - self.last[1], 0.0) / speed


def plain_line(name: str, step: int, t: float, t_end: float, dt: float, iters,
               est: Estimate, final: bool = False) -> str:
    pct = 100.0 * min(t / t_end, 1.0) if t_end > 0 else 100.0
    head = (f"{name}: step {step}  t={t:.4g}/{t_end:.4g} ({pct:.0f}%)  dt={dt:.3g}  "
            f"iters={iters}")
    rate = est.steps_per_second
    if final:
        return f"{head}  done"
    if rate is None:
        first = est.first_step_seconds
        return f"{head}  first step {first:.1f} s (compilation included)" \
            if first is not None else head
    return f"{head}  {rate:.3g} steps/s  ETA {format_eta(est.eta(t_end))}"


@dataclass
class _Display:
    name: str
    t_end: float
    tty: bool
    stream: object
    est: Estimate = field(default_factory=Estimate)
    bar: object = None
    last_line_wall: float = -math.inf
    last_line_fraction: float = -1.0
    interval: float = 30.0

    def step_end(self, t: float, step: int, dt: float, iters, final: bool,
                 wall: float) -> None:
        self.est.update(wall, t, step)
        t_next = t + dt
        if self.tty:
            self._bar(t_next, dt, iters, final)
            return
        frac = min(t_next / self.t_end, 1.0) if self.t_end > 0 else 1.0
        first = self.last_line_wall == -math.inf
        due = first or final or frac >= self.last_line_fraction + 0.1 \
            or wall - self.last_line_wall >= self.interval
        if due:
            line = plain_line(self.name, step + (0 if final else 1), t if final else t_next,
                              self.t_end, dt, iters, self.est, final)
            print(line, file=self.stream, flush=True)
            self.last_line_wall = wall
            self.last_line_fraction = frac

    def _bar(self, target, dt, iters, final):
        bar = self.bar
        rate = self.est.steps_per_second
        eta = format_eta(self.est.eta(self.t_end))
        shown = f"{rate:.2f} steps/s" if rate is not None else "first step"
        bar.set_postfix_str(f"{shown}, ETA {eta}, dt={dt:.3g}, iters={iters}",
                            refresh=False)
        target = min(target, bar.total)
        if final:
            bar.n = target
            bar.refresh()
        elif target > bar.n:
            bar.update(target - bar.n)  # honours tqdm's mininterval

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _interval() -> float:
    try:
        return max(float(os.environ.get("CFFRAME_PROGRESS_INTERVAL", "30")), 0.0)
    except ValueError:
        return 30.0


@hookimpl
def cfframe_run_start(run):
    if run.quiet:
        return
    stream = sys.stderr
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):
        tty = False
    t_end = run.scene.run.t_end
    d = _Display(run.scene.name, t_end, tty, stream, interval=_interval())
    d.est.start(time.perf_counter(), run.t, run.step)
    if tty:
        from tqdm import tqdm

        d.bar = tqdm(total=t_end, initial=min(run.t, t_end), file=stream, unit="M",
                     unit_scale=False, dynamic_ncols=True, desc=f"{run.scene.name}",
                     bar_format="{desc}: {percentage:3.0f}%|{bar}| t={n:.4g}/{total:.4g} "
                                "[{elapsed}{postfix}]")
    _DISPLAYS[id(run)] = d


@hookimpl
def cfframe_step_end(run, step):
    d = _DISPLAYS.get(id(run))
    if d is None:
        return
    d.step_end(step.t, step.step, step.dt, step.row.get("field_iterations", 0), step.final,
               time.perf_counter())


@hookimpl
def cfframe_run_end(run, status):
    d = _DISPLAYS.pop(id(run), None)
    if d is not None:
        d.close()
