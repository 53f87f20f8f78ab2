"""Reading a run directory back: :func:`open_run` (also ``cfframe.open_run``).

::

    run = cfframe.open_run("runs/ov1-quick")
    run.timeseries                  # xarray.Dataset, coordinate t, units on every variable
    run.timeseries.rho_star_max.plot()
    run.analysis                    # analysis.json (headline numbers, records)
    run.analysis_table("field_errors")   # a record list as a pandas DataFrame
    run.scene, run.scene_toml, run.provenance, run.units
    run.snapshot(-1)                # cfframe.io.read_snapshot of the last snapshot
    for snap in run.snapshots(): ...     # one at a time, read when reached
    run.snapshot_times              # from the headers only

The time series is built from ``timeseries.h5`` with h5py (xarray and pandas are imported
by :func:`open_run`, not by ``import cfframe``), with the dimensions and unit attributes
that ``xarray.open_dataset(path, engine="h5netcdf")`` reads from the file itself
(:mod:`cfframe.io.timeseries`), plus a coordinate ``t_s`` (the time in seconds).  It also
works for a file written before the dimension scales (the units then come from the
quantity table).
"""

from __future__ import annotations

import json
import re
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..units import Units
from .provenance import plain_attribute, read_provenance
from .timeseries import CARTESIAN_LABELS, TIME_DIM, quantity_units, timeseries_dims

__all__ = ["RunOutput", "open_run", "timeseries_dataset"]

_SNAP_RE = re.compile(r"^snap_(\d+)\.h5$")


def timeseries_dataset(path):
    """``timeseries.h5`` (a file or a run directory) as an :class:`xarray.Dataset`.

    Dimension ``t`` (coordinate: the code time, plus ``t_s`` in seconds), ``i``, ``j``
    (Cartesian labels "x", "y", "z"), ``body``, ``semi_axis`` and ``<name>_dim<k>`` for
    other axes; every variable's attributes are the file's (``units``, ``units_si``,
    ``si_factor``, ``long_name``), the dataset's attributes the file's root attributes
    (the unit system, ``rows``).
    """
    try:
        import xarray as xr
    except ImportError:
        raise ImportError("reading a time series as an xarray Dataset needs xarray "
                          "(pip install xarray)") from None

    path = Path(path)
    if path.is_dir():
        path = path / "timeseries.h5"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with h5py.File(path, "r") as f:
        root = {k: plain_attribute(v) for k, v in f.attrs.items()}
        mass = root.get("UnitMass_in_Msun")
        if mass is None and "Units" in f:
            mass = plain_attribute(f["Units"].attrs.get("UnitMass_in_Msun"))
        if TIME_DIM not in f:
            raise ValueError(f"{path}: no dataset 't'")
        t = np.asarray(f[TIME_DIM][()], dtype=float)
        variables: dict[str, Any] = {}
        for name, ds in f.items():
            if not isinstance(ds, h5py.Dataset) or name == TIME_DIM or ds.is_scale:
                continue
            arr = ds[()]
            attrs = {k: plain_attribute(v) for k, v in ds.attrs.items()
                     if k not in ("DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME")}
            if not attrs:
                attrs = quantity_units(name, None if mass is None else float(mass))
            if arr.ndim == 0 or arr.shape[0] != t.shape[0]:
                dims = tuple(f"{name}_dim{k}" for k in range(arr.ndim))
            else:
                dims = timeseries_dims(name, arr.shape)
            variables[name] = (dims, arr, attrs)
        t_attrs = {k: plain_attribute(v) for k, v in f[TIME_DIM].attrs.items()
                   if k not in ("DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME")}
    if not t_attrs:
        t_attrs = quantity_units(TIME_DIM, None if mass is None else float(mass))
    coords: dict[str, Any] = {TIME_DIM: (TIME_DIM, t, t_attrs)}
    if mass is not None:
        coords["t_s"] = (TIME_DIM, t * Units(float(mass)).time_s,
                         {"units": "s", "long_name": "coordinate time in seconds"})
    dims_used = {d for dims, _, _ in variables.values() for d in dims}
    for d in ("i", "j"):
        if d in dims_used:
            coords[d] = (d, np.array(CARTESIAN_LABELS), {"long_name": "Cartesian index"})
    sizes = {d: n for dims, arr, _ in variables.values() for d, n in zip(dims, np.shape(arr))}
    for d in sorted(dims_used - {TIME_DIM, "i", "j"}):
        coords[d] = (d, np.arange(sizes[d]), {"long_name": {
            "body": "body of the layout (0, 1)",
            "semi_axis": "semi-axis of the fitted ellipsoid"}.get(d, "index")})
    ds = xr.Dataset(variables, coords=coords, attrs=root)
    return ds


