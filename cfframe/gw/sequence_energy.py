"""The energy of a quasi-equilibrium sequence against the GW frequency, its spectrum dE/df
and the break frequency (paper Secs. V B and VI, Eqs. 90-92, Fig. 19).

A sequence of quasi-equilibrium binaries (``cfframe qe-sequence``) gives, at each
separation, the orbital Omega (f_GW = Omega / pi), the ADM mass and J.  Their E(f) is what
the inspiral attachment (:mod:`~cfframe.gw.inspiral`) and the energy spectrum of Fig. 19
use:

* :func:`energy_fit` fits ``E_b/M_ch = c0 + E_N(x) + c1 x + c2 x^2`` with x = M_ch f_GW and
  ``E_N(x) = -(pi^(2/3)/2) x^(2/3)``, the Newtonian binding energy of Eq. (90)
  (:func:`~cfframe.gw.inspiral.newtonian_relations`), held fixed: the form of Eq. (92)
  (c0 = 0 there; a free c0 absorbs a constant offset of M_ADM, e.g. its truncation error
  at a given resolution, and does not enter dE/df);
* :func:`break_frequency`: the lowest M_ch f at which the fitted spectrum
  ``dE/df = -dE_b/df`` falls to ``fraction`` of the Newtonian point-mass spectrum Eq. (91)
  (:func:`~cfframe.gw.spectrum.newtonian_energy_spectrum`).  The paper's Sec. VI: where the
  spectrum "deviates from the Newtonian power-law relation by more than 50 %", fraction =
  :data:`BREAK_FRACTION` = 0.5.  For the paper's own fit Eq. (92) it is M_ch f = 0.0054570
  (916 Hz for two 1.4 M_sun stars), below the sign change of dE/df at 0.00858;
* :func:`first_law_energy` and :func:`first_law_slope`: the same energy from the first law
  of binary sequences dM_ADM = Omega dJ (fixed baryon masses and circulation; Friedman,
  Uryu & Shibata 2002, PRD 65, 064035), which needs no isolated masses;
* :func:`sequence_energy_slope`: -dE/df by finite differences along the sequence;
* :func:`pn1_binding_energy`, :func:`pn1_energy_slope`: the 1PN point-mass reference.

Units G = c = 1, any mass unit: f_GW in 1/mass, energies in mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .inspiral import newtonian_relations
from .spectrum import newtonian_energy_spectrum

__all__ = ["BREAK_FRACTION", "EnergyFit", "energy_fit", "break_frequency",
           "first_law_energy", "first_law_slope", "sequence_energy_slope",
           "pn1_binding_energy", "pn1_energy_slope"]

#: the default fraction of the Newtonian dE/df that defines the break frequency: the
#: paper's Sec. VI ("deviates from the Newtonian power-law relation by more than 50 %")
BREAK_FRACTION = 0.5

#: Eq. (90) with M_ch = 1: E_N(x) = 2^1.2 - (pi^(2/3)/2) x^(2/3) and its x-derivative
_NEWTON = newtonian_relations(1.0)
_M_TOTAL = 2.0 ** 1.2                    # M_t / M_ch of an equal-mass binary


def _newtonian_binding(x):
    """E_N/M_ch - M_t/M_ch at x = M_ch f (Eq. 90)."""
    return _NEWTON.energy(x) - _M_TOTAL


@dataclass(frozen=True)
class EnergyFit:
    """``E_b/M_ch = c0 + E_N(x) + c1 x + c2 x^2`` (module docstring); ``rms``: the fit's
    residual in E_b/M_ch over ``n`` configurations."""

    c0: float
    c1: float
    c2: float
    rms: float
    n: int

    def binding_energy(self, x):
        """E_b/M_ch at x = M_ch f."""
        x = np.asarray(x, dtype=float)
        return self.c0 + _newtonian_binding(x) + self.c1 * x + self.c2 * x ** 2

    def energy_spectrum(self, x):
        """M_ch^-2 dE/df = -d(E_b/M_ch)/dx: the energy radiated per unit GW frequency."""
        x = np.asarray(x, dtype=float)
        return -_NEWTON.d_energy_df(x) - (self.c1 + 2.0 * self.c2 * x)

    def ratio_to_newtonian(self, x):
        """(dE/df) / (dE/df)_Newt, Eq. (91)."""
        x = np.asarray(x, dtype=float)
        return self.energy_spectrum(x) / newtonian_energy_spectrum(x)


def energy_fit(f_gw, binding_energy, chirp_mass: float, *,
               free_offset: bool = True) -> EnergyFit:
    """Fit :class:`EnergyFit` to E_b(f_GW) by least squares: >= 2 configurations (>= 3
    with ``free_offset``)."""
    mc = float(chirp_mass)
    x = np.asarray(f_gw, dtype=float) * mc
    e = np.asarray(binding_energy, dtype=float) / mc
    ok = np.isfinite(x) & np.isfinite(e) & (x > 0)
    x, e = x[ok], e[ok]
    need = 3 if free_offset else 2
    if x.size < need:
        raise ValueError(f"energy_fit: need >= {need} configurations, have {x.size}")
    xm = x.max()
    cols = [x / xm, (x / xm) ** 2] + ([np.ones_like(x)] if free_offset else [])
    b = e - _newtonian_binding(x)
    c, *_ = np.linalg.lstsq(np.stack(cols, axis=1), b, rcond=None)
    fit = EnergyFit(float(c[2]) if free_offset else 0.0, float(c[0] / xm),
                    float(c[1] / xm ** 2), 0.0, int(x.size))
    rms = float(np.sqrt(np.mean((fit.binding_energy(x) - e) ** 2)))
    return EnergyFit(fit.c0, fit.c1, fit.c2, rms, fit.n)


def break_frequency(fit: EnergyFit, fraction: float = BREAK_FRACTION,
                    x_max: float = 0.05) -> float:
    """M_ch f_break: the lowest M_ch f_GW at which ``fit``'s dE/df falls to ``fraction`` of
    Eq. (91) (module docstring); NaN if it does not fall that far below ``x_max``."""
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"break_frequency: fraction = {fraction!r} must be in (0, 1)")
    xs = np.geomspace(1e-6, x_max, 4000)
    g = fit.ratio_to_newtonian(xs) - fraction
    below = np.nonzero(g <= 0.0)[0]
    if below.size == 0:
        return float("nan")
    i = int(below[0])
    if i == 0:
        return float(xs[0])
    return float(brentq(lambda x: float(fit.ratio_to_newtonian(x)) - fraction, xs[i - 1],
                        xs[i], xtol=1e-15, rtol=1e-13))


def first_law_energy(f_gw, omega, angular_momentum) -> np.ndarray:
    """E(f) - E(f_first) from dM_ADM = Omega dJ, integrated by the trapezoid rule along the
    sequence in the given order (``f_gw`` sets nothing but the shape)."""
    om = np.asarray(omega, dtype=float)
    jz = np.asarray(angular_momentum, dtype=float)
    if om.size == 0:
        return om
    de = 0.5 * (om[1:] + om[:-1]) * np.diff(jz)
    return np.concatenate([[0.0], np.cumsum(de)])


def sequence_energy_slope(f_gw, binding_energy) -> np.ndarray:
    """-dE_b/df_GW at the configurations by finite differences along the sequence
    (second order on the non-uniform frequencies, one-sided at the ends); NaN for fewer
    than 2 configurations."""
    f = np.asarray(f_gw, dtype=float)
    e = np.asarray(binding_energy, dtype=float)
    if f.size < 2:
        return np.full(f.shape, np.nan)
    order = np.argsort(f)
    out = np.empty_like(f)
    fs, es = f[order], e[order]
    out[order] = -np.gradient(es, fs, edge_order=2 if f.size > 2 else 1)
    return out


def first_law_slope(f_gw, omega, angular_momentum) -> np.ndarray:
    """-dE/df_GW = -Omega dJ/df_GW at the configurations (finite differences of J as in
    :func:`sequence_energy_slope`)."""
    om = np.asarray(omega, dtype=float)
    return om * sequence_energy_slope(f_gw, angular_momentum)


def pn1_binding_energy(f_gw, m1: float, m2: float) -> np.ndarray:
    """1PN binding energy of point masses at f_GW (orbital omega = pi f):
    ``-(mu/2) v^2 [1 - (9 + eta) v^2 / 12]``, v^2 = (M omega)^(2/3)."""
    m = m1 + m2
    mu, eta = m1 * m2 / m, m1 * m2 / m ** 2
    v2 = (m * math.pi * np.asarray(f_gw, dtype=float)) ** (2 / 3)
    return -0.5 * mu * v2 * (1.0 - (9.0 + eta) / 12.0 * v2)


def pn1_energy_slope(f_gw, m1: float, m2: float) -> np.ndarray:
    """-dE/df_GW of :func:`pn1_binding_energy` (energy radiated per unit frequency)."""
    m = m1 + m2
    mu, eta = m1 * m2 / m, m1 * m2 / m ** 2
    f = np.asarray(f_gw, dtype=float)
    v2 = (m * math.pi * f) ** (2 / 3)
    dv2 = (2.0 / 3.0) * v2 / f
    return 0.5 * mu * dv2 * (1.0 - 2.0 * (9.0 + eta) / 12.0 * v2)
