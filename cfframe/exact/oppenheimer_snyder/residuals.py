"""Independent check of the Oppenheimer-Snyder solution: the 3+1 equations by finite
differences of the output (:func:`einstein_residuals`).

Works on any provider of the ``matter(t, r)`` dict of
:meth:`.solution.OppenheimerSnyder.matter`; imports nothing of the solution itself.
"""

from __future__ import annotations

import numpy as np

# ---------------------------------------------------------------------------------------
# independent check: the 3+1 equations by finite differences of the output
# ---------------------------------------------------------------------------------------

def _d4(f, x, h):
    """Fourth-order central difference of f at x."""
    return (8.0 * (f(x + h) - f(x - h)) - (f(x + 2 * h) - f(x - 2 * h))) / (12.0 * h)


def einstein_residuals(matter, t: float, r, h: float, dt: float | None = None):
    """Relative residuals of the Einstein equations for a spherical maximal-slicing metric.

    ``matter(t, r)`` returns the dict of :meth:`OppenheimerSnyder.matter` (any provider of
    those keys will do).  Derivatives that the output does not carry are taken by fourth-order
    central differences with steps ``h`` (radius) and ``dt`` (time); each residual is
    ``max |sum of terms| / max sum |terms|`` over the radii ``r`` (keep the stencils off the
    surface, where the density jumps).  With the metric ``A^2 f_ij``, psi = sqrt(A),
    ``K^r_r = -2 K^theta_theta`` (K = 0), E = rho W^2, j = E v, S = E v^2:

    * ``hamiltonian``: Lap psi + 2 pi psi^5 E + psi^5 K_ij K^ij / 8 = 0
    * ``momentum``: d_r K^r_r + 3 (ln A r)' K^r_r - 8 pi A j = 0
    * ``lapse``: (A r^2 N')' / (A^3 r^2) - N (K_ij K^ij + 4 pi (E + S)) = 0 (maximal slicing)
    * ``trace`` (if dt): 3 d_t ln A + N^r (3 A'/A + 2/r) + d_r N^r = 0 (d_t ln sqrt(gamma)
      = -N K + D_i beta^i with K = 0, beta = -N^r: the slices are maximal)
    * ``theta`` (if dt): d_t ln A + N^r (A'/A + 1/r) - N K^r_r / 2 = 0 (the angular metric
      evolves with this lapse, shift and K: the shift keeps the slices conformally flat)
    """
    r = np.asarray(r, dtype=float)

    def field(key, tt=t):
        return lambda rr: matter(tt, rr)[key]

    c = matter(t, r)
    A, dA, K = c["conformal_factor"], c["d_conformal_factor_dr"], c["extrinsic_curvature_rr"]
    E = c["rho"] * c["lorentz_factor"] ** 2
    v = c["proper_velocity"]
    KK = 1.5 * K**2

    def dpsi(rr):
        f = matter(t, rr)
        return f["d_conformal_factor_dr"] / (2.0 * np.sqrt(f["conformal_factor"]))

    def flux(rr):
        f = matter(t, rr)
        return f["conformal_factor"] * rr**2 * f["d_lapse_dr"]

    psi5 = A**2.5
    terms = {
        "hamiltonian": [_d4(dpsi, r, h) + 2.0 * dpsi(r) / r, 2.0 * np.pi * psi5 * E,
                        psi5 * KK / 8.0],
        "momentum": [_d4(field("extrinsic_curvature_rr"), r, h), 3.0 * (dA / A + 1.0 / r) * K,
                     -8.0 * np.pi * A * E * v],
        "lapse": [_d4(flux, r, h) / (A**3 * r**2),
                  -c["lapse"] * (KK + 4.0 * np.pi * (E + E * v**2))],
    }
    if dt is not None:
        N, Nr, dNr = c["lapse"], c["shift_r"], c["d_shift_r_dr"]
        dlnA = _d4(lambda tt: np.log(matter(tt, r)["conformal_factor"]), t, dt)
        terms["trace"] = [3.0 * dlnA, Nr * (3.0 * dA / A + 2.0 / r), dNr]
        terms["theta"] = [dlnA, Nr * (dA / A + 1.0 / r), -N * K / 2.0]
    out = {}
    for name, parts in terms.items():
        scale = np.max(sum(np.abs(x) for x in parts))
        out[name] = float(np.max(np.abs(sum(parts))) / scale) if scale > 0 else 0.0
    return out
