"""Gravitational waves from a run: strain, energy spectrum, inspiral and ringdown ends.

Everything here works on the time series a run records (``timeseries.h5``: ``t`` and
``quadrupole_dot``, see :mod:`cfframe.quadrupole`), in code units G = c = 1.

* Strain (Eqs. 54-55) for an observer on the z axis at distance d:
  ``d h_+ = Q^[2]_xx - Q^[2]_yy``, ``d h_x = 2 Q^[2]_xy``, with Q^[2] obtained, as in the
  paper, by differentiating the recorded dQ/dt numerically.  The stencil is the
  ``points``-point Lagrange (Fornberg) first-derivative stencil on the actual, non-uniform
  sample times: centred in the interior, shifted at the ends; order ``points - 1`` for any
  sample spacing (3 points: 2nd order, 5 points: 4th order), see :func:`time_derivative`.
* Energy spectrum (Eqs. 56-57, prefactors corrected in ERRATA.md):
  ``dE/df = (8 pi^2 / 5) f^2 sum_ij |Q~^[2]_ij(f)|^2`` for f > 0, with
  ``Q~(f) = int exp(2 pi i f t) Q^[2](t) dt``; Parseval makes ``int_0^inf dE/df df`` equal to
  ``int L dt`` with ``L = (1/5) Q^[3]_ij Q^[3]_ij`` (Eq. 96 corrected).  The transform is a
  zero-padded FFT of the signal resampled on a uniform grid (cubic spline).
* Ends of the signal (Sec. V B): a quasi-equilibrium inspiral precursor integrated
  backward in time from a matching time ``t_match`` (Eqs. 90-96: E(f), f(r), amplitude
  Eqs. 94-95 with (1 - kappa) matched to the calculated amplitude, energy loss Eq. 96), and
  an exponentially damped continuation of the last oscillation (ringdown).  The paper
  matches at t/M_ch = 250, which avoids the "energy pile-up" that matching at t = 0 causes.
* Radiated energy and angular momentum after the fact: Eqs. (96)-(97) (ERRATA) with Q^[2],
  Q^[3] from the recorded dQ/dt by the same stencils.

Relations of the inspiral (ERRATA: before Eq. 90 the binding energy is ``-M_t^2/(8 r)``):
``E_N(f) = 2^1.2 M_ch - (pi^(2/3)/2) M_ch^(5/3) f^(2/3)`` (Eq. 90, equal masses), the fit
Eq. (92) ``E = E_N - 0.4905 M_ch^2 f + 231 M_ch^3 f^2`` and the fit Eq. (93) of f(r).  Any
other :class:`InspiralRelations` is accepted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .quadrupole import quadrupole_luminosity, quadrupole_torque
from .units import MSUN_S, Units

__all__ = [
    "AttachmentError",
    "derivative_weights",
    "time_derivative",
    "Strain",
    "strain",
    "energy_spectrum",
    "spectrum_from_pairs",
    "newtonian_energy_spectrum",
    "InspiralRelations",
    "newtonian_relations",
    "paper_relations",
    "inspiral_amplitude",
    "inspiral_luminosity",
    "Precursor",
    "inspiral_precursor",
    "MatchPoint",
    "match_point",
    "ringdown_tail",
    "planck_taper",
    "Radiated",
    "radiated",
    "GWSpectrum",
    "gw_spectrum",
    "TimeSeries",
    "read_timeseries",
    "write_gw",
    "MIN_SPECTRUM_SAMPLES",
    "NS_MASS_MSUN",
    "chirp_mass_msun_for_equal_stars",
    "hz_per_inverse_chirp_mass",
    "point_mass_inspiral",
    "quasi_equilibrium_signal",
]

class AttachmentError(ValueError):
    """The inspiral precursor cannot be attached (no rotating signal at the matching time,
    or the E(f) relation does not hold there)."""


#: The paper's standard model: each star has ADM mass 1.4 M_sun (Fig. 19's Hz axis).
NS_MASS_MSUN = 1.4


def chirp_mass_msun_for_equal_stars(mass_msun: float = NS_MASS_MSUN) -> float:
    """M_ch = 2^(-1/5) m for two stars of mass m (1.2188 M_sun for 1.4 M_sun stars)."""
    return mass_msun * 2.0 ** -0.2


# ----------------------------------------------------------------------------------------
# Finite differences on non-uniform samples
# ----------------------------------------------------------------------------------------
def derivative_weights(nodes: np.ndarray, at: np.ndarray, order: int = 1) -> np.ndarray:
    """Finite-difference weights of the ``order``-th derivative (Fornberg's recursion).

    Parameters
    ----------
    nodes : (m, p) the p stencil abscissae of each of m stencils (any spacing, distinct)
    at : (m,) where each derivative is wanted
    order : derivative order, < p

    Returns
    -------
    (m, p) weights w such that ``f^(order)(at) ~ sum_j w[:, j] f(nodes[:, j])``; exact for
    polynomials of degree < p.
    """
    x = np.asarray(nodes, dtype=float)
    z = np.asarray(at, dtype=float)
    m, p = x.shape
    if not 0 <= order < p:
        raise ValueError(f"derivative_weights: order {order} needs more than {p} nodes")
    c = np.zeros((m, p, order + 1))
    c[:, 0, 0] = 1.0
    c1 = np.ones(m)
    c4 = x[:, 0] - z
    for i in range(1, p):
        mn = min(i, order)
        c2 = np.ones(m)
        c5 = c4
        c4 = x[:, i] - z
        for j in range(i):
            c3 = x[:, i] - x[:, j]
            c2 = c2 * c3
            if j == i - 1:
                for k in range(mn, 0, -1):
                    c[:, i, k] = c1 * (k * c[:, i - 1, k - 1] - c5 * c[:, i - 1, k]) / c2
                c[:, i, 0] = -c1 * c5 * c[:, i - 1, 0] / c2
            for k in range(mn, 0, -1):
                c[:, j, k] = (c4 * c[:, j, k] - k * c[:, j, k - 1]) / c3
            c[:, j, 0] = c4 * c[:, j, 0] / c3
        c1 = c2
    return c[:, :, order]


def _check_times(t) -> np.ndarray:
    t = np.asarray(t, dtype=float).reshape(-1)
    if not np.all(np.isfinite(t)):
        raise ValueError("time samples t contain non-finite values")
    bad = np.nonzero(np.diff(t) <= 0.0)[0]
    if bad.size:
        raise ValueError(f"time samples t are not strictly increasing at index {bad[0] + 1} "
                         f"(t = {t[bad[0]]!r}, {t[bad[0] + 1]!r})")
    return t


def time_derivative(t, y, points: int = 5) -> np.ndarray:
    """dy/dt at the samples ``t`` (non-uniform) with ``points``-point Lagrange stencils.

    The stencil of sample i is the ``points`` samples centred on i (shifted inward at the
    two ends, keeping its width), and the weights are exact for polynomials of degree
    ``points - 1`` on the actual times, so the error is O(dt^(points-1)) for any spacing.

    Parameters
    ----------
    t : (n,) strictly increasing times
    y : (n, ...) samples
    points : odd stencil width, 3 or more (5 is the default: 4th order)
    """
    t = _check_times(t)
    y = np.asarray(y, dtype=float)
    n = t.shape[0]
    if y.shape[0] != n:
        raise ValueError(f"time_derivative: y has {y.shape[0]} samples, t has {n}")
    if points < 2:
        raise ValueError(f"time_derivative: points must be >= 2, got {points}")
    if n < points:
        raise ValueError(f"time_derivative: {n} samples, a {points}-point stencil needs {points}")
    start = np.clip(np.arange(n) - points // 2, 0, n - points)
    idx = start[:, None] + np.arange(points)[None, :]
    w = derivative_weights(t[idx], t, order=1)
    return np.einsum("ij,ij...->i...", w, y[idx])


# ----------------------------------------------------------------------------------------
# Strain
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Strain:
    """Strain times distance for an observer on the z axis (Eqs. 54-55).

    t : (n,) sample times;  quadrupole_ddot : (n, 3, 3) Q^[2]
    h_plus : (n,) d h_+ = Q^[2]_xx - Q^[2]_yy;  h_cross : (n,) d h_x = 2 Q^[2]_xy
    (code units of mass; divide by the distance for the dimensionless strain)
    """

    t: np.ndarray
    quadrupole_ddot: np.ndarray
    h_plus: np.ndarray
    h_cross: np.ndarray


def _strain_from_q2(q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return q2[..., 0, 0] - q2[..., 1, 1], 2.0 * q2[..., 0, 1]


def strain(t, quadrupole_dot, points: int = 5) -> Strain:
    """d h_+, d h_x (Eqs. 54-55) from the recorded dQ/dt, differentiated numerically."""
    qd = np.asarray(quadrupole_dot, dtype=float)
    if qd.ndim != 3 or qd.shape[1:] != (3, 3):
        raise ValueError(f"quadrupole_dot: expected shape (n, 3, 3), got {qd.shape}")
    q2 = time_derivative(t, qd, points)
    hp, hx = _strain_from_q2(q2)
    return Strain(np.asarray(t, dtype=float), q2, hp, hx)


# ----------------------------------------------------------------------------------------
# Energy spectrum (Eqs. 56-57, ERRATA)
# ----------------------------------------------------------------------------------------
def energy_spectrum(dt: float, q2_uniform, pad_factor: int = 2) -> tuple[np.ndarray, np.ndarray,
                                                                        np.ndarray]:
    """One-sided GW energy spectrum of Q^[2] sampled on a uniform grid of step ``dt``.

    ``Q~_ij(f) = dt sum_n Q^[2]_ij(t_n) exp(2 pi i f t_n)`` (Eq. 56 by the rectangle rule,
    exact for a band-limited signal that starts and ends at zero), on the FFT frequencies
    of the zero-padded series (length the power of two >= ``pad_factor`` n), and
    ``dE/df = (8 pi^2/5) f^2 sum_ij |Q~_ij|^2`` (Eq. 57 corrected).

    Returns
    -------
    f (k,), dE/df (k,), Q~ (k, 3, 3) (its phase is relative to the first sample)
    """
    q2 = np.asarray(q2_uniform, dtype=float)
    if q2.ndim != 3 or q2.shape[1:] != (3, 3):
        raise ValueError(f"energy_spectrum: expected (n, 3, 3), got {q2.shape}")
    n = q2.shape[0]
    nfft = 1 << int(np.ceil(np.log2(max(2, pad_factor * n))))
    # exp(+2 pi i f t) is the complex conjugate of numpy's convention: same modulus
    qt = np.conj(np.fft.rfft(q2, n=nfft, axis=0)) * dt
    f = np.fft.rfftfreq(nfft, d=dt)
    de_df = (8.0 * np.pi ** 2 / 5.0) * f ** 2 * np.sum(np.abs(qt) ** 2, axis=(1, 2))
    return f, de_df, qt


def spectrum_from_pairs(f, qt) -> np.ndarray:
    """Eq. (57) in the paper's component form with the corrected prefactors (ERRATA):

    ``pi f^2 [ (8 pi/15) sum_pairs |Q~_ii - Q~_jj|^2 + (16 pi/5) sum_{i<j} |Q~_ij|^2 ]``,
    equal to :func:`energy_spectrum`'s ``(8 pi^2/5) f^2 sum_ij |Q~_ij|^2`` for a trace-free
    tensor (used in the tests).
    """
    qt = np.asarray(qt)
    pairs = (np.abs(qt[:, 0, 0] - qt[:, 1, 1]) ** 2 + np.abs(qt[:, 0, 0] - qt[:, 2, 2]) ** 2
             + np.abs(qt[:, 1, 1] - qt[:, 2, 2]) ** 2)
    off = np.abs(qt[:, 0, 1]) ** 2 + np.abs(qt[:, 0, 2]) ** 2 + np.abs(qt[:, 1, 2]) ** 2
    return np.pi * np.asarray(f) ** 2 * (8.0 * np.pi / 15.0 * pairs + 16.0 * np.pi / 5.0 * off)


def newtonian_energy_spectrum(f, chirp_mass: float = 1.0) -> np.ndarray:
    """Eq. (91): dE/df = (pi^(2/3)/3) M_ch^(5/3) f^(-1/3) (point masses, energy radiated)."""
    return np.pi ** (2.0 / 3.0) / 3.0 * chirp_mass ** (5.0 / 3.0) * np.asarray(f, float) ** (-1 / 3)


# ----------------------------------------------------------------------------------------
# Quasi-equilibrium inspiral relations (Eqs. 90-93)
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class InspiralRelations:
    """E(f_GW) and r(f_GW) along a sequence of circular orbits, and the reduced mass.

    energy : f -> E, the system's mass-energy (its f-derivative is what matters)
    separation : f -> r, the orbital separation (enters the amplitude, Eqs. 94-95)
    reduced_mass : mu (amplitude ``2 pi^2 mu r^2 f^2``; 2^-0.8 M_ch for equal masses)
    d_energy_df : optional exact dE/df; a central difference of ``energy`` otherwise
    """

    name: str
    energy: Callable[[np.ndarray], np.ndarray]
    separation: Callable[[np.ndarray], np.ndarray]
    reduced_mass: float
    d_energy_df: Callable[[np.ndarray], np.ndarray] | None = None

    def slope(self, f) -> np.ndarray:
        """dE/df (negative along an inspiral: the orbit loses energy as f rises)."""
        f = np.asarray(f, dtype=float)
        if self.d_energy_df is not None:
            return np.asarray(self.d_energy_df(f), dtype=float)
        h = 1e-5 * f
        return (np.asarray(self.energy(f + h)) - np.asarray(self.energy(f - h))) / (2.0 * h)


def _equal_mass(chirp_mass: float) -> tuple[float, float]:
    """(M_t, mu) of an equal-mass binary of chirp mass M_ch: 2^1.2 M_ch and 2^-0.8 M_ch."""
    return 2.0 ** 1.2 * chirp_mass, 2.0 ** -0.8 * chirp_mass


def newtonian_relations(chirp_mass: float = 1.0) -> InspiralRelations:
    """Point masses, equal: E = M_t - M_t^2/(8 r) (ERRATA), f_GW = (1/pi) sqrt(M_t/r^3).

    In terms of f this is Eq. (90): ``E = 2^1.2 M_ch - (pi^(2/3)/2) M_ch^(5/3) f^(2/3)``.
    """
    mc = float(chirp_mass)
    mt, mu = _equal_mass(mc)

    def energy(f):
        return mt - 0.5 * np.pi ** (2 / 3) * mc ** (5 / 3) * np.asarray(f, float) ** (2 / 3)

    def d_energy_df(f):
        return -np.pi ** (2 / 3) / 3.0 * mc ** (5 / 3) * np.asarray(f, float) ** (-1 / 3)

    def separation(f):
        return (mt / (np.pi * np.asarray(f, float)) ** 2) ** (1.0 / 3.0)

    return InspiralRelations("newtonian", energy, separation, mu, d_energy_df)


#: Coefficients of the paper's fits: Eq. (92) (c1, c2) and Eq. (93) (d1, d2).
PAPER_FIT = {"e1": -0.4905, "e2": 231.0, "r1": -1.592, "r2": 6.325}


def paper_relations(chirp_mass: float = 1.0) -> InspiralRelations:
    """The paper's quasi-equilibrium fits, Eqs. (92) and (93), for an equal-mass binary.

    ``E/M_ch = E_N/M_ch - 0.4905 (M_ch f) + 231 (M_ch f)^2`` and
    ``M_ch f = (2^0.6/pi) x^-1.5 - 1.592 x^-2.5 + 6.325 x^-3.5`` with x = r/M_ch (inverted
    by Newton's method; the right side decreases monotonically in x for all x > 0).
    dE/df changes sign at M_ch f ~ 0.00858 (the end of the sequence's validity).
    """
    mc = float(chirp_mass)
    base = newtonian_relations(mc)
    e1, e2, r1, r2 = PAPER_FIT["e1"], PAPER_FIT["e2"], PAPER_FIT["r1"], PAPER_FIT["r2"]
    c0 = 2.0 ** 0.6 / np.pi

    def energy(f):
        x = mc * np.asarray(f, float)
        return base.energy(f) + mc * (e1 * x + e2 * x ** 2)

    def d_energy_df(f):
        x = mc * np.asarray(f, float)
        return base.d_energy_df(f) + mc ** 2 * (e1 + 2.0 * e2 * x)

    def separation(f):
        y = mc * np.asarray(f, float)
        x = (c0 / y) ** (2.0 / 3.0)                      # Kepler first guess
        for _ in range(60):
            g = c0 * x ** -1.5 + r1 * x ** -2.5 + r2 * x ** -3.5 - y
            dg = -1.5 * c0 * x ** -2.5 - 2.5 * r1 * x ** -3.5 - 3.5 * r2 * x ** -4.5
            step = g / dg
            x = np.where(x - step > 0.0, x - step, 0.5 * x)
            if np.all(np.abs(step) <= 1e-14 * x):
                break
        else:
            raise ArithmeticError("paper_relations.separation: Eq. (93) inversion did not "
                                  "converge")
        return x * mc

    return InspiralRelations("paper", energy, separation, base.reduced_mass, d_energy_df)


def inspiral_amplitude(relations: InspiralRelations, f, kappa: float = 0.0) -> np.ndarray:
    """Amplitude of Q^[2]_xx = -Q^[2]_yy and Q^[2]_xy (Eqs. 94-95).

    ``(1 - kappa) 2 pi^2 mu r^2 f^2``, which is the paper's ``(1 - kappa) 2^0.2 pi^2 M_ch r^2
    f^2`` for equal masses.
    """
    f = np.asarray(f, dtype=float)
    r = np.asarray(relations.separation(f), dtype=float)
    return (1.0 - kappa) * 2.0 * np.pi ** 2 * relations.reduced_mass * r ** 2 * f ** 2


def inspiral_luminosity(relations: InspiralRelations, f, kappa: float = 0.0) -> np.ndarray:
    """Eq. (96) (corrected) for the waveform of Eqs. (94)-(95): ``(8 pi^2/5) f^2 A^2``.

    Q^[3] of that waveform is 2 pi f times Q^[2] turned by a quarter cycle, so
    (1/5) Q^[3]_ij Q^[3]_ij = (1/5) (2 pi f)^2 (2 A^2 cos^2 + 2 A^2 sin^2).
    """
    a = inspiral_amplitude(relations, f, kappa)
    return 8.0 * np.pi ** 2 / 5.0 * np.asarray(f, float) ** 2 * a ** 2


@dataclass
class Precursor:
    """The inspiral attached before ``t_match``, evaluated at any earlier time.

    t_start : time at which the frequency has fallen to ``f_start``
    f_match, phase_match, kappa, sense : the matching data (sense +1 counter-clockwise)
    solution : the backward ODE solution, ``(f, theta)(t)`` for t in [t_start, t_match]
    """

    relations: InspiralRelations
    t_match: float
    t_start: float
    f_match: float
    f_start: float
    phase_match: float
    kappa: float
    sense: float
    solution: Any = field(repr=False)

    def frequency_phase(self, t) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        if np.any(t < self.t_start - 1e-9 * abs(self.t_start)) or np.any(t > self.t_match):
            raise ValueError("Precursor evaluated outside [t_start, t_match]")
        y = self.solution(t)
        return y[0], y[1]

    def q2_at(self, t) -> np.ndarray:
        """Q^[2] (m, 3, 3) of Eqs. (94)-(95) at times ``t`` (m,)."""
        f, theta = self.frequency_phase(t)
        amp = inspiral_amplitude(self.relations, f, self.kappa)
        q2 = np.zeros(np.shape(f) + (3, 3))
        q2[..., 0, 0] = amp * np.cos(theta)
        q2[..., 1, 1] = -amp * np.cos(theta)
        q2[..., 0, 1] = q2[..., 1, 0] = amp * np.sin(theta)
        return q2


def inspiral_precursor(relations: InspiralRelations, *, t_match: float, f_match: float,
                       phase_match: float, amplitude_match: float | None = None,
                       f_start: float, sense: float = 1.0, rtol: float = 1e-11) -> Precursor:
    """Integrate the quasi-equilibrium inspiral backward in time from ``t_match``.

    Along the sequence ``dE/dt = -L(f)`` (Eq. 96 for the waveform of Eqs. 94-95) and
    ``E = E(f)`` (Eq. 92, or any relation), so ``df/dt = -L(f) / (dE/df)`` and the GW phase
    obeys ``d theta/dt = 2 pi f`` (times ``sense``); both are integrated backward from
    (f_match, phase_match) until f = f_start (DOP853, dense output).  The amplitude factor
    (1 - kappa) makes the amplitude equal ``amplitude_match`` at f_match (kappa = 0 if
    None); it scales L and therefore the sweep rate, leaving dE/df unchanged (Sec. V B).

    Raises :class:`AttachmentError` if dE/df >= 0 anywhere in [f_start, f_match] (the
    relation is outside its range: match earlier).
    """
    from scipy.integrate import solve_ivp

    if not (0.0 < f_start < f_match):
        raise AttachmentError(f"inspiral_precursor: need 0 < f_start < f_match, got "
                         f"f_start = {f_start!r}, f_match = {f_match!r}")
    grid = np.geomspace(f_start, f_match, 257)
    slope = relations.slope(grid)
    if not np.all(slope < 0.0):
        bad = grid[np.argmax(slope >= 0.0)]
        raise AttachmentError(f"inspiral_precursor: the {relations.name} E(f) relation has "
                         f"dE/df >= 0 at f = {bad:.6g} within [f_start, f_match]; "
                         "match at an earlier time (lower frequency)")
    if amplitude_match is None:
        kappa = 0.0
    else:
        model = float(inspiral_amplitude(relations, f_match))
        if not (amplitude_match > 0.0 and model > 0.0):
            raise AttachmentError(f"inspiral_precursor: amplitude at the match must be > 0, got "
                             f"{amplitude_match!r}")
        kappa = 1.0 - amplitude_match / model
    sense = 1.0 if sense >= 0 else -1.0

    def rhs(t, y):
        f = y[0]
        return [-float(inspiral_luminosity(relations, f, kappa)) / float(relations.slope(f)),
                sense * 2.0 * np.pi * f]

    def reached_start(t, y):
        return y[0] - f_start

    reached_start.terminal = True
    # a generous bound on the duration: 100 times the Newtonian time to coalescence from
    # f_start, (5/256) M_ch^(-5/3) (pi f)^(-8/3), with M_ch = 2^0.8 mu (equal masses)
    mch = 2.0 ** 0.8 * relations.reduced_mass
    span = 100.0 * ((5.0 / 256.0) * mch ** (-5.0 / 3.0) * (np.pi * f_start) ** (-8.0 / 3.0)
                    + 1.0 / f_start)
    sol = solve_ivp(rhs, (t_match, t_match - span), [f_match, phase_match], method="DOP853",
                    rtol=rtol, atol=[1e-14 * f_match, 1e-10], events=reached_start,
                    dense_output=True)
    if sol.status != 1 or not sol.t_events[0].size:
        raise AttachmentError(f"inspiral_precursor: the backward integration did not reach "
                              f"f_start = {f_start!r} ({sol.message})")
    t_start = float(sol.t_events[0][0])
    return Precursor(relations, float(t_match), t_start, float(f_match), float(f_start),
                     float(phase_match), float(kappa), sense, sol.sol)


# ----------------------------------------------------------------------------------------
# Matching to the calculated signal, ringdown tail, start taper
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MatchPoint:
    """The calculated signal's GW frequency, phase and amplitude at one time.

    ``h_plus + i h_cross = 2 A exp(i theta)``; ``frequency = |d theta/dt| / (2 pi)``;
    ``sense`` = sign of d theta/dt; ``amplitude`` = A (that of Q^[2]_xx, Eqs. 94-95).
    """

    t: float
    frequency: float
    phase: float
    amplitude: float
    sense: float
    phase_rate: float


def match_point(t, h_plus, h_cross, t_match: float, window_cycles: float = 1.0) -> MatchPoint:
    """Frequency, phase and amplitude of the calculated strain at ``t_match``.

    Local least-squares fits over ``window_cycles`` GW cycles centred on ``t_match``
    (one-sided at the ends of the series): a cubic to the unwrapped phase of
    ``h_+ + i h_x`` (value and slope at t_match) and a quadratic to its modulus.  The
    window is found from a first frequency estimate and holds at least 8 samples.
    """
    t = _check_times(t)
    hp = np.asarray(h_plus, dtype=float)
    hx = np.asarray(h_cross, dtype=float)
    if not (t[0] <= t_match <= t[-1]):
        raise ValueError(f"match time {t_match!r} outside the series [{t[0]!r}, {t[-1]!r}]")
    theta = np.unwrap(np.arctan2(hx, hp))
    amp = 0.5 * np.hypot(hp, hx)

    def fit_window(half):
        sel = np.nonzero(np.abs(t - t_match) <= half)[0]
        if sel.size < 8:
            order = np.argsort(np.abs(t - t_match), kind="stable")[:8]
            sel = np.sort(order)
        return sel

    # first estimate from the 8 nearest samples
    sel = fit_window(0.0)
    rate0 = np.polyfit(t[sel] - t_match, theta[sel], 1)[0]
    if not (np.isfinite(rate0) and rate0 != 0.0):
        raise AttachmentError(f"no rotating quadrupole signal at t = {t_match!r} (phase rate "
                              f"{rate0!r})")
    half = 0.5 * window_cycles * 2.0 * np.pi / abs(rate0)
    sel = fit_window(half)
    s = t[sel] - t_match
    deg = min(3, sel.size - 1)
    cph = np.polyfit(s, theta[sel], deg)
    phase = float(np.polyval(cph, 0.0))
    rate = float(np.polyval(np.polyder(cph), 0.0))
    camp = np.polyfit(s, amp[sel], min(2, sel.size - 1))
    amplitude = float(np.polyval(camp, 0.0))
    if not (np.isfinite(rate) and rate != 0.0 and amplitude > 0.0):
        raise AttachmentError(f"no rotating quadrupole signal at t = {t_match!r} (phase rate "
                              f"{rate!r}, amplitude {amplitude!r})")
    return MatchPoint(float(t_match), abs(rate) / (2.0 * np.pi), phase, amplitude,
                      1.0 if rate > 0 else -1.0, rate)


def ringdown_tail(s, q2_end, q3_end, frequency: float | None, damping_time: float) -> np.ndarray:
    """Exponentially damped continuation of Q^[2] after the last sample.

    For each component, with s = t - t_end, omega_e = 2 pi f_e and tau the damping time::

        Q2(s) = exp(-s/tau) [Q2_e cos(omega_e s) + (Q3_e + Q2_e/tau)/omega_e sin(omega_e s)]

    which matches the value Q2_e and the slope Q3_e at s = 0 (so Q^[3] has no jump).
    With no frequency (None or 0) the continuation is ``exp(-s/tau) (Q2_e + s (Q3_e +
    Q2_e/tau))``, also matching value and slope.
    """
    s = np.asarray(s, dtype=float)[:, None, None]
    q2e = np.asarray(q2_end, dtype=float)[None]
    q3e = np.asarray(q3_end, dtype=float)[None]
    tau = float(damping_time)
    if not tau > 0.0:
        raise ValueError(f"ringdown damping time must be > 0, got {damping_time!r}")
    decay = np.exp(-s / tau)
    if frequency:
        w = 2.0 * np.pi * float(frequency)
        return decay * (q2e * np.cos(w * s) + (q3e + q2e / tau) / w * np.sin(w * s))
    return decay * (q2e + s * (q3e + q2e / tau))


def planck_taper(s, width: float) -> np.ndarray:
    """Smooth (C-infinity) rise from 0 at s <= 0 to 1 at s >= width (Planck taper)."""
    s = np.asarray(s, dtype=float)
    out = np.ones_like(s)
    if not width > 0.0:
        return out
    out[s <= 0.0] = 0.0
    mid = (s > 0.0) & (s < width)
    x = s[mid] / width
    with np.errstate(over="ignore"):
        out[mid] = 1.0 / (1.0 + np.exp(1.0 / x - 1.0 / (1.0 - x)))
    return out


# ----------------------------------------------------------------------------------------
# Radiated energy and angular momentum after the fact (Eqs. 96-97)
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Radiated:
    """Quadrupole-formula losses on the run's samples (Eqs. 96-97, ERRATA).

    luminosity (n,) L;  torque (n, 3) dJ/dt (negative z for a counter-clockwise binary);
    energy (n,) int_t0^t L;  angular_momentum (n, 3) -int_t0^t dJ/dt (the J carried away).
    """

    t: np.ndarray
    luminosity: np.ndarray
    torque: np.ndarray
    energy: np.ndarray
    angular_momentum: np.ndarray


def _cumtrapz(t, y):
    out = np.zeros_like(y)
    dt = np.diff(t).reshape((-1,) + (1,) * (y.ndim - 1))
    out[1:] = np.cumsum(0.5 * dt * (y[1:] + y[:-1]), axis=0)
    return out


def radiated(t, quadrupole_dot, points: int = 5) -> Radiated:
    """L and dJ/dt from Q^[2] = d(dQ/dt)/dt and Q^[3] = dQ^[2]/dt (same stencils)."""
    q2 = time_derivative(t, quadrupole_dot, points)
    q3 = time_derivative(t, q2, points)
    lum = quadrupole_luminosity(q3)
    tor = quadrupole_torque(q2, q3)
    t = np.asarray(t, dtype=float)
    return Radiated(t, lum, tor, _cumtrapz(t, lum), -_cumtrapz(t, tor))


# ----------------------------------------------------------------------------------------
# The whole spectrum of a run: precursor + calculated signal + ringdown
# ----------------------------------------------------------------------------------------
#: Fewest samples of dQ/dt for which a spectrum is attempted.
MIN_SPECTRUM_SAMPLES = 16


@dataclass
class GWSpectrum:
    """Everything :func:`gw_spectrum` computed (written to ``gw.h5`` by :func:`write_gw`).

    strain : the calculated signal on the run's samples
    f, de_df : the spectrum of the assembled signal (Eq. 57 corrected)
    de_df_calculated, de_df_inspiral : the spectra of its two parts alone (Fig. 19 dotted)
    signal_t, signal_q2 : the assembled uniform series (precursor, run, ringdown; tapered)
    energy_parseval : int_0^fmax dE/df df;  energy_luminosity : int L dt of the same signal
    info : matching and tail parameters (t_match, f_match, kappa, f_ringdown, ...)
    """

    strain: Strain
    f: np.ndarray
    de_df: np.ndarray
    de_df_calculated: np.ndarray
    de_df_inspiral: np.ndarray | None
    signal_t: np.ndarray
    signal_q2: np.ndarray
    energy_parseval: float
    energy_luminosity: float
    precursor: Precursor | None
    info: dict[str, Any]


def gw_spectrum(t, quadrupole_dot, *, relations: InspiralRelations | None = None,
                match_time: float | None = None, f_start: float | None = None,
                ringdown_cycles: float = 3.0, ringdown_time: float | None = None,
                taper_cycles: float = 2.0, points: int = 5, sample_step: float | None = None,
                match_window_cycles: float = 1.0, max_samples: int = 1 << 24) -> GWSpectrum:
    """Strain and energy spectrum of a run, with the paper's treatment of the ends.

    Parameters
    ----------
    t, quadrupole_dot : the run's samples (n,), (n, 3, 3)
    relations : the quasi-equilibrium relations of the inspiral precursor; None: no
        precursor (the calculated signal alone, tapered at its start)
    match_time : where the precursor replaces the calculated signal (the paper: 250 M_ch);
        default the first sample
    f_start : the precursor's lowest frequency (default f_match / 3)
    ringdown_cycles, ringdown_time : damping time of the tail, in GW cycles of the final
        frequency (at most the run's duration) or (if given) in time units
    taper_cycles : Planck-taper width at the start of the assembled signal, in GW cycles
        of its first frequency (0: none)
    points : stencil width of the time derivatives (3 or 5)
    sample_step : step of the uniform grid (default the median step of the run)
    """
    from scipy.interpolate import CubicSpline

    t = _check_times(t)
    qd = np.asarray(quadrupole_dot, dtype=float)
    n = t.shape[0]
    if n < MIN_SPECTRUM_SAMPLES:
        raise ValueError(f"{n} samples of quadrupole_dot; a spectrum needs at least "
                         f"{MIN_SPECTRUM_SAMPLES}")
    if not np.all(np.isfinite(qd)):
        raise ValueError("quadrupole_dot contains non-finite values")
    st = strain(t, qd, points)
    q3 = time_derivative(t, st.quadrupole_ddot, points)
    dt = float(np.median(np.diff(t))) if sample_step is None else float(sample_step)
    if not dt > 0.0:
        raise ValueError(f"sample_step must be > 0, got {dt!r}")
    info: dict[str, Any] = {"stencil_points": points, "sample_step": dt}

    # --- the matching point and the precursor -----------------------------------------
    t_match = float(t[0]) if match_time is None else float(np.clip(match_time, t[0], t[-1]))
    info["match_time"] = t_match
    precursor = None
    if relations is not None:
        mp = match_point(t, st.h_plus, st.h_cross, t_match, match_window_cycles)
        fs = mp.frequency / 3.0 if f_start is None else float(f_start)
        precursor = inspiral_precursor(relations, t_match=t_match, f_match=mp.frequency,
                                       phase_match=mp.phase, amplitude_match=mp.amplitude,
                                       f_start=fs, sense=mp.sense)
        info.update(f_match=mp.frequency, phase_match=mp.phase, amplitude_match=mp.amplitude,
                    kappa=precursor.kappa, f_start=fs, precursor_start=precursor.t_start,
                    relations=relations.name)

    # --- the ringdown tail -------------------------------------------------------------
    try:
        end = match_point(t, st.h_plus, st.h_cross, float(t[-1]), match_window_cycles)
        f_end = end.frequency
    except AttachmentError:
        f_end = None
    if ringdown_time is not None:
        tau = float(ringdown_time)
    elif f_end:
        # at most the run's duration (a run without a clear final frequency)
        tau = min(float(ringdown_cycles) / f_end, float(t[-1] - t[0]))
    else:
        tau = 10.0 * dt
    info.update(f_ringdown=f_end if f_end else 0.0, ringdown_time=tau)

    # --- the uniform grid and the assembled signal ---------------------------------------
    t0 = precursor.t_start if precursor is not None else float(t[0])
    k0 = int(np.ceil((t0 - t_match) / dt - 1e-9))
    k1 = int(np.floor((t[-1] + 25.0 * tau - t_match) / dt))
    if k1 - k0 + 1 > max_samples:
        raise ValueError(f"the assembled signal needs {k1 - k0 + 1} samples of step {dt:.4g} "
                         f"(more than {max_samples}): raise f_start or sample_step")
    tu = t_match + dt * np.arange(k0, k1 + 1)
    q2u = np.zeros((tu.size, 3, 3))
    part_pre = tu < t_match
    part_run = (tu >= t_match) & (tu <= t[-1])
    part_end = tu > t[-1]
    if precursor is not None and part_pre.any():
        q2u[part_pre] = precursor.q2_at(np.maximum(tu[part_pre], precursor.t_start))
    keep = t >= t_match
    if precursor is None:
        keep[:] = True
    sel = np.nonzero(keep)[0]
    if sel.size >= 4:
        spline = CubicSpline(t[sel], st.quadrupole_ddot[sel], axis=0)
        q2u[part_run] = spline(tu[part_run])
    else:  # t_match at the very end: keep only the precursor and the tail
        q2u[part_run] = st.quadrupole_ddot[-1]
    q2u[part_end] = ringdown_tail(tu[part_end] - t[-1], st.quadrupole_ddot[-1], q3[-1],
                                  f_end, tau)
    # start taper over taper_cycles GW cycles of the first frequency
    f_first = (precursor.f_start if precursor is not None else
               _first_frequency(t, st.h_plus, st.h_cross, match_window_cycles))
    width = taper_cycles / f_first if (f_first and taper_cycles > 0) else 0.0
    taper = planck_taper(tu - tu[0], width)
    q2u *= taper[:, None, None]
    info["taper_width"] = width

    f, de_df, _ = energy_spectrum(dt, q2u)
    pre_only = q2u * part_pre[:, None, None]
    _, de_df_calc, _ = energy_spectrum(dt, q2u - pre_only)
    de_df_pre = energy_spectrum(dt, pre_only)[1] if precursor is not None else None
    df = f[1] - f[0]
    e_parseval = float(np.sum(de_df) * df - 0.5 * (de_df[0] + de_df[-1]) * df)
    lum = quadrupole_luminosity(time_derivative(tu, q2u, points))
    e_lum = float(np.sum(lum) * dt - 0.5 * (lum[0] + lum[-1]) * dt)
    info.update(energy_parseval=e_parseval, energy_luminosity=e_lum)
    return GWSpectrum(st, f, de_df, de_df_calc, de_df_pre, tu, q2u, e_parseval, e_lum,
                      precursor, info)


def _first_frequency(t, hp, hx, window_cycles) -> float | None:
    try:
        return match_point(t, hp, hx, float(t[0]), window_cycles).frequency
    except AttachmentError:
        return None


# ----------------------------------------------------------------------------------------
# A run's time series and the gw.h5 output
# ----------------------------------------------------------------------------------------
@dataclass
class TimeSeries:
    """The quadrupole entries of a run's ``timeseries.h5`` (datasets at the root)."""

    path: Path
    t: np.ndarray
    quadrupole_dot: np.ndarray
    quadrupole: np.ndarray | None
    omega: np.ndarray | None
    units: Units
    attrs: dict[str, Any]


def read_timeseries(path) -> TimeSeries:
    """Read ``t``, ``quadrupole_dot`` (and ``quadrupole``, ``omega`` if present) and the
    unit attributes (``UnitMass_in_Msun``, :meth:`cfframe.units.Units.as_attrs`).

    Raises ``FileNotFoundError`` or ``ValueError`` with one line naming the file and the
    missing or malformed dataset.
    """
    import h5py

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with h5py.File(path, "r") as h5:
        for name in ("t", "quadrupole_dot"):
            if name not in h5:
                raise ValueError(f"{path}: no dataset {name!r}")
        t = np.asarray(h5["t"][...], dtype=float).reshape(-1)
        qd = np.asarray(h5["quadrupole_dot"][...], dtype=float)
        if qd.ndim != 3 or qd.shape[1:] != (3, 3) or qd.shape[0] != t.shape[0]:
            raise ValueError(f"{path}: quadrupole_dot has shape {qd.shape}, expected "
                             f"({t.shape[0]}, 3, 3)")
        q = np.asarray(h5["quadrupole"][...], dtype=float) if "quadrupole" in h5 else None
        om = np.asarray(h5["omega"][...], dtype=float) if "omega" in h5 else None
        attrs = {k: (v.item() if hasattr(v, "item") and np.ndim(v) == 0 else v)
                 for k, v in h5.attrs.items()}
    if "UnitMass_in_Msun" not in attrs:
        raise ValueError(f"{path}: no root attribute 'UnitMass_in_Msun' (the unit system)")
    return TimeSeries(path, t, qd, q, om, Units(float(attrs["UnitMass_in_Msun"])), attrs)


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

    from .version import __version__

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


def hz_per_inverse_chirp_mass(mass_msun: float = NS_MASS_MSUN) -> float:
    """Hz of ``M_ch f = 1`` for two stars of ``mass_msun`` each (Fig. 19's upper axis)."""
    return 1.0 / (chirp_mass_msun_for_equal_stars(mass_msun) * MSUN_S)


# ----------------------------------------------------------------------------------------
# Reference signal: the Newtonian point-mass inspiral
# ----------------------------------------------------------------------------------------
def point_mass_inspiral(t, *, total_mass: float, reduced_mass: float, t_coalescence: float,
                        phase: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q, dQ/dt and f_GW of two point masses on a Newtonian quasi-circular inspiral.

    With tau = t_c - t (the quadrupole loss, Peters 1964): r^4 = (256/5) mu M^2 tau,
    omega = sqrt(M/r^3), orbital phase ``phi = phase - (8/5) M^(1/2) ((256/5) mu M^2)^(-3/8)
    tau^(5/8)``, ``Q = mu r^2 (n n - I/3)`` with n = (cos phi, sin phi, 0) and
    ``dQ/dt = mu [2 r dr/dt (n n - I/3) + r^2 omega (n m + m n)]``, m = dn/dphi,
    dr/dt = -r/(4 tau).  f_GW = omega/pi.

    Returns Q (n, 3, 3), dQ/dt (n, 3, 3), f_GW (n,) at times t < t_c.
    """
    t = np.asarray(t, dtype=float)
    tau = t_coalescence - t
    if np.any(tau <= 0.0):
        raise ValueError("point_mass_inspiral: times must precede the coalescence")
    mt, mu = float(total_mass), float(reduced_mass)
    k = 256.0 / 5.0 * mu * mt ** 2
    r = (k * tau) ** 0.25
    omega = np.sqrt(mt / r ** 3)
    phi = phase - 1.6 * np.sqrt(mt) * k ** (-3.0 / 8.0) * tau ** (5.0 / 8.0)
    n = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=-1)
    m = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], axis=-1)
    eye = np.eye(3)
    nn = np.einsum("...i,...j->...ij", n, n) - eye / 3.0
    nm = np.einsum("...i,...j->...ij", n, m)
    r_dot = -r / (4.0 * tau)
    q = mu * r[:, None, None] ** 2 * nn
    q_dot = mu * (2.0 * (r * r_dot)[:, None, None] * nn
                  + (r ** 2 * omega)[:, None, None] * (nm + np.swapaxes(nm, -1, -2)))
    return q, q_dot, omega / np.pi


def quasi_equilibrium_signal(relations: InspiralRelations, t, *, f_initial: float,
                             phase: float = 0.0, kappa: float = 0.0,
                             sweep_factor: Callable[[float], float] | None = None,
                             rtol: float = 1e-11) -> tuple[np.ndarray, np.ndarray]:
    """dQ/dt of the inspiral of Eqs. (94)-(96) integrated forward in time (a reference).

    The frequency obeys ``df/dt = s(t) (-L(f) / (dE/df))`` (``s = sweep_factor``, 1 if
    None: a factor rising from 0 mimics initial data without infall velocity, which
    makes the sweep start late), the phase ``d theta/dt = 2 pi f``, and dQ/dt is the time
    integral of Q^[2] of Eqs. (94)-(95), integrated with the same ODE (started at its
    adiabatic value so that it has no secular offset).

    Parameters
    ----------
    t : (n,) increasing sample times; the integration starts at t[0] with f = f_initial

    Returns
    -------
    dQ/dt (n, 3, 3), f_GW (n,)
    """
    from scipy.integrate import solve_ivp

    t = _check_times(t)
    s_of_t = sweep_factor or (lambda _t: 1.0)

    def rhs(tt, y):
        f, theta = y[0], y[1]
        amp = float(inspiral_amplitude(relations, f, kappa))
        slope = float(relations.slope(f))
        if not slope < 0.0:
            raise ValueError(f"quasi_equilibrium_signal: dE/df >= 0 at f = {f:.6g} "
                             f"(t = {tt:.6g}): the relation ends before t[-1]")
        return [s_of_t(tt) * -float(inspiral_luminosity(relations, f, kappa)) / slope,
                2.0 * np.pi * f, amp * np.cos(theta), amp * np.sin(theta)]

    a0 = float(inspiral_amplitude(relations, f_initial, kappa)) / (2.0 * np.pi * f_initial)
    y0 = [f_initial, phase, a0 * np.sin(phase), -a0 * np.cos(phase)]
    sol = solve_ivp(rhs, (t[0], t[-1]), y0, method="DOP853", t_eval=t, rtol=rtol,
                    atol=[1e-14 * f_initial, 1e-10, 1e-12 * a0, 1e-12 * a0])
    if sol.status != 0:
        raise ArithmeticError(f"quasi_equilibrium_signal: integration failed ({sol.message})")
    qd = np.zeros((t.size, 3, 3))
    qd[:, 0, 0] = sol.y[2]
    qd[:, 1, 1] = -sol.y[2]
    qd[:, 0, 1] = qd[:, 1, 0] = sol.y[3]
    return qd, sol.y[0]
