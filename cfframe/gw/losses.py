"""Radiated energy and angular momentum after the fact (Eqs. 96-97, ERRATA).

Q^[2], Q^[3] from the recorded dQ/dt by the stencils of :mod:`cfframe.gw.stencils`, then
the quadrupole formulas of :mod:`cfframe.quadrupole` and their running time integrals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..quadrupole import quadrupole_luminosity, quadrupole_torque
from .stencils import time_derivative

__all__ = ["Radiated", "radiated"]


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