@dataclass
class RunOutput:
    """What :func:`open_run` returns (see the module docstring)."""

    path: Path
    timeseries: Any                       # xarray.Dataset
    analysis: dict[str, Any] | None
    scene: dict[str, Any]
    scene_toml: str
    provenance: dict[str, Any]
    units: Units
    snapshot_paths: list[Path] = field(default_factory=list)

    def __len__(self) -> int:
        """The number of snapshots."""
        return len(self.snapshot_paths)

    def snapshot(self, i: int):
        """Snapshot ``i`` (negative counts from the end), read now by
        :func:`cfframe.io.read_snapshot`."""
        from .snapshots import read_snapshot

        if not self.snapshot_paths:
            raise IndexError(f"{self.path}: no snapshots")
        try:
            p = self.snapshot_paths[i]
        except IndexError:
            raise IndexError(f"{self.path}: snapshot {i} out of range (the run has "
                             f"{len(self.snapshot_paths)})") from None
        return read_snapshot(p)

    def snapshots(self) -> Iterator:
        """Every snapshot in order, each read when the iteration reaches it."""
        for i in range(len(self.snapshot_paths)):
            yield self.snapshot(i)

    __iter__ = snapshots

    @property
    def snapshot_times(self) -> np.ndarray:
        """The ``Header/Time`` of every snapshot (headers only, no particle data)."""
        out = []
        for p in self.snapshot_paths:
            with h5py.File(p, "r") as f:
                out.append(float(plain_attribute(f["Header"].attrs["Time"])))
        return np.asarray(out)

    def analysis_table(self, name: str):
        """A list of records of ``analysis.json`` (e.g. ``"field_errors"``) as a
        :class:`pandas.DataFrame`, one row per record."""
        import pandas as pd

        if not self.analysis or name not in self.analysis:
            raise KeyError(f"{self.path}: analysis.json has no {name!r}")
        recs = self.analysis[name]
        if not (isinstance(recs, list) and all(isinstance(r, dict) for r in recs)):
            raise TypeError(f"analysis.json {name!r} is not a list of records")
        return pd.DataFrame.from_records(recs)

    @property
    def gw_path(self) -> Path | None:
        """``gw.h5`` if ``cfframe gw`` wrote one (read it with ``cfframe.gw.read_gw``)."""
        p = self.path / "gw.h5"
        return p if p.is_file() else None

    def __repr__(self) -> str:
        name = self.scene.get("scene", {}).get("name", "?") if self.scene else "?"
        n = self.timeseries.sizes.get(TIME_DIM, 0) if self.timeseries is not None else 0
        return (f"RunOutput({str(self.path)!r}: scene {name!r}, {n} time-series rows, "
                f"{len(self.snapshot_paths)} snapshots, "
                f"analysis {'yes' if self.analysis is not None else 'no'})")


def _snapshot_paths(path: Path) -> list[Path]:
    found = []
    for p in path.iterdir():
        m = _SNAP_RE.match(p.name)
        if m and p.is_file():
            found.append((int(m.group(1)), p))
    return [p for _, p in sorted(found)]


def open_run(path) -> RunOutput:
    """Open a run directory: the time series (xarray), analysis numbers, scene,
    provenance, units and lazy access to the snapshots.

    Raises ``FileNotFoundError`` for a missing directory or one with neither
    ``timeseries.h5`` nor ``scene.toml`` (not a run directory).
    """
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such run directory")
    ts_path = path / "timeseries.h5"
    scene_path = path / "scene.toml"
    if not ts_path.is_file() and not scene_path.is_file():
        raise FileNotFoundError(f"{path}: not a run directory (no timeseries.h5, no "
                                f"scene.toml)")
    ds = timeseries_dataset(ts_path) if ts_path.is_file() else None
    provenance: dict[str, Any] = {}
    snaps = _snapshot_paths(path)
    for source in [ts_path, *snaps[:1]]:
        if source.is_file():
            with h5py.File(source, "r") as f:
                if "Provenance" in f:
                    provenance = read_provenance(f)
                    break
    scene_toml = scene_path.read_text(encoding="utf-8") if scene_path.is_file() else \
        provenance.get("scene_resolved_toml", "")
    try:
        scene = tomllib.loads(scene_toml) if scene_toml else {}
    except tomllib.TOMLDecodeError:
        scene = {}
    analysis = None
    if (path / "analysis.json").is_file():
        analysis = json.loads((path / "analysis.json").read_text(encoding="utf-8"))
    mass = None
    if ds is not None:
        mass = ds.attrs.get("UnitMass_in_Msun")
    if mass is None:
        mass = (provenance.get("units") or {}).get("UnitMass_in_Msun")
    if mass is None:
        mass = (scene.get("run") or {}).get("mass_unit_msun", 1.0)
    return RunOutput(path, ds, analysis, scene, scene_toml, provenance,
                     Units(float(mass)), snaps)
