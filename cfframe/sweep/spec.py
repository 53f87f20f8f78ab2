"""The sweep file: TOML -> validated :class:`SweepSpec` -> one :class:`Task` per point.

A sweep names a base (a scene with a preset, or the quasi-equilibrium sequence of
``cfframe qe-sequence``), fixed overrides, the swept parameters and what to collect::

    [sweep]
    name = "ov1-particles"
    scene = "ov1"                 # built-in scene or a path (relative to this file)
    preset = "quick"
    timeout = 600                 # seconds per task (0: none)

    [set]                         # fixed overrides of every task
    run.t_end = 5.0
    run.figures = false

    [grid]                        # one dimension per key, every combination is a task
    initial_data.particles = [500, 1000, 2000]

    [zip]                         # keys walked together: one dimension, named by the
    # field_solver.spectral.n_r = [9, 13, 17]   first key (a resolution ladder)
    # initial_data.particles = [1000, 4000, 16000]

    [collect]
    analysis = true               # every number of analysis.json, a list of keys, or a
                                  # table column = "path" (field_errors[label=initial].x)
    timeseries = ["rho_star_max"] # final values of time-series columns

With ``kind = "qe-sequence"`` the keys of ``[set]``, ``[grid]`` and ``[zip]`` are the
options of ``cfframe qe-sequence`` (``compactness``, ``gamma``, ``mass_ratio``,
``separations``, ``resolution``, ...), and ``[collect]`` takes ``sequence`` (numbers of
``sequence.json``: the break frequencies, the chirp mass, ...) and ``configurations``
(columns of ``sequence.csv``, one value per configuration).

Every failure raises :class:`~cfframe.errors.SceneError` with one line naming the key
(``sweep.toml: [grid] initial_data.particles = 5: expected a non-empty list of values``);
the tasks' scenes are all validated before anything runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import OptionError, SceneError
from ..options import build_options, option

__all__ = ["SweepOptions", "SweepSpec", "Task", "Dimension", "load_sweep", "loads_sweep",
           "KINDS", "TABLES", "MAX_TASKS", "qe_options"]

KINDS = ("scene", "qe-sequence")
TABLES = ("sweep", "set", "grid", "zip", "collect")
MAX_TASKS = 100_000
#: ``cfframe qe-sequence`` options the sweep itself controls (not settable in a sweep file)
QE_RESERVED = ("out", "overwrite", "quiet", "help")
#: default ``sequence.csv`` columns collected per configuration of a QE sequence
QE_CONFIGURATION_COLUMNS = ("target_separation_over_Mch", "separation_over_Mch",
                            "omega_times_Mch", "adm_mass_over_Mch", "J_over_Mch2",
                            "binding_energy_over_Mch", "f_gw_times_Mch",
                            "dE_df_first_law_over_newtonian", "star1_chi")


@dataclass(frozen=True)
class SweepOptions:
    """The ``[sweep]`` table."""

    name: str = option("", "short name of the sweep (default: the file's stem)")
    description: str = option("", "one line saying what the sweep is")
    kind: str = option("scene", "what a task runs", choices=KINDS)
    scene: str = option("", "base scene: a built-in name or a .toml path (relative to the "
                            "sweep file); kind = 'scene' only")
    preset: str = option("quick", "preset of the base scene", choices=("quick", "paper"))
    threads: int = option(1, "numba/BLAS threads of each task", min=1, max=256)
    timeout: float = option(0.0, "wall-clock seconds a task may take (0: no limit)", min=0.0)
    memory_limit: str = option("auto", "memory of a worker and of one task: 'auto' (the "
                                       "machine's memory / workers), '0' (no limit) or a "
                                       "size such as '4GB'")
    workers: int = option(0, "LocalCluster worker processes (0: one per core)", min=0,
                          max=4096)


@dataclass(frozen=True)
class CollectOptions:
    """The ``[collect]`` table (validated by :func:`_collect` for the sweep's kind)."""

    analysis: Any = True
    timeseries: tuple = ()
    sequence: Any = True
    configurations: tuple = QE_CONFIGURATION_COLUMNS
    figures: Any = True


@dataclass(frozen=True)
class Dimension:
    """One axis of the result: a grid key, or a zip group (named by its first key)."""

    name: str
    keys: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]  # values[i] = the keys' values at position i

    @property
    def size(self) -> int:
        return len(self.values)


