"""Discovery of components by entry-point name, and the pluggy lifecycle plugin manager.

Components are chosen by the name of an entry point in one of four groups (as xarray picks
a backend by ``engine=``); the name is exactly what a scene writes.  Built-ins are found
through the same entry points as third-party packages (``pyproject.toml``).

Two further groups hold the extensions a scene names by ``kind`` rather than by ``name``:
initial-data builders (``cfframe.initial_data``, ``[initial_data] kind = "tov"``; see
:mod:`cfframe.initial_data.registry`) and scene analyses (``cfframe.analyses``,
``[analysis] kind = "tov_star"``; see :mod:`cfframe.analyses`).  They are discovered,
listed and loaded by the same code (:func:`available`, :func:`plugin_info`,
:func:`load_object`); their own modules check what they load.
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata as md
from dataclasses import dataclass
from typing import Any

import pluggy

from .errors import OptionError, PluginNotFoundError
from .interfaces import BackReaction, Component, EquationOfState, FieldSolver, HydroScheme
from .options import build_options

__all__ = ["GROUPS", "KIND_CLASSES", "EXTENSION_KINDS", "PluginInfo", "available",
           "plugin_info", "load", "load_object", "extension_names", "find_extension", "create",
           "plugin_manager", "reset_caches", "lazy_exports"]

#: kind -> entry-point group
GROUPS: dict[str, str] = {
    "eos": "cfframe.eos",
    "hydro": "cfframe.hydro",
    "field_solver": "cfframe.field_solvers",
    "backreaction": "cfframe.backreaction",
    "initial_data": "cfframe.initial_data",
    "analysis": "cfframe.analyses",
}
#: kinds that are not components (no ``Options``-configured class of a seam): loaded with
#: :func:`load_object` and checked by :mod:`cfframe.initial_data.registry` /
#: :mod:`cfframe.analyses`
EXTENSION_KINDS = ("initial_data", "analysis")
KIND_CLASSES: dict[str, type] = {
    "eos": EquationOfState,
    "hydro": HydroScheme,
    "field_solver": FieldSolver,
    "backreaction": BackReaction,
}
HOOK_GROUP = "cfframe"


@dataclass(frozen=True)
class PluginInfo:
    kind: str
    group: str
    name: str
    value: str
    distribution: str
    version: str

    def as_dict(self) -> dict[str, str]:
        return {"kind": self.kind, "group": self.group, "name": self.name, "object": self.value,
                "distribution": self.distribution, "version": self.version}


def _check_kind(kind: str) -> str:
    if kind not in GROUPS:
        raise OptionError(f"unknown component kind {kind!r}; valid kinds: {', '.join(GROUPS)}")
    return kind


@functools.cache
def _entry_points(group: str) -> dict[str, md.EntryPoint]:
    eps = {}
    for ep in md.entry_points(group=group):
        eps.setdefault(ep.name, ep)  # first distribution on sys.path wins, like importlib
    return eps


def reset_caches() -> None:
    """Forget discovered entry points (after installing a plugin at run time, in tests)."""
    _entry_points.cache_clear()
    load.cache_clear()
    load_object.cache_clear()
    _plugin_manager.cache_clear()


def available(kind: str) -> list[str]:
    """Installed entry-point names of a component kind, sorted."""
    return sorted(_entry_points(GROUPS[_check_kind(kind)]))


def plugin_info(kind: str | None = None) -> list[PluginInfo]:
    """Group, name, distribution and version of every installed component."""
    kinds = [kind] if kind else list(GROUPS)
    out = []
    for k in kinds:
        group = GROUPS[_check_kind(k)]
        for name, ep in sorted(_entry_points(group).items()):
            dist = getattr(ep, "dist", None)
            out.append(PluginInfo(k, group, name, ep.value,
                                  dist.metadata["Name"] if dist else "?",
                                  dist.version if dist else "?"))
    return out


@functools.cache
def load_object(kind: str, name: str) -> Any:
    """The object the entry point ``name`` in ``kind``'s group points to (not checked:
    :func:`load` checks components, the extension kinds' modules check theirs)."""
    eps = _entry_points(GROUPS[_check_kind(kind)])
    if name not in eps:
        installed = ", ".join(sorted(eps)) or "(none installed)"
        raise PluginNotFoundError(f"unknown {kind} {name!r}; installed: {installed}")
    return eps[name].load()


