"""Finite differences on non-uniform samples: Fornberg weights and dy/dt of a series.

Q^[2] and Q^[3] are obtained, as in the paper, by differentiating the recorded dQ/dt
numerically.  The stencil is the ``points``-point Lagrange (Fornberg) first-derivative
stencil on the actual, non-uniform sample times: centred in the interior, shifted at the
ends; order ``points - 1`` for any sample spacing (3 points: 2nd order, 5 points: 4th
order), see :func:`time_derivative`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["derivative_weights", "time_derivative"]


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
