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

A broken third-party distribution disables only itself: a component entry point that
fails to import, or names something that is not a usable component of its seam (not a
subclass, abstract methods left unimplemented), raises
:class:`~cfframe.errors.PluginLoadError` (one line naming the distribution and the entry
point) when a scene selects it, and nothing before; a lifecycle hook plugin (group
``cfframe``) that fails to import or to validate (a misspelled hook) is skipped with a
warning naming it, and the run goes on with the others.  :func:`check_plugins` loads every
entry point and reports what fails (``cfframe plugins`` shows it).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.metadata as md
import inspect
import logging
from dataclasses import dataclass
from typing import Any

import pluggy

from .errors import OptionError, PluginLoadError, PluginNotFoundError
from .interfaces import BackReaction, Component, EquationOfState, FieldSolver, HydroScheme
from .options import build_options

__all__ = ["GROUPS", "KIND_CLASSES", "EXTENSION_KINDS", "PluginInfo", "available",
           "plugin_info", "hook_plugin_info", "check_plugins", "hook_failures", "load",
           "load_object", "extension_names", "find_extension", "create", "plugin_manager",
           "reset_caches", "lazy_exports", "HOOK_GROUP"]

log = logging.getLogger("cfframe.registry")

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
    error: str | None = None  # why it cannot be loaded (check_plugins), None if it can

    def as_dict(self) -> dict[str, str]:
        d = {"kind": self.kind, "group": self.group, "name": self.name, "object": self.value,
             "distribution": self.distribution, "version": self.version}
        if self.error is not None:
            d["error"] = self.error
        return d


@functools.cache
def _dist(ep: md.EntryPoint) -> tuple[str, str]:
    """(name, version) of the distribution of an entry point (cached: reading the
    metadata costs a few milliseconds each time)."""
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "?", "?"
    try:
        return dist.metadata["Name"] or "?", dist.version or "?"
    except Exception:  # noqa: BLE001 - broken metadata: only for messages
        return "?", "?"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _origin(group: str, name: str, ep: md.EntryPoint) -> str:
    dist, version = _dist(ep)
    return f"entry point {group}:{name} = {ep.value!r} of the distribution {dist} {version}"


def _load_error(kind: str, name: str, ep: md.EntryPoint, why: str) -> PluginLoadError:
    dist, _ = _dist(ep)
    exc = PluginLoadError(f"{kind} {name!r} cannot be used: {_origin(GROUPS[kind], name, ep)}"
                          f" {why}; fix or uninstall {dist}, or choose another {kind}")
    exc.reason = why
    return exc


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
    _dist.cache_clear()
    load.cache_clear()
    load_object.cache_clear()
    _plugin_manager.cache_clear()


def available(kind: str) -> list[str]:
    """Installed entry-point names of a component kind, sorted."""
    return sorted(_entry_points(GROUPS[_check_kind(kind)]))


def plugin_info(kind: str | None = None) -> list[PluginInfo]:
    """Group, name, distribution and version of every installed component (nothing is
    imported: :func:`check_plugins` adds whether each loads)."""
    kinds = [kind] if kind else list(GROUPS)
    out = []
    for k in kinds:
        group = GROUPS[_check_kind(k)]
        for name, ep in sorted(_entry_points(group).items()):
            out.append(PluginInfo(k, group, name, ep.value, *_dist(ep)))
    return out


def hook_plugin_info() -> list[PluginInfo]:
    """The lifecycle hook plugins (group ``cfframe``), kind ``"hook"``, each with the
    error that made the plugin manager skip it (None for the loaded ones)."""
    _plugin_manager()
    failed = {f.name: f.error for f in _HOOK_FAILURES}
    out = []
    for name, ep in sorted(_entry_points(HOOK_GROUP).items()):
        out.append(PluginInfo("hook", HOOK_GROUP, name, ep.value, *_dist(ep),
                              error=failed.get(name)))
    return out


def hook_failures() -> list[PluginInfo]:
    """The hook plugins skipped because they fail to import or to validate."""
    _plugin_manager()
    return list(_HOOK_FAILURES)


def check_plugins() -> list[PluginInfo]:
    """Every installed entry point (components, initial-data kinds, analyses, hooks), each
    loaded and checked; ``error`` says why one cannot be used (None: it can)."""
    out = []
    for info in plugin_info():
        error = None
        try:
            if info.kind in EXTENSION_KINDS:
                load_object(info.kind, info.name)
            else:
                load(info.kind, info.name)
        except PluginLoadError as exc:
            error = getattr(exc, "reason", None) or str(exc)
        except Exception as exc:  # noqa: BLE001 - reported, not raised
            error = _first_line(exc)
        out.append(PluginInfo(**{**info.__dict__, "error": error}))
    return out + hook_plugin_info()


@functools.cache
def load_object(kind: str, name: str) -> Any:
    """The object the entry point ``name`` in ``kind``'s group points to (not checked:
    :func:`load` checks components, the extension kinds' modules check theirs).  An entry
    point that fails to import raises :class:`~cfframe.errors.PluginLoadError` naming the
    distribution."""
    eps = _entry_points(GROUPS[_check_kind(kind)])
    if name not in eps:
        installed = ", ".join(sorted(eps)) or "(none installed)"
        raise PluginNotFoundError(f"unknown {kind} {name!r}; installed: {installed}")
    try:
        return eps[name].load()
    except Exception as exc:  # noqa: BLE001 - any import failure of a third party
        raise _load_error(kind, name, eps[name], f"fails to load ({_first_line(exc)})") \
            from exc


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
        raise _load_error(kind, name, eps[name], f"names {cls!r}, not a subclass of "
                          f"cfframe.interfaces.{base.__name__}")
    if inspect.isabstract(cls):
        missing = ", ".join(sorted(getattr(cls, "__abstractmethods__", ())))
        raise _load_error(kind, name, eps[name], f"names the class {cls.__qualname__}, "
                          f"which does not implement {missing} (abstract methods of "
                          f"{base.__name__})")
    opts = getattr(cls, "Options", None)
    if not (isinstance(opts, type) and dataclasses.is_dataclass(opts)):
        raise _load_error(kind, name, eps[name], f"names the class {cls.__qualname__}, "
                          "whose Options is not a dataclass")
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
_HOOK_FAILURES: list[PluginInfo] = []


@functools.cache
def _plugin_manager() -> pluggy.PluginManager:
    """Every ``cfframe`` entry point registered one by one: one that fails to import, to
    register (a hook with the wrong arguments) or to validate (a hook no spec knows, i.e.
    a misspelled name) is skipped with a warning naming its distribution."""
    from . import hookspecs

    pm = pluggy.PluginManager(HOOK_GROUP)
    pm.add_hookspecs(hookspecs)
    _HOOK_FAILURES.clear()
    for name, ep in sorted(_entry_points(HOOK_GROUP).items()):
        if pm.get_plugin(name) is not None or pm.is_blocked(name):
            continue
        plugin = None
        try:
            plugin = ep.load()
            pm.register(plugin, name=name)
            pm.check_pending()
        except Exception as exc:  # noqa: BLE001 - a broken third party must not stop runs
            if plugin is not None and pm.is_registered(plugin):
                pm.unregister(plugin)
            why = _first_line(exc)
            _HOOK_FAILURES.append(PluginInfo("hook", HOOK_GROUP, name, ep.value, *_dist(ep),
                                             error=why))
            log.warning("skipped the hook plugin %s: %s (fix or uninstall %s)",
                        _origin(HOOK_GROUP, name, ep), why, _dist(ep)[0])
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
