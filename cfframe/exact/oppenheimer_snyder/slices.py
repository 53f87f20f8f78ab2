"""The maximal slices of the Oppenheimer-Snyder spacetime: compiled kernels (numba, M = 1).

The regular interior of the slice labelled by its central conformal time eta_c (series
start and integration, :func:`_interior`; surface quantities, :func:`_surface_state`), the
existence of the exterior Schwarzschild maximal slice (:func:`_exterior_valid`), the fields
at a point (:func:`_interior_fields`, :func:`_exterior_fields`), the surface geodesic's
Eddington-Finkelstein time (:func:`_surface_v`) and everything about one slice on given
radial nodes (:func:`_slice`: the scalar record with the slots ``_S_*`` and the label,
interior, near- and far-exterior tables; :func:`_unscale_far` undoes the far-table scaling).
Also the constants of the limiting maximal slice of Schwarzschild.  The integrations are
those of :mod:`.ode`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .ode import _FAR, _INTERIOR, _NEAR, _hermite, _integrate, _rhs

#: areal radius of the limiting maximal slice of Schwarzschild, in units of M
SCHWARZSCHILD_LIMIT_RADIUS = 1.5
#: |C| of the limiting slice, C^2 = 27 M^4 / 16
SCHWARZSCHILD_LIMIT_C = math.sqrt(27.0) / 4.0
#: e-folding time of the collapsing lapse near the limiting slice, 3 sqrt(6) M / 4 (derived
#: in docs/dust-exact.md from Gamma^2 ~ delta + (8/9)(R - 3M/2)^2)
SCHWARZSCHILD_LAPSE_EFOLD = 3.0 * math.sqrt(6.0) / 4.0

#: start of the interior integration (series below), as a fraction of chi_s
_CHI_START = 1e-3


@njit(cache=True)
def _interior_start(eta_c, chi0):
    """Series of the regular interior solution at small chi (errors O(chi^5))."""
    T0 = math.tan(0.5 * eta_c)
    dT0 = 0.5 * (1.0 + T0 * T0)
    c1 = T0
    c3 = 17.0 * T0 / 60.0 + 9.0 * T0 ** 3 / 20.0
    dc1 = dT0
    dc3 = (17.0 / 60.0 + 27.0 * T0 * T0 / 20.0) * dT0
    y = np.empty(6)
    x2 = chi0 * chi0
    y[0] = eta_c + 0.5 * c1 * x2 + 0.25 * (c3 - 0.5 * c1 ** 3) * x2 * x2
    y[1] = c1 * chi0 + c3 * chi0 * x2
    y[2] = 1.0 + 0.5 * dc1 * x2 + 0.25 * (dc3 - 1.5 * c1 * c1 * dc1) * x2 * x2
    y[3] = dc1 * chi0 + dc3 * chi0 * x2
    y[4] = -0.25 * c1 * c1 * x2
    u3 = -0.3 * T0 * (1.0 + T0 * T0)
    y[5] = 1.5 * u3 * x2
    return y


@njit(cache=True)
def _interior(eta_c, chi_s):
    """The interior of the slice labelled eta_c: (n, xs, ys, fs, status), chi = 0 included."""
    chi0 = _CHI_START * chi_s
    y0 = _interior_start(eta_c, chi0)
    n, xs, ys, fs, status = _integrate(_INTERIOR, np.zeros(1), chi0, y0, chi_s, 0.1 * chi0, 0.0,
                                         chi_s / 256.0)
    # prepend the centre (exact values) for the dense output on [0, chi0]
    xs2 = np.empty(n + 1)
    ys2 = np.empty((n + 1, 6))
    fs2 = np.empty((n + 1, 6))
    xs2[1:] = xs[:n]
    ys2[1:] = ys[:n]
    fs2[1:] = fs[:n]
    xs2[0] = 0.0
    ys2[0, 0] = eta_c
    ys2[0, 1] = 0.0
    ys2[0, 2] = 1.0
    ys2[0, 3] = 0.0
    ys2[0, 4] = 0.0
    ys2[0, 5] = 0.0
    f0 = np.empty(6)
    _rhs(_INTERIOR, 0.0, ys2[0], np.zeros(1), f0)
    fs2[0] = f0
    return n + 1, xs2, ys2, fs2, status


@njit(cache=True)
def _surface_state(eta_c, chi_s):
    """Interior-only surface quantities of the slice eta_c (used to scan and bisect eta_c).

    Returns (status, H_s, J_s, Gamma_s, U_s): surface conformal time, Jacobi field
    dH_s/d eta_c, dR/dl and n.grad R at the surface (R_s = a(H_s) sin chi_s).
    """
    n, xs, ys, fs, status = _interior(eta_c, chi_s)
    y = ys[n - 1]
    H = y[0]
    p = y[1]
    T = math.tan(0.5 * H)
    w = math.sqrt(1.0 + p * p)
    sn = math.sin(chi_s)
    cs = math.cos(chi_s)
    return status, H, y[2], w * cs - T * sn * p, p * cs - T * sn * w


@njit(cache=True)
def _exterior_valid(C, Rs):
    """Is there a maximal slice Gamma^2 = 1 - 2/R + C^2/R^4 > 0 for all R >= Rs?"""
    Rm = (2.0 * C * C) ** (1.0 / 3.0)
    if Rm < Rs:
        Rm = Rs
    return 1.0 - 2.0 / Rm + C * C / Rm ** 4 > 0.0


_NSCAL = 24
# scalar slots of a slice record
(_S_T, _S_ETA, _S_LAM, _S_K, _S_C, _S_RS, _S_RSISO, _S_RB, _S_RBISO, _S_XB, _S_HS, _S_GS,
 _S_NC, _S_NS, _S_STATUS, _S_DNDL_IN, _S_DNDL_OUT, _S_SHIFT_C, _S_VS, _S_I2S, _S_US,
 _S_JS, _S_NRS) = range(23)

_NF_IN = 11   # lapse, conf, shift, dlapse, dconf, dshift, Krr, rho, W, v, R
_NF_EX = 8    # lapse, conf, shift, dlapse, dconf, dshift, Krr, R
_NF_LAB = 4   # xi = r / r_s, H (conformal time), p, J


@njit(cache=True)
def _interior_fields(chi, y, a_m, rho0, lam, lnr_shift, nr_over_r_s, S_s, out):
    """Fields at an interior point (state y at chi) into out[0:_NF_IN]; returns r."""
    H = y[0]
    p = y[1]
    J = y[2]
    q = y[3]
    T = math.tan(0.5 * H)
    w = math.sqrt(1.0 + p * p)
    a = 0.5 * a_m * (1.0 + math.cos(H))
    lapse = lam * a * J * w
    rho = rho0 * (2.0 / (1.0 + math.cos(H))) ** 3
    if chi == 0.0:
        # centre: limits (A from the regular form of r ~ tan(chi/2) e^L)
        A = a * 2.0 * math.exp(-lnr_shift)
        out[0] = lapse
        out[1] = A
        out[2] = 0.0
        out[3] = 0.0
        out[4] = 0.0
        out[5] = nr_over_r_s + lam * S_s
        out[6] = 0.0
        out[7] = rho
        out[8] = 1.0
        out[9] = 0.0
        out[10] = 0.0
        return 0.0
    sn = math.sin(chi)
    cs = math.cos(chi)
    r = math.tan(0.5 * chi) * math.exp(y[4] + lnr_shift)
    R = a * sn
    A = R / r
    G = w * cs - T * p * sn
    U = p * cs - T * sn * w
    dp = -2.0 * cs / sn * p + 3.0 * T * w
    dlapse_dl = lam * (-T * p * J * w + q / w + J * p * dp)
    nr_over_r = nr_over_r_s + lam * (S_s - y[5])
    out[0] = lapse
    out[1] = A
    out[2] = nr_over_r * r
    out[3] = A * dlapse_dl
    out[4] = A * (G - 1.0) / r
    out[5] = nr_over_r - 3.0 * lapse * U / R
    out[6] = 2.0 * U / R
    out[7] = rho
    out[8] = w
    out[9] = -p / w
    out[10] = R
    return r


@njit(cache=True)
def _exterior_fields(R, G, I2, J4, C, k, r, out):
    """Exterior fields at areal radius R (Gamma = G, I2, J4 = the integrals to infinity)."""
    lapse = G * (1.0 + k * I2)
    A = R / r
    dlapse_dl = (1.0 / (R * R) - 2.0 * C * C / R ** 5) * (1.0 + k * I2) - k / (R * R * G)
    nr_over_r = 3.0 * C * (1.0 / (3.0 * R ** 3) + k * J4)
    U = C / (R * R)
    out[0] = lapse
    out[1] = A
    out[2] = nr_over_r * r
    out[3] = A * dlapse_dl
    out[4] = A * (G - 1.0) / r
    out[5] = nr_over_r - 3.0 * lapse * U / R
    out[6] = 2.0 * U / R
    out[7] = R


@njit(cache=True)
def _surface_v(eta, R0):
    """Ingoing Eddington-Finkelstein v = T + R + 2 ln|R/2 - 1| of the surface geodesic (M=1).

    From the closed form of the Schwarzschild time of a radial geodesic from rest at R0
    (e.g. MTW Eq. 31.10); the logarithms of T and of the tortoise radius combine into a
    form regular across R = 2.
    """
    b = math.sqrt(0.5 * R0 - 1.0)
    x = math.tan(0.5 * eta)
    R = 0.5 * R0 * (1.0 + math.cos(eta))
    return (2.0 * (2.0 * math.log(b + x) - math.log(1.0 + x * x))
            + 2.0 * b * (eta + 0.25 * R0 * (eta + math.sin(eta))) + R)


@njit(cache=True)
def _slice(eta_c, chi_s, a_m, R0, label_nodes, xi_nodes, zeta_nodes, u_nodes):
    """Everything about the maximal slice with central conformal time eta_c (M = 1).

    Returns (scalars (_NSCAL,), label table (_NF_LAB, nl), interior table (_NF_IN, ni),
    near-exterior table (_NF_EX, nz), far-exterior table (_NF_EX, nu)).
    Node arrays: label_nodes = chi / chi_s, xi_nodes = r / r_s (interior),
    zeta_nodes = ln(r / r_s) / ln(r_b / r_s) (near), u_nodes = r_b / r (far).
    """
    sc = np.zeros(_NSCAL)
    lab = np.zeros((_NF_LAB, label_nodes.shape[0]))
    tin = np.zeros((_NF_IN, xi_nodes.shape[0]))
    tnear = np.zeros((_NF_EX, zeta_nodes.shape[0]))
    tfar = np.zeros((_NF_EX, u_nodes.shape[0]))
    sc[_S_ETA] = eta_c
    ni, xi_s, yi, fi, st = _interior(eta_c, chi_s)
    if st != 0:
        sc[_S_STATUS] = 10 + st
        return sc, lab, tin, tnear, tfar
    y = yi[ni - 1]
    fsurf = fi[ni - 1]
    H = y[0]
    p = y[1]
    J = y[2]
    q = y[3]
    T = math.tan(0.5 * H)
    w = math.sqrt(1.0 + p * p)
    sn = math.sin(chi_s)
    cs = math.cos(chi_s)
    a = 0.5 * a_m * (1.0 + math.cos(H))
    Rs = a * sn
    G_s = w * cs - T * p * sn
    U_s = p * cs - T * sn * w
    C = U_s * Rs * Rs
    if not _exterior_valid(C, Rs) or G_s <= 0.0:
        sc[_S_STATUS] = 20
        return sc, lab, tin, tnear, tfar
    # ---- exterior near the body, X = ln(r / r_s) from 0 to X_b (R = R_b)
    Rb = 1.5 * (Rs + 3.0)
    par = np.empty(2)
    par[0] = C
    par[1] = Rb
    ye = np.zeros(5)
    ye[0] = Rs
    ye[1] = G_s
    nn, xn, yn, fn, st = _integrate(_NEAR, par, 0.0, ye, 1e6, 1e-3, Rb, 0.0025)
    if st != 0:
        sc[_S_STATUS] = 30 + st
        return sc, lab, tin, tnear, tfar
    Xb = xn[nn - 1]
    yb = yn[nn - 1]
    # ---- far exterior, s = R_b / R from 0 (infinity) to 1
    nf, xf, yf, ff, st = _integrate(_FAR, par, 0.0, np.zeros(4), 1.0, 1e-2, 0.0, 1.0 / 256.0)
    if st != 0:
        sc[_S_STATUS] = 40 + st
        return sc, lab, tin, tnear, tfar
    L_b = yf[nf - 1, 0]
    T_b = yf[nf - 1, 1]
    I2_b = yf[nf - 1, 2]
    J4_b = yf[nf - 1, 3]
    I2_s = I2_b + yb[3]
    # ---- time at infinity: t = v(R_b) - R_b + 2 ln(2/R_b) + T_B
    v_s = _surface_v(H, R0)
    t = v_s + yb[2] - Rb + 2.0 * math.log(2.0 / Rb) + T_b
    # ---- lapse matching at the surface: lambda n = N, lambda n' = dN/dl
    n_s = a * J * w
    dn_s = -T * p * J * w + q / w + J * p * fsurf[1]
    Gp = 1.0 / (Rs * Rs) - 2.0 * C * C / Rs ** 5
    # lambda n_s - k G_s I2_s = G_s ;  lambda dn_s - k (Gp I2_s - 1/(Rs^2 G_s)) = Gp
    a11 = n_s
    a12 = -G_s * I2_s
    a21 = dn_s
    a22 = -(Gp * I2_s - 1.0 / (Rs * Rs * G_s))
    det = a11 * a22 - a12 * a21
    lam = (G_s * a22 - a12 * Gp) / det
    k = (a11 * Gp - a21 * G_s) / det
    # ---- isotropic radii
    lnr_b = math.log(Rb) + L_b
    lnr_s = lnr_b - Xb
    lnr_shift = lnr_s - math.log(math.tan(0.5 * chi_s)) - y[4]
    J4_s = J4_b + I2_s * (1.0 / Rs ** 3 - 1.0 / Rb ** 3) / 3.0 - yb[4]
    nr_over_r_s = 3.0 * C * (1.0 / (3.0 * Rs ** 3) + k * J4_s)
    S_s = y[5]
    rho0 = 3.0 / (4.0 * math.pi * R0 ** 3)
    sc[_S_T] = t
    sc[_S_LAM] = lam
    sc[_S_K] = k
    sc[_S_C] = C
    sc[_S_RS] = Rs
    sc[_S_RSISO] = math.exp(lnr_s)
    sc[_S_RB] = Rb
    sc[_S_RBISO] = math.exp(lnr_b)
    sc[_S_XB] = Xb
    sc[_S_HS] = H
    sc[_S_GS] = G_s
    sc[_S_NC] = lam * 0.5 * a_m * (1.0 + math.cos(eta_c))
    sc[_S_NS] = lam * n_s
    sc[_S_DNDL_IN] = lam * dn_s
    sc[_S_DNDL_OUT] = Gp * (1.0 + k * I2_s) - k / (Rs * Rs * G_s)
    sc[_S_SHIFT_C] = nr_over_r_s + lam * S_s
    sc[_S_VS] = v_s
    sc[_S_I2S] = I2_s
    sc[_S_US] = U_s
    sc[_S_JS] = J
    sc[_S_NRS] = nr_over_r_s
    out = np.empty(max(_NF_IN, _NF_EX))
    ystate = np.empty(6)
    # ---- tracer (label) table: chi = x chi_s
    for j in range(label_nodes.shape[0]):
        chi = label_nodes[j] * chi_s
        _hermite(xi_s, yi, fi, ni, chi, ystate)
        if chi == 0.0:
            lab[0, j] = 0.0
        else:
            lab[0, j] = math.tan(0.5 * chi) * math.exp(ystate[4] + lnr_shift - lnr_s)
        lab[1, j] = ystate[0]
        lab[2, j] = ystate[1]
        lab[3, j] = ystate[2]
    # ---- interior field table at xi = r / r_s: Newton on ln tan(chi/2) + L(chi)
    ts = math.tan(0.5 * chi_s)
    for j in range(xi_nodes.shape[0]):
        xi = xi_nodes[j]
        if xi <= 0.0:
            chi = 0.0
            _hermite(xi_s, yi, fi, ni, 0.0, ystate)
        else:
            target = math.log(xi * ts) + y[4]
            chi = 2.0 * math.atan(xi * ts)
            for _ in range(50):
                _hermite(xi_s, yi, fi, ni, chi, ystate)
                g = math.log(math.tan(0.5 * chi)) + ystate[4] - target
                wv = math.sqrt(1.0 + ystate[1] ** 2)
                dchi = g * math.sin(chi) * wv
                chi -= dchi
                if chi > chi_s:
                    chi = chi_s
                if abs(dchi) < 1e-15 * chi_s:
                    break
            _hermite(xi_s, yi, fi, ni, chi, ystate)
        _interior_fields(chi, ystate, a_m, rho0, lam, lnr_shift, nr_over_r_s, S_s, out)
        for i in range(_NF_IN):
            tin[i, j] = out[i]
    # ---- near exterior table at X = zeta X_b
    yst = np.empty(5)
    for j in range(zeta_nodes.shape[0]):
        X = zeta_nodes[j] * Xb
        _hermite(xn, yn, fn, nn, X, yst)
        I2 = I2_s - yst[3]
        J4 = J4_b + I2_s * (1.0 / yst[0] ** 3 - 1.0 / Rb ** 3) / 3.0 - (yb[4] - yst[4])
        _exterior_fields(yst[0], yst[1], I2, J4, C, k, math.exp(lnr_s + X), out)
        for i in range(_NF_EX):
            tnear[i, j] = out[i]
    # ---- far exterior table at u = r_b / r: Newton on ln s - L(s) = ln u - L_b
    ysf = np.empty(4)
    rbi = math.exp(lnr_b)
    for j in range(u_nodes.shape[0]):
        u = u_nodes[j]
        if u <= 0.0:
            # spatial infinity: limits of the scaled far-field quantities (see below)
            tfar[0, j] = (k - 1.0) / rbi
            tfar[1, j] = 1.0 / rbi
            tfar[2, j] = C / rbi ** 2
            tfar[3, j] = (1.0 - k) / rbi ** 2
            tfar[4, j] = -1.0 / rbi ** 2
            tfar[5, j] = -2.0 * C / rbi ** 3
            tfar[6, j] = 2.0 * C / rbi ** 3
            tfar[7, j] = 1.0
            continue
        s = u * math.exp(-L_b)
        target = math.log(u) - L_b
        for _ in range(50):
            _hermite(xf, yf, ff, nf, s, ysf)
            g = math.log(s) - ysf[0] - target
            uu = s / Rb
            G = math.sqrt(1.0 - 2.0 * uu + C * C * uu ** 4)
            ds = g * s * G
            s -= ds
            if s > 1.0:
                s = 1.0
            if abs(ds) < 1e-15:
                break
        _hermite(xf, yf, ff, nf, s, ysf)
        R = Rb / s
        uu = s / Rb
        G = math.sqrt(1.0 - 2.0 * uu + C * C * uu ** 4)
        r = R * math.exp(ysf[0])
        _exterior_fields(R, G, ysf[2], ysf[3], C, k, r, out)
        # far field scaled by powers of u = r_b / r (smooth, O(1) as u -> 0):
        # N - 1, A - 1 ~ u; N^r, dN/dr, dA/dr ~ u^2; dN^r/dr, K ~ u^3; R / r -> 1
        tfar[0, j] = (out[0] - 1.0) / u
        tfar[1, j] = (out[1] - 1.0) / u
        tfar[2, j] = out[2] / u ** 2
        tfar[3, j] = out[3] / u ** 2
        tfar[4, j] = out[4] / u ** 2
        tfar[5, j] = out[5] / u ** 3
        tfar[6, j] = out[6] / u ** 3
        tfar[7, j] = out[7] / r
    return sc, lab, tin, tnear, tfar


def _unscale_far(vals, u, r):
    """Undo the far-table scaling of :func:`_slice` (u = r_b / r, r the conformal radius)."""
    return [1.0 + u * vals[0], 1.0 + u * vals[1], u**2 * vals[2], u**2 * vals[3],
            u**2 * vals[4], u**3 * vals[5], u**3 * vals[6], r * vals[7]]
