"""The GW analysis' output: ``gw.h5`` (strain, spectrum, assembled signal, losses).

Written atomically (a ``.tmp`` file renamed into place) by :func:`write_gw`; the format
is described in its docstring and in docs/gw.md.
"""

from __future__ import annotations

from pathlib import Path

from ..units import Units
from ..version import __version__
from .losses import Radiated
from .run_spectrum import GWSpectrum
from .strain import _strain_from_q2

__all__ = ["write_gw"]


def write_gw(path, result: GWSpectrum, units: Units, *, chirp_mass: float = 1.0,
             radiated_losses: Radiated | None = None, source: str = "") -> None:
    """Write ``gw.h5``: strain on the run's samples, the spectrum, the assembled signal.

    Root datasets ``t``, ``h_plus``, ``h_cross`` (distance times strain, code mass units),
    ``f``, ``dE_df`` (code units; ``f_Hz`` in Hz for the run's unit), group ``signal``
    (the assembled series) and, if given, the after-the-fact losses (``gw_luminosity``,
    ``gw_torque``, ``radiated_energy``, ``radiated_angular_momentum``).  Root attributes:
    the unit system, ``chirp_mass`` (code units), every matching/tail parameter, the two
    energies of the Parseval check.
    """
    import h5py

    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with h5py.File(tmp, "w") as h5:
        for k, v in units.as_attrs().items():
            h5.attrs[k] = v
        h5.attrs["chirp_mass"] = float(chirp_mass)
        h5.attrs["cfframe_version"] = __version__
        h5.attrs["source"] = source
        h5.attrs["convention"] = ("d h_+ = Q2_xx - Q2_yy, d h_x = 2 Q2_xy (Eqs. 54-55), "
                                  "dE/df = (8 pi^2/5) f^2 sum |Q~2_ij|^2 (Eq. 57, ERRATA)")
        for k, v in result.info.items():
            h5.attrs[k] = v
        st = result.strain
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
        g = h5.create_group("signal")
        hp, hx = _strain_from_q2(result.signal_q2)
        g.create_dataset("t", data=result.signal_t)
        g.create_dataset("h_plus", data=hp)
        g.create_dataset("h_cross", data=hx)
        if radiated_losses is not None:
            h5.create_dataset("gw_luminosity", data=radiated_losses.luminosity)
            h5.create_dataset("gw_torque", data=radiated_losses.torque)
            h5.create_dataset("radiated_energy", data=radiated_losses.energy)
            h5.create_dataset("radiated_angular_momentum", data=radiated_losses.angular_momentum)
    tmp.replace(path)