def extension_names(kind: str, local: dict[str, Any]) -> list[str]:
    """Names of an extension kind: installed entry points and ``local`` (in-process
    registrations, e.g. in tests), sorted."""
    return sorted(set(available(kind)) | set(local))


def find_extension(kind: str, name: str, local: dict[str, Any], section: str):
    """What a scene's ``[section] kind = name`` names: ``(obj, origin)``.

    An in-process registration in ``local`` comes first (origin ``"in-process"``), then
    the entry point (origin ``"GROUP:NAME -> module:object"``); an unknown name raises
    :class:`~cfframe.errors.PluginNotFoundError` in one line listing the valid kinds.  The
    caller checks what it gets (a builder, an Analysis subclass).
    """
    if name in local:
        return local[name], "in-process"
    names = extension_names(kind, local)
    if name not in names:
        raise PluginNotFoundError(f"[{section}] kind = {name!r}: unknown; valid kinds: "
                                  f"{', '.join(names) or '(none installed)'}")
    eps = _entry_points(GROUPS[_check_kind(kind)])
    return load_object(kind, name), f"{GROUPS[kind]}:{name} -> {eps[name].value}"


@functools.cache
def load(kind: str, name: str) -> type[Component]:
    """The component class registered as ``name`` in ``kind``'s group."""
    if kind in EXTENSION_KINDS:
        raise OptionError(f"{kind!r} is not a component kind (use load_object); component "
                          f"kinds: {', '.join(KIND_CLASSES)}")
    group = GROUPS[_check_kind(kind)]
    eps = _entry_points(group)
    cls = load_object(kind, name)
    base = KIND_CLASSES[kind]
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise TypeError(f"entry point {group}:{name} -> {eps[name].value} is not a "
                        f"{base.__name__} subclass")
    cls.entry_point_name = name
    return cls


def create(kind: str, name: str, /, options: dict[str, Any] | None = None, *,
           where: str | None = None, **kw) -> Component:
    """A configured component: ``create("eos", "polytrope", gamma=2.0)``.

    Unknown options raise :class:`~cfframe.errors.OptionError` listing the valid ones.
    """
    cls = load(kind, name)
    opts = build_options(cls.Options, {**(options or {}), **kw}, where=where or kind)
    return cls(opts)


# ----------------------------------------------------------------------------------------
# pluggy: the run lifecycle
# ----------------------------------------------------------------------------------------
@functools.cache
def _plugin_manager() -> pluggy.PluginManager:
    from . import hookspecs

    pm = pluggy.PluginManager(HOOK_GROUP)
    pm.add_hookspecs(hookspecs)
    pm.load_setuptools_entrypoints(HOOK_GROUP)
    pm.check_pending()
    return pm


def plugin_manager() -> pluggy.PluginManager:
    """The lifecycle plugin manager, with every ``cfframe`` entry point loaded (explicitly)."""
    return _plugin_manager()


def lazy_exports(package: str, exports: dict[str, str]):
    """A module ``__getattr__`` (PEP 562) for a plugin package's face.

    ``exports`` maps each public name to the submodule that defines it (``".solver"``);
    the submodule is imported on first access.  Importing the package itself then costs
    nothing -- the plugin manager imports every plugin package for its hooks, so eager
    re-exports in ``__init__`` cost each process 0.8 s (scipy for the fem and multigrid
    solvers) -- and ``from cfframe_fem import FEMSolver`` still works.
    """

    def __getattr__(name: str):
        if name in exports:
            return getattr(importlib.import_module(exports[name], package), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
