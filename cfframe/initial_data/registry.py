"""Initial-data builders, found by entry point (group ``cfframe.initial_data``).

A builder turns the ``[initial_data]`` table of a scene into particles.  It is a callable
with a frozen ``Options`` dataclass (built with :func:`cfframe.options.option`), given the
validated options and the scene's components::

    from cfframe.initial_data.registry import InitialData, SceneComponents, initial_data_builder

    @initial_data_builder(Options=BoxOptions)
    def build_box(options: BoxOptions, components: SceneComponents) -> InitialData: ...

and registered under the name a scene writes as ``kind`` (``[initial_data] kind =
"uniform_box"``) in the package's ``pyproject.toml``::

    [project.entry-points."cfframe.initial_data"]
    uniform_box = "my_package.box:build_box"

The built-in builders (:mod:`cfframe.initial_data.builders`: ``snapshot``, ``tov``,
``dust_ball``) are registered in cfframe's own ``pyproject.toml`` the same way, so
``cfframe plugins`` lists them with their distribution and version like any other.
Discovery is :mod:`cfframe.registry`'s (kind ``"initial_data"``).

:func:`register` adds a builder in this process only (tests, notebooks); it shadows an
installed entry point of the same name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, is_dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..interfaces import EquationOfState, MetricAtPoints, ParticleState

if TYPE_CHECKING:
    from ..interfaces import BackReaction, FieldSolver, HydroScheme

__all__ = ["InitialData", "SceneComponents", "Builder", "initial_data_builder", "register",
           "kinds", "builders", "get", "GROUP"]

#: the entry-point group of initial-data builders
GROUP = "cfframe.initial_data"
_KIND = "initial_data"
_REGISTRY: dict[str, Builder] = {}


@dataclass
class InitialData:
    """What a builder returns.

    state : the particles (u~ at t = 0; the run does the initial half step)
    eos : the EOS to evolve with if the builder changed it (e.g. TOV rescaling k), else None
    metric : optional callable ``points (m,3) -> MetricAtPoints`` giving the initial data's
        metric (exact where known); used for the particle pressure before the first solve
    info : numbers describing the initial data (written into run attributes and printed)
    bodies : optional (n,) body label of every particle, 0 or 1, for a binary: the run's
        first layout takes these two stars whatever the kernel supports do (stars whose
        supports touch are still two), and membership follows from there (cfframe.layout)
    """

    state: ParticleState
    eos: EquationOfState | None = None
    metric: Callable[[Any], MetricAtPoints] | None = None
    info: dict[str, Any] = field(default_factory=dict)
    bodies: np.ndarray | None = None


@dataclass(frozen=True)
class SceneComponents:
    """The scene's components, as a builder receives them.

    eos : the scene's equation of state (a builder that changes it, e.g. rescales a
        polytrope's k, returns the new one in :attr:`InitialData.eos`)
    hydro : the scene's hydro scheme, configured but *not initialised*: it holds no particles
        yet (the run hands it the builder's particles afterwards).  Use its services that need
        no particles, e.g. :meth:`~cfframe.interfaces.HydroScheme.density_estimator` for
        particles in equilibrium with the scheme's own density (the HCP lattice does).
    symmetry : the run's symmetry, ``"none"``, ``"equatorial"`` or ``"spherical"`` (with a
        mirror symmetry store the z >= 0 particles only, each standing for two images of
        half its mass)
    field_solver, backreaction : the scene's other components (None where a caller has none,
        e.g. a test building initial data alone)
    """

    eos: EquationOfState
    hydro: HydroScheme | None = None
    symmetry: str = "none"
    field_solver: FieldSolver | None = None
    backreaction: BackReaction | None = None


@dataclass(frozen=True)
class _NoOptions:
    """This builder has no options."""


@dataclass(frozen=True)
class Builder:
    """A loaded builder: ``build(options, components) -> InitialData``.

    origin : ``"cfframe.initial_data:NAME -> module:object"`` for an entry point,
        ``"in-process"`` for :func:`register`
    """

    name: str
    Options: type
    build: Callable[..., InitialData]
    doc: str = ""
    origin: str = "in-process"


def _first_line(fn) -> str:
    return (fn.__doc__ or "").strip().split("\n")[0]


def initial_data_builder(*, Options: type = _NoOptions):
    """Decorator declaring ``build(options, components) -> InitialData`` a builder with
    ``Options`` (it only attaches ``build.Options``; the entry point gives the name)."""

    def deco(fn):
        fn.Options = Options
        return fn

    return deco


def register(name: str, *, Options: type):
    """Decorator registering ``build(options, components) -> InitialData`` as ``name`` in
    this process only (tests); shadows an installed entry point of that name."""

    def deco(fn):
        if name in _REGISTRY and _REGISTRY[name].build is not fn:
            raise ValueError(f"initial-data builder {name!r} registered twice")
        _REGISTRY[name] = Builder(name, Options, fn, _first_line(fn))
        return fn

    return deco


def kinds() -> list[str]:
    """Names of every builder (installed entry points and in-process ones), sorted."""
    from .. import registry

    return registry.extension_names(_KIND, _REGISTRY)


def get(name: str) -> Builder:
    """The builder a scene names ``kind = name``.

    Raises :class:`~cfframe.errors.PluginNotFoundError` (one line, the valid kinds) for an
    unknown name, :class:`TypeError` if the entry point is not a builder.
    """
    from .. import registry

    obj, origin = registry.find_extension(_KIND, name, _REGISTRY, "initial_data")
    if isinstance(obj, Builder):
        return obj
    Options = getattr(obj, "Options", _NoOptions)
    if not callable(obj) or not (isinstance(Options, type) and is_dataclass(Options)):
        raise TypeError(f"entry point {origin} is not an initial-data builder (a callable "
                        "build(options, components) with an Options dataclass; see "
                        "cfframe.initial_data.registry)")
    return Builder(name, Options, obj, _first_line(obj), origin)


def builders() -> dict[str, Builder]:
    """Every builder, loaded (imports every initial-data plugin: for listings)."""
    return {name: get(name) for name in kinds()}
