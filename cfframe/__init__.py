"""cfframe: relativistic Lagrangian hydrodynamics in conformally flat gravity.

The public surface is declared here once.  Components (equation of state, hydro scheme,
field solver, back-reaction) are found by entry-point name::

    import cfframe
    cfframe.available("field_solver")          # ['fem', 'flat', 'multigrid', 'spectral']
    eos = cfframe.create("eos", "polytrope", gamma=2.0, k=100.0)
    scene = cfframe.load_scene("ov1", overrides=["field_solver.name=multigrid"])
    result = cfframe.run(scene, out="runs/ov1")
"""

from .errors import (
    CFFrameError,
    FieldSolveError,
    NonFiniteError,
    OptionError,
    ParticleError,
    PluginNotFoundError,
    SceneError,
)
from .interfaces import (
    BackReaction,
    BackReactionResult,
    Body,
    Discretization,
    EOSState,
    EquationOfState,
    FieldEvaluator,
    FieldSolver,
    HydroScheme,
    Layout,
    MatterSample,
    Metric,
    MetricAtPoints,
    ParticleState,
    SolveRecord,
)
from .units import Units
from .version import __version__


def available(kind: str) -> list[str]:
    """Installed entry-point names of ``kind``: "eos", "hydro", "field_solver", "backreaction"."""
    from .registry import available as _available

    return _available(kind)


def create(kind: str, name: str, **options):
    """A configured component; an unknown option raises OptionError listing the valid ones."""
    from .registry import create as _create

    return _create(kind, name, options)


def load_scene(name_or_path, overrides=(), *, preset: str | None = "quick"):
    """A validated :class:`cfframe.scene.Scene` from a built-in name or a TOML path.

    ``overrides``: ``["section.key=value", ...]`` or ``{"section.key": value}``.
    """
    from .scene import load_scene as _load

    return _load(name_or_path, overrides, preset=preset)


def run(scene, out=None, *, preset: str = "quick", overrides=(), resume: bool = False,
        quiet: bool = True, overwrite: bool = False):
    """Evolve a scene into ``out``; returns the finished :class:`cfframe.evolve.Run`."""
    from .evolve import run as _run

    return _run(scene, out, preset=preset, overrides=overrides, resume=resume, quiet=quiet,
                overwrite=overwrite)


def open_run(path):
    """Read a run directory back: a :class:`cfframe.io.run_reader.RunOutput` with the time
    series as an ``xarray.Dataset`` (``.timeseries``), ``.analysis`` (analysis.json),
    ``.scene``, ``.provenance``, ``.units`` and the snapshots, read one at a time
    (``.snapshot(i)``, iteration).  Needs xarray (imported when called, not by ``import cfframe``).
    """
    from .io.run_reader import open_run as _open_run

    return _open_run(path)


def __getattr__(name: str):
    # ``cfframe.sweep``: the module cfframe.sweep, imported on first use (it imports Dask
    # only when a sweep runs); calling it, ``cfframe.sweep(path, out, ...)``, runs a sweep
    if name == "sweep":
        import importlib

        return importlib.import_module(".sweep", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "__version__",
    "available",
    "create",
    "load_scene",
    "run",
    "sweep",
    "open_run",
    "Units",
    "CFFrameError",
    "SceneError",
    "OptionError",
    "PluginNotFoundError",
    "FieldSolveError",
    "NonFiniteError",
    "ParticleError",
    "EquationOfState",
    "EOSState",
    "HydroScheme",
    "ParticleState",
    "MatterSample",
    "FieldSolver",
    "Discretization",
    "FieldEvaluator",
    "Metric",
    "MetricAtPoints",
    "SolveRecord",
    "Layout",
    "Body",
    "BackReaction",
    "BackReactionResult",
]
