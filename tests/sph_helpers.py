"""Helpers of the SPH tests: the core's step in a given metric, lattices, the exact
Riemann solution of a Newtonian ideal gas.

``evolve`` drives a :class:`cfframe_sph.SPH` with the core's own step
(:func:`cfframe.stepping.evolve_in_metric`), with a metric callable (flat by default), so
the tests need no field solver.
"""

from __future__ import annotations

import math

import numpy as np

from cfframe.stepping import evolve_in_metric

__all__ = ["evolve", "cubic_lattice", "fcc_lattice", "riemann_exact", "total_energy_flat"]


def evolve(sph, t_end, *, metric=None, observe=None, dt_fixed=None, max_steps=100000):
    """Advance ``sph`` to ``t_end``; ``observe(t, sph, acc, v)`` at every synchronised state.

    ``metric`` is a callable ``positions -> MetricAtPoints`` (flat if None).  Returns the
    number of steps taken.
    """
    return evolve_in_metric(sph, t_end, metric=None if metric is None else
                            (lambda x, t: metric(x)), observe=observe, dt_fixed=dt_fixed,
                            max_steps=max_steps)


def cubic_lattice(spacing, counts, lower=(0.0, 0.0, 0.0)):
    """Simple cubic lattice: ``counts = (nx, ny, nz)`` sites, cell centres from ``lower``."""
    g = np.meshgrid(*(np.arange(c) for c in counts), indexing="ij")
    pts = (np.stack([a.ravel() for a in g], axis=1) + 0.5) * spacing
    return pts + np.asarray(lower, dtype=float)


def fcc_lattice(cell, counts):
    """Face-centred cubic lattice (a Bravais close packing): ``counts`` cubic cells of edge
    ``cell``, four sites each.  Returns sites and the periodic box size."""
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) + 0.25
    g = np.meshgrid(*(np.arange(c) for c in counts), indexing="ij")
    corners = np.stack([a.ravel() for a in g], axis=1)
    pts = (corners[:, None, :] + base[None]).reshape(-1, 3) * cell
    return pts, np.asarray(counts, dtype=float) * cell


def total_energy_flat(state, quantities):
    """sum_a m_a (gamma h - P / rho_*)_a: the conserved energy of flat-space SR hydro."""
    g = quantities["lorentz_factor"]
    return float(np.sum(state.masses * (g * quantities["enthalpy"]
                                        - quantities["pressure"] / quantities["rho_star"])))


# ----------------------------------------------------------------------------------------
# Exact Riemann problem, Newtonian ideal gas (Toro, Riemann Solvers, ch. 4)
# ----------------------------------------------------------------------------------------
def _pressure_function(p, rho, pk, ck, gamma):
    """f_K(p) and f_K'(p) for one side (shock if p > p_K, rarefaction otherwise)."""
    if p > pk:
        a = 2.0 / ((gamma + 1.0) * rho)
        b = (gamma - 1.0) / (gamma + 1.0) * pk
        s = math.sqrt(a / (p + b))
        return (p - pk) * s, s * (1.0 - 0.5 * (p - pk) / (p + b))
    e = (gamma - 1.0) / (2.0 * gamma)
    f = (2.0 * ck / (gamma - 1.0)) * ((p / pk) ** e - 1.0)
    df = (p / pk) ** (-(gamma + 1.0) / (2.0 * gamma)) / (rho * ck)
    return f, df


def riemann_exact(left, right, gamma, xi):
    """Density, velocity, pressure of the exact solution at ``xi = (x - x0) / t``.

    ``left``, ``right`` are ``(rho, u, p)``.  Newton iteration on the star pressure
    ``f_L(p) + f_R(p) + u_R - u_L = 0`` from the two-rarefaction guess.
    """
    rl, ul, pl = left
    rr, ur, pr = right
    cl = math.sqrt(gamma * pl / rl)
    cr = math.sqrt(gamma * pr / rr)
    e = (gamma - 1.0) / (2.0 * gamma)
    p = ((cl + cr - 0.5 * (gamma - 1.0) * (ur - ul)) / (cl / pl**e + cr / pr**e)) ** (1.0 / e)
    for _ in range(100):
        fl, dl = _pressure_function(p, rl, pl, cl, gamma)
        fr, dr = _pressure_function(p, rr, pr, cr, gamma)
        new = max(p - (fl + fr + ur - ul) / (dl + dr), 1e-14 * p)
        if abs(new - p) < 1e-15 * p:
            p = new
            break
        p = new
    fl, _ = _pressure_function(p, rl, pl, cl, gamma)
    fr, _ = _pressure_function(p, rr, pr, cr, gamma)
    u = 0.5 * (ul + ur) + 0.5 * (fr - fl)
    xi = np.asarray(xi, dtype=float)
    rho = np.empty_like(xi)
    vel = np.empty_like(xi)
    prs = np.empty_like(xi)
    g1 = (gamma - 1.0) / (gamma + 1.0)
    for side, (rk, uk, pk, ck, sgn) in (("L", (rl, ul, pl, cl, -1.0)),
                                         ("R", (rr, ur, pr, cr, 1.0))):
        mask = xi <= u if side == "L" else xi > u
        x = xi[mask]
        if p > pk:  # shock
            rs = rk * (p / pk + g1) / (g1 * p / pk + 1.0)
            speed = uk + sgn * ck * math.sqrt((gamma + 1) / (2 * gamma) * p / pk
                                              + (gamma - 1) / (2 * gamma))
            behind = (x - speed) * sgn < 0
            r_ = np.where(behind, rs, rk)
            u_ = np.where(behind, u, uk)
            p_ = np.where(behind, p, pk)
        else:       # rarefaction
            rs = rk * (p / pk) ** (1.0 / gamma)
            cs = ck * (p / pk) ** e
            head = uk + sgn * ck
            tail = u + sgn * cs
            fan_u = 2.0 / (gamma + 1.0) * (-sgn * ck + 0.5 * (gamma - 1.0) * uk + x)
            fan_c = -sgn * (fan_u - x)
            fan_r = rk * (np.maximum(fan_c, 0.0) / ck) ** (2.0 / (gamma - 1.0))
            fan_p = pk * (np.maximum(fan_c, 0.0) / ck) ** (2.0 * gamma / (gamma - 1.0))
            outside = (x - head) * sgn >= 0
            inside_star = (x - tail) * sgn <= 0
            r_ = np.where(outside, rk, np.where(inside_star, rs, fan_r))
            u_ = np.where(outside, uk, np.where(inside_star, u, fan_u))
            p_ = np.where(outside, pk, np.where(inside_star, p, fan_p))
        rho[mask], vel[mask], prs[mask] = r_, u_, p_
    return rho, vel, prs, {"p_star": p, "u_star": u}
