"""The l = 2 modes of the quadrupole strain and the polarizations seen from any direction.

Convention (the one of SXS, LALSuite and most numerical-relativity catalogues): for an
observer in the direction n = (sin i cos p, sin i sin p, cos i) (inclination i from the z
axis, azimuth p from the x axis) at distance r, with the polarization basis
e_theta = (cos i cos p, cos i sin p, -sin i) and e_phi = (-sin p, cos p, 0),

    h_+ = (1/2) (e_theta e_theta - e_phi e_phi) : h^TT,
    h_x = (1/2) (e_theta e_phi + e_phi e_theta) : h^TT,
    h_+ - i h_x = sum_{l m} h_lm(t) -2Y_lm(i, p),

with h^TT_ij = (2/r) (Q^[2]_ij)^TT (the quadrupole formula, G = c = 1) and -2Y_lm the
spin-weighted spherical harmonics of spin weight -2 (Goldberg et al. 1967; e.g.
-2Y_22 = sqrt(5/64 pi) (1 + cos i)^2 e^{2 i p}).  Face-on (i = 0, p = 0) this is the paper's
Eqs. (54)-(55), d h_+ = Q^[2]_xx - Q^[2]_yy, d h_x = 2 Q^[2]_xy.  The quadrupole gives only
l = 2:

    r h_2,+-2 = sqrt(4 pi/5)  (Q2_xx - Q2_yy -+ 2 i Q2_xy)
    r h_2,+-1 = sqrt(16 pi/5) (-+Q2_xz + i Q2_yz)
    r h_2,0   = sqrt(32 pi/15) (Q2_zz - (Q2_xx + Q2_yy)/2)

(h_2,-m = (-1)^m conj(h_2m) for a real Q).  ``tests/test_gw_output.py`` checks the mode
sum against the TT projection of h_ij at several directions, and the modes of a rotating
quadrupole against its face-on h_+, h_x.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MODES_L2", "quadrupole_modes", "spin_weighted_harmonic", "polarizations",
           "mode_sum", "polarization_basis"]

#: the (l, m) pairs the quadrupole formula gives, in SXS order
MODES_L2 = ((2, -2), (2, -1), (2, 0), (2, 1), (2, 2))


def quadrupole_modes(quadrupole_ddot) -> dict[tuple[int, int], np.ndarray]:
    """r h_2m (complex, same leading shape as Q^[2]) from Q^[2] (..., 3, 3).

    Returns ``{(2, m): r h_2m}`` for m = -2..2 (times the distance: code units of length
    for Q^[2] in code units).  The trace of Q^[2] does not enter.
    """
    q = np.asarray(quadrupole_ddot, dtype=float)
    if q.shape[-2:] != (3, 3):
        raise ValueError(f"quadrupole_ddot: expected shape (..., 3, 3), got {q.shape}")
    xx, yy, zz = q[..., 0, 0], q[..., 1, 1], q[..., 2, 2]
    xy = 0.5 * (q[..., 0, 1] + q[..., 1, 0])
    xz = 0.5 * (q[..., 0, 2] + q[..., 2, 0])
    yz = 0.5 * (q[..., 1, 2] + q[..., 2, 1])
    a2 = math.sqrt(4.0 * math.pi / 5.0)
    a1 = math.sqrt(16.0 * math.pi / 5.0)
    a0 = math.sqrt(32.0 * math.pi / 15.0)
    return {
        (2, -2): a2 * ((xx - yy) + 2j * xy),
        (2, -1): a1 * (xz + 1j * yz),
        (2, 0): a0 * (zz - 0.5 * (xx + yy)) + 0j,
        (2, 1): a1 * (-xz + 1j * yz),
        (2, 2): a2 * ((xx - yy) - 2j * xy),
    }


def spin_weighted_harmonic(s: int, ell: int, m: int, theta, phi) -> np.ndarray:
    """sY_lm(theta, phi) by Goldberg's sum (the LALSuite / SXS convention).

    sY_lm = (-1)^m sqrt((l+m)!(l-m)!(2l+1) / (4 pi (l+s)!(l-s)!)) sin^{2l}(theta/2)
            sum_r C(l-s, r) C(l+s, r+s-m) (-1)^{l-r-s} e^{i m phi} cot^{2r+s-m}(theta/2)

    evaluated in the overflow-free form with cos(theta/2), sin(theta/2) powers.
    """
    if not (abs(s) <= ell and abs(m) <= ell):
        raise ValueError(f"need |s|, |m| <= l, got s={s}, l={ell}, m={m}")
    theta = np.asarray(theta, dtype=float)
    phi = np.asarray(phi, dtype=float)
    f = math.factorial
    pref = (-1) ** m * math.sqrt(f(ell + m) * f(ell - m) * (2 * ell + 1)
                                 / (4.0 * math.pi * f(ell + s) * f(ell - s)))
    c, sn = np.cos(0.5 * theta), np.sin(0.5 * theta)
    total = np.zeros(np.broadcast(theta, phi).shape)
    for r in range(0, ell - s + 1):
        k = r + s - m
        if k < 0 or k > ell + s:
            continue
        coef = math.comb(ell - s, r) * math.comb(ell + s, k) * (-1) ** (ell - r - s)
        p_cos = 2 * r + s - m            # cot^p sin^{2l} = cos^p sin^{2l - p}
        total = total + coef * c ** p_cos * sn ** (2 * ell - p_cos)
    return pref * total * np.exp(1j * m * phi)


def polarization_basis(inclination: float, azimuth: float):
    """(n, e_theta, e_phi) for the direction (inclination from z, azimuth from x)."""
    i, p = float(inclination), float(azimuth)
    n = np.array([math.sin(i) * math.cos(p), math.sin(i) * math.sin(p), math.cos(i)])
    e_t = np.array([math.cos(i) * math.cos(p), math.cos(i) * math.sin(p), -math.sin(i)])
    e_p = np.array([-math.sin(p), math.cos(p), 0.0])
    return n, e_t, e_p


def polarizations(quadrupole_ddot, inclination: float = 0.0, azimuth: float = 0.0):
    """(r h_+, r h_x) seen from (inclination, azimuth), by direct projection of Q^[2].

    ``r h_+ = Q^[2] : (e_theta e_theta - e_phi e_phi)``, ``r h_x = 2 Q^[2] : e_theta e_phi``
    (the TT part needs no separate projection: both tensors are transverse and trace-free).
    """
    q = np.asarray(quadrupole_ddot, dtype=float)
    _, e_t, e_p = polarization_basis(inclination, azimuth)
    plus = np.outer(e_t, e_t) - np.outer(e_p, e_p)
    cross = np.outer(e_t, e_p) + np.outer(e_p, e_t)
    return (np.einsum("...ij,ij->...", q, plus), np.einsum("...ij,ij->...", q, cross))


def mode_sum(modes: dict[tuple[int, int], np.ndarray], inclination: float = 0.0,
             azimuth: float = 0.0):
    """(h_+, h_x) from ``h_+ - i h_x = sum h_lm -2Y_lm(inclination, azimuth)``."""
    h = None
    for (ell, m), hlm in modes.items():
        term = np.asarray(hlm) * spin_weighted_harmonic(-2, ell, m, inclination, azimuth)
        h = term if h is None else h + term
    if h is None:
        raise ValueError("mode_sum: no modes")
    return h.real, -h.imag
