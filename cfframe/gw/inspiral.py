"""The quasi-equilibrium inspiral (Eqs. 90-96): its relations and the attached precursor.

Relations of the inspiral (ERRATA: before Eq. 90 the binding energy is ``-M_t^2/(8 r)``):
``E_N(f) = 2^1.2 M_ch - (pi^(2/3)/2) M_ch^(5/3) f^(2/3)`` (Eq. 90, equal masses), the fit
Eq. (92) ``E = E_N - 0.4905 M_ch^2 f + 231 M_ch^3 f^2`` and the fit Eq. (93) of f(r).  Any
other :class:`InspiralRelations` is accepted.  The amplitude (Eqs. 94-95, with (1 - kappa)
matched to the calculated amplitude) and the energy loss (Eq. 96) drive the precursor,
integrated backward in time from the matching time (Sec. V B).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import AttachmentError

__all__ = [
    "InspiralRelations",
    "newtonian_relations",
    "PAPER_FIT",
    "paper_relations",
    "inspiral_amplitude",
    "inspiral_luminosity",
    "Precursor",
    "inspiral_precursor",
]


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
