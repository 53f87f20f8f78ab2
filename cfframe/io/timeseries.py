"""The run's time series: one HDF5 dataset per recorded quantity, first axis time.

Core quantities (every step): ``t``, ``dt``, ``step``, ``baryon_mass``, ``adm_mass_sph``
(Eq. 42), ``adm_mass_surface`` (Eq. 41), ``angular_momentum_sph`` (3,) (Eq. 44),
``angular_momentum_surface`` (3,) (Eq. 43), ``rho_star_max``, ``lapse_min``,
``conformal_factor_max``, ``field_iterations``, ``field_residual``, ``wall_time``, and the
layout (:func:`cfframe.layout.layout_row`: ``layout_bodies``, ``layout_separation``,
``layout_centers`` (2, 3), ``layout_axes``, ``layout_lag_angles``, ...).
Plugins and hooks add more (``quadrupole``, ``omega``, ...).  Quantities a method cannot
compute are recorded as NaN.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .atomic import atomic_h5
from .provenance import read_provenance, write_provenance

__all__ = ["TimeSeries", "read_timeseries"]


class TimeSeries:
    """Rows of named scalars/arrays kept in memory and written whole (atomically)."""

    def __init__(self):
        self.columns: dict[str, list] = {}
        self.n = 0

    def append(self, row: dict[str, Any]) -> None:
        for k in row:
            if k not in self.columns:  # a quantity that appears late: pad earlier rows
                shape = np.shape(row[k])
                self.columns[k] = [np.full(shape, np.nan)] * self.n
        for k, col in self.columns.items():
            if k in row:
                col.append(np.asarray(row[k], dtype=float))
            else:
                col.append(np.full(np.shape(col[-1]) if col else (), np.nan))
        self.n += 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.stack(v) if v else np.zeros(0) for k, v in self.columns.items()}

    def write(self, path, provenance: dict[str, Any] | None = None) -> None:
        with atomic_h5(path) as f:
            for k, arr in self.arrays().items():
                f.create_dataset(k, data=arr)
            f.attrs["rows"] = self.n
            write_provenance(f, provenance or {})

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> TimeSeries:
        ts = cls()
        n = {len(v) for v in arrays.values()}
        if len(n) > 1:
            raise ValueError("time-series columns of different lengths")
        ts.n = n.pop() if n else 0
        ts.columns = {k: [np.asarray(x) for x in v] for k, v in arrays.items()}
        return ts


def read_timeseries(path) -> dict[str, np.ndarray]:
    """All datasets of a ``timeseries.h5`` (plus ``_provenance``)."""
    path = Path(path)
    if path.is_dir():
        path = path / "timeseries.h5"
    with h5py.File(path, "r") as f:
        out = {k: f[k][()] for k in f if isinstance(f[k], h5py.Dataset)}
        out["_attrs"] = dict(f.attrs)
        out["_provenance"] = read_provenance(f) if "Provenance" in f else {}
    return out
