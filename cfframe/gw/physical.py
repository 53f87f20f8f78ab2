"""The strain in physical units: one mass convention for seconds, Hz, distance and masses.

The code works in G = c = 1 with a mass unit of ``UnitMass_in_Msun`` solar masses (the
run's, :class:`cfframe.units.Units`).  ``cfframe gw`` takes every physical number from one
:class:`~cfframe.units.Units`: the run's own, or the one that makes each of two equal stars
``ns_mass_msun`` (``--ns-mass``: M_ch = 2^(-1/5) m in code units ``chirp_mass``).  From it:

* times in seconds: t [code] x UnitTime_in_s;  frequencies in Hz: f [code] / UnitTime_in_s;
* the dimensionless strain at a distance D: h = (d h) [code length] x UnitLength_in_km /
  D, i.e. h = (r h / M_u) (G M_u / c^2) / D (r h in units of the code mass M_u);
* the total mass M_t = M_ch eta^(-3/5) with eta = q / (1 + q)^2 (q the mass ratio).

1 Mpc = 3.0856775814913673e22 m (IAU 2015: 1 pc = 648000/pi au, 1 au = 149597870700 m).
"""

from __future__ import annotations

import math

from ..units import Units

__all__ = ["MPC_M", "MPC_KM", "gw_units", "strain_per_code_length", "total_mass_for"]

#: one megaparsec in metres (IAU 2015 definitions of the au and the parsec)
MPC_M = 648000.0 / math.pi * 149597870700.0 * 1e6
MPC_KM = MPC_M / 1e3


def gw_units(run_units: Units, chirp_mass: float, ns_mass_msun: float | None = None):
    """The unit system of the GW output and a sentence saying where it came from.

    ``ns_mass_msun`` None: the run's own units.  Else the mass unit for which two equal
    stars of ``ns_mass_msun`` each have the chirp mass ``chirp_mass`` (code units):
    M_u = 2^(-1/5) ns_mass_msun / chirp_mass.
    """
    if ns_mass_msun is None:
        return run_units, (f"the run's unit: M_u = {run_units.mass_msun:.6g} M_sun "
                           f"(UnitMass_in_Msun)")
    m = float(ns_mass_msun)
    if not (m > 0 and math.isfinite(m)):
        raise ValueError(f"star mass must be a positive number of solar masses, got {m!r}")
    mu = m * 2.0 ** -0.2 / float(chirp_mass)
    return Units(mu), (f"two equal stars of {m:g} M_sun: M_ch = {m * 2.0 ** -0.2:.6g} M_sun "
                       f"= {float(chirp_mass):g} code units, M_u = {mu:.6g} M_sun")


def strain_per_code_length(units: Units, distance_mpc: float) -> float:
    """The dimensionless strain at ``distance_mpc`` of one code length of d h."""
    d = float(distance_mpc)
    if not (d > 0 and math.isfinite(d)):
        raise ValueError(f"distance must be a positive number of Mpc, got {distance_mpc!r}")
    return units.length_km / (d * MPC_KM)


def total_mass_for(chirp_mass: float, mass_ratio: float = 1.0) -> float:
    """M_t = M_ch eta^(-3/5), eta = q/(1+q)^2 (2^(6/5) M_ch for equal masses)."""
    q = float(mass_ratio)
    if not (q > 0 and math.isfinite(q)):
        raise ValueError(f"mass ratio must be a positive number, got {mass_ratio!r}")
    eta = q / (1.0 + q) ** 2
    return float(chirp_mass) * eta ** -0.6
