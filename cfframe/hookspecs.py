"""Lifecycle hook specifications (pluggy project ``cfframe``).

Implement any of these in a module or object and register it under the entry-point group
``cfframe`` (the core's own writers and progress display are registered exactly so).
Every hook receives the :class:`cfframe.evolve.Run` it belongs to.
"""

from __future__ import annotations

import pluggy

hookspec = pluggy.HookspecMarker("cfframe")
hookimpl = pluggy.HookimplMarker("cfframe")


@hookspec
def cfframe_run_start(run) -> None:
    """The run is set up (initial state built or checkpoint loaded); nothing returned."""


@hookspec
def cfframe_diagnostics(run, step) -> dict | None:
    """Extra time-series quantities for this step: ``{name: scalar or array}`` or None.

    Called after the step's own diagnostics; the returned items are recorded in
    ``timeseries.h5`` (one dataset per name, first axis time).
    """


@hookspec
def cfframe_step_end(run, step) -> None:
    """A step finished; ``step`` is a :class:`cfframe.evolve.StepInfo`; nothing returned."""


@hookspec
def cfframe_layout_changed(run, before, after) -> None:
    """The number of bodies changed this step (e.g. the binary -> single switch of a
    merger): ``before`` and ``after`` are :class:`cfframe.interfaces.Layout`; called before
    the first solve on the new layout (``run.metric`` is still the last one on the old);
    nothing returned."""


@hookspec
def cfframe_snapshot_written(run, path) -> None:
    """A snapshot file was written at ``path``; nothing returned."""


@hookspec
def cfframe_run_end(run, status) -> None:
    """The run ended with ``status`` (0 ok, 3 field solve failed, 4 non-finite state, ...)."""


@hookspec
def cfframe_benchmarks() -> list | None:
    """Benchmarks to add to ``cfframe bench``: a list of :class:`cfframe.bench.Benchmark`."""
