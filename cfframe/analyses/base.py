"""The scene-analysis base class and its lookup by kind.

An analysis is named in a scene's ``[analysis]`` table (``kind = "..."``) and follows the
run: ``start(run)``, ``step(run, step)`` every step, ``finish(run) -> dict`` at the end,
writing its figures (PNG) into the run directory and returning its headline numbers, which
the run prints and stores in ``analysis.json``.

An analysis is a subclass of :class:`Analysis` (with a frozen ``Options`` dataclass for the
rest of the ``[analysis]`` table) registered under its ``kind`` in the entry-point group
``cfframe.analyses``::

    [project.entry-points."cfframe.analyses"]
    my_comparison = "my_package.analysis:MyComparison"

The built-ins (:mod:`cfframe.analyses.tov_star`, :mod:`cfframe.analyses.dust_collapse`) are
registered in cfframe's own ``pyproject.toml`` the same way; discovery and listing are
:mod:`cfframe.registry`'s (kind ``"analysis"``).  :func:`register_analysis` adds one in
this process only (tests); it shadows an installed entry point of the same name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["Analysis", "GROUP", "register_analysis", "analysis_kinds", "get_analysis",
           "analyses"]

#: the entry-point group of scene analyses
GROUP = "cfframe.analyses"
_KIND = "analysis"
_REGISTRY: dict[str, type] = {}


@dataclass(frozen=True)
class _NoOptions:
    pass


class Analysis:
    """Base class: override what you need."""

    Options: type = _NoOptions

    def __init__(self, options):
        self.options = options

    def start(self, run) -> None:
        """Called once the run is set up (initial state known)."""

    def step(self, run, step) -> None:
        """Called after every step (``step`` is a :class:`cfframe.evolve.StepInfo`)."""

    def finish(self, run) -> dict[str, Any]:
        """Write figures into ``run.out_dir``; return the headline numbers."""
        return {}

    def state(self) -> dict[str, Any]:
        """What must survive a checkpoint (arrays / scalars)."""
        return {}

    def restore(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`state`."""


def register_analysis(name: str):
    """Class decorator registering an :class:`Analysis` as ``name`` in this process only."""

    def deco(cls):
        _REGISTRY[name] = cls
        return cls

    return deco


def analysis_kinds() -> list[str]:
    """Names of every analysis (installed entry points and in-process ones), sorted."""
    from .. import registry

    return registry.extension_names(_KIND, _REGISTRY)


def get_analysis(name: str) -> type[Analysis]:
    """The :class:`Analysis` subclass a scene names ``kind = name``.

    Raises :class:`~cfframe.errors.PluginNotFoundError` (one line, the valid kinds) for an
    unknown name, :class:`TypeError` if the entry point is not an Analysis subclass.
    """
    from .. import registry

    cls, origin = registry.find_extension(_KIND, name, _REGISTRY, "analysis")
    if not (isinstance(cls, type) and issubclass(cls, Analysis)):
        raise TypeError(f"entry point {origin} is not an Analysis subclass "
                        "(cfframe.analyses.Analysis)")
    return cls


def analyses() -> dict[str, type]:
    """Every analysis, loaded (imports every analysis plugin: for listings)."""
    return {name: get_analysis(name) for name in analysis_kinds()}
