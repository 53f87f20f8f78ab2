"""The rho_2 moment of Eq. (48), ``int rho_2 x^k x^l d^3x``, with its divergent part removed.

Far from matter with ADM momentum P the extrinsic curvature is the Bowen-York momentum
term, ``K_ij = (3 / 2 r^2) [P_i n_j + P_j n_i - (delta_ij - n_i n_j) P.n]``, so

    K_ij K^ij = (9 / 2 r^4) [P^2 + 2 (P.n)^2],   rho_2 = K_ij K^ij / 16 pi   (A -> 1),

and with ``int n_k n_l dOmega = (4 pi / 3) delta_kl`` and
``int n_a n_b n_k n_l dOmega = (4 pi / 15)(delta_ab delta_kl + delta_ak delta_bl
+ delta_al delta_bk)``
every shell ``R < |y| < R + dR`` adds

    d/dR int rho_2 y_k y_l d^3y = D_kl = (3 / 40) (7 P^2 delta_kl + 4 P_k P_l),

whose STF part is ``(3/10) STF(P_k P_l)``: the moment grows linearly with the radius
reached (checked by quadrature in tests/test_fields_moments.py).  The moment is therefore
defined here as

    Q_2 = lim_R [ int_{|y| < R} rho_2 x^k x^l d^3x - D R ],

evaluated for a domain set about its centre c as (``inner_ball`` of the discretization:
radius R_b and the nodes that integrate exactly over the ball)

    int_{|y| < R_b} rho_2 x x  +  int_{|y| > R_b} rho_2[K_odd] x x  +  T(P, c, R_b),
    T = - D R_b + (15 / 8) P^2 c c / R_b,

``T`` being the regularised Bowen-York integral beyond the ball (its ``c c`` part is
``c c int_{|y|>R} rho_2 = (15/8) P^2 / R``; the ``y c`` parts vanish by parity).
Outside the ball only the part of K odd under ``y -> -y`` about c (built from the shift's
part odd about c: rotation, the 1/r^2 dipole) is integrated numerically: the momentum part
is even, and its cross terms with the odd part vanish shell by shell.  So a rotating star
(P = 0, K odd) keeps the full-space quadrature exactly, and the momentum part -- whose 1/r
shift carries a ln r / r^2 tail that a compactified spectral domain resolves badly far out
-- enters only through the ball and the exact formula.

Not subtracted: the next order of the momentum part.  Measured in the shell of a boosted
OV star (M = 1.40), ``d/dR STF int rho_2 x x = (3/10) STF(PP) (1 - 4.00 M / R)`` for
R = 9-16, a logarithmic term ``-(6/5) M STF(PP) ln R`` in the moment: Q_2 depends on the
ball radius through it (constant in time when P is).  In a binary only the residual
momentum feeds these terms.

Several sets: the split above does not hold for the sum of two stars' fields (the
companion's field is not odd about this set's centre: with it, the moment of two stars
with momenta +-P came out 50.3 against the integral's 31.5).  Each set integrates its
share of rho_2 of the total field everywhere instead, which converges when the net
momentum vanishes -- a binary in its centre-of-mass frame (measured 1.2e-3 from the
all-space integral at 17x13x12, tests/test_binary_moving.py); for several sets with a net
momentum the divergent part is not removed (:func:`rho2_far_tail` serves one set).
"""

from __future__ import annotations

import numpy as np

from ..physics import cf

__all__ = ["momentum_moment_rate", "rho2_far_tail", "odd_part_rho2"]


def momentum_moment_rate(P) -> np.ndarray:
    """``D_kl = d/dR int_{|y|<R} rho_2 y_k y_l d^3y`` of the Bowen-York field of P, (3, 3)."""
    P = np.asarray(P, dtype=float).reshape(3)
    return (3.0 / 40.0) * (7.0 * (P @ P) * np.eye(3) + 4.0 * np.outer(P, P))


def rho2_far_tail(P, centers, radii) -> np.ndarray:
    """``sum_i (1/n) T(P, c_i, R_i)``: the regularised rho_2 moment of the Bowen-York field
    of the total momentum P beyond each set's ball (module docstring), (3, 3)."""
    P = np.asarray(P, dtype=float).reshape(3)
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    n = len(radii)
    D = momentum_moment_rate(P)
    out = np.zeros((3, 3))
    for c, R in zip(centers, radii):
        out += (-D * R + (15.0 / 8.0) * (P @ P) * np.outer(c, c) / R) / n
    return out


def odd_part_rho2(points, center, lapse, conformal_factor, d_shift, shift_gradient_at):
    """rho_2 at ``points`` from the part of the shift odd under reflection about ``center``.

    ``d_shift (m, 3, 3)`` [a, i, j] = d_i N^j at the points; ``shift_gradient_at(p)`` the
    same at other points.  With N_o(x) = (N(x) - N(2c - x)) / 2,
    ``d_i N_o(x) = (d_i N(x) + (d_i N)(2c - x)) / 2``.
    """
    refl = 2.0 * np.asarray(center, dtype=float).reshape(3) - np.asarray(points)
    d_odd = 0.5 * (np.asarray(d_shift) + shift_gradient_at(refl))
    K = cf.extrinsic_curvature(lapse, conformal_factor, d_odd)
    return cf.rho_2(conformal_factor, cf.k_squared(K, conformal_factor))
