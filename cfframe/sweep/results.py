"""What a sweep gives: one row per task read back from its run directory, the rows as an
xarray Dataset with one dimension per swept parameter (NetCDF-4/HDF5 via h5netcdf) and
as CSV, and figures of every collected quantity against every swept parameter.

Rows are read from the files the tasks wrote (``analysis.json``, ``timeseries.h5``,
``sequence.json``, ``sequence.csv``), never from the workers' memory, so a resumed sweep
and ``cfframe run`` of one task's recorded scene give the same row.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .spec import SweepSpec
from .tasks import write_text_atomic

__all__ = ["collect_row", "build_dataset", "write_results", "write_figures", "META_COLUMNS",
           "CONFIGURATION_DIM"]

#: columns every row has, whatever the kind
META_COLUMNS = ("task", "status", "reason", "exit_code", "error", "wall_time", "attempt")
CONFIGURATION_DIM = "configuration"


def _number(v: Any) -> float | None:
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, int | float | np.integer | np.floating):
        return float(v)
    return None


def collect_row(spec: SweepSpec, run_dir: str | os.PathLike
                ) -> tuple[dict[str, Any], dict[str, list[float]], list[str]]:
    """The collected quantities of one run directory: (scalars, per-configuration arrays,
    warnings).  Missing files or keys give NaN and a warning naming them."""
    run_dir = Path(run_dir)
    if spec.kind == "scene":
        scalars, warnings = _scene_row(spec, run_dir)
        return scalars, {}, warnings
    return _qe_row(spec, run_dir)


_MISSING = object()
_STEP = re.compile(r"([^.\[\]]+)(?:\[([^\]]*)\])?")


def resolve(table: Any, path: str) -> Any:
    """The value at ``path`` in a JSON table: dotted keys into tables, and ``key[a=x,b=y]``
    for the first record of a list whose fields match (``field_errors[label=initial,
    quantity=lapse].error_max``); a missing step gives ``_MISSING``."""
    node = table
    for key, sel in _STEP.findall(path):
        if not isinstance(node, dict) or key not in node:
            return _MISSING
        node = node[key]
        if sel:
            want = dict(part.split("=", 1) for part in sel.split(",") if "=" in part)
            if not isinstance(node, list):
                return _MISSING
            node = next((r for r in node if isinstance(r, dict) and all(
                str(r.get(k)) == v.strip() for k, v in
                ((k.strip(), v) for k, v in want.items()))), _MISSING)
            if node is _MISSING:
                return node
    return node


def _pick(table: dict[str, Any], wanted, what: str, warnings: list[str]) -> dict[str, Any]:
    """``wanted``: True (every top-level number), False, a list of keys (or paths, see
    :func:`resolve`), or a table column name -> path."""
    out: dict[str, Any] = {}
    if wanted is False:
        return out
    from ..analyses.headline import flat_numbers

    flat = flat_numbers(table)    # top-level numbers and records as stable flat names
    if wanted is True:
        return dict(flat)
    pairs = wanted.items() if isinstance(wanted, dict) else ((k, k) for k in wanted)
    for name, path in pairs:
        v = resolve(table, path)
        if v is _MISSING and path in flat:
            v = flat[path]
        if v is _MISSING:
            warnings.append(f"{what} has no {path!r}")
            out[name] = math.nan
            continue
        x = _number(v)
        out[name] = x if x is not None else json.dumps(v, default=str)
    return out


def _scene_row(spec: SweepSpec, run_dir: Path) -> tuple[dict[str, Any], list[str]]:
    from ..io.timeseries import read_timeseries

    warnings: list[str] = []
    out: dict[str, Any] = {}
    want = spec.collect.analysis
    analysis = run_dir / "analysis.json"
    if want is not False:
        try:
            table = json.loads(analysis.read_text())
        except (OSError, ValueError):
            table = {}
            if want is not True:
                warnings.append(f"{analysis} cannot be read")
        out.update(_pick(table, want, str(analysis), warnings))
    try:
        ts = read_timeseries(run_dir)
    except (OSError, KeyError):
        warnings.append(f"{run_dir / 'timeseries.h5'} cannot be read")
        ts = {}
    t = np.asarray(ts.get("t", []))
    out["steps"] = float(ts["step"][-1]) if len(ts.get("step", [])) else math.nan
    out["t_final"] = float(t[-1]) if t.size else math.nan
    for col in spec.collect.timeseries:
        arr = ts.get(col)
        if arr is None or not isinstance(arr, np.ndarray) or not arr.size:
            if ts:
                warnings.append(f"{run_dir / 'timeseries.h5'} has no column {col!r}")
            out[f"final_{col}"] = math.nan
        elif arr.ndim != 1:
            warnings.append(f"time-series column {col!r} is not a scalar per step "
                            f"(shape {arr.shape[1:]}); not collected")
            out[f"final_{col}"] = math.nan
        else:
            out[f"final_{col}"] = float(arr[-1])
    return out, warnings


def _read_sequence_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    return list(csv.DictReader(lines))


def _qe_row(spec: SweepSpec, run_dir: Path):
    warnings: list[str] = []
    out: dict[str, Any] = {}
    meta_path = run_dir / "sequence.json"
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError):
        meta = {}
        warnings.append(f"{meta_path} cannot be read")
    out.update(_pick(meta, spec.collect.sequence, str(meta_path), warnings))
    arrays: dict[str, list[float]] = {}
    csv_path = run_dir / "sequence.csv"
    try:
        rows = _read_sequence_csv(csv_path)
    except OSError:
        rows = []
        warnings.append(f"{csv_path} cannot be read")
    for col in spec.collect.configurations:
        vals = []
        for r in rows:
            try:
                vals.append(float(r.get(col, "nan") or "nan"))
            except ValueError:
                vals.append(math.nan)
        if rows and col not in rows[0]:
            warnings.append(f"{csv_path} has no column {col!r}")
        arrays[col] = vals
    return out, arrays, warnings


# ----------------------------------------------------------------------------------------
# the table
# ----------------------------------------------------------------------------------------
def _coord(values: list[Any]) -> np.ndarray:
    """Coordinate values: numbers as numbers, anything else as its TOML text."""
    from ..scene import dumps_value

    if all(_number(v) is not None and not isinstance(v, bool) for v in values):
        arr = np.asarray(values)
        return arr if arr.dtype.kind in "if" else arr.astype(float)
    return np.asarray([v if isinstance(v, str) else dumps_value(v) for v in values],
                      dtype=object).astype(str)


def build_dataset(spec: SweepSpec, rows: dict[str, dict[str, Any]],
                  arrays: dict[str, dict[str, list[float]]]):
    """The rows (task id -> {column: value}) as an xarray Dataset over the sweep's
    dimensions; per-configuration arrays (QE) get the extra dimension ``configuration``."""
    import xarray as xr

    dims = [d.name for d in spec.dims]
    shape = spec.shape
    coords: dict[str, Any] = {}
    for d in spec.dims:
        for j, key in enumerate(d.keys):
            vals = _coord([row[j] for row in d.values])
            coords[key] = ((d.name,), vals) if key != d.name else vals
    columns: list[str] = []
    for r in rows.values():
        for k in r:
            if k not in columns:
                columns.append(k)
    data_vars: dict[str, Any] = {}
    index = {t.id: t.index for t in spec.tasks}
    for col in columns:
        vals = [r[col] for r in rows.values() if col in r]
        numeric = all(_number(v) is not None for v in vals if v is not None) and \
            col not in ("task", "status", "reason", "error")
        if numeric:
            arr = np.full(shape, np.nan)
        else:
            arr = np.full(shape, "", dtype=object)
        for tid, r in rows.items():
            if col in r and r[col] is not None:
                arr[index[tid]] = float(r[col]) if numeric else str(r[col])
        data_vars[col] = (dims, arr.astype(str) if not numeric else arr)
    n_conf = max((len(v) for a in arrays.values() for v in a.values()), default=0)
    if n_conf:
        names = list(dict.fromkeys(k for a in arrays.values() for k in a))
        for col in names:
            arr = np.full((*shape, n_conf), np.nan)
            for tid, a in arrays.items():
                v = a.get(col, [])
                arr[(*index[tid], slice(0, len(v)))] = v
            data_vars[f"sequence_{col}"] = ((*dims, CONFIGURATION_DIM), arr)
        coords[CONFIGURATION_DIM] = np.arange(n_conf)
    ds = xr.Dataset(data_vars, coords=coords)
    from ..version import __version__

    ds.attrs.update({
        "title": f"cfframe sweep {spec.name}", "sweep_name": spec.name,
        "description": spec.options.description, "kind": spec.kind,
        "base_scene": spec.base, "preset": spec.options.preset if spec.kind == "scene" else "",
        "fixed": json.dumps(spec.fixed, default=str), "swept": json.dumps(
            {d.name: list(d.keys) for d in spec.dims}), "sweep_toml": spec.text,
        "cfframe_version": __version__, "tasks": len(spec.tasks),
    })
    return ds


def _atomic_netcdf(ds, path: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine="h5netcdf", invalid_netcdf=False)
        from ..io.atomic import default_file_mode

        os.chmod(tmp, default_file_mode())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _csv_text(header: list[str], lines: list[list[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in lines:
        w.writerow([repr(float(v)) if isinstance(v, float | np.floating) else
                    ("" if v is None else v) for v in row])
    return buf.getvalue()


def write_results(spec: SweepSpec, out_dir: str | os.PathLike, rows, arrays, ds=None
                  ) -> dict[str, Path]:
    """``results.nc`` (the Dataset: ``ds``, or built from the rows), ``results.csv`` (one
    line per task) and, for QE sequences, ``configurations.csv`` (one line per
    configuration of every task)."""
    out_dir = Path(out_dir)
    if ds is None:
        ds = build_dataset(spec, rows, arrays)
    paths = {"netcdf": out_dir / "results.nc", "csv": out_dir / "results.csv"}
    _atomic_netcdf(ds, paths["netcdf"])
    keys = spec.swept_keys()
    columns = list(dict.fromkeys(k for r in rows.values() for k in r))
    order = [c for c in META_COLUMNS if c in columns] + \
        [c for c in columns if c not in META_COLUMNS]
    lines = []
    for t in spec.tasks:
        r = rows.get(t.id, {})
        lines.append([_plain(t.params[k]) for k in keys] + [r.get(c) for c in order])
    write_text_atomic(paths["csv"], _csv_text(keys + order, lines))
    if any(arrays.values()):
        names = list(dict.fromkeys(k for a in arrays.values() for k in a))
        lines = []
        for t in spec.tasks:
            a = arrays.get(t.id, {})
            n = max((len(v) for v in a.values()), default=0)
            for i in range(n):
                lines.append([_plain(t.params[k]) for k in keys] + [t.id, i] +
                             [a[c][i] if i < len(a.get(c, [])) else None for c in names])
        paths["configurations"] = out_dir / "configurations.csv"
        write_text_atomic(paths["configurations"],
                          _csv_text(keys + ["task", CONFIGURATION_DIM] + names, lines))
    return paths


def _plain(v: Any) -> Any:
    from ..scene import dumps_value

    if isinstance(v, bool | int | float | str):
        return v
    return dumps_value(v)


# ----------------------------------------------------------------------------------------
# figures
# ----------------------------------------------------------------------------------------
def _figure_quantities(spec: SweepSpec, ds) -> list[str]:
    want = spec.collect.figures
    if want is False:
        return []
    numeric = [v for v in ds.data_vars if ds[v].dtype.kind == "f"
               and CONFIGURATION_DIM not in ds[v].dims and v not in ("exit_code", "attempt")
               and np.isfinite(ds[v].values).any()]
    if want is True:
        return numeric
    return [v for v in want if v in numeric]


def write_figures(spec: SweepSpec, ds, out_dir: str | os.PathLike) -> list[Path]:
    """``figures/<quantity>.png``: the quantity against each swept parameter (one panel
    per parameter, one line per combination of the others); for QE sequences also
    ``figures/qe_sequences.png``: Omega, M_ADM and J against separation, one line per
    task."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir = Path(out_dir) / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    dims = [d.name for d in spec.dims]
    for q in _figure_quantities(spec, ds):
        if not dims:
            break
        fig, axes = plt.subplots(1, len(dims), figsize=(4.6 * len(dims), 3.6), squeeze=False)
        for ax, dim in zip(axes[0], dims):
            _panel(ax, ds[q], dim, dims)
            ax.set_ylabel(q)
        fig.suptitle(f"{spec.name}: {q}", fontsize=10)
        fig.tight_layout()
        path = fig_dir / f"{_safe(q)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    if spec.kind == "qe-sequence" and "sequence_separation_over_Mch" in ds:
        paths.extend(_qe_figure(spec, ds, fig_dir, plt))
    return paths


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in name)


