"""Scene files: TOML -> validated :class:`Scene`, with presets and ``--set`` overrides.

A scene names the plugin for each seam and its options, the initial data, and the run
control::

    [scene]
    name = "ov1"
    description = "Equilibrium Gamma = 2 OV star"

    [eos]
    name = "polytrope"          # entry-point name in cfframe.eos
    gamma = 2.0

    [hydro]
    name = "sph"
    neighbours = 64

    [field_solver]
    name = "spectral"
    tolerance = 1e-9            # keys every solver knows (the CF iteration options)
    [field_solver.spectral]     # keys for one plugin only, used when it is selected
    n_r = 17

    [backreaction]
    name = "none"

    [initial_data]
    kind = "tov"                # a registered initial-data builder
    adm_mass = 1.0

    [run]
    t_end = 120.0
    symmetry = "spherical"

    [layout]                    # optional: the layout's density cut, binary -> single
    merge_neck_ratio = 0.5

    [presets.quick.initial_data]   # presets override any key
    particles = 4000

Every validation failure raises :class:`~cfframe.errors.SceneError` with one line naming
the key and the allowed values or range; nothing is written.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.resources
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w

from . import registry
from .errors import OptionError, SceneError
from .layout import LayoutOptions
from .options import build_options, option, options_to_dict

__all__ = ["Scene", "ComponentSpec", "RunOptions", "load_scene", "builtin_scenes",
           "builtin_scene_path",
           "parse_override", "apply_overrides", "SECTIONS", "PRESETS", "RESUME_SAFE_RUN_KEYS",
           "dumps_toml", "dumps_value", "MAX_DEPTH", "check_combinations"]

#: component section -> registry kind
COMPONENT_SECTIONS: dict[str, str] = {
    "eos": "eos",
    "hydro": "hydro",
    "field_solver": "field_solver",
    "backreaction": "backreaction",
}
SECTIONS = ("scene", *COMPONENT_SECTIONS, "initial_data", "run", "layout", "analysis",
            "presets")
PRESETS = ("quick", "paper")
DEFAULT_COMPONENTS = {"backreaction": "none"}
#: the deepest nesting of tables and arrays a scene may have (a real scene needs 5:
#: presets.quick.field_solver.spectral.key = [..]); deeper input is refused with one line
#: instead of exhausting the parser's recursion
MAX_DEPTH = 32
#: ``[run]`` keys that ``--resume`` lets change: they say when to stop and what to write,
#: not what the equations are (``threads`` resumes with a warning: the continuation is
#: then not bit-identical to an uninterrupted run).  Every other key of the scene, in
#: ``[run]`` (symmetry, dt_max, dt_fixed, mass_unit_msun) or outside it, must match the
#: checkpoint.
RESUME_SAFE_RUN_KEYS = ("t_end", "max_steps", "output_every", "checkpoint_every", "figures",
                        "dt_fixed_over_cfl", "threads", "snapshot_images")


@dataclass(frozen=True)
class SceneInfo:
    name: str = option("", "short name of the scene")
    description: str = option("", "one line saying what the scene is")
    paper: str = option("", "where in the paper the run is described")


@dataclass(frozen=True)
class RunOptions:
    """The ``[run]`` table: end time, output and checkpoint cadence, symmetry, threads."""

    t_end: float = option(doc="simulated end time (code units)", min=0.0)
    max_steps: int = option(1_000_000_000, "stop after this many steps", min=0)
    output_every: float = option(0.0, "simulated time between snapshots (0: t_end / 10)",
                                 min=0.0)
    checkpoint_every: int = option(200, "steps between checkpoints (0: only at the end)",
                                   min=0)
    symmetry: str = option("none", "symmetry the scene assumes",
                           choices=("none", "equatorial", "spherical"))
    dt_max: float = option(1e30, "largest time step allowed", min=0.0, min_inclusive=False)
    dt_fixed: float = option(0.0, "fixed time step (0: adaptive CFL step from the hydro); "
                             "an error where it exceeds the CFL step unless "
                             "dt_fixed_over_cfl", min=0.0)
    dt_fixed_over_cfl: bool = option(False, "let dt_fixed exceed the hydro's CFL step "
                                     "(convergence studies of the step itself)")
    threads: int = option(1, "numba and BLAS threads", min=1, max=256)
    mass_unit_msun: float = option(1.0, "the code mass unit in solar masses (for output units)",
                                   min=0.0, min_inclusive=False)
    figures: bool = option(True, "write the scene's standard figures (PNG) at the end")
    snapshot_images: str = option("full", "under equatorial or spherical symmetry, write "
                                  "the mirrored full star ('full': what SPH readers expect) "
                                  "or the stored half ('half'); docs/output.md",
                                  choices=("full", "half"))

    def validate(self):
        if self.dt_fixed > self.dt_max:
            raise OptionError(f"dt_fixed = {self.dt_fixed!r}: out of range, must not exceed "
                              f"dt_max = {self.dt_max!r}")
        _check_mass_unit(self.mass_unit_msun)


def _check_mass_unit(msun: float) -> None:
    """The unit conversions of every output must be finite and non-zero (1e-300 divided
    by zero, 1e300 overflowed, after the whole set-up)."""
    import math

    from .units import Units

    try:
        attrs = Units(msun).as_attrs()
        ok = all(math.isfinite(v) and v != 0 for v in attrs.values()
                 if isinstance(v, float))
    except (ArithmeticError, ValueError):
        ok = False
    if not ok:
        raise OptionError(f"mass_unit_msun = {msun!r}: out of range, the conversions to "
                          "physical units over- or underflow (a mass unit between 1e-30 and "
                          "1e30 solar masses works)")


@dataclass(frozen=True)
class ComponentSpec:
    """A component chosen by entry-point name, with its validated options."""

    kind: str
    name: str
    options: Any

    def create(self):
        cls = registry.load(self.kind, self.name)
        return cls(self.options)

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, **options_to_dict(self.options)}


@dataclass(frozen=True)
class InitialDataSpec:
    kind: str
    options: Any


@dataclass(frozen=True)
class AnalysisSpec:
    kind: str
    options: Any


@dataclass(frozen=True)
class Scene:
    """A validated scene: components, initial data, run control and the text it came from."""

    info: SceneInfo
    eos: ComponentSpec
    hydro: ComponentSpec
    field_solver: ComponentSpec
    backreaction: ComponentSpec
    initial_data: InitialDataSpec
    run: RunOptions
    analysis: AnalysisSpec | None
    preset: str | None
    source: str                 # where the scene came from (path or builtin:NAME)
    text: str                   # the scene file's TOML text, as read
    resolved: dict              # the merged table (preset and overrides applied)
    overrides: tuple[str, ...] = ()
    layout: LayoutOptions = dataclasses.field(default_factory=LayoutOptions)

    @property
    def name(self) -> str:
        return self.info.name

    def components(self) -> dict[str, ComponentSpec]:
        return {"eos": self.eos, "hydro": self.hydro, "field_solver": self.field_solver,
                "backreaction": self.backreaction}

    def resolved_toml(self) -> str:
        """The merged scene as TOML text (what actually ran)."""
        return dumps_toml(self.resolved)

    def with_overrides(self, overrides: Iterable[str]) -> Scene:
        return _build(self.text, source=self.source, preset=self.preset,
                      overrides=(*self.overrides, *overrides))


# ----------------------------------------------------------------------------------------
def builtin_scenes() -> dict[str, str]:
    """Built-in scene names -> their one-line description."""
    out = {}
    for entry in sorted(importlib.resources.files("cfframe.scenes").iterdir(),
                        key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            name = entry.name[:-5]
            try:
                data = tomllib.loads(entry.read_text())
                out[name] = str(data.get("scene", {}).get("description", ""))
            except tomllib.TOMLDecodeError:
                out[name] = "(unreadable)"
    return out


def builtin_scene_path(name: str) -> Path:
    """The file a built-in scene is read from."""
    return Path(str(importlib.resources.files("cfframe.scenes").joinpath(f"{name}.toml")))


def _is_builtin(name: str) -> bool:
    if not name or "/" in name or "\\" in name or name.startswith("."):
        return False
    return importlib.resources.files("cfframe.scenes").joinpath(f"{name}.toml").is_file()


def _read_scene_text(name_or_path: str | Path) -> tuple[str, str]:
    p = Path(name_or_path)
    # a directory of that name (a run's --out, say) does not hide a built-in scene
    builtin = p.suffix != ".toml" and not p.is_file() and _is_builtin(str(name_or_path))
    if not builtin and (p.suffix == ".toml" or p.exists()):
        if p.is_dir():
            raise SceneError(f"scene file {str(p)!r} is a directory, not a scene file "
                             f"(built-in scenes: {', '.join(builtin_scenes())})")
        return read_text_file(p, "scene file"), str(p)
    name = str(name_or_path)
    if not _is_builtin(name):
        listed = ", ".join(builtin_scenes()) or "(none)"
        raise SceneError(f"unknown scene {name!r}; built-in scenes: {listed} "
                         f"(or give a path to a .toml file)")
    return importlib.resources.files("cfframe.scenes").joinpath(f"{name}.toml").read_text(), \
        f"builtin:{name}"


def read_text_file(path, what: str) -> str:
    """The UTF-8 text of an input file (a scene, a sweep), or a one-line
    :class:`SceneError` naming ``what`` and the path: missing, unreadable, not UTF-8."""
    p = Path(path)
    if not p.is_file():
        raise SceneError(f"{what} {str(p)!r} does not exist")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise SceneError(f"{what} {str(p)!r} cannot be read: {exc.strerror or exc}") from None
    return _decode(raw, str(p), what)


def _decode(raw: bytes, source: str, what: str = "scene file") -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(f"{source}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                         f"{exc.start}); save the {what} as UTF-8") from None


def _plain(value: Any, key: str) -> Any:
    """A value of the Python API's override mapping as a TOML value: numpy scalars and
    arrays become Python numbers and lists; ``None`` (TOML has no null) is refused."""
    import numpy as np

    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if value is None:
        raise SceneError(f"override {key} = None: TOML has no null value (leave the key "
                         "out to use its default)")
    if isinstance(value, bool | int | float | str):
        return str(value) if isinstance(value, str) else value
    if isinstance(value, list | tuple):
        return [_plain(v, f"{key}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{key}.{k}") for k, v in value.items()}
    raise SceneError(f"override {key} = {value!r}: a {type(value).__name__} is not a "
                     "TOML value (give a number, string, boolean, list or table)")


def load_scene(name_or_path: str | Path, overrides: Iterable[str] | Mapping[str, Any] = (),
               *, preset: str | None = "quick") -> Scene:
    """Read, merge and validate a scene.

    Parameters
    ----------
    name_or_path : a built-in scene name (``cfframe scenes`` lists them) or a TOML path.
    overrides : ``"section.key=value"`` strings (values parsed as TOML, else taken as
        strings) or a mapping ``{"section.key": value}``, applied after the preset.
    preset : ``"quick"`` (default), ``"paper"`` or None (the base keys only).  A scene
        without the requested preset table is accepted with its base keys.
    """
    text, source = _read_scene_text(name_or_path)
    if isinstance(overrides, Mapping):
        overrides = tuple(f"{k}={dumps_value(_plain(v, str(k)))}" for k, v in overrides.items())
    return _build(text, source=source, preset=preset, overrides=tuple(overrides))


def loads_scene(text: str, overrides: Iterable[str] = (), *, preset: str | None = "quick",
                source: str = "<string>") -> Scene:
    """Like :func:`load_scene` for TOML text (or UTF-8 bytes)."""
    if isinstance(text, bytes | bytearray):
        text = _decode(bytes(text), source)
    return _build(text, source=source, preset=preset, overrides=tuple(overrides))


def _build(text: str, *, source: str, preset: str | None, overrides: tuple[str, ...]) -> Scene:
    data = _parse_toml(text, source)
    _check_depth(data, source)
    unknown = [k for k in data if k not in SECTIONS]
    if unknown:
        raise SceneError(f"unknown section [{unknown[0]}]; valid sections: {', '.join(SECTIONS)}")
    for k, v in data.items():
        if not isinstance(v, dict):
            raise SceneError(f"[{k}] must be a table, got {type(v).__name__} {v!r}")
    presets = data.pop("presets", {})
    for pname, ptable in presets.items():
        if pname not in PRESETS:
            raise SceneError(f"unknown preset [presets.{pname}]; valid presets: "
                             f"{', '.join(PRESETS)}")
        if not isinstance(ptable, dict):
            raise SceneError(f"[presets.{pname}] must be a table")
        bad = [k for k in ptable if k not in SECTIONS or k == "presets"]
        if bad:
            raise SceneError(f"unknown section [presets.{pname}.{bad[0]}]; valid sections: "
                             f"{', '.join(s for s in SECTIONS if s != 'presets')}")
        for k, v in ptable.items():
            if not isinstance(v, dict):
                raise SceneError(f"[presets.{pname}] {k} = {v!r}: must be a table "
                                 f"([presets.{pname}.{k}] with the keys to override)")
    if preset is not None:
        if preset not in PRESETS:
            raise SceneError(f"unknown preset {preset!r}; valid presets: {', '.join(PRESETS)}")
        data = _deep_merge(data, presets.get(preset, {}))
    data = apply_overrides(data, overrides)
    for k, v in data.items():
        if not isinstance(v, dict):
            raise SceneError(f"[{k}] must be a table, got {type(v).__name__} {v!r}")
    resolved = copy.deepcopy(data)

    info = build_options(SceneInfo, data.get("scene", {}), where="scene")
    comps = {}
    for section, kind in COMPONENT_SECTIONS.items():
        comps[section] = _component(section, kind, data.get(section))
    initial = _initial_data(data.get("initial_data"))
    if "run" not in data:
        raise SceneError("missing section [run] (needs at least t_end)")
    run = build_options(RunOptions, data["run"], where="run")
    layout = build_options(LayoutOptions, data.get("layout", {}), where="layout")
    analysis = _analysis(data.get("analysis"))
    if not info.name:
        stem = source.split(":", 1)[1] if source.startswith("builtin:") else Path(source).stem
        info = dataclasses.replace(info, name=stem)
    scene = Scene(info=info, initial_data=initial, run=run, analysis=analysis, preset=preset,
                  source=source, text=text, resolved=resolved, overrides=overrides,
                  layout=layout, **comps)
    check_combinations(scene)
    return scene


# ----------------------------------------------------------------------------------------
# ranges a single key's declaration cannot say: they depend on another key, the machine,
# or what the scene's analysis can compare with
# ----------------------------------------------------------------------------------------
#: a lower bound of the memory a stored SPH particle takes in a run (positions, momenta,
#: neighbour lists, the lattice it is cut from, the field sources): a scene that needs more
#: than the machine has is refused before anything is built (measured: ~2 kB per particle,
#: ov1 with 300 and 16 000 particles, 217 and 249 MB peak)
BYTES_PER_PARTICLE = 1024
#: the fewest stored particles a lattice star can be built from and evolved: with fewer the
#: layout finds no surface (the density cut leaves no particle inside it)
MIN_LATTICE_PARTICLES = 20
#: below this R0 / M the maximal slices of the exact Oppenheimer-Snyder collapse pass
#: through a minimal surface before the lapse collapses (the ``throat`` end of
#: :class:`cfframe.exact.oppenheimer_snyder.OppenheimerSnyder`); above it, no check needed
_OS_COMPACT_BELOW = 4.5


def _physical_memory() -> int | None:
    import os

    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return None


def check_combinations(scene: Scene) -> None:
    """Refuse (one-line :class:`~cfframe.errors.SceneError` naming the key) what every
    key's own range allows and the run cannot do: a particle count the machine cannot
    hold or a lattice too small to have a surface, a dust ball too compact for the exact
    collapse its analysis compares with."""
    opts = scene.initial_data.options
    n = getattr(opts, "particles", None)
    if isinstance(n, int) and not isinstance(n, bool):
        per = 2 if scene.initial_data.kind in ("tov_pair", "irrotational_binary") else 1
        mem = _physical_memory()
        if mem and n * per * BYTES_PER_PARTICLE > mem:
            raise SceneError(f"[initial_data] particles = {n!r}: needs at least "
                             f"{n * per * BYTES_PER_PARTICLE / 2**30:.3g} GiB (about "
                             f"{BYTES_PER_PARTICLE} bytes per particle), more than this "
                             f"machine's {mem / 2**30:.3g} GiB; give fewer")
        if scene.initial_data.kind in ("tov", "tov_pair", "dust_ball",
                                       "irrotational_binary") and n < MIN_LATTICE_PARTICLES:
            raise SceneError(f"[initial_data] particles = {n!r}: out of range for a lattice "
                             f"star, allowed [{MIN_LATTICE_PARTICLES}, inf) (with fewer the "
                             "layout finds no surface)")
    if scene.analysis is not None and scene.analysis.kind == "dust_collapse" \
            and scene.initial_data.kind == "dust_ball":
        m = float(getattr(opts, "adm_mass", 1.0))
        r0 = float(getattr(opts, "areal_radius", 0.0))
        if m > 0 and 2 * m < r0 < _OS_COMPACT_BELOW * m:
            from .exact.oppenheimer_snyder import OppenheimerSnyder

            if OppenheimerSnyder(m, r0).family_end == "throat":
                raise SceneError(
                    f"[initial_data] areal_radius = {r0!r}: too compact for [analysis] kind "
                    "= 'dust_collapse' (its exact Oppenheimer-Snyder maximal slices pass "
                    "through a minimal surface before the lapse collapses, and are not "
                    f"followed below R0 = 4.19 adm_mass); give areal_radius >= "
                    f"{4.2 * m:.4g}, or a scene without the analysis")


def _component(section: str, kind: str, table: dict | None) -> ComponentSpec:
    if table is None:
        if section in DEFAULT_COMPONENTS:
            table = {"name": DEFAULT_COMPONENTS[section]}
        else:
            raise SceneError(f"missing section [{section}] (needs name = one of: "
                             f"{', '.join(registry.available(kind))})")
    table = dict(table)
    if "name" not in table:
        raise SceneError(f"[{section}] missing required key 'name'; installed: "
                         f"{', '.join(registry.available(kind))}")
    name = table.pop("name")
    if not isinstance(name, str):
        raise SceneError(f"[{section}] name = {name!r}: expected a string naming one of: "
                         f"{', '.join(registry.available(kind))}")
    installed = registry.available(kind)
    if name not in installed:
        raise SceneError(f"[{section}] name = {name!r}: unknown {kind}; installed: "
                         f"{', '.join(installed) or '(none)'}")
    own: dict[str, Any] = {}
    common: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, dict):
            if key not in installed:
                raise SceneError(f"[{section}.{key}]: not an installed {kind} (per-plugin "
                                 f"tables are named after one of: {', '.join(installed)})")
            if key == name:
                own.update(value)
        else:
            common[key] = value
    cls = registry.load(kind, name)
    merged = {**common, **own}
    try:
        options = build_options(cls.Options, merged, where=section)
    except OptionError as exc:
        raise SceneError(str(exc)) from None
    return ComponentSpec(kind, name, options)


def _initial_data(table: dict | None) -> InitialDataSpec:
    from .initial_data import registry as initial_data

    available = initial_data.kinds()
    if table is None:
        raise SceneError("missing section [initial_data] (needs kind = one of: "
                         f"{', '.join(sorted(available))})")
    table = dict(table)
    kind = table.pop("kind", None)
    if kind is None:
        raise SceneError("[initial_data] missing required key 'kind'; valid kinds: "
                         f"{', '.join(sorted(available))}")
    if not isinstance(kind, str) or kind not in available:
        raise SceneError(f"[initial_data] kind = {kind!r}: unknown; valid kinds: "
                         f"{', '.join(sorted(available))}")
    options = build_options(initial_data.get(kind).Options, table, where="initial_data")
    return InitialDataSpec(kind, options)


def _analysis(table: dict | None) -> AnalysisSpec | None:
    if table is None:
        return None
    from .analyses import analysis_kinds, get_analysis

    available = analysis_kinds()
    table = dict(table)
    kind = table.pop("kind", None)
    if not isinstance(kind, str) or kind not in available:
        raise SceneError(f"[analysis] kind = {kind!r}: unknown; valid kinds: "
                         f"{', '.join(available) or '(none)'}")
    return AnalysisSpec(kind, build_options(get_analysis(kind).Options, table,
                                            where="analysis"))


# ----------------------------------------------------------------------------------------
def _parse_toml(text: str, source: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise SceneError(f"{source}: not a scene: arrays or tables nested too deeply "
                         f"(a scene needs at most {MAX_DEPTH} levels)") from None


def _depth(value: Any) -> int:
    """Nesting depth of tables and arrays (iterative: any depth is measured)."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict):
            children = v.values()
        elif isinstance(v, list | tuple):
            children = v
        else:
            deepest = max(deepest, d)
            continue
        deepest = max(deepest, d + 1)
        if d + 1 > MAX_DEPTH:
            return d + 1
        stack.extend((c, d + 1) for c in children)
    return deepest