@dataclass(frozen=True)
class Task:
    """One point of the sweep: its place on the dimensions, its parameters, its id."""

    index: tuple[int, ...]
    params: dict[str, Any]       # swept key -> value (in the file's order)
    overrides: tuple[str, ...]   # "key=value" texts: [set], then the swept keys
    id: str                      # directory name under tasks/ (parameters + hash)
    values: dict[str, Any]       # [set] and the swept keys' values merged
    expected_scene: str = ""     # kind = scene: the resolved scene TOML the run must record

    def label(self) -> str:
        return ", ".join(f"{k}={_show(v)}" for k, v in self.params.items()) or "(base)"


@dataclass
class SweepSpec:
    options: SweepOptions
    source: str                         # the sweep file's path (or "<string>")
    text: str                           # its TOML text, as read
    base: str                           # the base scene as a task names it ("" for QE)
    fixed: dict[str, Any]               # [set], flattened
    dims: list[Dimension]
    collect: CollectOptions
    tasks: list[Task] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.options.name

    @property
    def kind(self) -> str:
        return self.options.kind

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(d.size for d in self.dims)

    def swept_keys(self) -> list[str]:
        return [k for d in self.dims for k in d.keys]


# ----------------------------------------------------------------------------------------
def _show(v: Any) -> str:
    from ..scene import dumps_value

    try:
        return dumps_value(v)
    except TypeError:
        return repr(v)


def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            if not v:
                raise SceneError(f"{key} = {{}}: an empty table sets nothing; give a key "
                                 "inside it")
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file; every task's scene is validated too."""
    from ..scene import read_text_file

    p = Path(path)
    text = read_text_file(p, "sweep file")
    return loads_sweep(text, source=str(p), base_dir=p.resolve().parent)


def loads_sweep(text: str, *, source: str = "<string>", base_dir: str | Path | None = None
                ) -> SweepSpec:
    """Like :func:`load_sweep` for TOML text; relative scene paths start at ``base_dir``
    (default: the working directory)."""
    where = source
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{where}: not valid TOML: {exc}") from None
    except RecursionError:
        raise SceneError(f"{where}: tables or arrays nested too deeply") from None
    try:
        return _build(data, text, source, Path(base_dir) if base_dir else Path.cwd())
    except SceneError as exc:
        raise type(exc)(f"{where}: {exc}") from None


