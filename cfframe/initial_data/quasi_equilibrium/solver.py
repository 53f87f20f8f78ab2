"""Quasi-equilibrium binary neutron stars: conformal flatness, maximal slicing, a helical
Killing vector (irrotational or corotating flow).

The problem (Bonazzola, Gourgoulhon & Marck 1999; Gourgoulhon et al. 2001; Taniguchi &
Gourgoulhon 2002): find the CF fields (N, A, N^i), the orbital angular velocity Omega, the
rotation axis x = x_axis, and in each star the log-enthalpy H = ln h and (irrotational) the
velocity potential Psi, such that

* the CF equations hold for the matter (the evolution's own CF iteration,
  :func:`cfframe.fields.iteration.solve_cf`, through any field-solver plugin's seam:
  ``solver.solve(sampler, eos, layout, previous)``, one domain set per star);
* h follows from the first integral of the Euler equation in each star
  (:mod:`cfframe.physics.helical`), with the constant fixed by the central enthalpy;
* Psi solves the continuity equation (irrotational, :class:`.star.PotentialBasis`);
* force balance at each star's centre, ``d_x h = 0``: two conditions for Omega and x_axis;
* each star's baryon mass is the requested one (the central enthalpy is adjusted).

The matter is not a stored field: at any point, h is the first integral of the current
metric, Omega, x_axis and Psi, so the sampler handed to the field solver evaluates it
at the solver's own nodes, and the surface (h = 1) of each star is found on rays
(:meth:`.star.StarGrid.fit_surface`), where the stars' surface-fitted quadrature lives.

One iteration k (metric g_k solved from the matter of iteration k-1):

1. zeta and rho_* at the stars' quadrature points from g_k and the previous parameters;
2. Psi's three Galerkin solutions (shift part, Omega part, Omega x_axis part: Psi is
   affine in them, so force balance sees Psi's dependence on Omega exactly);
3. (Omega, x_axis) from force balance (``scipy.optimize.root``);
4. the new enthalpy, the surfaces, the baryon masses, the central enthalpies' update;
5. the change of H since the previous iteration, ``max |H_k - H_{k-1}| / max H_k`` at
   the quadrature points: the convergence test (1e-7 by default);
6. the CF solve g_{k+1} for the new matter, warm-started from g_k.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import brentq, root

from ...errors import FieldSolveError
from ...fields.acceleration import Anderson, Relaxation
from ...interfaces import EquationOfState, FieldSolver
from ...physics import helical
from ...records import Body, Layout, MatterSample, Symmetry
from ..tov import _Thermo
from .isolated import QEError, star_for_baryon_mass
from .star import PotentialBasis, StarGrid, default_star_grid

__all__ = ["QEBinary", "QEStar", "QEError", "solve_binary", "tov_for_baryon_mass",
           "FLOWS"]

FLOWS = ("irrotational", "corotating")


def tov_for_baryon_mass(eos: EquationOfState, baryon_mass: float):
    """The isolated OV star of this baryon mass (:func:`.isolated.star_for_baryon_mass`)."""
    return star_for_baryon_mass(eos, baryon_mass)


# ----------------------------------------------------------------------------------------
# the solution
# ----------------------------------------------------------------------------------------
@dataclass
class QEStar:
    """One star of the binary: centre, central enthalpy, first-integral constant, its
    surface-fitted grid, Psi's coefficients, and the isolated star of its baryon mass."""

    center: np.ndarray
    target_baryon_mass: float
    log_enthalpy_c: float
    constant: float
    grid: StarGrid
    basis: PotentialBasis | None
    coefficients: np.ndarray | None
    isolated: Any = None
    baryon_mass: float = float("nan")