def _check_depth(data: Any, where: str) -> None:
    if _depth(data) > MAX_DEPTH:
        raise SceneError(f"{where}: tables or arrays nested more than {MAX_DEPTH} levels "
                         "deep; no scene key takes that")


def _deep_merge(base: dict, over: Mapping) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"section.key=value"`` -> (["section", "key"], value).

    The value is parsed as a TOML value (``3``, ``1e-9``, ``true``, ``"x"``, ``[1, 2]``);
    anything that is not valid TOML is taken as a string (``name=multigrid``).
    """
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise SceneError(f"--set {text[:60]!r}: not UTF-8 text (undecodable byte at "
                         f"offset {exc.start})") from None
    if "=" not in text:
        raise SceneError(f"--set {text!r}: expected section.key=value")
    key, raw = text.split("=", 1)
    path = [p.strip() for p in key.strip().split(".")]
    if len(path) < 2 or not all(path):
        raise SceneError(f"--set {text!r}: the key must be section.key (e.g. run.t_end=10)")
    if len(path) > MAX_DEPTH:
        raise SceneError(f"--set {text[:60]!r}...: the key has {len(path)} parts; no scene "
                         f"key has more than {MAX_DEPTH}")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    except RecursionError:
        raise SceneError(f"--set {key.strip()}=...: the value is nested too deeply (no "
                         f"scene key takes more than {MAX_DEPTH} levels)") from None
    _check_depth({"v": value}, f"--set {key.strip()}")
    return path, value


def apply_overrides(data: dict, overrides: Iterable[str]) -> dict:
    data = copy.deepcopy(data)
    for text in overrides:
        path, value = parse_override(text)
        if path[0] not in SECTIONS or path[0] == "presets":
            raise SceneError(f"--set {text!r}: unknown section {path[0]!r}; valid sections: "
                             f"{', '.join(s for s in SECTIONS if s != 'presets')}")
        node = data
        for p in path[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise SceneError(f"--set {text!r}: {p!r} is a value, not a table")
            node = nxt
        node[path[-1]] = value
    return data


def dumps_value(v: Any) -> str:
    """One TOML value on one line (strings escaped by tomli-w), for ``--set`` text."""
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_dumps_key(k)} = {dumps_value(x)}" for k, x in v.items()) \
            + "}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(dumps_value(x) for x in v) + "]"
    if not isinstance(v, bool | int | float | str):
        raise TypeError(f"cannot write {type(v).__name__} as TOML")
    return tomli_w.dumps({"v": v})[len("v = "):].rstrip("\n")


def _dumps_key(k: str) -> str:
    return tomli_w.dumps({str(k): 0})[:-len(" = 0\n")]


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Scene tables as TOML text, written by tomli-w (any string or key round-trips)."""
    try:
        return tomli_w.dumps(data).rstrip("\n")
    except (TypeError, ValueError) as exc:
        raise SceneError(f"the scene cannot be written as TOML: {exc}") from None
