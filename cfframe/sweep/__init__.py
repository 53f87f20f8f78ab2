"""Surveys on Dask: a sweep file names a base scene (or a quasi-equilibrium sequence) and
a grid of overrides; each point is one ordinary run directory; the results are one
xarray Dataset (one dimension per swept parameter), a CSV table and figures.

    import cfframe
    result = cfframe.sweep("ov1-particles.toml", out="runs/sweep-ov1")   # LocalCluster
    result.dataset["lapse_error_max_t0"]      # over the dimension initial_data.particles
    result.failed                              # ids of the tasks that failed

``cfframe.sweep(...)`` is :func:`run_sweep` (this module is callable); ``cfframe sweep``
is its command line.  Dask is imported when a sweep runs, not when this module is.
See :mod:`cfframe.sweep.spec` for the file format, :mod:`cfframe.sweep.engine` for the
output directory and resume rules, ``docs/sweep.md`` for both with a real survey.
"""

from __future__ import annotations

import sys
import types

from .engine import EXIT_TASKS_FAILED, SweepResult, default_out_dir, plan, run_sweep
from .spec import SweepSpec, Task, load_sweep, loads_sweep

__all__ = ["run_sweep", "load_sweep", "loads_sweep", "SweepSpec", "SweepResult", "Task",
           "plan", "default_out_dir", "EXIT_TASKS_FAILED"]


class _CallableModule(types.ModuleType):
    """``cfframe.sweep(path, ...)`` calls :func:`run_sweep`: the module stays the module
    (``cfframe.sweep.load_sweep`` ...), and calling it runs a sweep."""

    def __call__(self, sweep, out=None, **kwargs) -> SweepResult:
        return run_sweep(sweep, out, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