@dataclass
class QEBinary:
    """A converged quasi-equilibrium binary (:func:`solve_binary`).

    Fields are evaluable anywhere: :meth:`metric_at`, :meth:`matter` (rho, rho_*, h, u~,
    the star each point belongs to), :meth:`sampler` (the field solver's matter sampler).
    """

    eos: EquationOfState
    flow: str
    omega: float
    axis_x: float
    stars: list[QEStar]
    metric: Any
    field_solver: FieldSolver
    iterations: int = 0
    history: list[float] = field(default_factory=list)
    wall_time: float = 0.0
    parameters: dict[str, Any] = field(default_factory=dict)
    nucleus_radii: list[float] = field(default_factory=list)

    # -- evaluation -------------------------------------------------------------------
    def _star_enthalpy(self, i, points, m=None):
        s = self.stars[i]
        m = self.metric.at(points) if m is None else m
        B = helical.rotating_shift(m.shift, points, self.omega, self.axis_x)
        if self.flow == "irrotational":
            g, _ = s.basis.gradient(s.coefficients, points)
            h = helical.irrotational_enthalpy(s.constant, B, g, m.lapse, m.conformal_factor)
            return h, g, B
        h = helical.corotating_enthalpy(s.constant, B, m.lapse, m.conformal_factor)
        return h, None, B

    def _regions(self, points):
        """Which star's region each point lies in (-1: none): inside 1.1 times the star's
        surface radius in the point's direction (:meth:`.star.StarGrid.radius_at`), on
        its side of the plane between the stars.  (Psi is a polynomial fitted inside the
        star: the first integral means nothing far outside it.)"""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.full(len(p), -1)
        split = self.split_x
        for i, s in enumerate(self.stars):
            side = (p[:, 0] - split) * np.sign(s.center[0] - split) > 0
            r = np.linalg.norm(p - s.center, axis=1)
            near = r < 1.1 * s.grid.max_radius
            idx = np.flatnonzero(side & near)
            inside = r[idx] < 1.1 * s.grid.radius_at(p[idx])
            out[idx[inside]] = i
        return out

    @property
    def split_x(self) -> float:
        """x of the plane between the stars (their regions' common boundary)."""
        a, b = self.stars
        ra, rb = a.grid.max_radius, b.grid.max_radius
        return float(a.center[0] + (b.center[0] - a.center[0]) * ra / (ra + rb))

    def matter(self, points) -> dict[str, np.ndarray]:
        """rho, rho_star, enthalpy, u_tilde, star (0, 1 or -1 outside) at ``points``."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        n = len(p)
        out = {"rho": np.zeros(n), "rho_star": np.zeros(n), "enthalpy": np.ones(n),
               "u_tilde": np.zeros((n, 3)), "star": np.full(n, -1)}
        reg = self._regions(p)
        th = _Thermo(self.eos, 1.0)
        for i in range(2):
            idx = np.flatnonzero(reg == i)
            if idx.size == 0:
                continue
            q = p[idx]
            m = self.metric.at(q)
            h, g, B = self._star_enthalpy(i, q, m)
            inside = np.isfinite(h) & (h > 1.0)
            if not inside.any():
                continue
            j = idx[inside]
            hi = h[inside]
            rho = th(np.log(hi))[0]
            A, N = m.conformal_factor[inside], m.lapse[inside]
            if self.flow == "irrotational":
                u = g[inside]
            else:
                u = helical.corotating_u_tilde(hi, B[inside], N, A)
            gam = helical.lorentz_factor_from_enthalpy(hi, u, A)
            out["rho"][j] = rho
            out["rho_star"][j] = A**3 * gam * rho
            out["enthalpy"][j] = hi
            out["u_tilde"][j] = u
            out["star"][j] = i
        return out

    def sampler(self) -> Callable:
        """``sampler(points, weights) -> MatterSample`` for a field solver: ``weights``
        None (both stars) or (2,) star weights (a domain set's share of the matter)."""
        s_ref = float(self.eos.reference_entropy)

        def sample(points, weights=None):
            mt = self.matter(points)
            rs, u = mt["rho_star"], mt["u_tilde"]
            if weights is not None:
                w = np.asarray(weights, dtype=float).reshape(-1)
                f = np.where(mt["star"] >= 0, w[np.maximum(mt["star"], 0)], 0.0)
                rs = rs * f
                u = np.where((f > 0)[:, None], u, 0.0)
            return MatterSample(rs, np.full(len(rs), s_ref), u)

        return sample

    def metric_at(self, points):
        return self.metric.at(np.asarray(points, dtype=float).reshape(-1, 3))

    # -- numbers -----------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """The published numbers of the configuration (module docstring of the docs page):
        Omega, M_ADM, M_Komar, J, per-star masses, separations, central densities, axis
        ratios, the mass-shedding indicator chi."""
        g = self.metric.globals
        out: dict[str, Any] = {
            "flow": self.flow, "omega": self.omega, "axis_x": self.axis_x,
            "adm_mass": float(g.get("adm_mass_surface", np.nan)),
            "komar_mass": float(g.get("komar_mass_surface", np.nan)),
            "angular_momentum": float(np.asarray(g.get("angular_momentum_surface",
                                                         np.zeros(3)))[2]),
            "iterations": self.iterations, "wall_time": self.wall_time,
            "residual": self.history[-1] if self.history else float("nan"),
        }
        out["virial_error"] = abs(out["adm_mass"] - out["komar_mass"]) / out["adm_mass"]
        cm = []
        for i, s in enumerate(self.stars):
            p, w = s.grid.points(), s.grid.weights()
            mt = self.matter(p)
            rs = np.where(mt["star"] == i, mt["rho_star"], 0.0)
            Mb = float(w @ rs)
            xg = (w * rs) @ p / Mb
            cm.append(xg)
            hc = math.exp(s.log_enthalpy_c)
            rho_c = float(_Thermo(self.eos, 1.0)(np.array([s.log_enthalpy_c]))[0][0])
            out_dir = np.array([np.sign(s.center[0] - self.split_x), 0.0, 0.0])
            a_out = self.surface_radius(i, out_dir)
            a_in = self.surface_radius(i, -out_dir)
            a1 = 0.5 * (a_out + a_in)
            a2 = self.surface_radius(i, [0.0, 1.0, 0.0])
            a3 = self.surface_radius(i, [0.0, 0.0, 1.0])
            pre = f"star{i + 1}_"
            out.update({pre + "baryon_mass": Mb,
                        pre + "isolated_adm_mass": float(s.isolated.adm_mass),
                        pre + "isolated_baryon_mass": float(s.isolated.baryon_mass),
                        pre + "central_enthalpy": hc, pre + "central_density": rho_c,
                        pre + "center_x": float(s.center[0]),
                        pre + "barycenter_x": float(xg[0]),
                        pre + "a2_over_a1": a2 / a1, pre + "a3_over_a1": a3 / a1,
                        pre + "radius_inner": a_in, pre + "radius_outer": a_out,
                        pre + "chi": self.shedding_indicator(i)})
        out["separation"] = float(abs(self.stars[1].center[0] - self.stars[0].center[0]))
        out["separation_barycenters"] = float(np.linalg.norm(cm[1] - cm[0]))
        M1 = out["star1_isolated_adm_mass"]
        M2 = out["star2_isolated_adm_mass"]
        out["binding_energy"] = out["adm_mass"] - M1 - M2
        out["orbital_period"] = 2.0 * math.pi / self.omega if self.omega > 0 else math.inf
        return out

    def surface_radius(self, i: int, direction) -> float:
        """The distance from star ``i``'s centre to its surface (h = 1) along
        ``direction``, by root finding on that ray."""
        s = self.stars[i]
        d = np.asarray(direction, dtype=float)
        d = d / np.linalg.norm(d)
        R = s.grid.radius_along(d)

        def f(r):
            h = self._star_enthalpy(i, s.center[None, :] + r * d[None, :])[0][0]
            return (h if np.isfinite(h) else 0.0) - 1.0

        lo, hi = 0.8 * R, 1.2 * R
        while f(lo) <= 0:
            lo *= 0.8
        while f(hi) > 0:
            hi *= 1.1
        return float(brentq(f, lo, hi, xtol=1e-14, rtol=1e-14))

    def shedding_indicator(self, i: int) -> float:
        """chi = (d_r H at the inner equator, facing the companion) / (d_r H at the pole),
        at the surface (Taniguchi & Gourgoulhon 2002): 1 for a sphere, 0 at the cusp."""
        s = self.stars[i]
        inward = np.array([-np.sign(s.center[0] - self.split_x), 0.0, 0.0])
        vals = []
        for d in (inward, np.array([0.0, 0.0, 1.0])):
            R = self.surface_radius(i, d)
            eps = 1e-5 * R
            pts = s.center + np.outer([R - eps, R + eps], d)
            h, _, _ = self._star_enthalpy(i, pts)
            vals.append((math.log(h[1]) - math.log(h[0])) / (2 * eps))
        return float(vals[0] / vals[1])


# ----------------------------------------------------------------------------------------
# the iteration
# ----------------------------------------------------------------------------------------
def _default_solver(symmetry):
    from ... import registry

    return registry.create("field_solver", "spectral", {"symmetry": "equatorial"}
                           if symmetry == "equatorial" else {})


def _tightened(solver: FieldSolver, tolerance: float) -> FieldSolver:
    """The field solver with its CF iteration converged to ``tolerance`` if its own is
    looser (None: the solver as given)."""
    import dataclasses

    if tolerance is None:
        return solver
    opts = solver.options
    if not dataclasses.is_dataclass(opts) or not hasattr(opts, "tolerance") \
            or opts.tolerance <= tolerance:
        return solver
    return type(solver)(dataclasses.replace(opts, tolerance=tolerance))


def _layout(qe: QEBinary) -> Layout:
    bodies = tuple(Body(center=np.array(s.center), surface_radius=r, support_radius=r,
                        weights=np.eye(2)[i])
                   for i, (s, r) in enumerate(zip(qe.stars, qe.nucleus_radii)))
    return Layout(bodies, symmetry=Symmetry.EQUATORIAL)


def _limit(qe: QEBinary, i: int):
    s = qe.stars[i]
    split = qe.split_x
    toward = -np.sign(s.center[0] - split)          # +1: the companion is at larger x
    dist = abs(split - s.center[0])

    def limit(dirs):
        nx = dirs[:, 0] * toward
        with np.errstate(divide="ignore"):
            r = np.where(nx > 1e-12, dist / np.maximum(nx, 1e-300), np.inf)
        return np.minimum(r, 3.0 * s.isolated.radius)

    return limit


def _force_balance(qe: QEBinary, parts, hc, guess):
    """(Omega, x_axis) with d_x h = 0 at both centres (``parts[i]``: Psi's three coefficient
    vectors, or None for corotation)."""
    centres = np.array([s.center for s in qe.stars])
    m = qe.metric.at(centres)
    pre = []
    for i, s in enumerate(qe.stars):
        if parts[i] is None:
            pre.append(None)
            continue
        c = centres[i:i + 1]
        gs, Hs = zip(*(s.basis.gradient(p, c, hessian=True) for p in parts[i].T))
        pre.append((gs, Hs))

    def residual(v):
        om, xa = v
        out = []
        for i in range(2):
            c = centres[i:i + 1]
            mi = m.take(slice(i, i + 1))
            B = helical.rotating_shift(mi.shift, c, om, xa)
            dB = np.array(mi.d_shift)                        # [0, k, i] = d_k N^i
            dB[0, 0, 1] -= om
            dB[0, 1, 0] += om
            if pre[i] is None:
                S = mi.lapse**2 - mi.conformal_factor**2 * np.sum(B * B, axis=1)
                dS = 2 * mi.lapse[:, None] * mi.d_lapse \
                    - 2 * (mi.conformal_factor * np.sum(B * B, axis=1))[:, None] \
                    * mi.d_conformal_factor \
                    - 2 * mi.conformal_factor[:, None] ** 2 * np.einsum("pi,pki->pk", B, dB)
                out.append(float(dS[0, 0] / S[0]))
                continue
            (g0, g1, g2), (H0, H1, H2) = pre[i]
            g = g0 + om * g1 + om * xa * g2
            H = H0 + om * H1 + om * xa * H2
            C = helical.irrotational_constant(hc[i], B, g, mi.lapse, mi.conformal_factor)
            h, dh = helical.irrotational_enthalpy_gradient(
                C, B, dB, g, H, mi.lapse, mi.d_lapse, mi.conformal_factor,
                mi.d_conformal_factor)
            out.append(float(dh[0, 0] / h[0]))
        return np.array(out) * qe.stars[0].isolated.radius

    # |d_x h| R / h below 1e-9: the enthalpy maximum within 1e-9 R of the centre
    sol = root(residual, np.asarray(guess, dtype=float), method="hybr",
               options={"xtol": 1e-13})
    ok = np.all(np.isfinite(sol.x)) and np.all(np.abs(residual(sol.x)) < 1e-9)
    if not ok:  # hybr stalls near the root when the residual is at round-off: polish
        sol = root(residual, sol.x if np.all(np.isfinite(sol.x)) else guess, method="lm",
                   options={"xtol": 1e-15, "ftol": 1e-15})
        ok = np.all(np.isfinite(sol.x)) and np.all(np.abs(residual(sol.x)) < 1e-9)
    if not ok or sol.x[0] <= 0:
        raise QEError(f"force balance: no orbital angular velocity balances both stars "
                      f"({sol.message}; Omega = {sol.x[0]!r}, x_axis = {sol.x[1]!r})")
    return float(sol.x[0]), float(sol.x[1])


def _constants(qe: QEBinary, hc):
    """First-integral constants from the central enthalpies (current metric, Omega, Psi)."""
    centres = np.array([s.center for s in qe.stars])
    m = qe.metric.at(centres)
    B = helical.rotating_shift(m.shift, centres, qe.omega, qe.axis_x)
    for i, s in enumerate(qe.stars):
        if qe.flow == "irrotational":
            g, _ = s.basis.gradient(s.coefficients, centres[i:i + 1])
            s.constant = float(helical.irrotational_constant(
                hc[i], B[i:i + 1], g, m.lapse[i:i + 1], m.conformal_factor[i:i + 1])[0])
        else:
            s.constant = float(helical.corotating_constant(
                hc[i], B[i:i + 1], m.lapse[i:i + 1], m.conformal_factor[i:i + 1])[0])


def _log_enthalpy_on(qe: QEBinary, pts_list):
    out = []
    for i, p in enumerate(pts_list):
        h, _, _ = qe._star_enthalpy(i, p)
        out.append(np.log(np.where(np.isfinite(h) & (h > 1.0), h, 1.0)))
    return out


def solve_binary(eos: EquationOfState, baryon_masses, separation: float, *,
                 flow: str = "irrotational", field_solver: FieldSolver | None = None,
                 psi_degree: int = 8, grid: tuple[int, int, int] | None = None,
                 tolerance: float = 1e-7, max_iterations: int = 200,
                 inner: int = 2, anderson_depth: int = 5, anderson_mixing: float = 0.5,
                 mass_step: float = 0.05, mass_gain: float = 1.0,
                 nucleus_factor: float = 1.15,
                 fit_nucleus: bool = True, field_tolerance: float | None = None,
                 start: QEBinary | None = None,
                 progress: Callable[[int, float], None] | None = None) -> QEBinary:
    """A quasi-equilibrium binary (module docstring).

    Parameters
    ----------
    eos : the EOS (its cold barotrope); any plugin the TOV solver takes
    baryon_masses : (M_B1, M_B2), each star's baryon mass
    separation : coordinate distance between the stars' centres (the points where the
        enthalpy is largest, forced by d_x h = 0), along x: star 1 at
        ``x = -d M_B2 / (M_B1 + M_B2)``, star 2 at ``d M_B1 / (M_B1 + M_B2)``
    flow : "irrotational" (h u = dPsi) or "corotating" (synchronised)
    field_solver : any field-solver plugin instance (default: spectral, 17x13x12,
        equatorial symmetry); one domain set per star
    psi_degree : total degree of Psi's Legendre-product basis
    grid : (n_r, n_mu, n_phi) of each star's surface-fitted quadrature (default:
        :func:`~.star.default_star_grid` of ``psi_degree``, 16 x 10 x 36 at degree 8)
    mass_step, mass_gain : the cap on, and the factor of, the Newton step of ln h_c on the
        baryon mass per iteration (the isolated star's slope)
    field_tolerance : the CF iteration's tolerance in every field solve, if tighter than
        ``field_solver``'s own (None: the solver's, 1e-9 by default; 1e-11 did not lower
        the outer iteration's noise floor at 9x7x6, docs/quasi-equilibrium.md)
    tolerance : stop when ``max |H_k - H_{k-1}| / max H_k`` falls below it
    start : a converged neighbour of the sequence to continue from (its metric, Omega,
        central enthalpies, Psi and surfaces, the stars moved to the new centres)
    progress : ``progress(iteration, residual)`` after every iteration

    Raises
    ------
    QEError : a baryon mass above the maximum, a star filling its region (beyond mass
        shedding or contact), no force balance, or no convergence in ``max_iterations``
    """
    t0 = time.perf_counter()
    if flow not in FLOWS:
        raise QEError(f"flow = {flow!r}: expected one of {', '.join(FLOWS)}")
    Mb = np.asarray(baryon_masses, dtype=float).reshape(-1)
    if Mb.size != 2 or not np.all(np.isfinite(Mb) & (Mb > 0)):
        raise QEError(f"baryon_masses = {list(np.ravel(baryon_masses))!r}: need two finite "
                      f"positive masses")
    if not (np.isfinite(separation) and separation > 0):
        raise QEError(f"separation = {separation!r} must be a finite positive distance")
    solver = _tightened(field_solver if field_solver is not None
                        else _default_solver("equatorial"), field_tolerance)
    iso = [tov_for_baryon_mass(eos, m) for m in Mb]
    if separation <= iso[0].radius + iso[1].radius:
        raise QEError(f"separation = {separation!r} is not larger than the sum of the "
                      f"isolated stars' radii ({iso[0].radius + iso[1].radius:.6g}): the "
                      f"stars would touch")
    xc = np.array([-separation * Mb[1], separation * Mb[0]]) / Mb.sum()
    if grid is None:
        grid = default_star_grid(psi_degree)
    n_r, n_mu, n_phi = grid
    stars = []
    for i in range(2):
        c = np.array([xc[i], 0.0, 0.0])
        R = float(iso[i].radius)
        g = StarGrid(c, R, n_r=n_r, n_mu=n_mu, n_phi=n_phi, mirror=True)
        basis = PotentialBasis(c, R, psi_degree, mirror=True) if flow == "irrotational" \
            else None
        stars.append(QEStar(c, float(Mb[i]), math.log(iso[i].central_enthalpy), 1.0, g,
                            basis, None if basis is None else np.zeros(basis.size), iso[i]))
    M = iso[0].adm_mass + iso[1].adm_mass
    qe = QEBinary(eos, flow, math.sqrt(M / separation**3), 0.0, stars, None, solver,
                  parameters={"baryon_masses": Mb.tolist(), "separation": float(separation),
                              "flow": flow, "psi_degree": psi_degree, "grid": list(grid),
                              "tolerance": tolerance, "field_solver": solver.provenance()})
    # d ln M_B / d ln H_c of each isolated star (the central enthalpies' Newton slope)
    slopes = []
    for s in iso:
        from .. import tov
        Hc = math.log(s.central_enthalpy)
        th = _Thermo(eos, 1.0)
        r2 = float(th(np.array([1.01 * Hc]))[0][0])
        s2 = tov.solve(eos, central_density=r2, rtol=1e-10)
        slopes.append(math.log(s2.baryon_mass / s.baryon_mass) / math.log(1.01))

    # the first metric: that of the neighbour's matter moved to the new centres, or of
    # the two isolated stars at rest about them
    if start is not None:
        _continue_from(qe, start)
        qe.nucleus_radii = list(start.nucleus_radii)
        qe.metric = solver.solve(_moved_sampler(start, qe), eos, _layout(qe), start.metric)
    else:
        qe.nucleus_radii = [nucleus_factor * s.isolated.radius for s in qe.stars]
        qe.metric = solver.solve(_isolated_sampler(qe), eos, _layout(qe))
    layout = _layout(qe)           # fixed nodes: the outer iteration's unknowns live there
    state0 = qe.metric.to_state()
    keys = sorted(state0["sets"], key=int)
    sizes = [np.asarray(state0["sets"][k]["values"]).shape for k in keys]
    hc = [math.exp(s.log_enthalpy_c) for s in qe.stars]
    history: list[float] = []
    prev_state = None
    accel = Anderson(anderson_depth, anderson_mixing) if anderson_depth > 0 else \
        Relaxation(anderson_mixing)

    def pack(metric, H):
        st = metric.to_state()
        return np.concatenate([np.asarray(st["sets"][k]["values"]).ravel() for k in keys]
                              + [np.asarray(H, dtype=float)])

    def unpack(x):
        st = qe.metric.to_state()
        sets, o = {}, 0
        for k, shp in zip(keys, sizes):
            n = int(np.prod(shp))
            sets[k] = {**st["sets"][k], "values": x[o:o + n].reshape(shp)}
            o += n
        return solver.metric_from_state({**st, "sets": sets}), x[o:o + 2]

    x = pack(qe.metric, [math.log(h) for h in hc])
    it = 0
    refitted = False
    for it in range(1, max_iterations + 1):
        qe.metric, Hc = unpack(x) if it > 1 else (qe.metric, x[-2:])
        hc = [math.exp(H) for H in Hc]
        for s, H in zip(qe.stars, Hc):
            s.log_enthalpy_c = float(H)
        if it > 1 or start is not None:
            _constants(qe, hc)
        # 1.-2. at this metric: Psi's three parts (zeta and rho_* from the current matter),
        # force balance (Omega, x_axis), the constants; repeated ``inner`` times so that
        # the fluid is in equilibrium with this metric before the next field solve
        for sub in range(inner if flow == "irrotational" else 1):
            pts = [s.grid.points() for s in qe.stars]
            wts = [s.grid.weights() for s in qe.stars]
            parts = [None, None]
            if flow == "irrotational":
                for i in range(2):
                    parts[i] = _psi_parts(qe, i, pts[i], wts[i],
                                          first=(it == 1 and sub == 0 and start is None))
            qe.omega, qe.axis_x = _force_balance(qe, parts, hc, (qe.omega, qe.axis_x))
            for i, s in enumerate(qe.stars):
                if parts[i] is not None:
                    s.coefficients = parts[i] @ np.array([1.0, qe.omega,
                                                          qe.omega * qe.axis_x])
            _constants(qe, hc)
            _fit_surfaces(qe, separation)
        # 3. baryon masses: the central enthalpies' Newton step (isolated stars' slope)
        H_next = []
        for i, s in enumerate(qe.stars):
            p, w = s.grid.points(), s.grid.weights()
            mt = qe.matter(p)
            s.baryon_mass = float(w @ np.where(mt["star"] == i, mt["rho_star"], 0.0))
            step = mass_gain * math.log(s.target_baryon_mass / s.baryon_mass) / slopes[i]
            H_next.append(math.log(hc[i]) * math.exp(min(max(step, -mass_step), mass_step)))
        # 4. convergence: the change of H since the previous iteration
        pts = [s.grid.points() for s in qe.stars]
        H_new = _log_enthalpy_on(qe, pts)
        if prev_state is not None:
            H_old = _log_enthalpy_on(prev_state, pts)
            top = max(float(np.max(v)) for v in H_new)
            res = max(float(np.max(np.abs(u - v))) for u, v in zip(H_new, H_old)) / top
            history.append(res)
            if progress is not None:
                progress(it, res)
            if res < tolerance:
                off = max(abs(r / st.grid.max_radius - 1.0)
                          for r, st in zip(qe.nucleus_radii, qe.stars))
                if fit_nucleus and not refitted and off > 1e-3:
                    # the nucleus boundary onto the stars' surfaces (their largest
                    # radius), where the density's kink then lies, and on to convergence
                    refitted = True
                    qe.nucleus_radii = [st.grid.max_radius for st in qe.stars]
                    layout = _layout(qe)
                    qe.metric = solver.solve(qe.sampler(), eos, layout, qe.metric)
                    x = pack(qe.metric, [math.log(h) for h in hc])
                    accel = Anderson(anderson_depth, anderson_mixing) \
                        if anderson_depth > 0 else Relaxation(anderson_mixing)
                    prev_state = None
                    continue
                break
        prev_state = _snapshot(qe)
        # 5. the CF solve for this matter; the accelerated step of (metric, H_c)
        try:
            new = solver.solve(qe.sampler(), eos, layout, qe.metric)
        except FieldSolveError as exc:
            raise QEError(f"field solve failed at iteration {it}: {exc}") from None
        gx = pack(new, H_next)
        scale = np.abs(gx)
        wts_x = 1.0 / np.maximum(np.concatenate([np.full(len(gx) - 2, scale[:-2].max()),
                                                 scale[-2:]]), 1e-300)
        x = accel.step(x, gx, wts_x)
    else:
        raise QEError(f"quasi-equilibrium did not converge in {max_iterations} iterations: "
                      f"enthalpy change {history[-1] if history else float('nan'):.3e} > "
                      f"tolerance {tolerance:.1e}")
    # the metric of the final matter (a CF solution, not the accelerated iterate), then the
    # first-integral constants and surfaces in it: h(centre) = h_c exactly
    qe.metric = solver.solve(qe.sampler(), eos, layout, qe.metric)
    _constants(qe, hc)
    _fit_surfaces(qe, separation)
    qe.iterations = it
    qe.history = history
    qe.wall_time = time.perf_counter() - t0
    return qe


def _psi_parts(qe: QEBinary, i: int, pts, wts, first: bool):
    """Psi's Galerkin solutions for the shift, Omega and Omega x_axis parts of B (K, 3),
    zeta and rho_* from the current matter (``first``: the isolated star at rest)."""
    s = qe.stars[i]
    m = qe.metric.at(pts)
    if first:
        prof = s.isolated.profile(np.linalg.norm(pts - s.center, axis=1))
        h, rho, u = prof["enthalpy"], prof["rho"], np.zeros((len(pts), 3))
    else:
        mt = qe.matter(pts)
        own = mt["star"] == i
        h = np.where(own, mt["enthalpy"], 1.0)
        rho = np.where(own, mt["rho"], 0.0)
        u = mt["u_tilde"]
    zeta, rstar = helical.psi_coefficients(rho, h, u, m.lapse, m.conformal_factor)
    rot = -helical.rotation_field(pts)                    # B's part per unit Omega
    ax = np.broadcast_to([0.0, 1.0, 0.0], pts.shape)      # per unit Omega x_axis
    fl = np.stack([rstar[:, None] * m.shift, rstar[:, None] * rot, rstar[:, None] * ax])
    return s.basis.solve(pts, wts, zeta, fl)


def _fit_surfaces(qe: QEBinary, separation):
    for i, s in enumerate(qe.stars):
        try:
            s.grid.fit_surface(lambda p, i=i: qe._star_enthalpy(i, p)[0], _limit(qe, i))
        except ValueError as exc:
            raise QEError(f"star {i + 1} at separation {separation:g}: {exc}") from None


def _snapshot(qe: QEBinary) -> QEBinary:
    """A frozen copy of the parameters and metric (the previous iteration's enthalpy)."""
    stars = [QEStar(s.center.copy(), s.target_baryon_mass, s.log_enthalpy_c, s.constant,
                    _copy_grid(s.grid), s.basis,
                    None if s.coefficients is None else s.coefficients.copy(), s.isolated,
                    s.baryon_mass) for s in qe.stars]
    return QEBinary(qe.eos, qe.flow, qe.omega, qe.axis_x, stars, qe.metric, qe.field_solver,
                    nucleus_radii=list(qe.nucleus_radii))


def _copy_grid(g: StarGrid) -> StarGrid:
    out = StarGrid.__new__(StarGrid)
    out.__dict__.update(g.__dict__)
    out.radii = g.radii.copy()
    return out


def _isolated_sampler(qe: QEBinary):
    """The two isolated stars at rest about their centres (the first field solve)."""
    s_ref = float(qe.eos.reference_entropy)

    def sample(points, weights=None):
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        rs = np.zeros(len(p))
        w = np.ones(2) if weights is None else np.asarray(weights, dtype=float)
        for i, s in enumerate(qe.stars):
            r = np.linalg.norm(p - s.center, axis=1)
            inside = r < s.isolated.radius
            if inside.any() and w[i] != 0:
                rs[inside] += w[i] * s.isolated.profile(r[inside])["rho_star"]
        return MatterSample(rs, np.full(len(p), s_ref), np.zeros((len(p), 3)))

    return sample


def _moved_sampler(start: QEBinary, qe: QEBinary):
    """The matter of ``start`` with each star moved to its centre in ``qe``."""
    base = start.sampler()
    shifts = [t.center - s.center for s, t in zip(qe.stars, start.stars)]

    def sample(points, weights=None):
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        reg = qe._regions(p)
        q = p.copy()
        for i in range(2):
            q[reg == i] += shifts[i]
        out = base(q, weights)
        keep = reg >= 0
        return MatterSample(np.where(keep, out.rho_star, 0.0), out.entropy,
                            np.where(keep[:, None], out.u_tilde, 0.0))

    return sample


def _continue_from(qe: QEBinary, start: QEBinary):
    """Take a neighbour's Omega (Kepler-rescaled), x_axis, central enthalpies, surfaces
    and Psi (re-expanded about the new centres: its gradient field moved with the star)."""
    d_old = abs(start.stars[1].center[0] - start.stars[0].center[0])
    d_new = abs(qe.stars[1].center[0] - qe.stars[0].center[0])
    qe.omega = start.omega * (d_old / d_new) ** 1.5
    qe.axis_x = start.axis_x * d_new / d_old
    for s, t in zip(qe.stars, start.stars):
        s.log_enthalpy_c = t.log_enthalpy_c
        if s.grid.radii.shape == t.grid.radii.shape:
            s.grid.radii = t.grid.radii.copy()
        else:   # another quadrature: the old surface on the new rays
            dirs = s.grid.directions.reshape(-1, 3)
            s.grid.radii = t.grid.radius_at(t.center + dirs).reshape(s.grid.radii.shape)
        if s.basis is not None and t.coefficients is not None:
            scale = qe.omega / start.omega
            if s.basis.size == t.basis.size and np.array_equal(s.basis.terms, t.basis.terms):
                # the same basis about the new centre: the coefficients carry over
                s.coefficients = t.coefficients * scale
            else:
                # another degree: the least-squares fit of the old gradient field
                p = t.grid.points()
                g_old, _ = t.basis.gradient(t.coefficients, p)
                _, G, _ = s.basis.design(p - t.center + s.center)
                A = G.transpose(0, 2, 1).reshape(-1, s.basis.size)
                s.coefficients = np.linalg.lstsq(A, g_old.reshape(-1), rcond=None)[0] * scale
        s.constant = t.constant