def _build(data: dict, text: str, source: str, base_dir: Path) -> SweepSpec:
    unknown = [k for k in data if k not in TABLES]
    if unknown:
        raise SceneError(f"unknown table [{unknown[0]}]; valid tables: {', '.join(TABLES)}")
    for k, v in data.items():
        if not isinstance(v, dict):
            raise SceneError(f"[{k}] must be a table, got {type(v).__name__} {v!r}")
    if "sweep" not in data:
        raise SceneError("missing table [sweep] (needs at least scene = NAME, or kind = "
                         "'qe-sequence')")
    opts = build_options(SweepOptions, data["sweep"], where="sweep")
    if not opts.name:
        stem = Path(source).stem if source != "<string>" else "sweep"
        opts = dataclasses.replace(opts, name=stem)
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._+-]*", opts.name) or ".." in opts.name:
        raise SceneError(f"[sweep] name = {opts.name!r}: must be a plain name of letters, "
                         "digits and . _ + - (it names the default output directory)")
    parse_memory(opts.memory_limit, "[sweep] memory_limit")
    if opts.kind == "scene":
        if not opts.scene:
            raise SceneError("[sweep] missing required key 'scene' (a built-in scene name or "
                             "a .toml path) for kind = 'scene'")
        base = _scene_ref(opts.scene, base_dir)
    else:
        if opts.scene:
            raise SceneError(f"[sweep] scene = {opts.scene!r}: kind = 'qe-sequence' runs "
                             "no scene; remove the key")
        base = ""
    fixed = _flatten(data.get("set", {}))
    grid = _flatten(data.get("grid", {}))
    zipped = _flatten(data.get("zip", {}))
    for table, keys in (("grid", grid), ("zip", zipped)):
        for k, v in keys.items():
            if not isinstance(v, list) or not v:
                raise SceneError(f"[{table}] {k} = {_show(v)}: expected a non-empty list of "
                                 "values (one task per value)")
            if len(v) > MAX_TASKS:
                raise SceneError(f"[{table}] {k}: {len(v)} values (max {MAX_TASKS})")
    for k in grid:
        if k in zipped:
            raise SceneError(f"[zip] {k}: also in [grid]; a key is swept once")
    for k in (*grid, *zipped):
        if k in fixed:
            raise SceneError(f"[set] {k}: also swept in [{'grid' if k in grid else 'zip'}]; "
                             "remove it from [set]")
    dims = [Dimension(k, (k,), tuple((x,) for x in v)) for k, v in grid.items()]
    if zipped:
        lengths = {k: len(v) for k, v in zipped.items()}
        if len(set(lengths.values())) > 1:
            first = next(iter(lengths))
            other = next(k for k in lengths if lengths[k] != lengths[first])
            raise SceneError(f"[zip] {other} has {lengths[other]} values, {first} has "
                             f"{lengths[first]}: keys walked together need as many values")
        keys = tuple(zipped)
        dims.append(Dimension(keys[0], keys, tuple(zip(*zipped.values()))))
    n = math.prod(d.size for d in dims)
    if n > MAX_TASKS:
        raise SceneError(f"[grid]: {n} tasks (max {MAX_TASKS})")
    collect = _collect(data.get("collect", {}), opts.kind)
    spec = SweepSpec(options=opts, source=source, text=text, base=base, fixed=fixed,
                     dims=dims, collect=collect)
    if opts.kind == "qe-sequence":
        _check_qe(spec)
    spec.tasks = _expand(spec)
    return spec


def _scene_ref(scene: str, base_dir: Path) -> str:
    """A built-in scene name as it is; a path made absolute (tasks run elsewhere)."""
    from ..scene import builtin_scenes

    p = Path(scene)
    if p.suffix == ".toml" or "/" in scene or (base_dir / p).exists():
        p = p if p.is_absolute() else base_dir / p
        if not p.is_file():
            raise SceneError(f"[sweep] scene = {scene!r}: no such scene file ({p})")
        return str(p.resolve())
    if scene not in builtin_scenes():
        raise SceneError(f"[sweep] scene = {scene!r}: unknown; built-in scenes: "
                         f"{', '.join(builtin_scenes())} (or give a path to a .toml file)")
    return scene


