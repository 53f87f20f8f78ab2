"""Synthetic reference signals: the Newtonian point-mass inspiral, a quasi-equilibrium one.

dQ/dt series with known strain and spectrum, for the tests and the checks of docs/gw.md.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .inspiral import InspiralRelations, inspiral_amplitude, inspiral_luminosity
from .stencils import _check_times

__all__ = ["point_mass_inspiral", "quasi_equilibrium_signal"]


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
