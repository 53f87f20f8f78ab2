"""The GW analysis' output: ``gw.h5`` (strain, spectrum, assembled signal, modes, losses).

Written atomically (a temporary file renamed into place) by :func:`write_gw`, read back by
:func:`read_gw`; the layout is in :func:`write_gw`'s docstring and in docs/gw.md.

* root: the strain on the run's own samples and the spectrum (as before);
* ``calculated/``: the calculated signal alone on the uniform grid;
* ``signal/``: the assembled signal (inspiral, run, ringdown) with ``part`` marking each
  sample;
* ``strain/``: dimensionless h_+, h_x at a distance and direction, every dataset readable
  by ``gwpy.timeseries.TimeSeries.read(path, path="strain/h_plus")`` (attributes ``t0``,
  ``dt`` in seconds, ``unit = "strain"``, ``name``, ``channel`` and nothing else: gwpy
  passes every attribute of the dataset to the constructor);
* ``modes/``: r h_2m / M of the calculated signal in the SXS layout, ``Y_l2_m{m}.dat`` of
  shape (n, 3) = (t/M, Re, Im), M the total mass (geometric units).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io.provenance import plain_attributes
from ..units import Units
from ..version import __version__
from .losses import Radiated
from .modes import MODES_L2, polarizations, quadrupole_modes
from .physical import strain_per_code_length
from .run_spectrum import PART_NAMES, GWSpectrum
from .strain import _strain_from_q2

__all__ = ["Observer", "BinaryMasses", "GWData", "write_gw", "read_gw", "mode_dataset_name"]

MODES_CONVENTION = ("h_+ - i h_x = sum_lm h_lm -2Y_lm(inclination, azimuth); direction "
                    "n = (sin i cos p, sin i sin p, cos i), polarization basis e_theta, e_phi; "
                    "h_ij^TT = (2/r) Q^[2]_ij^TT; -2Y_lm of Goldberg et al. (LALSuite/SXS)")


@dataclass(frozen=True)
class Observer:
    """Where the strain of ``strain/`` is seen from.

    distance_mpc : distance in Mpc (default 100);  inclination, azimuth : radians, of the
    direction of the observer (inclination from the z axis: 0 is face-on, the paper's
    Eqs. 54-55; azimuth from the x axis);  gps_start : GPS time (s) of the run's t = 0.
    """

    distance_mpc: float = 100.0
    inclination: float = 0.0
    azimuth: float = 0.0
    gps_start: float = 0.0


@dataclass(frozen=True)
class BinaryMasses:
    """Total mass (code units) and mass ratio q = m1/m2 >= 1 of the source (mode metadata)."""

    total_mass: float
    mass_ratio: float = 1.0
    total_mass_source: str = ""
    mass_ratio_source: str = ""


def mode_dataset_name(ell: int, m: int) -> str:
    """The SXS dataset name of a mode: ``Y_l2_m-2.dat``."""
    return f"Y_l{ell}_m{m}.dat"


def _timeseries_attrs(ds, t0: float, dt: float, name: str) -> None:
    ds.attrs["unit"] = "strain"
    ds.attrs["t0"] = float(t0)
    ds.attrs["dt"] = float(dt)
    ds.attrs["name"] = name
    ds.attrs["channel"] = f"cfframe:{name}"


def write_gw(path, result: GWSpectrum, units: Units, *, chirp_mass: float = 1.0,
             radiated_losses: Radiated | None = None, source: str = "",
             observer: Observer | None = None, masses: BinaryMasses | None = None,
             warnings: list[str] | tuple[str, ...] = (),
             extra_attrs: dict[str, Any] | None = None) -> None:
    """Write ``gw.h5``.

    Root datasets ``t``, ``h_plus``, ``h_cross`` (distance times strain for the face-on
    observer on the run's samples, code units of length), ``quadrupole_ddot``, ``f``,
    ``f_Hz`` (Hz for ``units``), ``dE_df`` (code units), ``dE_df_calculated``,
    ``dE_df_inspiral`` and, if given, the after-the-fact losses (``gw_luminosity``,
    ``gw_torque``, ``radiated_energy``, ``radiated_angular_momentum``).  Root attributes:
    the unit system (``units``: the one ``f_Hz``, the seconds and the strain at a distance
    all use), ``chirp_mass`` (code units), every matching/tail parameter, the two energies
    of the Parseval check, ``warnings`` (a JSON list of strings; ``[]`` when all is well).

    Groups:

    * ``calculated/``: ``t``, ``h_plus``, ``h_cross`` (face-on, code units): the run alone on
      the uniform grid (step ``sample_step``), no taper, no ends;
    * ``signal/``: ``t``, ``h_plus``, ``h_cross`` of the assembled signal (face-on) and
      ``part`` (int8: 0 inspiral precursor, 1 calculated, 2 ringdown tail);
    * ``strain/`` (with ``observer``): ``h_plus``, ``h_cross`` (assembled) and
      ``calculated_h_plus``, ``calculated_h_cross``: dimensionless strain at
      ``observer.distance_mpc`` from ``(inclination, azimuth)``, as gwpy TimeSeries;
    * ``modes/`` (with ``masses``): ``Y_l2_m{m}.dat`` (n, 3): t/M, Re(r h_2m/M),
      Im(r h_2m/M) of the calculated signal, M = ``masses.total_mass``; group attributes
      ``total_mass``, ``total_mass_msun``, ``mass_ratio`` and the convention.
    """
    from ..io.atomic import atomic_h5

    path = Path(path)
    st = result.strain
    dt_code = float(result.info.get("sample_step", np.nan))
    with atomic_h5(path) as h5:
        for k, v in units.as_attrs().items():
            h5.attrs[k] = v
        h5.attrs["chirp_mass"] = float(chirp_mass)
        h5.attrs["cfframe_version"] = __version__
        h5.attrs["source"] = source
        h5.attrs["convention"] = ("d h_+ = Q2_xx - Q2_yy, d h_x = 2 Q2_xy (Eqs. 54-55), "
                                  "dE/df = (8 pi^2/5) f^2 sum |Q~2_ij|^2 (Eq. 57, ERRATA)")
        for k, v in result.info.items():
            h5.attrs[k] = v
        h5.attrs["warnings"] = json.dumps(list(warnings))
        for k, v in (extra_attrs or {}).items():
            h5.attrs[k] = v
        h5.create_dataset("t", data=st.t).attrs["unit"] = "code time (UnitTime_in_s)"
        for name, data in (("h_plus", st.h_plus), ("h_cross", st.h_cross)):
            h5.create_dataset(name, data=data).attrs["unit"] = \
                "distance x strain, code length (UnitLength_in_km)"
        h5.create_dataset("quadrupole_ddot", data=st.quadrupole_ddot)
        h5.create_dataset("f", data=result.f).attrs["unit"] = "1 / code time"
        h5.create_dataset("f_Hz", data=result.f * units.frequency_hz).attrs["unit"] = "Hz"
        h5.create_dataset("dE_df", data=result.de_df).attrs["unit"] = \
            "code mass x code time (energy per unit frequency)"
        h5.create_dataset("dE_df_calculated", data=result.de_df_calculated)
        if result.de_df_inspiral is not None:
            h5.create_dataset("dE_df_inspiral", data=result.de_df_inspiral)

        # --- the assembled signal, its parts marked ------------------------------------
        g = h5.create_group("signal")
        hp, hx = _strain_from_q2(result.signal_q2)
        g.create_dataset("t", data=result.signal_t)
        g.create_dataset("h_plus", data=hp)
        g.create_dataset("h_cross", data=hx)
        g.attrs["unit"] = "t: code time; h_plus, h_cross: distance x strain, code length"
        if result.signal_part is not None:
            g.create_dataset("part", data=result.signal_part.astype(np.int8))
            g.attrs["part_names"] = json.dumps(dict(enumerate(PART_NAMES)))
            calc = result.signal_t[result.signal_part == 1]
            if calc.size:
                g.attrs["calculated_start"] = float(calc[0])
                g.attrs["calculated_end"] = float(calc[-1])
        g.attrs["taper_width"] = float(result.info.get("taper_width", 0.0))

        # --- the calculated signal alone on the uniform grid -----------------------------
        if result.calculated_t is not None:
            c = h5.create_group("calculated")
            chp, chx = _strain_from_q2(result.calculated_q2)
            c.create_dataset("t", data=result.calculated_t)
            c.create_dataset("h_plus", data=chp)
            c.create_dataset("h_cross", data=chx)
            c.attrs["dt"] = dt_code
            c.attrs["unit"] = "t: code time; h_plus, h_cross: distance x strain, code length"
            c.attrs["description"] = ("the run's Q^[2] (every sample) resampled by a cubic "
                                      "spline on the uniform grid of signal/, no taper")

        # --- dimensionless strain at a distance, gwpy-readable ----------------------------
        if observer is not None:
            s = h5.create_group("strain")
            scale = strain_per_code_length(units, observer.distance_mpc)
            dt_s = dt_code * units.time_s
            s.attrs.update({
                "distance_Mpc": float(observer.distance_mpc),
                "inclination_rad": float(observer.inclination),
                "inclination_deg": math.degrees(observer.inclination),
                "azimuth_rad": float(observer.azimuth),
                "azimuth_deg": math.degrees(observer.azimuth),
                "gps_start": float(observer.gps_start),
                "UnitMass_in_Msun": units.mass_msun,
                "strain_per_code_length": scale,
                "dt_s": dt_s,
                "description": ("dimensionless h_+, h_x at distance_Mpc seen from "
                                "(inclination, azimuth); t0 = gps_start + t[0] UnitTime_in_s; "
                                "read with gwpy.timeseries.TimeSeries.read(file, "
                                "path='strain/h_plus')"),
                "convention": MODES_CONVENTION,
            })
            series = [("", result.signal_t, result.signal_q2)]
            if result.calculated_t is not None:
                series.append(("calculated_", result.calculated_t, result.calculated_q2))
            for prefix, tt, q2 in series:
                if not tt.size:
                    continue
                hp_o, hx_o = polarizations(q2, observer.inclination, observer.azimuth)
                t0 = observer.gps_start + float(tt[0]) * units.time_s
                for name, data in (("h_plus", hp_o), ("h_cross", hx_o)):
                    ds = s.create_dataset(prefix + name, data=data * scale)
                    _timeseries_attrs(ds, t0, dt_s, prefix + name)

        # --- the l = 2 modes in the SXS layout --------------------------------------------
        if masses is not None and result.calculated_t is not None:
            mt = float(masses.total_mass)
            mg = h5.create_group("modes")
            mg.attrs.update({
                "total_mass": mt, "total_mass_msun": mt * units.mass_msun,
                "mass_ratio": float(masses.mass_ratio),
                "total_mass_source": masses.total_mass_source,
                "mass_ratio_source": masses.mass_ratio_source,
                "ell_min": 2, "ell_max": 2,
                "layout": "SXS: Y_l{l}_m{m}.dat = columns (t/M, Re r h_lm/M, Im r h_lm/M)",
                "units": "geometric, G = c = 1, in units of the total mass M",
                "time_origin": "the run's t = 0",
                "signal": "the calculated signal (calculated/), on its uniform grid",
                "convention": MODES_CONVENTION,
            })
            modes = quadrupole_modes(result.calculated_q2)
            tm = result.calculated_t / mt
            for ell, m in MODES_L2:
                hlm = modes[(ell, m)] / mt
                mg.create_dataset(mode_dataset_name(ell, m),
                                  data=np.column_stack([tm, hlm.real, hlm.imag]))

        if radiated_losses is not None:
            h5.create_dataset("gw_luminosity", data=radiated_losses.luminosity)
            h5.create_dataset("gw_torque", data=radiated_losses.torque)
            h5.create_dataset("radiated_energy", data=radiated_losses.energy)
            h5.create_dataset("radiated_angular_momentum", data=radiated_losses.angular_momentum)


@dataclass
class GWData:
    """``gw.h5`` read back by :func:`read_gw` (None for parts an older file lacks).

    t, h_plus, h_cross : the calculated strain on the run's samples (d h, code units)
    f, f_hz, de_df, de_df_calculated, de_df_inspiral : the spectrum
    signal : ``{"t", "h_plus", "h_cross", "part"}`` the assembled signal (face-on, d h)
    calculated : ``{"t", "h_plus", "h_cross"}`` the calculated signal on the uniform grid
    strain : ``{name: (t0_s, dt_s, values)}`` the dimensionless strain at the observer
    modes : ``{(2, m): r h_2m / M}`` (complex), ``modes_t`` = t / M
    losses : ``{"gw_luminosity", ...}``;  attrs : root attributes; ``group_attrs``: per group
    warnings : the warnings ``cfframe gw`` recorded
    """

    path: Path
    attrs: dict[str, Any]
    t: np.ndarray
    h_plus: np.ndarray
    h_cross: np.ndarray
    f: np.ndarray
    f_hz: np.ndarray
    de_df: np.ndarray
    de_df_calculated: np.ndarray | None
    de_df_inspiral: np.ndarray | None
    signal: dict[str, np.ndarray]
    calculated: dict[str, np.ndarray] | None
    strain: dict[str, tuple[float, float, np.ndarray]] | None
    modes: dict[tuple[int, int], np.ndarray] | None
    modes_t: np.ndarray | None
    losses: dict[str, np.ndarray]
    group_attrs: dict[str, dict[str, Any]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def units(self) -> Units:
        return Units(float(self.attrs["UnitMass_in_Msun"]))

    def timeseries(self, name: str = "h_plus"):
        """A ``gwpy.timeseries.TimeSeries`` of ``strain/<name>`` (gwpy imported here)."""
        from gwpy.timeseries import TimeSeries

        if not self.strain or name not in self.strain:
            raise KeyError(f"{self.path}: no strain/{name} (have "
                           f"{sorted(self.strain or ())})")
        t0, dt, values = self.strain[name]
        return TimeSeries(values, t0=t0, dt=dt, unit="strain", name=name,
                          channel=f"cfframe:{name}")


def read_gw(path) -> GWData:
    """Read a ``gw.h5`` (a file, or a run directory holding one) into a :class:`GWData`."""
    import h5py

    path = Path(path)
    if path.is_dir():
        path = path / "gw.h5"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with h5py.File(path, "r") as h5:
        def get(name):
            return h5[name][()] if name in h5 else None

        attrs = plain_attributes(h5)
        groups = {k: plain_attributes(h5[k]) for k in h5 if isinstance(h5[k], h5py.Group)}
        signal = {k: h5["signal"][k][()] for k in h5["signal"]} if "signal" in h5 else {}
        calculated = ({k: h5["calculated"][k][()] for k in h5["calculated"]}
                      if "calculated" in h5 else None)
        strain = None
        if "strain" in h5:
            strain = {k: (float(d.attrs["t0"]), float(d.attrs["dt"]), d[()])
                      for k, d in h5["strain"].items()}
        modes = modes_t = None
        if "modes" in h5:
            modes = {}
            for ell, m in MODES_L2:
                name = mode_dataset_name(ell, m)
                if name in h5["modes"]:
                    a = h5["modes"][name][()]
                    modes[(ell, m)] = a[:, 1] + 1j * a[:, 2]
                    modes_t = a[:, 0]
        losses = {k: h5[k][()] for k in ("gw_luminosity", "gw_torque", "radiated_energy",
                                         "radiated_angular_momentum") if k in h5}
        data = GWData(path, attrs, get("t"), get("h_plus"), get("h_cross"), get("f"),
                      get("f_Hz"), get("dE_df"), get("dE_df_calculated"),
                      get("dE_df_inspiral"), signal, calculated, strain, modes, modes_t,
                      losses, groups)
    try:
        data.warnings = list(json.loads(attrs.get("warnings", "[]")))
    except (TypeError, ValueError):
        data.warnings = []
    return data