def _str_list(value: Any, key: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise SceneError(f"[collect] {key} = {_show(value)}: expected a list of names")
    return tuple(value)


def _collect(table: dict[str, Any], kind: str) -> CollectOptions:
    scene_keys = ("analysis", "timeseries", "figures")
    qe_keys = ("sequence", "configurations", "figures")
    valid = scene_keys if kind == "scene" else qe_keys
    for k in table:
        if k not in valid:
            raise SceneError(f"[collect] unknown key {k!r} for kind = {kind!r}; valid keys: "
                             f"{', '.join(valid)}")
    out: dict[str, Any] = {}
    for k in ("analysis", "sequence", "figures"):
        if k in table:
            v = table[k]
            if isinstance(v, dict) and k != "figures":  # column name -> path
                if not v or not all(isinstance(x, str) and x for x in v.values()):
                    raise SceneError(f"[collect] {k} = {_show(v)}: expected a table of "
                                     "column = \"key or path\"")
                out[k] = dict(v)
            else:
                out[k] = v if isinstance(v, bool) else _str_list(v, k)
    for k in ("timeseries", "configurations"):
        if k in table:
            out[k] = _str_list(table[k], k) if table[k] != [] else ()
    return CollectOptions(**out)


# ----------------------------------------------------------------------------------------
# quasi-equilibrium sequences: the options of ``cfframe qe-sequence``
# ----------------------------------------------------------------------------------------
def qe_options() -> dict[str, argparse.Action]:
    """``cfframe qe-sequence``'s options by name (``mass_ratio``), from its own parser."""
    from ..cli import qe_sequence

    sub = argparse.ArgumentParser(add_help=False).add_subparsers()
    sp = qe_sequence.add_parser(sub)
    return {a.dest: a for a in sp._actions
            if a.option_strings and a.dest not in QE_RESERVED}


def _qe_value(action: argparse.Action, value: Any, key: str) -> Any:
    """A sweep value checked against the option's type (the TOML value, normalised)."""
    if isinstance(action, argparse._StoreTrueAction):
        if not isinstance(value, bool):
            raise OptionError(f"{key} = {_show(value)}: expected true or false")
        return value
    if isinstance(action, argparse._AppendAction):
        items = value if isinstance(value, list) else [value]
        if not all(isinstance(x, str) and "=" in x for x in items):
            raise OptionError(f"{key} = {_show(value)}: expected a list of 'KEY=VALUE' "
                              "strings")
        return list(items)
    if action.dest == "separations" and isinstance(value, list):
        if not value or not all(isinstance(x, int | float) and not isinstance(x, bool)
                                for x in value):
            raise OptionError(f"{key} = {_show(value)}: expected a list of numbers or "
                              "'START:STOP:STEP'")
        value = ",".join(repr(float(x)) for x in value)
    tp = action.type
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value):
            raise OptionError(f"{key} = {_show(value)}: expected a finite number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise OptionError(f"{key} = {_show(value)}: expected an integer")
        return value
    if not isinstance(value, str):
        raise OptionError(f"{key} = {_show(value)}: expected a string")
    return value


def _qe_checks(values: dict[str, Any], swept: dict[str, Any]) -> None:
    """The range checks ``cfframe qe-sequence`` makes before it solves anything."""
    from ..cli.qe_sequence import parse_resolution, parse_separations
    from ..initial_data.quasi_equilibrium.sequence import SEPARATION_KINDS
    from ..initial_data.quasi_equilibrium.solver import FLOWS

    def bad(k, msg):
        raise OptionError(f"{'[grid]' if k in swept else '[set]'} {k} = {_show(values[k])}: "
                          f"{msg}")

    for k, fn in (("separations", parse_separations), ("resolution", parse_resolution)):
        if k in values:
            try:
                fn(values[k])
            except ValueError as exc:
                bad(k, str(exc).split(": ", 1)[-1])
    if values.get("flow", "irrotational") not in FLOWS:
        bad("flow", f"expected one of {', '.join(FLOWS)}")
    if values.get("separation_kind", "centers") not in SEPARATION_KINDS:
        bad("separation_kind", f"expected one of {', '.join(SEPARATION_KINDS)}")
    for k in ("compactness", "mass_ratio", "tolerance", "ns_mass", "gamma", "k"):
        if k in values and not values[k] > 0:
            bad(k, "must be a positive number")
    if "break_fraction" in values and not 0 < values["break_fraction"] < 1:
        bad("break_fraction", "must be in (0, 1)")
    if "max_iterations" in values and values["max_iterations"] < 1:
        bad("max_iterations", "must be >= 1")


def _check_qe(spec: SweepSpec) -> None:
    actions = qe_options()
    valid = ", ".join(sorted(actions))
    for table, keys in (("set", spec.fixed), ("grid", {k: None for d in spec.dims
                                                       for k in d.keys})):
        for k in keys:
            if k not in actions:
                raise OptionError(f"[{table}] unknown qe-sequence option {k!r}; valid keys: "
                                  f"{valid}")
    spec.fixed = {k: _qe_value(actions[k], v, f"[set] {k}") for k, v in spec.fixed.items()}
    dims = []
    for d in spec.dims:
        table = "grid" if len(d.keys) == 1 else "zip"
        vals = tuple(tuple(_qe_value(actions[k], v, f"[{table}] {k}[{i}]")
                           for k, v in zip(d.keys, row)) for i, row in enumerate(d.values))
        dims.append(Dimension(d.name, d.keys, vals))
    spec.dims = dims


def qe_argv(values: dict[str, Any]) -> list[str]:
    """``cfframe qe-sequence`` arguments for option values (bools as flags)."""
    actions = qe_options()
    argv: list[str] = []
    for k, v in values.items():
        flag = max(actions[k].option_strings, key=len)
        if isinstance(v, bool):
            if v:
                argv.append(flag)
        elif isinstance(v, list):
            for item in v:
                argv += [flag, item]
        else:
            argv += [flag, repr(v) if isinstance(v, float) else str(v)]
    return argv


# ----------------------------------------------------------------------------------------
# tasks
# ----------------------------------------------------------------------------------------
def _slug(v: Any) -> str:
    s = _show(v) if not isinstance(v, str) else v
    s = re.sub(r"[^A-Za-z0-9.+-]+", "-", s).strip("-")
    return s[:24] or "x"


def task_id(spec: SweepSpec, params: dict[str, Any], overrides: tuple[str, ...]) -> str:
    """``particles=500_3f9c2a1b``: the swept values (short keys) and a hash of everything
    that defines the task (kind, base scene, preset, every override), so a task keeps its
    directory when the grid grows and a changed fixed key makes a new one."""
    ident = json.dumps({"kind": spec.kind, "base": spec.base,
                        "preset": spec.options.preset if spec.kind == "scene" else None,
                        "threads": spec.options.threads, "overrides": list(overrides)},
                       sort_keys=True)
    digest = hashlib.sha256(ident.encode()).hexdigest()[:10]
    words = "_".join(f"{k.split('.')[-1]}={_slug(v)}" for k, v in params.items())
    return (words[:100] + "_" if words else "") + digest


def _expand(spec: SweepSpec) -> list[Task]:
    from ..scene import dumps_value, load_scene

    tasks: list[Task] = []
    threads = spec.options.threads
    for index in itertools.product(*(range(d.size) for d in spec.dims)):
        params: dict[str, Any] = {}
        for d, i in zip(spec.dims, index):
            params.update(zip(d.keys, d.values[i]))
        values = {**spec.fixed, **params}
        if spec.kind == "scene":
            if threads != 1 and "run.threads" not in values:
                values["run.threads"] = threads
            overrides = tuple(f"{k}={dumps_value(v)}" for k, v in values.items())
            label = ", ".join(f"{k}={_show(v)}" for k, v in params.items()) or "(base)"
            try:
                scene = load_scene(spec.base, overrides, preset=spec.options.preset)
            except SceneError as exc:
                raise type(exc)(f"task {label}: {exc}") from None
            expected = scene.resolved_toml()
        else:
            _qe_checks(values, params)
            overrides = tuple(f"{k}={_show(v)}" for k, v in values.items())
            expected = ""
        tasks.append(Task(index=tuple(index), params=params, overrides=overrides,
                          id=task_id(spec, params, overrides), values=values,
                          expected_scene=expected))
    ids = [t.id for t in tasks]
    if len(set(ids)) != len(ids):  # two values printing alike; the hash still differs
        dup = next(i for i in ids if ids.count(i) > 1)
        raise SceneError(f"[grid]: two tasks with the same parameters ({dup}); a value "
                         "is listed twice")
    return tasks


_SIZE = re.compile(r"(\d+(?:\.\d*)?(?:[eE][+-]?\d+)?)\s*([kKMGTP]?)(i?)[bB]?")


def parse_memory(text: str, key: str) -> int | None:
    """'auto' -> None, '0' -> 0 (no limit), '4GB' / '4GiB' / '500MB' -> bytes (decimal
    and binary units as Dask reads them); SceneError naming ``key``."""
    s = str(text).strip()
    if s.lower() == "auto":
        return None
    if s.lower() in ("0", "none"):
        return 0
    m = _SIZE.fullmatch(s)
    if not m:
        raise SceneError(f"{key} = {text!r}: expected 'auto', '0' or a size such as '4GB'")
    power = "KMGTP".index(m.group(2).upper()) + 1 if m.group(2) else 0
    n = int(float(m.group(1)) * (1024 if m.group(3) else 1000) ** power)
    if n <= 0:
        raise SceneError(f"{key} = {text!r}: must be positive ('0' for no limit)")
    return n
