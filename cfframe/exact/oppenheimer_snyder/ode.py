"""The ODE engine of the Oppenheimer-Snyder slices: compiled kernels (numba, M = 1).

The right-hand sides of the three slice ODEs (interior in chi, near exterior in
``X = ln(r / r_s)``, far exterior in ``s = R_b / R``; :func:`_rhs`), one Dormand-Prince 5(4)
step (:func:`_dp_step`), the adaptive integrator storing every accepted step
(:func:`_integrate`, rtol 1e-12) and its cubic Hermite dense output (:func:`_hermite`).
The slices built from these integrations are in :mod:`.slices`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# ---------------------------------------------------------------------------------------
# compiled kernels (M = 1)
# ---------------------------------------------------------------------------------------

_INTERIOR, _NEAR, _FAR = 0, 1, 2
_RTOL, _ATOL = 1e-12, 1e-14
_MAXSTEPS = 20000

# Dormand-Prince 5(4) tableau
_C2, _C3, _C4, _C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0,
                                -5103.0 / 18656.0)
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
# b - b* (error estimate), b* the embedded 4th-order weights
_E1 = _B1 - 5179.0 / 57600.0
_E3 = _B3 - 7571.0 / 16695.0
_E4 = _B4 - 393.0 / 640.0
_E5 = _B5 + 92097.0 / 339200.0
_E6 = _B6 - 187.0 / 2100.0
_E7 = -1.0 / 40.0


@njit(cache=True)
def _rhs(kind, x, y, par, f):
    """Right-hand sides of the three slice ODEs (M = 1).

    interior (x = chi):  y = H, p, J, q, L, S with J = dH/d eta_c, q = dp/d eta_c,
        L = ln r - ln tan(chi/2) + const, S = int 3 J U / sin^2 chi (shift integral / lambda)
    near exterior (x = X = ln r/r_s):  y = R, Gamma, v, I2c = int dR/(R^2 Gamma^3),
        P2 = int I2c dR / R^4 (both from the surface outward); par = (C,)
    far exterior (x = s = R_b / R):  y = L = ln(r/R), T = int (dv/dR - 1 - 2/R) dR,
        I2, J4 = int I2 / R^4 dR (all from infinity inward); par = (C, R_b)
    """
    if kind == 0:
        H = y[0]
        p = y[1]
        J = y[2]
        q = y[3]
        T = math.tan(0.5 * H)
        dT = 0.5 * (1.0 + T * T)
        if x == 0.0:
            f[0] = 0.0
            f[1] = T
            f[2] = 0.0
            f[3] = dT
            f[4] = 0.0
            f[5] = 0.0
            return
        w = math.sqrt(1.0 + p * p)
        sn = math.sin(x)
        cs = math.cos(x)
        cot = cs / sn
        f[0] = p / w
        f[1] = -2.0 * cot * p + 3.0 * T * w
        f[2] = q / (w * w * w)
        f[3] = -2.0 * cot * q + 3.0 * dT * J * w + 3.0 * T * p * q / w
        f[4] = -p * p / (w * (1.0 + w) * sn)
        U = p * cs - T * sn * w
        f[5] = 3.0 * J * U / (sn * sn)
    elif kind == 1:
        C = par[0]
        R = y[0]
        G = y[1]
        R3 = R * R * R
        f[0] = R * G
        f[1] = 1.0 / R - 2.0 * C * C / (R3 * R)
        f[2] = R / (G - C / (R * R))
        f[3] = 1.0 / (R * G * G)
        f[4] = G * y[3] / R3
    else:
        C = par[0]
        Rb = par[1]
        u = x / Rb
        g2 = 1.0 - 2.0 * u + C * C * u * u * u * u
        if g2 <= 0.0:
            g2 = 1e-300
        G = math.sqrt(g2)
        f[0] = (-2.0 + C * C * u * u * u) / (G * (G + 1.0)) / Rb
        f[1] = (4.0 / (1.0 - 2.0 * u) + C / (G * (1.0 - 2.0 * u))) / Rb
        f[2] = 1.0 / (Rb * G * G * G)
        f[3] = y[2] * u * u / Rb


@njit(cache=True)
def _dp_step(kind, par, x, y, f1, h, ynew, fnew, err):
    """One Dormand-Prince 5(4) step (FSAL: f1 = f(x, y)); returns the scaled error norm."""
    m = y.shape[0]
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    k5 = np.empty(m)
    k6 = np.empty(m)
    tmp = np.empty(m)
    for i in range(m):
        tmp[i] = y[i] + h * _A21 * f1[i]
    _rhs(kind, x + _C2 * h, tmp, par, k2)
    for i in range(m):
        tmp[i] = y[i] + h * (_A31 * f1[i] + _A32 * k2[i])
    _rhs(kind, x + _C3 * h, tmp, par, k3)
    for i in range(m):
        tmp[i] = y[i] + h * (_A41 * f1[i] + _A42 * k2[i] + _A43 * k3[i])
    _rhs(kind, x + _C4 * h, tmp, par, k4)
    for i in range(m):
        tmp[i] = y[i] + h * (_A51 * f1[i] + _A52 * k2[i] + _A53 * k3[i] + _A54 * k4[i])
    _rhs(kind, x + _C5 * h, tmp, par, k5)
    for i in range(m):
        tmp[i] = y[i] + h * (_A61 * f1[i] + _A62 * k2[i] + _A63 * k3[i] + _A64 * k4[i]
                             + _A65 * k5[i])
    _rhs(kind, x + h, tmp, par, k6)
    for i in range(m):
        ynew[i] = y[i] + h * (_B1 * f1[i] + _B3 * k3[i] + _B4 * k4[i] + _B5 * k5[i]
                              + _B6 * k6[i])
    _rhs(kind, x + h, ynew, par, fnew)
    s = 0.0
    for i in range(m):
        e = h * (_E1 * f1[i] + _E3 * k3[i] + _E4 * k4[i] + _E5 * k5[i] + _E6 * k6[i]
                 + _E7 * fnew[i])
        sc = _ATOL + _RTOL * max(abs(y[i]), abs(ynew[i]))
        err[i] = e
        s += (e / sc) ** 2
    return math.sqrt(s / m)


@njit(cache=True)
def _integrate(kind, par, x0, y0, x1, h0, stop_value, hmax):
    """Adaptive DP5(4) from x0 to x1 (> x0), storing every accepted step.

    If ``kind == _NEAR`` the integration stops where y[0] (the areal radius) reaches
    ``stop_value`` (located by Newton on the step length); steps never exceed ``hmax`` (the
    cubic Hermite dense output is then accurate to ~1e-13).  Returns (n, xs, ys, fs, status):
    status 0 ok, 1 too many steps, 2 invalid state (interior p or H out of range, Gamma <= 0).
    """
    m = y0.shape[0]
    xs = np.empty(_MAXSTEPS + 1)
    ys = np.empty((_MAXSTEPS + 1, m))
    fs = np.empty((_MAXSTEPS + 1, m))
    y = y0.copy()
    f = np.empty(m)
    _rhs(kind, x0, y, par, f)
    xs[0] = x0
    ys[0] = y
    fs[0] = f
    n = 1
    x = x0
    h = min(h0, x1 - x0)
    ynew = np.empty(m)
    fnew = np.empty(m)
    err = np.empty(m)
    while True:
        if n > _MAXSTEPS - 2:
            return n, xs, ys, fs, 1
        last = False
        if x + h >= x1:
            h = x1 - x
            last = True
        en = _dp_step(kind, par, x, y, f, h, ynew, fnew, err)
        bad = False
        for i in range(m):
            if not math.isfinite(ynew[i]):
                bad = True
        if kind == _INTERIOR and (abs(ynew[1]) > 1e8 or ynew[0] >= math.pi):
            bad = True
        if kind == _NEAR and ynew[1] <= 0.0:
            bad = True
        if bad and h < 1e-14 * max(1.0, abs(x)):
            return n, xs, ys, fs, 2
        if bad or en > 1.0:
            fac = 0.2 if bad else max(0.2, 0.9 * en ** -0.2)
            h *= fac
            continue
        if kind == _NEAR and ynew[0] >= stop_value:
            # land exactly on R = stop_value: Newton on the step length
            hs = h * (stop_value - y[0]) / (ynew[0] - y[0])
            for _ in range(30):
                _dp_step(kind, par, x, y, f, hs, ynew, fnew, err)
                dh = (ynew[0] - stop_value) / fnew[0]
                hs -= dh
                if abs(dh) <= 1e-15 * max(1.0, abs(hs)):
                    break
            _dp_step(kind, par, x, y, f, hs, ynew, fnew, err)
            x = x + hs
            xs[n] = x
            ys[n] = ynew
            fs[n] = fnew
            n += 1
            return n, xs, ys, fs, 0
        x = x1 if last else x + h
        y[:] = ynew
        f[:] = fnew
        xs[n] = x
        ys[n] = y
        fs[n] = f
        n += 1
        if last:
            if kind == _NEAR:
                return n, xs, ys, fs, 1
            return n, xs, ys, fs, 0
        h *= min(5.0, max(0.2, 0.9 * en ** -0.2 if en > 0 else 5.0))
        if h > hmax:
            h = hmax


@njit(cache=True)
def _hermite(xs, ys, fs, n, x, out):
    """Cubic Hermite dense output of a stored integration at x (clamped to the range)."""
    if x <= xs[0]:
        out[:] = ys[0]
        return
    if x >= xs[n - 1]:
        out[:] = ys[n - 1]
        return
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    h = xs[hi] - xs[lo]
    s = (x - xs[lo]) / h
    h00 = (1.0 + 2.0 * s) * (1.0 - s) ** 2
    h10 = s * (1.0 - s) ** 2
    h01 = s * s * (3.0 - 2.0 * s)
    h11 = s * s * (s - 1.0)
    for i in range(ys.shape[1]):
        out[i] = (h00 * ys[lo, i] + h10 * h * fs[lo, i] + h01 * ys[hi, i]
                  + h11 * h * fs[hi, i])