def _panel(ax, da, dim: str, dims: list[str]) -> None:
    others = [d for d in dims if d != dim]
    x = da[dim].values
    numeric_x = x.dtype.kind in "if"
    xs = x if numeric_x else np.arange(len(x))
    stacked = da.transpose(dim, *others).values.reshape(len(x), -1)
    combos = list(np.ndindex(*[da.sizes[o] for o in others])) if others else [()]
    for j, combo in enumerate(combos[:12]):
        label = ", ".join(f"{o}={_fmt(da[o].values[i])}" for o, i in zip(others, combo))
        ax.plot(xs, stacked[:, j], "o-", ms=4, lw=1, label=label or None)
    if not numeric_x:
        ax.set_xticks(xs, [str(v) for v in x], rotation=30, fontsize=7)
    elif len(x) > 2 and np.min(x) > 0 and np.max(x) / np.min(x) >= 4:
        ax.set_xscale("log")  # a ladder (particle counts, resolutions): log spacing
        ax.set_xticks(xs, [_fmt(v) for v in x])
        ax.minorticks_off()
    ax.set_xlabel(dim)
    ax.grid(True, alpha=0.3)
    if others:
        ax.legend(fontsize=6, title=None if len(combos) <= 12 else
                  f"first 12 of {len(combos)}")


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float | np.floating) else str(v)


