"""Strain for an observer on the z axis (Eqs. 54-55).

``d h_+ = Q^[2]_xx - Q^[2]_yy``, ``d h_x = 2 Q^[2]_xy``, with Q^[2] the numerical time
derivative of the recorded dQ/dt (:mod:`cfframe.gw.stencils`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .stencils import time_derivative

__all__ = ["Strain", "strain"]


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
