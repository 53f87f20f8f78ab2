"""The public Oppenheimer-Snyder solution: :class:`OppenheimerSnyder`.

The facade over the slices (:mod:`.slices`) and their tables (:mod:`.tables`): closed
forms, the slice at a given maximal time, the horizons, the lazily built tables, tracers
and the interpolated (``fields``, ``matter``, ``metric_at_points``) or direct
(``fields_direct``) fields.  Physics and numerics: the package docstring
(:mod:`cfframe.exact.oppenheimer_snyder`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import make_interp_spline

from ...interfaces import MetricAtPoints
from .slices import (
    _S_C,
    _S_DNDL_IN,
    _S_DNDL_OUT,
    _S_ETA,
    _S_GS,
    _S_HS,
    _S_K,
    _S_LAM,
    _S_NC,
    _S_NS,
    _S_RBISO,
    _S_RS,
    _S_RSISO,
    _S_SHIFT_C,
    _S_STATUS,
    _S_T,
    _S_US,
    _S_XB,
    SCHWARZSCHILD_LIMIT_C,
    _exterior_valid,
    _slice,
    _surface_state,
    _unscale_far,
)
from .tables import _Table

# ---------------------------------------------------------------------------------------
# the public solution
# ---------------------------------------------------------------------------------------

#: points within this relative distance outside r_s count as the (closed) interior, so that
#: tracers on the surface see the dust there despite round-off in r_s
_SURFACE_TOL = 1e-9

_FIELD_KEYS = ("lapse", "conformal_factor", "shift_r", "d_lapse_dr", "d_conformal_factor_dr",
               "d_shift_r_dr", "extrinsic_curvature_rr")
_MATTER_KEYS = ("rho", "lorentz_factor", "proper_velocity")


def _as_float_array(x, name):
    arr = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"OppenheimerSnyder: {name} must be finite")
    return arr


class OppenheimerSnyder:
    """Exact collapse of a uniform dust ball from rest, maximal slicing, isotropic coordinates.

    Parameters
    ----------
    adm_mass : float
        ADM mass M (all lengths and times scale with it).
    areal_radius : float
        Initial areal (Schwarzschild) radius R0 of the surface, > 2M.
    t_max : float, optional
        Latest maximal-slicing time tabulated (in the same units as M).  Default: the time
        at which the central lapse has fallen to ``lapse_floor``.
    lapse_floor : float
        Central lapse at the default ``t_max`` (default 1e-4).
    time_resolution : float
        Tabulated slices are spaced so that ln N_c, ln r_s and eta_c change by at most this
        much between neighbours (and by at most 1/200 of the free-fall time); the default
        0.05 gives ~0.1 M spacing in the final collapse of the lapse (e-folding 1.84 M).
    n_label, n_radial : int
        Nodes of the tracer (comoving) and field (radial) tables.

    Notes
    -----
    Time t is maximal-slicing coordinate time with N -> 1 at spatial infinity; t = 0 is the
    moment of time symmetry.  The shift is in the paper's sign (Eq. 2: N^i = -beta^i), so a
    comoving shell moves with ``dr/dt = N^r + N v / A`` (Eq. 7), v the proper velocity
    relative to the Eulerian observers.  Tables are built lazily on first use of an
    interpolating method; ``fields_direct`` and ``horizon_times`` need no table.
    """

    def __init__(self, adm_mass: float = 1.0, areal_radius: float = 10.0, *,
                 t_max: float | None = None, lapse_floor: float = 1e-4,
                 time_resolution: float = 0.05, n_label: int = 97, n_radial: int = 97):
        if not (adm_mass > 0 and math.isfinite(adm_mass)):
            raise ValueError(f"OppenheimerSnyder: adm_mass = {adm_mass} must be > 0")
        if not (areal_radius > 2.0 * adm_mass and math.isfinite(areal_radius)):
            raise ValueError(f"OppenheimerSnyder: areal_radius = {areal_radius} must exceed "
                             f"2 adm_mass = {2 * adm_mass}")
        if not 0 < lapse_floor < 1:
            raise ValueError(f"OppenheimerSnyder: lapse_floor = {lapse_floor} must be in (0, 1)")
        self.adm_mass = float(adm_mass)
        self.areal_radius = float(areal_radius)
        self._R0 = self.areal_radius / self.adm_mass          # M = 1 units
        self.chi_surface = math.asin(math.sqrt(2.0 / self._R0))
        self._am = self._R0 / math.sin(self.chi_surface)
        self._lapse_floor = float(lapse_floor)
        self._t_max_request = None if t_max is None else float(t_max) / self.adm_mass
        if not 0 < time_resolution <= 1:
            raise ValueError(f"OppenheimerSnyder: time_resolution = {time_resolution} must be "
                             "in (0, 1]")
        self._time_resolution = float(time_resolution)
        self._label_nodes = np.linspace(0.0, 1.0, int(n_label))
        self._xi_nodes = np.linspace(0.0, 1.0, int(n_radial))
        self._zeta_nodes = np.linspace(0.0, 1.0, int(n_radial))
        self._u_nodes = np.linspace(0.0, 1.0, int(n_radial) // 2 + 1)
        self._empty = np.zeros(0)
        self._slice_nodes = (self._label_nodes, self._xi_nodes, self._zeta_nodes,
                             self._u_nodes)
        self._eta_limit = None
        self._family_end = None
        self._tables = None

    # ---------------------------------------------------------------- closed forms
    @property
    def max_scale_factor(self) -> float:
        """a_m = R0 / sin chi_s = 2 M / sin^3 chi_s (Eq. 83)."""
        return self._am * self.adm_mass

    @property
    def initial_conformal_radius(self) -> float:
        """Conformal surface radius at t = 0, Eq. (85): (R0 - M + sqrt(R0 (R0 - 2M))) / 2."""
        R0, M = self.areal_radius, self.adm_mass
        return 0.5 * (R0 - M + math.sqrt(R0 * (R0 - 2.0 * M)))

    @property
    def initial_density(self) -> float:
        """Uniform rest-mass density at t = 0: 3 M / (4 pi R0^3)."""
        return 3.0 * self.adm_mass / (4.0 * math.pi * self.areal_radius ** 3)

    @property
    def baryon_mass(self) -> float:
        """Rest mass: rho x proper volume = (3M/4)(2 chi_s - sin 2 chi_s) / sin^3 chi_s."""
        x = self.chi_surface
        return 0.75 * self.adm_mass * (2.0 * x - math.sin(2.0 * x)) / math.sin(x) ** 3

    @property
    def crunch_proper_time(self) -> float:
        """Proper time of every shell from rest to R = 0: pi a_m / 2 = (pi/2) sqrt(R0^3/2M)."""
        return 0.5 * math.pi * self.max_scale_factor

    def comoving_label(self, r0):
        """Comoving chi of the shell at initial conformal radius r0 (inverse of Eq. 87)."""
        r0 = _as_float_array(r0, "r0")
        rs = self.initial_conformal_radius
        if np.any(r0 < 0) or np.any(r0 > rs * (1 + 1e-12)):
            raise ValueError(f"OppenheimerSnyder: r0 must lie in [0, r_s = {rs:.6g}]")
        return 2.0 * np.arctan(np.minimum(r0 / rs, 1.0) * math.tan(0.5 * self.chi_surface))

    def initial_radius(self, chi):
        """Initial conformal radius of the shell chi: r_s tan(chi/2)/tan(chi_s/2) (Eq. 87)."""
        chi = _as_float_array(chi, "chi")
        return self.initial_conformal_radius * np.tan(0.5 * chi) / math.tan(
            0.5 * self.chi_surface)

    def conformal_time_of_proper_time(self, tau):
        """eta(tau) of a comoving shell: tau = (a_m/2)(eta + sin eta), inverted by Newton."""
        tau = _as_float_array(tau, "tau") / (0.5 * self.max_scale_factor)
        eta = 0.5 * tau                  # eta + sin eta ~ 2 eta; Newton below
        for _ in range(60):
            d = (eta + np.sin(eta) - tau) / (1.0 + np.cos(eta) + 1e-300)
            eta = np.clip(eta - d, 0.0, math.pi)
        return eta

    # ---------------------------------------------------------------- slices
    def _slice_raw(self, eta_c, label=None, xi=None, zeta=None, u=None):
        e = self._empty
        return _slice(float(eta_c), self.chi_surface, self._am, self._R0,
                      e if label is None else np.ascontiguousarray(label, dtype=float),
                      e if xi is None else np.ascontiguousarray(xi, dtype=float),
                      e if zeta is None else np.ascontiguousarray(zeta, dtype=float),
                      e if u is None else np.ascontiguousarray(u, dtype=float))

    def _scalars(self, eta_c):
        sc = self._slice_raw(eta_c)[0]
        if sc[_S_STATUS] != 0:
            raise RuntimeError(f"OppenheimerSnyder: slice eta_c = {eta_c!r} failed "
                               f"(status {int(sc[_S_STATUS])})")
        return sc

    @property
    def eta_limit(self) -> float:
        """Central conformal time of the limiting maximal slice (t -> infinity)."""
        if self._eta_limit is None:
            self._eta_limit = self._find_eta_limit()
        return self._eta_limit

    def _valid(self, eta_c):
        st, H, J, G, U = _surface_state(eta_c, self.chi_surface)
        if st != 0:
            return False
        Rs = 0.5 * self._am * (1.0 + math.cos(H)) * math.sin(self.chi_surface)
        return G > 0 and _exterior_valid(U * Rs * Rs, Rs)

    def _find_eta_limit(self):
        # scan upward (validity is lost first at the limit slice, may return beyond it)
        step = 0.01
        eta = 0.0
        while self._valid(eta + step):
            eta += step
            if eta + step >= math.pi:
                raise RuntimeError("OppenheimerSnyder: no limiting slice found")
        lo, hi = eta, eta + step
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if self._valid(mid):
                lo = mid
            else:
                hi = mid
            if hi - lo < 4e-16:
                break
        # what ends the family: the limiting slice (exterior Gamma^2 acquires a double root
        # at R = 3M/2) or, for compact balls (R0 below 4.19 M), dR/dl -> 0 at the surface
        # first: the slices then continue through a minimal surface outside the dust, which
        # this construction (exterior R increasing outward) does not follow
        st, H, J, G, U = _surface_state(lo, self.chi_surface)
        Rs = 0.5 * self._am * (1.0 + math.cos(H)) * math.sin(self.chi_surface)
        at_limit = abs(abs(U) * Rs * Rs / SCHWARZSCHILD_LIMIT_C - 1.0) < 1e-4
        self._family_end = "limit" if at_limit else "throat"
        return lo

    @property
    def family_end(self) -> str:
        """``"limit"``: the slices reach the limiting maximal slice (the lapse collapses);
        ``"throat"``: dR/dl vanishes at the surface first (compact balls, R0 below 4.19 M),
        and the solution is only available for t before that (give ``t_max``)."""
        _ = self.eta_limit          # computed together with the family's end
        return self._family_end

    def _eta_at_time(self, t_hat, eta_guess=None):
        """Central conformal time of the slice at maximal time t_hat (M = 1), Newton."""
        if t_hat == 0.0:
            return 0.0
        sign = 1.0 if t_hat > 0 else -1.0
        t_hat = abs(t_hat)
        lo, hi = 0.0, self.eta_limit
        eta = 0.5 * hi if eta_guess is None else min(abs(eta_guess), hi * (1 - 1e-15))
        for _ in range(200):
            sc = self._scalars(eta)
            f = sc[_S_T] - t_hat
            if f > 0:
                hi = min(hi, eta)
            else:
                lo = max(lo, eta)
            new = eta - f * sc[_S_LAM]
            if not (lo < new < hi):
                new = 0.5 * (lo + hi)
            # t(eta_c) carries ~1e-10 noise from the adaptive steps on the late slices
            if abs(f) < 1e-11 * max(1.0, t_hat) or hi - lo < 8e-16 * hi:
                return sign * eta
            eta = new
        raise RuntimeError(f"OppenheimerSnyder: no slice found at t = {t_hat}")

    def _time_of_eta(self, eta_c):
        if eta_c < 0:
            return -self._time_of_eta(-eta_c)
        if eta_c == 0:
            return 0.0
        return float(self._scalars(eta_c)[_S_T])

    # ---------------------------------------------------------------- horizons
    @property
    def horizon_conformal_times(self) -> tuple[float, float]:
        """(eta_0, eta_h): the event horizon leaves the centre at eta_0 and meets the surface
        at eta_h, where the surface crosses R = 2M: cos eta_h = 4M/R0 - 1, eta_0 = eta_h - chi_s
        (outgoing radial null rays inside have d chi = d eta)."""
        eta_h = math.acos(4.0 / self._R0 - 1.0)
        return eta_h - self.chi_surface, eta_h

    def horizon_times(self) -> tuple[float, float]:
        """(t_centre, t_surface): maximal time at which the event horizon appears at the
        centre and at which it reaches (encloses) the cloud surface."""
        eta0, eta_h = self.horizon_conformal_times
        if eta0 >= self.eta_limit:
            raise RuntimeError("OppenheimerSnyder: the event horizon forms beyond the "
                               "limiting slice")
        t_c = self._time_of_eta(eta0) if eta0 >= 0 else -self._time_of_eta(-eta0)
        # surface: H(chi_s; eta_c) = eta_h, monotone in eta_c (dH_s/d eta_c = J_s > 0)
        lo, hi = max(eta0, 0.0) if eta0 > 0 else -eta_h, self.eta_limit
        st, H_hi, _, _, _ = _surface_state(hi, self.chi_surface)
        if H_hi <= eta_h:
            raise RuntimeError("OppenheimerSnyder: the horizon does not reach the surface "
                               "before the limiting slice")
        eta = 0.5 * (lo + hi)
        for _ in range(200):
            st, H, J, _, _ = _surface_state(eta, self.chi_surface)
            f = H - eta_h
            if f > 0:
                hi = eta
            else:
                lo = eta
            new = eta - f / J
            if not (lo < new < hi):
                new = 0.5 * (lo + hi)
            if abs(f) < 1e-14 or hi - lo < 1e-16:
                break
            eta = new
        t_s = self._time_of_eta(eta) if eta >= 0 else -self._time_of_eta(-eta)
        return t_c * self.adm_mass, t_s * self.adm_mass

    # ---------------------------------------------------------------- tables
    @property
    def t_max(self) -> float:
        """Latest tabulated maximal time (the lapse collapses towards the limiting slice)."""
        return self._build()["t_max"] * self.adm_mass

    def _default_t_max(self):
        # central lapse N_c = lambda a(eta_c): bisection on log N_c
        lo, hi = 0.0, self.eta_limit
        if self.family_end == "throat":
            t_end = self._time_of_eta(hi) * self.adm_mass
            raise ValueError(f"OppenheimerSnyder: areal_radius = {self.areal_radius}: the "
                             "maximal slices develop a minimal surface at the dust surface at "
                             f"t = {t_end:.6g} (not followed); give t_max below it")
        target = math.log(self._lapse_floor)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            sc = self._scalars(mid)
            if math.log(sc[_S_NC]) > target:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-15:
                break
        return float(self._scalars(lo)[_S_T])

    def _build(self):
        if self._tables is not None:
            return self._tables
        t_end = self._default_t_max() if self._t_max_request is None else self._t_max_request
        if t_end <= 0:
            raise ValueError("OppenheimerSnyder: t_max must be > 0")
        nodes = self._slice_nodes
        # march in t: spacing from the rates of change of the last two slices
        h_max = self.crunch_proper_time / self.adm_mass / 200.0
        eps = self._time_resolution
        ts = [0.0]
        etas = [0.0]
        recs = [self._slice_raw(0.0, *nodes)]
        dt = 0.1 * h_max
        while ts[-1] < t_end:
            t_new = ts[-1] + dt
            if t_new > t_end - 0.3 * dt:
                t_new = t_end
            guess = etas[-1] + (t_new - ts[-1]) * recs[-1][0][_S_LAM]
            eta = self._eta_at_time(t_new, min(guess, 0.5 * (etas[-1] + self.eta_limit)))
            rec = self._slice_raw(eta, *nodes)
            if rec[0][_S_STATUS] != 0:
                raise RuntimeError(f"OppenheimerSnyder: slice at t = {t_new} failed "
                                   f"(status {int(rec[0][_S_STATUS])}); t_max too late?")
            a, b = recs[-1][0], rec[0]
            rate = max(abs(math.log(b[_S_NC] / a[_S_NC])),
                       abs(math.log(b[_S_RSISO] / a[_S_RSISO])),
                       abs(b[_S_ETA] - a[_S_ETA])) / (t_new - ts[-1])
            ts.append(t_new)
            etas.append(eta)
            recs.append(rec)
            dt = min(h_max, 1.5 * dt, eps / max(rate, 1e-300))
        ts = np.array(ts)
        etas = np.array(etas)
        n = len(ts) - 1
        if abs(recs[-1][0][_S_T] - t_end) > 1e-8 * max(1.0, t_end):
            raise ValueError(f"OppenheimerSnyder: t_max = {t_end * self.adm_mass} is beyond "
                             "the reachable maximal time")
        # mirror 6 slices to t < 0 (time symmetry: even fields even, shift/K/H/p odd)
        n_m = 6
        order = list(range(n_m, 0, -1)) + list(range(n + 1))
        sgn_t = np.array([-1.0] * n_m + [1.0] * (n + 1))
        t_nodes = np.array([ts[i] for i in order]) * sgn_t
        odd_in = np.array([0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0], dtype=bool)
        odd_ex = np.array([0, 0, 1, 0, 0, 1, 1, 0], dtype=bool)
        odd_lab = np.array([0, 1, 1, 0], dtype=bool)

        def stack(idx, odd):
            arr = np.array([recs[i][idx] for i in order])
            arr[:n_m][:, odd] *= -1.0
            return arr

        scal = np.array([recs[i][0] for i in order])
        lab = stack(1, odd_lab)
        tin = stack(2, odd_in)
        tnear = stack(3, odd_ex)
        tfar = stack(4, odd_ex)
        def spl2(x_nodes, table):
            return _Table(t_nodes, x_nodes, table)

        def spl1(values):
            return make_interp_spline(t_nodes, values, k=5)

        self._tables = {
            "t_max": t_end, "t_nodes": t_nodes, "eta": etas, "scalars": scal,
            "label": spl2(self._label_nodes, lab), "interior": spl2(self._xi_nodes, tin),
            "near": spl2(self._zeta_nodes, tnear), "far": spl2(self._u_nodes, tfar),
            "r_s": spl1(scal[:, _S_RSISO]), "R_s": spl1(scal[:, _S_RS]),
            "ln_rb_rs": spl1(scal[:, _S_XB]), "r_b": spl1(scal[:, _S_RBISO]),
            "C": spl1(scal[:, _S_C] * sgn_t), "lapse_c": spl1(scal[:, _S_NC]),
            "eta_c": spl1(scal[:, _S_ETA] * sgn_t),
        }
        return self._tables

    def _check_times(self, t_hat):
        tab = self._build()
        if np.any(t_hat < -1e-12) or np.any(t_hat > tab["t_max"] * (1 + 1e-12)):
            raise ValueError(f"OppenheimerSnyder: t must lie in [0, t_max = "
                             f"{tab['t_max'] * self.adm_mass:.6g}]")
        return tab

    # ---------------------------------------------------------------- tracers
    def _label_eval(self, t, r0, which):
        M = self.adm_mass
        t_hat, r0 = np.broadcast_arrays(_as_float_array(t, "t") / M, _as_float_array(r0, "r0"))
        tab = self._check_times(t_hat)
        x = self.comoving_label(r0) / self.chi_surface
        vals = tab["label"].eval(t_hat.ravel(), x.ravel(), [which])[0]
        return tab, t_hat, x, vals.reshape(x.shape)

    def tracer_radius(self, t, r0):
        """Conformal (isotropic) radius at time t of the shell initially at conformal radius r0.

        Vectorised, broadcasting t against r0.  ``r0`` in [0, initial_conformal_radius].
        """
        tab, t_hat, x, xi = self._label_eval(t, r0, 0)
        xi = np.clip(xi, 0.0, 1.0)      # the ends are exact (0 and r_s); no spline overshoot
        return xi * tab["r_s"](t_hat.ravel()).reshape(xi.shape) * self.adm_mass

    def tracer_conformal_time(self, t, r0):
        """FRW conformal time eta of the shell r0 on the slice t (H(chi; t))."""
        return self._label_eval(t, r0, 1)[3]

    def proper_time(self, t, r0):
        """Proper time elapsed on the shell r0 from t = 0 to the slice t: (a_m/2)(eta+sin eta)."""
        eta = self.tracer_conformal_time(t, r0)
        return 0.5 * self.max_scale_factor * (eta + np.sin(eta))

    def tracer_areal_radius(self, t, r0):
        """Areal radius a(eta) sin chi of the shell r0 on the slice t."""
        chi = self.comoving_label(r0)
        eta = self.tracer_conformal_time(t, r0)
        return 0.5 * self.max_scale_factor * (1.0 + np.cos(eta)) * np.sin(chi)

    def surface_radius(self, t):
        """(conformal, areal) radius of the cloud surface on the slice t."""
        t_hat = _as_float_array(t, "t") / self.adm_mass
        tab = self._check_times(t_hat)
        return (tab["r_s"](t_hat) * self.adm_mass, tab["R_s"](t_hat) * self.adm_mass)

    def central_lapse(self, t):
        """Lapse at the centre on the slice t."""
        t_hat = _as_float_array(t, "t") / self.adm_mass
        return self._check_times(t_hat)["lapse_c"](t_hat)

    def exterior_parameter(self, t):
        """C(t) of the exterior Schwarzschild maximal slice (K^r_r = 2C/R^3), units M^2."""
        t_hat = _as_float_array(t, "t") / self.adm_mass
        return self._check_times(t_hat)["C"](t_hat) * self.adm_mass ** 2

    # ---------------------------------------------------------------- fields
    def _regions(self, t_hat, r_hat, tab):
        rs = tab["r_s"](t_hat)
        inside = r_hat <= rs * (1.0 + _SURFACE_TOL)
        X = np.log(np.maximum(r_hat, 1e-300) / rs)
        Xb = tab["ln_rb_rs"](t_hat)
        near = ~inside & (X <= Xb)
        far = ~inside & ~near
        return rs, X, Xb, inside, near, far

    def _interp(self, t, r, with_matter):
        M = self.adm_mass
        t_hat, r_hat = np.broadcast_arrays(_as_float_array(t, "t") / M,
                                           _as_float_array(r, "r") / M)
        shape = r_hat.shape
        t_hat = t_hat.ravel()
        r_hat = r_hat.ravel()
        if np.any(r_hat < 0):
            raise ValueError("OppenheimerSnyder: radii must be >= 0")
        tab = self._check_times(t_hat)
        rs, X, Xb, inside, near, far = self._regions(t_hat, r_hat, tab)
        out = {k: np.empty(r_hat.shape) for k in _FIELD_KEYS + ("areal_radius",)}
        if with_matter:
            for k in _MATTER_KEYS:
                out[k] = np.zeros(r_hat.shape)
            out["lorentz_factor"][:] = 1.0
        keys_in = _FIELD_KEYS + _MATTER_KEYS + ("areal_radius",)
        keys_ex = _FIELD_KEYS + ("areal_radius",)
        if np.any(inside):
            xi = np.clip(r_hat[inside] / rs[inside], 0.0, 1.0)
            vals = tab["interior"].eval(t_hat[inside], xi)
            for i, key in enumerate(keys_in):
                if key in out:
                    out[key][inside] = vals[i]
        if np.any(near):
            zeta = np.clip(X[near] / Xb[near], 0.0, 1.0)
            vals = tab["near"].eval(t_hat[near], zeta)
            for i, key in enumerate(keys_ex):
                out[key][near] = vals[i]
        if np.any(far):
            u = np.clip(tab["r_b"](t_hat[far]) / r_hat[far], 0.0, 1.0)
            vals = tab["far"].eval(t_hat[far], u)
            for key, val in zip(keys_ex, _unscale_far(vals, u, r_hat[far])):
                out[key][far] = val
        return self._finish(out, shape, with_matter)

    def _finish(self, out, shape, with_matter):
        M = self.adm_mass
        scale = {"d_lapse_dr": 1 / M, "d_conformal_factor_dr": 1 / M, "d_shift_r_dr": 1 / M,
                 "extrinsic_curvature_rr": 1 / M, "areal_radius": M, "rho": 1 / M ** 2}
        res = {k: (v * scale.get(k, 1.0)).reshape(shape) for k, v in out.items()}
        if with_matter:
            A = res["conformal_factor"]
            W = res["lorentz_factor"]
            v = res["proper_velocity"]
            res["rho_star"] = W * A ** 3 * res["rho"]
            res["velocity_r"] = res["shift_r"] + res["lapse"] * v / A
            res["u_tilde_r"] = W * A * v
        return res

    def fields(self, t, r):
        """Metric fields at maximal time t and conformal radius r (interpolated; vectorised).

        Returns a dict of arrays (broadcast shape of t and r): ``lapse`` N,
        ``conformal_factor`` A, ``shift_r`` the radial shift N^r (paper sign, N^i = N^r x^i/r),
        ``d_lapse_dr``, ``d_conformal_factor_dr``, ``d_shift_r_dr``,
        ``extrinsic_curvature_rr`` K^r_r (mixed; K^theta_theta = -K^r_r/2, MTW sign as
        ERRATA Eq. 13) and ``areal_radius`` A r.
        """
        return self._interp(t, r, False)

    def matter(self, t, r):
        """Fields plus the dust at (t, r): ``rho`` (rest-mass density, 0 outside),
        ``lorentz_factor`` gamma_n = W, ``proper_velocity`` v relative to Eulerian observers,
        ``rho_star`` = gamma_n A^3 rho (Eq. 5), ``velocity_r`` dr/dt = N^r + N v / A (Eq. 7),
        ``u_tilde_r`` = u_r = W A v (radial covariant, dust h = 1; Eq. 10)."""
        return self._interp(t, r, True)

    def metric_at_points(self, t, positions) -> MetricAtPoints:
        """The exact CF metric at Cartesian positions (m, 3) at time t (scalar)."""
        x = np.asarray(positions, dtype=float).reshape(-1, 3)
        r = np.linalg.norm(x, axis=1)
        f = self.fields(np.full(r.shape, float(t)), r)
        with np.errstate(invalid="ignore", divide="ignore"):
            nhat = np.where(r[:, None] > 0, x / np.where(r > 0, r, 1.0)[:, None], 0.0)
        nr = f["shift_r"]
        with np.errstate(invalid="ignore", divide="ignore"):
            nr_over_r = np.where(r > 0, nr / np.where(r > 0, r, 1.0), f["d_shift_r_dr"])
        d_shift = (nr_over_r[:, None, None] * np.eye(3)[None]
                   + (f["d_shift_r_dr"] - nr_over_r)[:, None, None]
                   * nhat[:, :, None] * nhat[:, None, :])
        return MetricAtPoints(lapse=f["lapse"], conformal_factor=f["conformal_factor"],
                              shift=nr[:, None] * nhat, d_lapse=f["d_lapse_dr"][:, None] * nhat,
                              d_conformal_factor=f["d_conformal_factor_dr"][:, None] * nhat,
                              d_shift=d_shift)

    def fields_direct(self, t: float, r, with_matter: bool = True):
        """As :meth:`matter` (or :meth:`fields`) but computed on the slice at exactly time t
        (scalar), without tables: the reference for the interpolation error (~ms per call)."""
        M = self.adm_mass
        t_hat = float(t) / M
        if t_hat < 0:
            res = self.fields_direct(-t, r, with_matter)
            for k in ("shift_r", "d_shift_r_dr", "extrinsic_curvature_rr", "proper_velocity",
                      "velocity_r", "u_tilde_r"):
                if k in res:
                    res[k] = -res[k]
            return res
        r_hat = _as_float_array(r, "r") / M
        shape = r_hat.shape
        r_hat = r_hat.ravel()
        if np.any(r_hat < 0):
            raise ValueError("OppenheimerSnyder: radii must be >= 0")
        eta = self._eta_at_time(t_hat)
        sc = self._scalars(eta)
        rs, Xb, rb = sc[_S_RSISO], sc[_S_XB], sc[_S_RBISO]
        with np.errstate(divide="ignore"):
            X = np.log(r_hat / rs)
        inside = r_hat <= rs * (1.0 + _SURFACE_TOL)
        near = ~inside & (X <= Xb)
        far = ~inside & ~near
        rec = self._slice_raw(eta, None, np.clip(r_hat[inside] / rs, 0, 1),
                              np.clip(X[near] / Xb, 0, 1), np.clip(rb / r_hat[far], 0, 1))
        out = {k: np.empty(r_hat.shape) for k in _FIELD_KEYS + ("areal_radius",)}
        if with_matter:
            for k in _MATTER_KEYS:
                out[k] = np.zeros(r_hat.shape)
            out["lorentz_factor"][:] = 1.0
        keys_in = _FIELD_KEYS + _MATTER_KEYS + ("areal_radius",)
        keys_ex = _FIELD_KEYS + ("areal_radius",)
        for i, key in enumerate(keys_in):
            if key in out:
                out[key][inside] = rec[2][i]
        far_vals = _unscale_far(rec[4], np.clip(rb / r_hat[far], 0, 1), r_hat[far])
        for i, key in enumerate(keys_ex):
            out[key][near] = rec[3][i]
            out[key][far] = far_vals[i]
        return self._finish(out, shape, with_matter)

    def slice_summary(self, t: float) -> dict[str, float]:
        """Scalars of the slice at exactly time t: central conformal time ``eta_c``,
        ``lambda`` = d eta_c / dt, ``k`` (exterior lapse constant, = dC/dt), ``C``, surface
        areal/conformal radii, ``lapse_centre``, ``lapse_surface``, the surface dN/dl from
        inside and outside, ``shift_centre_over_r`` (N^r / r at r = 0), ``surface_eta``."""
        M = self.adm_mass
        sc = self._scalars(self._eta_at_time(float(t) / M))
        return {"t": sc[_S_T] * M, "eta_c": sc[_S_ETA], "lambda": sc[_S_LAM] / M,
                "k": sc[_S_K] * M, "C": sc[_S_C] * M ** 2, "areal_surface_radius": sc[_S_RS] * M,
                "conformal_surface_radius": sc[_S_RSISO] * M, "lapse_centre": sc[_S_NC],
                "lapse_surface": sc[_S_NS], "dlapse_dl_inside": sc[_S_DNDL_IN] / M,
                "dlapse_dl_outside": sc[_S_DNDL_OUT] / M,
                "shift_centre_over_r": sc[_S_SHIFT_C] / M, "surface_eta": sc[_S_HS],
                "surface_gamma": sc[_S_GS], "surface_U": sc[_S_US]}

    def event_horizon_radius(self, t):
        """Conformal radius of the event horizon on the slice t (nan before it forms).

        Inside the cloud the horizon is the outgoing null ray chi = eta - eta_0; outside it
        is R = 2M.  Found on the tables by bisection (vectorised over t).
        """
        t_hat = np.atleast_1d(_as_float_array(t, "t") / self.adm_mass).astype(float)
        tab = self._check_times(t_hat)
        eta0, eta_h = self.horizon_conformal_times
        chis = self.chi_surface
        out = np.full(t_hat.shape, np.nan)
        Hs = tab["label"].splines[1].ev(t_hat, np.ones_like(t_hat))
        Hc = tab["label"].splines[1].ev(t_hat, np.zeros_like(t_hat))
        # inside: g(x) = H(t, x chi_s) - x chi_s - eta0 changes sign on [0, 1]
        ins = (Hc >= eta0) & (Hs - chis <= eta0)
        if np.any(ins):
            lo = np.zeros(ins.sum())
            hi = np.ones(ins.sum())
            tt = t_hat[ins]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                g = tab["label"].splines[1].ev(tt, mid) - mid * chis - eta0
                lo = np.where(g > 0, mid, lo)
                hi = np.where(g > 0, hi, mid)
            x = 0.5 * (lo + hi)
            out[ins] = (tab["label"].splines[0].ev(tt, x) * tab["r_s"](tt))
        outs = Hs - chis > eta0
        if np.any(outs):
            tt = t_hat[outs]
            lo = np.zeros(outs.sum())
            hi = np.ones(outs.sum())
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                R = tab["near"].splines[7].ev(tt, mid)
                lo = np.where(R < 2.0, mid, lo)
                hi = np.where(R < 2.0, hi, mid)
            z = 0.5 * (lo + hi)
            out[outs] = tab["r_s"](tt) * np.exp(z * tab["ln_rb_rs"](tt))
        return out * self.adm_mass