def _qe_figure(spec: SweepSpec, ds, fig_dir: Path, plt) -> list[Path]:
    quantities = [(f"sequence_{c}", lab) for c, lab in (
        ("omega_times_Mch", r"$\Omega\,\mathcal{M}_{ch}$"),
        ("adm_mass_over_Mch", r"$M_{ADM}/\mathcal{M}_{ch}$"),
        ("J_over_Mch2", r"$J/\mathcal{M}_{ch}^2$")) if f"sequence_{c}" in ds]
    if not quantities:
        return []
    fig, axes = plt.subplots(len(quantities), 1, sharex=True, figsize=(6, 2.5 * len(quantities)),
                             squeeze=False)
    dims = [d.name for d in spec.dims]
    sep = ds["sequence_separation_over_Mch"]
    for t in spec.tasks:
        sel = dict(zip(dims, t.index))
        d = sep.isel(sel).values
        if not np.isfinite(d).any():
            continue
        for ax, (q, lab) in zip(axes[:, 0], quantities):
            ax.plot(d, ds[q].isel(sel).values, "o-", ms=3, lw=1, label=t.label())
            ax.set_ylabel(lab)
    axes[-1, 0].set_xlabel(r"$d/\mathcal{M}_{ch}$")
    axes[0, 0].invert_xaxis()
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(f"{spec.name}: quasi-equilibrium sequences", fontsize=10)
    fig.tight_layout()
    path = fig_dir / "qe_sequences.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
