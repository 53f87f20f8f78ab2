"""The run's time series: one HDF5 dataset per recorded quantity, first axis time.

Core quantities (every step): ``t``, ``dt``, ``step``, ``baryon_mass``, ``adm_mass_sph``
(Eq. 42), ``adm_mass_surface`` (Eq. 41), ``angular_momentum_sph`` (3,) (Eq. 44),
``angular_momentum_surface`` (3,) (Eq. 43), ``rho_star_max``, ``lapse_min``,
``conformal_factor_max``, ``field_iterations``, ``field_residual``, ``wall_time``, and the
layout (:func:`cfframe.layout.layout_row`: ``layout_bodies``, ``layout_separation``,
``layout_centers`` (2, 3), ``layout_axes``, ``layout_lag_angles``, ...).
Plugins and hooks add more (``quadrupole``, ``omega``, ...).  Quantities a method cannot
compute are recorded as NaN.

The file is also a netCDF-4 file as xarray reads it (``xarray.open_dataset(path,
engine="h5netcdf")``): ``t`` is an HDF5 dimension scale attached to the first axis of
every dataset, the other axes have their own scales (``i``, ``j`` = "x", "y", "z" for
Cartesian indices, ``body`` = 0, 1 for the layout's two bodies, ``semi_axis`` for the fitted
ellipsoids' axes, ``<name>_dim<k>`` for any other axis), and every dataset carries
``units`` (geometric, G = c = 1, in powers of the code mass M: "M", "M^2", "1", ...;
:func:`quantity_units`), ``units_si`` and ``si_factor`` (multiply for SI) and ``long_name``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..units import MSUN_SI, Units
from .atomic import atomic_h5
from .provenance import read_provenance, write_provenance

__all__ = ["TimeSeries", "read_timeseries", "quantity_units", "timeseries_dims",
           "TIME_DIM", "CARTESIAN_LABELS"]

#: the name of the time dimension (the dataset ``t`` is its coordinate)
TIME_DIM = "t"
#: the labels of a Cartesian index axis (dimensions ``i`` and ``j``)
CARTESIAN_LABELS = ("x", "y", "z")

# physical dimension (mass, length, time exponents) -> SI unit string
_SI_NAMES = {(0, 0, 0): "1", (0, 0, 1): "s", (1, 0, 0): "kg", (0, 1, 0): "m",
             (1, 2, -1): "kg m^2 s^-1", (1, -3, 0): "kg m^-3", (0, 0, -1): "rad s^-1",
             (1, 2, -3): "W", (1, 2, -2): "kg m^2 s^-2", (1, 2, 0): "kg m^2",
             (1, 2, -5): "kg m^2 s^-5"}
_TIME, _MASS, _LENGTH = (0, 0, 1), (1, 0, 0), (0, 1, 0)
_ONE, _ANGMOM, _DENSITY = (0, 0, 0), (1, 2, -1), (1, -3, 0)
_OMEGA, _POWER, _TORQUE = (0, 0, -1), (1, 2, -3), (1, 2, -2)
_QUAD, _QDOT, _Q5 = (1, 2, 0), (1, 2, -1), (1, 2, -5)

#: quantity -> (physical dimension, long name); prefixes below for families
_QUANTITIES: dict[str, tuple[tuple[int, int, int] | None, str]] = {
    "t": (_TIME, "coordinate time"),
    "dt": (_TIME, "time step"),
    "step": (_ONE, "step number"),
    "wall_time": (None, "wall-clock time since the run (or resume) started"),
    "baryon_mass": (_MASS, "rest (baryon) mass, Eq. 19"),
    "adm_mass_sph": (_MASS, "ADM mass from the particles, Eq. 42"),
    "adm_mass_surface": (_MASS, "ADM mass from the surface integral, Eq. 41"),
    "angular_momentum_sph": (_ANGMOM, "angular momentum from the particles, Eq. 44"),
    "angular_momentum_surface": (_ANGMOM, "angular momentum, surface integral, Eq. 43"),
    "rho_star_max": (_DENSITY, "max rho_* (coordinate rest-mass density, Eq. 8)"),
    "lapse_min": (_ONE, "minimum lapse N at the particles"),
    "conformal_factor_max": (_ONE, "maximum conformal factor A at the particles"),
    "field_iterations": (_ONE, "field-solver iterations of the step (both solves)"),
    "field_residual": (_ONE, "field-solver residual"),
    "layout_bodies": (_ONE, "number of bodies of the layout"),
    "layout_merged": (_ONE, "1 once the layout has switched to one body"),
    "layout_separation": (_LENGTH, "separation of the bodies, Eq. 29"),
    "layout_frame_angle": (_ONE, "binary-frame angle (rad), Eq. 25"),
    "layout_neck_ratio": (_ONE, "neck ratio of the layout"),
    "layout_centers": (_LENGTH, "centres of the bodies"),
    "layout_axes": (_LENGTH, "semi-axes of the fitted ellipsoids, Eqs. 31-38"),
    "layout_lag_angles": (_ONE, "lag angles (rad), Eq. 30"),
    "quadrupole": (_QUAD, "STF mass quadrupole Q, Eq. 48"),
    "quadrupole_dot": (_QDOT, "dQ/dt, Eqs. 49-51"),
    "quadrupole_center": (_LENGTH, "centre the quadrupole is taken about"),
    "omega": (_OMEGA, "orbital angular velocity (the run's estimator), Eq. 53"),
    "gw_luminosity": (_POWER, "GW luminosity (rigid-rotation Q^[3]), Eq. 96"),
    "gw_torque": (_TORQUE, "GW torque dJ/dt, Eq. 97"),
    "backreaction_power": (_POWER, "back-reaction power sum m v.a"),
    "backreaction_torque": (_TORQUE, "back-reaction torque sum m x cross a"),
    "backreaction_quadrupole_dot": (_QDOT, "dQ/dt seen by the back-reaction"),
    "backreaction_quadrupole_fifth": (_Q5, "Q^[5] of the back-reaction, Eq. 52"),
    "backreaction_center": (_LENGTH, "centre of the back-reaction potential"),
}
_PREFIXES = (("omega_", _OMEGA, "angular velocity, estimator "),
             ("backreaction_omega", _OMEGA, "back-reaction angular velocity"))


def quantity_units(name: str, unit_mass_msun: float | None = None) -> dict[str, Any]:
    """The unit attributes of a time-series quantity ({} for one cfframe does not know).

    ``units``: geometric (G = c = 1), a power of the code mass M ("M", "M^2", "M^-2", "1"),
    ``units_si`` and (with ``unit_mass_msun``) ``si_factor``, the factor to SI:
    M^a L^b T^c of the code units (mass M, length G M/c^2, time G M/c^3) for a quantity of
    dimension kg^a m^b s^c.  ``wall_time`` is in seconds of the wall clock.
    """
    entry = _QUANTITIES.get(name)
    if entry is None:
        for prefix, dim, text in _PREFIXES:
            if name.startswith(prefix):
                entry = (dim, text + name[len(prefix):].lstrip("_"))
                break
    if entry is None:
        return {}
    dim, long_name = entry
    if dim is None:
        return {"units": "s", "units_si": "s", "si_factor": 1.0, "long_name": long_name}
    power = sum(dim)
    units = "1" if power == 0 else ("M" if power == 1 else f"M^{power}")
    out: dict[str, Any] = {"units": units, "units_si": _SI_NAMES.get(dim, ""),
                           "long_name": long_name}
    if unit_mass_msun is not None:
        u = Units(float(unit_mass_msun))
        mass_kg = u.mass_msun * MSUN_SI
        out["si_factor"] = (mass_kg ** dim[0] * (u.length_km * 1e3) ** dim[1]
                            * u.time_s ** dim[2])
    return out


def timeseries_dims(name: str, shape: tuple[int, ...]) -> tuple[str, ...]:
    """The dimension names of a time-series dataset of ``shape`` (first axis time)."""
    dims = [TIME_DIM]
    rest = tuple(shape[1:])
    if name == "layout_axes" and rest == (2, 3):
        return (TIME_DIM, "body", "semi_axis")
    cart = ("i", "j")
    k_cart = 0
    for k, n in enumerate(rest, start=1):
        if n == 3 and k_cart < 2:
            dims.append(cart[k_cart])
            k_cart += 1
        elif n == 2 and name.startswith("layout_") and "body" not in dims:
            dims.append("body")
        else:
            dims.append(f"{name}_dim{k}")
    return tuple(dims)


def _write_scales(f, arrays: dict[str, np.ndarray], unit_mass_msun: float | None) -> None:
    """Dimension scales and unit attributes (netCDF-4 as h5netcdf / xarray read it)."""
    t = arrays.get(TIME_DIM)
    if t is None or np.ndim(t) != 1:
        return
    n = len(t)
    f[TIME_DIM].make_scale(TIME_DIM)
    scales: dict[str, Any] = {TIME_DIM: f[TIME_DIM]}

    def scale(dim: str, size: int):
        if dim in scales:
            return scales[dim] if scales[dim].shape[0] == size else None
        if dim in f:  # a quantity of that name: do not shadow it
            return None
        if dim in ("i", "j") and size == 3:
            ds = f.create_dataset(dim, data=np.array(CARTESIAN_LABELS, dtype=object),
                                  dtype=h5py.string_dtype())
            ds.attrs["long_name"] = "Cartesian index"
        else:
            ds = f.create_dataset(dim, data=np.arange(size, dtype=np.int64))
            ds.attrs["long_name"] = {"body": "body of the layout (0, 1)",
                                     "semi_axis": "semi-axis of the fitted ellipsoid"}.get(
                                         dim, "index")
        ds.make_scale(dim)
        scales[dim] = ds
        return ds

    for name, arr in arrays.items():
        ds = f[name]
        for k, v in quantity_units(name, unit_mass_msun).items():
            ds.attrs[k] = v
        if name == TIME_DIM or arr.ndim == 0 or arr.shape[0] != n:
            continue
        for axis, dim in enumerate(timeseries_dims(name, arr.shape)):
            sc = scales[TIME_DIM] if axis == 0 else scale(dim, arr.shape[axis])
            if sc is not None:
                ds.dims[axis].attach_scale(sc)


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
        """Write every column (one dataset each, first axis time) with dimension scales and
        unit attributes, the row count and ``/Provenance``, ``/Units``."""
        provenance = provenance or {}
        arrays = self.arrays()
        mass = (provenance.get("units") or {}).get("UnitMass_in_Msun")
        with atomic_h5(path) as f:
            for k, arr in arrays.items():
                f.create_dataset(k, data=arr)
            _write_scales(f, arrays, None if mass is None else float(mass))
            f.attrs["rows"] = self.n
            write_provenance(f, provenance)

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
    """All quantities of a ``timeseries.h5`` (plus ``_attrs`` and ``_provenance``).

    The dimension scales other than ``t`` (``i``, ``j``, ``body``, ...) are coordinates,
    not quantities, and are left out.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "timeseries.h5"
    with h5py.File(path, "r") as f:
        out = {k: f[k][()] for k in f if isinstance(f[k], h5py.Dataset)
               and (k == TIME_DIM or not f[k].is_scale)}
        out["_attrs"] = dict(f.attrs)
        out["_provenance"] = read_provenance(f) if "Provenance" in f else {}
    return out
