"""Cross-solver comparison: static problems with exact answers, solved by every field solver
over a ladder of resolutions, error against cost (wall time, peak memory).

Problems (``cfframe compare --list``):

``gaussian``
    linear Poisson ``Lap u = exp(-r^2/s^2)`` (s = 1), exact ``u = -(s^3 sqrt(pi)/4) erf(r/s)/r``;
    error: max |u - u_exact| / max |u_exact| at probe points (r <= 3 s).
``two-gaussians``
    two such sources of weights 1 and 0.5 at x = -1.5 and x = +1.5 (the non-spherical
    case); exact by superposition.
``tov``
    the OV1 star (Gamma = 2, M0 = 1, r_s = 6.874) with the exact TOV matter given at the
    nodes: the full nonlinear CF solve against the exact isotropic solution (N, A at probe
    points, r <= 2 r_s) and the ADM mass (surface form Eq. 41 and volume form).
``tov-sph``
    the same star with the matter sampled from SPH particles (HCP lattice, 4000 stored
    particles under spherical symmetry): N and A at the particles against exact.
``rotating-tov``
    the OV1 star in uniform rotation (u~ = h Omega x r with Omega = 0.02): the angular
    momentum by the surface integral (Eq. 43) against the matter integral (Eqs. 20, 44)
    over the same sampled matter; no exact metric exists, so J is the check.
``moving-tov``
    the OV1 star moved to (0, 5, 0) with u~_x = 0.05 in the star: J_z about the origin by
    the surface integral (Eq. 43) against the matter's -y P_x (Eq. 44).
``two-stars``
    two OV1 stars at rest, centres 3 radii apart on the x axis (equatorial symmetry), the
    exact TOV matter at the nodes, each star selected by its body's weights; solved by
    every solver declaring ``max_bodies >= 2`` (the others get one refusal row).  No
    closed form: the surface ADM mass (Eq. 41) against the volume form (Eq. 21), an
    identity of the exact solution, and N, A at 400 probe points (r <= 4.5 R) and the ADM
    mass against the reference solver's finest rung (spectral 25x17x16; run once in its
    own subprocess when the comparison did not include it).
``two-spheres``
    two n = 1 polytropes of M/R = 1e-9 three radii apart, at rest: the full CF solve in
    weak field against the closed-form Newtonian potential Phi of the pair
    (:mod:`cfframe.exact.weak_field`): max |ln N - Phi| and max |ln A + Phi| relative to
    max |Phi| (the O(M/R) post-Newtonian terms: 7e-10, 1.2e-9).

Each rung of each solver runs in its own subprocess (``python -m cfframe.compare``), so
its peak resident memory (``ru_maxrss``) is measured by the parent.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .fields import check_layout
from .interfaces import Body, Layout, MatterSample
from .records import Symmetry

__all__ = ["PROBLEMS", "problem_names", "solve_problem", "compare", "write_chart",
           "format_markdown", "format_table"]


@dataclass(frozen=True)
class Problem:
    name: str
    description: str
    run: Callable[[Any], dict[str, float]]
    symmetry: str = "none"
    #: bodies of the problem's layout: a solver declaring fewer (``max_bodies``) is not run
    #: but given one refusal row
    bodies: int = 1
    #: a problem without an exact answer: the solver whose finest rung is the reference of
    #: the ``_probe_*`` values every rung returns (``q_vs_<solver>_<rung>`` errors)
    reference: str | None = None


def _probe_points(radius: float, n: int = 2000, seed: int = 3, symmetry: str = "none"):
    # fixed seed: the same probe points for every solver and rung
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    r = radius * rng.uniform(0, 1, n) ** (1 / 3)
    pts = d * r[:, None]
    if Symmetry.of(symmetry).mirror:
        pts[:, 2] = np.abs(pts[:, 2])
    return pts


def _gaussian_u(r, s=1.0):
    from scipy.special import erf

    r = np.asarray(r, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = -(s**3 * math.sqrt(math.pi) / 4) * erf(r / s) / r
    return np.where(r > 1e-12, u, -s**2 / 2)


def _linear(solver, centers, weights, symmetry, extent):
    centers = np.asarray(centers, dtype=float)
    com = (np.asarray(weights)[:, None] * centers).sum(0) / np.sum(weights)
    reach = float(np.max(np.linalg.norm(centers - com, axis=1))) + 3.0
    layout = Layout(bodies=(Body(center=com, surface_radius=reach, support_radius=reach,
                                 axes=np.full(3, reach)),), symmetry=symmetry)
    disc = solver.discretize(layout)
    nodes = disc.nodes
    src = sum(w * np.exp(-np.sum((nodes - c) ** 2, axis=1)) for w, c in zip(weights, centers))
    t0 = time.perf_counter()
    u = disc.solve_poisson(src[None, :])
    t_solve = time.perf_counter() - t0
    pts = _probe_points(extent, symmetry=symmetry) + com
    vals, _ = disc.evaluator(u).evaluate(pts, gradient=False)
    exact = sum(w * _gaussian_u(np.linalg.norm(pts - c, axis=1)) for w, c in zip(weights,
                                                                                  centers))
    return {"potential": float(np.max(np.abs(vals[0] - exact)) / np.max(np.abs(exact))),
            "_solve_seconds": t_solve, "_nodes": float(len(nodes))}


def _linear_sets(solver, centers, weights, symmetry, extent, reach: float = 3.0):
    """:func:`_linear` on the solver's own domain sets of a layout with one body per
    Gaussian (radius ``reach``): a set that carries a body solves that Gaussian, a set
    that carries all the matter (one grid or mesh) solves the sum; the potential is the
    sum of the sets' solutions (the problem is linear)."""
    centers = np.asarray(centers, dtype=float)
    layout = Layout(bodies=tuple(Body(center=c, surface_radius=reach, support_radius=reach,
                                      axes=np.full(3, reach)) for c in centers),
                    symmetry=symmetry)
    check_layout(solver, layout)
    com = (np.asarray(weights)[:, None] * centers).sum(0) / np.sum(weights)
    pts = _probe_points(extent, symmetry=symmetry) + com
    vals = np.zeros(len(pts))
    t_solve, nodes = 0.0, 0
    for dset in solver.domain_sets(layout):
        disc = dset.discretization
        own = range(len(centers)) if dset.body is None else [dset.body]
        src = sum(weights[b] * np.exp(-np.sum((disc.nodes - centers[b]) ** 2, axis=1))
                  for b in own)
        t0 = time.perf_counter()
        u = disc.solve_poisson(src[None, :])
        t_solve += time.perf_counter() - t0
        vals += disc.evaluator(u).evaluate(pts, gradient=False)[0][0]
        nodes += len(disc.nodes)
    exact = sum(w * _gaussian_u(np.linalg.norm(pts - c, axis=1)) for w, c in zip(weights,
                                                                                  centers))
    return {"potential": float(np.max(np.abs(vals - exact)) / np.max(np.abs(exact))),
            "_solve_seconds": t_solve, "_nodes": float(nodes)}


def _gaussian(solver):
    return _linear(solver, [[0.0, 0.0, 0.0]], [1.0], "none", 3.0)


def _two_gaussians(solver):
    return _linear(solver, [[-1.5, 0.0, 0.0], [1.5, 0.0, 0.0]], [1.0, 0.5], "equatorial", 4.0)


def _ov_star():
    from . import registry
    from .initial_data import tov

    eos = registry.create("eos", "polytrope", gamma=2.0, k=1.0)
    return tov.solve(eos, adm_mass=1.0, radius=6.874)


def _exact_matter(star, pts, omega: float = 0.0, velocity=None):
    """rho_* and u~ of the exact star at ``pts`` (relative to its centre)."""
    r = np.linalg.norm(pts, axis=1)
    prof = star.profile(r)
    rho_star = np.where(r < star.radius, prof["rho_star"], 0.0)
    u = np.zeros_like(pts)
    if velocity is not None:
        u = np.where((rho_star > 0)[:, None], np.asarray(velocity, dtype=float), 0.0)
    if omega:
        # u~_i = h u_i with u_i = A^2 u^0 (v^i - N^i); slow rotation: v = Omega z x r
        v = omega * np.stack([-pts[:, 1], pts[:, 0], np.zeros(len(pts))], axis=1)
        u = (prof["enthalpy"] * prof["conformal_factor"] ** 2 / prof["lapse"])[:, None] * v
        u[rho_star == 0] = 0.0
    return rho_star, u


def _exact_sampler(star, omega: float = 0.0, center=(0.0, 0.0, 0.0), velocity=None):
    """The exact star's matter at points; ``center`` moves it, ``velocity`` gives every
    point of the star that uniform u~ (a boosted star, not an equilibrium)."""
    return _exact_stars_sampler(star, [center], omega=omega, velocity=velocity)


def _exact_stars_sampler(star, centers, omega: float = 0.0, velocity=None):
    """Copies of the exact star at ``centers`` (not overlapping).  ``weights`` (one per
    star), as a body's per-particle weights select its particles, scale each star's
    matter (``np.eye(2)[q]``: star q alone); None: all of them."""
    eos = star.eos
    cs = [np.asarray(c, dtype=float).reshape(3) for c in centers]
    for i in range(len(cs)):
        for j in range(i):
            if np.linalg.norm(cs[i] - cs[j]) < 2 * star.radius:
                raise ValueError(f"exact stars at {cs[j].tolist()} and {cs[i].tolist()} "
                                 f"overlap (radius {star.radius})")

    def sampler(points, weights=None):
        pts = np.asarray(points, dtype=float)
        w = np.ones(len(cs)) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != (len(cs),):
            raise ValueError(f"exact-star sampler: weights {w.shape}, expected one per star "
                             f"({len(cs)})")
        rho_star = np.zeros(len(pts))
        u = np.zeros_like(pts)
        for c, wq in zip(cs, w):
            rho_q, u_q = _exact_matter(star, pts - c, omega, velocity)
            if len(cs) == 1:
                rho_star, u = wq * rho_q, u_q
                continue
            rho_star = rho_star + wq * rho_q
            u = np.where((wq * rho_q > 0)[:, None], u_q, u)  # supports are disjoint
        return MatterSample(rho_star, np.full(len(pts), eos.reference_entropy), u)

    return sampler


def _tov(solver):
    star = _ov_star()
    layout = Layout(bodies=(Body(center=np.zeros(3), surface_radius=star.radius,
                                 support_radius=star.radius,
                                 axes=np.full(3, star.radius)),), symmetry="spherical")
    t0 = time.perf_counter()
    metric = solver.solve(_exact_sampler(star), star.eos, layout)
    t_solve = time.perf_counter() - t0
    pts = _probe_points(2 * star.radius, symmetry="spherical")
    m = metric.at(pts)
    prof = star.profile(np.linalg.norm(pts, axis=1))
    g = metric.globals
    out = {"lapse": float(np.max(np.abs(m.lapse / prof["lapse"] - 1))),
           "conformal_factor": float(np.max(np.abs(m.conformal_factor
                                                   / prof["conformal_factor"] - 1))),
           "adm_mass_surface": abs(float(g.get("adm_mass_surface", np.nan)) - star.adm_mass),
           "_solve_seconds": t_solve, "_iterations": float(metric.record.iterations)}
    if "adm_mass_volume" in g:
        out["adm_mass_volume"] = abs(float(g["adm_mass_volume"]) - star.adm_mass)
    return out


def _tov_sph(solver, particles: int = 4000):
    from .initial_data.builders import TOVOptions, build_tov
    from .initial_data.registry import SceneComponents
    from .options import build_options

    star = _ov_star()
    hydro = _make_sph()
    init = build_tov(build_options(TOVOptions, {"particles": particles}),
                     SceneComponents(eos=star.eos, hydro=hydro, symmetry="spherical"))
    hydro.initialize(init.state, init.eos, "spherical")
    hydro.prepare(init.metric(np.array(hydro.positions)))
    from .layout import compute_layout

    layout = compute_layout(hydro, "spherical")
    t0 = time.perf_counter()
    metric = solver.solve(hydro.sample, init.eos, layout)
    t_solve = time.perf_counter() - t0
    x = np.array(hydro.positions)
    m = metric.at(x)
    prof = star.profile(np.linalg.norm(x, axis=1))
    return {"lapse": float(np.max(np.abs(m.lapse / prof["lapse"] - 1))),
            "conformal_factor": float(np.max(np.abs(m.conformal_factor
                                                    / prof["conformal_factor"] - 1))),
            "adm_mass_surface": abs(float(metric.globals.get("adm_mass_surface", np.nan))
                                    - star.adm_mass),
            "_solve_seconds": t_solve, "_iterations": float(metric.record.iterations)}


def _make_sph():
    from . import registry

    return registry.create("hydro", "sph")


def _rotating_tov(solver, omega: float = 0.02):
    star = _ov_star()
    layout = Layout(bodies=(Body(center=np.zeros(3), surface_radius=star.radius,
                                 support_radius=star.radius,
                                 axes=np.full(3, star.radius)),), symmetry="equatorial")
    sampler = _exact_sampler(star, omega)
    t0 = time.perf_counter()
    metric = solver.solve(sampler, star.eos, layout)
    t_solve = time.perf_counter() - t0
    # matter angular momentum (Eq. 20) by Gauss-Legendre quadrature on the star
    n = 96
    xg, wg = np.polynomial.legendre.leggauss(n)
    r = 0.5 * star.radius * (xg + 1)
    wr = 0.5 * star.radius * wg
    mu, wmu = np.polynomial.legendre.leggauss(32)
    rr, mm = np.meshgrid(r, mu, indexing="ij")
    s = np.sqrt(1 - mm**2)
    pts = np.stack([rr * s, np.zeros_like(rr), rr * mm], axis=-1).reshape(-1, 3)
    samp = sampler(pts)
    # J_z = int rho_* (x u~_y - y u~_x) d^3x; at phi = 0 the integrand is rho_* x u~_y
    integrand = (samp.rho_star * pts[:, 0] * samp.u_tilde[:, 1]).reshape(rr.shape)
    j_matter = 2 * np.pi * np.einsum("i,j,ij->", wr * r**2, wmu, integrand)
    j_surface = np.asarray(metric.globals.get("angular_momentum_surface", np.full(3, np.nan)))
    return {"angular_momentum": float(abs(j_surface[2] - j_matter) / abs(j_matter)),
            "_j_matter": float(j_matter), "_j_surface": float(j_surface[2]),
            "_solve_seconds": t_solve, "_iterations": float(metric.record.iterations)}


def _moving_tov(solver, center=(0.0, 5.0, 0.0), ux: float = 0.05):
    """Eq. (43) about the origin for a moving star off the origin: J_z against Eq. (44),
    -y_c P_x with P_x = u~_x int rho_* d^3x over the same sampled matter."""
    star = _ov_star()
    c = np.asarray(center, dtype=float)
    layout = Layout(bodies=(Body(center=c, surface_radius=star.radius,
                                 support_radius=star.radius,
                                 axes=np.full(3, star.radius)),), symmetry="equatorial")
    sampler = _exact_sampler(star, center=c, velocity=(ux, 0.0, 0.0))
    t0 = time.perf_counter()
    metric = solver.solve(sampler, star.eos, layout)
    t_solve = time.perf_counter() - t0
    xg, wg = np.polynomial.legendre.leggauss(200)
    r = 0.5 * star.radius * (xg + 1)
    rest_mass = float((0.5 * star.radius * wg) @ (4 * np.pi * r**2 * star.profile(r)["rho_star"]))
    j_matter = -c[1] * ux * rest_mass
    j_surface = np.asarray(metric.globals.get("angular_momentum_surface", np.full(3, np.nan)))
    return {"angular_momentum": float(abs(j_surface[2] - j_matter) / abs(j_matter)),
            "_j_matter": j_matter, "_j_surface": float(j_surface[2]),
            "_solve_seconds": t_solve, "_iterations": float(metric.record.iterations)}


def _pair_layout(radius: float, separation: float, symmetry: str = "equatorial") -> Layout:
    """Two bodies of ``radius`` on the x axis, ``separation`` apart about the origin; body q
    carries the weights ``np.eye(2)[q]`` (its star, for the exact-star samplers)."""
    centers = (np.array([separation / 2, 0.0, 0.0]), np.array([-separation / 2, 0.0, 0.0]))
    return Layout(bodies=tuple(Body(center=c, surface_radius=radius, support_radius=radius,
                                    axes=np.full(3, radius), weights=np.eye(2)[q])
                               for q, c in enumerate(centers)), symmetry=symmetry)


#: probe points of the two-body problems: the ball of 3 stellar radii about the centre of
#: mass (both stars and the gap), z >= 0; fewer than the single-star problems' since they
#: travel to the parent (differences to the reference solve)
_PAIR_PROBES = 400


def _two_stars(solver, separation: float = 3.0):
    """Two exact OV1 stars ``separation`` radii apart (centres), at rest, equatorial
    symmetry: no closed form, so the surface ADM mass (Eq. 41) against the volume form
    (Eq. 21, partition of unity over the sets) -- an identity of the exact solution -- and
    N, A at probe points (returned to the parent, which takes the difference to the
    reference solver's finest rung)."""
    star = _ov_star()
    layout = _pair_layout(star.radius, separation * star.radius)
    check_layout(solver, layout)
    sampler = _exact_stars_sampler(star, [b.center for b in layout.bodies])
    t0 = time.perf_counter()
    metric = solver.solve(sampler, star.eos, layout)
    t_solve = time.perf_counter() - t0
    pts = _probe_points(1.5 * separation * star.radius, n=_PAIR_PROBES, symmetry="equatorial")
    m = metric.at(pts)
    g = metric.globals
    m_s = float(g.get("adm_mass_surface", np.nan))
    m_v = float(g.get("adm_mass_volume", np.nan))
    return {"adm_mass_identity": abs(m_s / m_v - 1),
            "_adm_mass_surface": m_s, "_adm_mass_volume": m_v,
            "_rest_mass_volume": float(g.get("rest_mass_volume", np.nan)),
            "_rest_mass_exact": 2 * float(star.baryon_mass),
            "_probe_lapse": m.lapse, "_probe_conformal_factor": m.conformal_factor,
            "_probe_adm_mass": [m_s],
            "_solve_seconds": t_solve, "_iterations": float(metric.record.iterations)}


def _log_lapse_and_conformal(metric, pts):
    """ln N and ln A at ``pts`` without the cancellation of ln(1 + 1e-6): from the
    primitive fields of a :class:`~cfframe.fields.CFMetric` (nu, beta or psi - 1,
    N psi - 1), else from N and A."""
    prim = getattr(metric, "primitives", None)
    form = getattr(metric, "formulation", None)
    if prim is not None and form in ("nu_beta", "psi"):
        v, _ = prim(pts, gradient=False)
        if form == "nu_beta":
            return v[0], v[1] - v[0]
        return np.log1p(v[1]) - np.log1p(v[0]), 2.0 * np.log1p(v[0])
    m = metric.at(pts)
    return np.log(m.lapse), np.log(m.conformal_factor)


def _two_spheres(solver, separation: float = 3.0, compactness: float = 1e-9,
                 radius: float = 8.0):
    """Two n = 1 polytropes (M/R = ``compactness``) ``separation`` radii apart, at rest,
    equatorial symmetry, the full CF solve: in weak field ln N -> Phi and ln A -> -Phi,
    Phi the Newtonian potential of the pair (closed form, superposed), up to O(M/R)
    relative.  Errors: max |ln N - Phi| and max |ln A + Phi| at probe points, relative to
    max |Phi|.  That O(M/R) term is measured as 0.74 M/R (N) and 1.25 M/R (A), linear in
    M/R from 1e-6 to 1e-10; at M/R = 1e-9 it lies below every solver's discretisation error
    but spectral's from 17 x 13 x 12 on (2e-12 there), whose errors show the floor."""
    from . import registry
    from .exact.weak_field import polytrope_n1_density, polytrope_n1_potential

    mass = compactness * radius
    # the n = 1 equilibrium constant, R = sqrt(pi k / 2) (G = 1): P / rho ~ M / R as well
    eos = registry.create("eos", "polytrope", gamma=2.0, k=2 * radius**2 / math.pi)
    layout = _pair_layout(radius, separation * radius)
    check_layout(solver, layout)
    centers = [b.center for b in layout.bodies]

    def sampler(points, weights=None):
        pts = np.asarray(points, dtype=float)
        w = np.ones(2) if weights is None else np.asarray(weights, dtype=float)
        rho = sum(wq * polytrope_n1_density(np.linalg.norm(pts - c, axis=1), mass, radius)
                  for wq, c in zip(w, centers))
        return MatterSample(rho, np.full(len(pts), eos.reference_entropy),
                            np.zeros_like(pts))

    t0 = time.perf_counter()
    metric = solver.solve(sampler, eos, layout)
    t_solve = time.perf_counter() - t0
    pts = _probe_points(1.5 * separation * radius, symmetry="equatorial")
    phi = sum(polytrope_n1_potential(np.linalg.norm(pts - c, axis=1), mass, radius)
              for c in centers)
    ln_n, ln_a = _log_lapse_and_conformal(metric, pts)
    scale = float(np.max(np.abs(phi)))
    return {"potential": float(np.max(np.abs(ln_n - phi))) / scale,
            "conformal_potential": float(np.max(np.abs(ln_a + phi))) / scale,
            "_max_abs_phi": scale, "_compactness": compactness,
            "_solve_seconds": t_solve, "_iterations": float(metric.record.iterations)}


PROBLEMS: dict[str, Problem] = {
    "gaussian": Problem("gaussian", "smooth source, linear Poisson, closed-form potential",
                        _gaussian),
    "two-gaussians": Problem("two-gaussians", "two separated smooth sources, exact by "
                             "superposition (non-spherical)", _two_gaussians, "equatorial"),
    "tov": Problem("tov", "OV1 star, exact TOV matter at the nodes, nonlinear CF solve vs "
                   "the exact isotropic solution", _tov, "spherical"),
    "tov-sph": Problem("tov-sph", "OV1 star sampled from 4000 SPH particles; N, A at the "
                       "particles vs exact", _tov_sph, "spherical"),
    "rotating-tov": Problem("rotating-tov", "OV1 star in uniform rotation: surface J "
                            "(Eq. 43) vs matter J (Eq. 44)", _rotating_tov, "equatorial"),
    "moving-tov": Problem("moving-tov", "OV1 star at (0, 5, 0) with u~_x = 0.05: surface J "
                          "(Eq. 43, about the origin) vs -y P_x (Eq. 44)", _moving_tov,
                          "equatorial"),
    "two-stars": Problem("two-stars", "two OV1 stars at rest 3 radii apart (equatorial): "
                         "surface vs volume ADM mass; N, A vs spectral's finest rung",
                         _two_stars, "equatorial", bodies=2, reference="spectral"),
    "two-spheres": Problem("two-spheres", "two n = 1 polytropes (M/R = 1e-9) 3 radii apart: "
                           "ln N, -ln A vs the closed-form Newtonian potential",
                           _two_spheres, "equatorial", bodies=2),
}


def problem_names() -> list[str]:
    return list(PROBLEMS)


def solve_problem(problem: str, solver_name: str, options: dict[str, Any]) -> dict[str, Any]:
    """Solve one problem with one solver configuration (in this process)."""
    from . import registry

    if problem not in PROBLEMS:
        raise KeyError(problem)
    solver = registry.create("field_solver", solver_name, options)
    t0 = time.perf_counter()
    res = PROBLEMS[problem].run(solver)
    seconds = time.perf_counter() - t0
    errors = {k: v for k, v in res.items() if not k.startswith("_")}
    probe = {k[len("_probe_"):]: np.asarray(v, dtype=float).tolist() for k, v in res.items()
             if k.startswith("_probe_")}
    extra = {k[1:]: v for k, v in res.items()
             if k.startswith("_") and not k.startswith("_probe_")}
    # the cost charted is the solver's own (set-up of the exact reference excluded)
    extra["problem_seconds"] = seconds
    out = {"errors": errors, "seconds": extra.pop("solve_seconds", seconds), "extra": extra}
    if probe:
        out["_probe"] = probe  # raw values for the parent's reference comparison
    return out


def _run_rung(problem, solver, label, options, timeout):
    cmd = [sys.executable, "-m", "cfframe.compare", problem, solver, json.dumps(options)]
    return _subprocess_record(cmd, solver, label, options, timeout)


def compare(problem: str, solvers: list[str], *, ladder: str | None = None,
            timeout: float = 900.0, progress: Callable[[str], None] | None = None
            ) -> list[dict[str, Any]]:
    """Run ``problem`` with every solver over its resolution ladder (a subprocess per rung).

    ``ladder``: ``"coarse..fine"`` slices each solver's ladder by label (either end may be
    omitted); None takes the solver's default ladder.
    """
    from . import registry

    prob = PROBLEMS[problem]
    records = []
    for name in solvers:
        cls = registry.load("field_solver", name)
        bodies = int(getattr(cls, "max_bodies", 1))
        if bodies < prob.bodies:
            if progress:
                progress(f"{problem}: {name} refused ({prob.bodies} bodies)")
            records.append(_refusal(name, bodies, prob))
            continue
        for label, opts in _slice_ladder(cls.resolution_ladder(), ladder):
            if progress:
                progress(f"{problem}: {name} {label} ...")
            records.append(_run_rung(problem, name, label, opts, timeout))
    if prob.reference is not None:
        _against_reference(problem, records, timeout, progress)
    for r in records:
        r.pop("_probe", None)
    return records


def _refusal(solver: str, max_bodies: int, prob: Problem) -> dict[str, Any]:
    """The one record of a solver that does not solve the problem's number of bodies."""
    return {"solver": solver, "resolution": "-", "options": {}, "errors": {},
            "seconds": float("nan"), "peak_memory_mb": None,
            "failed": f"refused: {solver!r} solves at most {max_bodies} "
                      f"bod{'y' if max_bodies == 1 else 'ies'} (max_bodies), {prob.name!r} "
                      f"has {prob.bodies}"}


#: reference probe values computed in this process's life, per (problem, solver, rung)
_REFERENCES: dict[tuple[str, str, str], dict[str, Any]] = {}


def _against_reference(problem: str, records: list[dict[str, Any]], timeout: float,
                       progress) -> None:
    """Errors of every record's probe values against the reference solver's finest rung
    (taken from ``records`` when it ran there, else run once in its own subprocess):
    ``<q>_vs_<solver>_<rung>`` = max |q / q_ref - 1|.  The reference rung itself gets none."""
    from . import registry

    name = PROBLEMS[problem].reference
    label, opts = list(registry.load("field_solver", name).resolution_ladder().items())[-1]
    key = (problem, name, label)
    ref = next((r for r in records if r["solver"] == name and r["resolution"] == label
                and r.get("_probe")), None)
    if ref is not None:
        _REFERENCES[key] = ref
    elif key in _REFERENCES:
        ref = _REFERENCES[key]
    else:
        if progress:
            progress(f"{problem}: reference {name} {label} ...")
        ref = _run_rung(problem, name, label, opts, timeout)
        if ref.get("_probe"):
            _REFERENCES[key] = ref
    if not ref.get("_probe"):
        for r in records:
            if r.get("_probe"):
                r.setdefault("extra", {})["reference_failed"] = \
                    f"{name} {label}: {ref.get('failed', 'no probe values')}"
        return
    for r in records:
        probe = r.get("_probe")
        if not probe or (r["solver"] == name and r["resolution"] == label):
            continue
        for q, vals in probe.items():
            a, b = np.asarray(vals), np.asarray(ref["_probe"].get(q, []))
            if a.shape == b.shape and a.size:
                r["errors"][f"{q}_vs_{name}_{label}"] = float(np.max(np.abs(a / b - 1)))


def _table_rows(records: list[dict[str, Any]]) -> list[list[str]]:
    """Header and one row of cells per record (errors, seconds, peak memory)."""
    quantities = sorted({q for r in records for q in r.get("errors", {})})
    rows = [["solver", "resolution", *quantities, "seconds", "peak MB"]]
    for r in records:
        e = r.get("errors", {})
        rows.append([r["solver"], r["resolution"],
                     *[(f"{e[q]:.2e}" if q in e and e[q] == e[q] else "-") for q in quantities],
                     f"{r.get('seconds', float('nan')):.2f}",
                     f"{r['peak_memory_mb']:.0f}" if r.get("peak_memory_mb") else "-"])
        if r.get("failed"):
            rows[-1][2] = f"FAILED: {r['failed']}"
    return rows


def format_table(records: list[dict[str, Any]]) -> str:
    rows = _table_rows(records)
    w = [max(len(str(row[i])) for row in rows if i < len(row)) for i in range(len(rows[0]))]
    return "\n".join("  ".join(str(c).ljust(w[i]) for i, c in enumerate(row)) for row in rows)


def format_markdown(records: list[dict[str, Any]]) -> str:
    """The records as a Markdown table (the docs' solver-comparison page)."""
    rows = _table_rows(records)
    lines = ["| " + " | ".join(rows[0]) + " |", "|---" * len(rows[0]) + "|"]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows[1:]])


def write_chart(records: list[dict[str, Any]], path, problem: str) -> None:
    """Error against seconds, log-log, one line per solver, points labelled by resolution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    quantities = sorted({q for r in records for q in r.get("errors", {})})
    ncol = min(2, max(len(quantities), 1))
    nrow = (max(len(quantities), 1) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 3.9 * nrow), squeeze=False)
    for ax in axes.ravel()[len(quantities):]:
        ax.set_visible(False)
    for ax, q in zip(axes.ravel(), quantities):
        for i, solver in enumerate(dict.fromkeys(r["solver"] for r in records)):
            pts = [(r["seconds"], r["errors"][q], r["resolution"]) for r in records
                   if r["solver"] == solver and q in r.get("errors", {})
                   and r["errors"][q] and r["errors"][q] == r["errors"][q]]
            if not pts:
                continue
            xs, ys, labels = zip(*pts)
            ax.loglog(xs, ys, "o-", color=f"C{i}", label=solver)
            for x, y, lab in pts:
                ax.annotate(lab, (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set_xlabel("solve time [s]")
        ax.set_ylabel(f"error: {q}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"cfframe compare {problem}: accuracy against cost")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_scene_rung(scene_name: str, solver_name: str, options: dict[str, Any],
                   t_end: float, out_dir: str) -> dict[str, Any]:
    """A short dynamical run of a built-in scene with one solver configuration.

    Errors at the final time: N and A at the particles against the exact solution where
    the scene has one (the OV star of ``tov_star`` scenes that are not stretched, the
    Oppenheimer-Snyder collapse of ``dust_collapse`` scenes); otherwise the raw values are
    returned for comparison with the finest rung (``_lapse``, ``_conformal_factor``).
    """
    from .evolve import Run
    from .io import read_snapshot
    from .scene import load_scene

    overrides = [f"field_solver.name={solver_name}", f"run.t_end={t_end}",
                 "run.figures=false", f"run.output_every={t_end}"]
    for k, v in options.items():
        overrides.append(f"field_solver.{solver_name}.{k}={json.dumps(v)}")
    scene = load_scene(scene_name, overrides)
    run = Run(scene, out_dir, quiet=True, overwrite=True)
    t0 = time.perf_counter()
    status = run.execute()
    seconds = time.perf_counter() - t0
    if status != 0:
        return {"errors": {}, "seconds": seconds, "failed": run.message[:200]}
    snap = read_snapshot(sorted(Path(out_dir).glob("snap_*.h5"))[-1])
    x = snap["Coordinates"]
    r = np.linalg.norm(x, axis=1)
    order = np.argsort(snap["ParticleIDs"])
    lapse, cf = snap["Lapse"][order], snap["ConformalFactor"][order]
    errors: dict[str, float] = {}
    exact = None
    kind = scene.analysis.kind if scene.analysis else None
    if kind == "tov_star" and scene.initial_data.options.stretch == 1.0:
        from .initial_data import tov

        exact = tov.solve(run.eos, central_density=float(run.initial_info["central_density"]))
        prof = exact.profile(r[order])
    elif kind == "dust_collapse":
        from .exact import OppenheimerSnyder

        ex = OppenheimerSnyder(float(run.initial_info["adm_mass"]),
                               float(run.initial_info["areal_radius"]))
        prof = ex.fields(np.full(r.shape, snap.time), r[order])
        exact = ex
    if exact is not None:
        errors["lapse"] = float(np.max(np.abs(lapse / prof["lapse"] - 1)))
        errors["conformal_factor"] = float(np.max(np.abs(cf / prof["conformal_factor"] - 1)))
    ts = run.timeseries.arrays()
    return {"errors": errors, "seconds": seconds, "steps": run.step,
            "extra": {"t": snap.time, "steps": run.step,
                      "rho_star_max": float(ts["rho_star_max"][-1]),
                      "adm_mass_sph": float(ts["adm_mass_sph"][-1])},
            "_lapse": lapse.tolist() if exact is None else None,
            "_conformal_factor": cf.tolist() if exact is None else None}


def compare_scene(scene_name: str, solvers: list[str], *, ladder: str | None = None,
                  t_end: float = 10.0, timeout: float = 1800.0, progress=None
                  ) -> list[dict[str, Any]]:
    """Short dynamical runs of a scene with each solver and rung; errors against the exact
    solution, or against the finest rung of the first solver when there is none."""
    import tempfile

    from . import registry

    records = []
    with tempfile.TemporaryDirectory(prefix="cfframe-compare-") as tmp:
        for name in solvers:
            rungs = _slice_ladder(registry.load("field_solver", name).resolution_ladder(),
                                  ladder)
            for label, opts in rungs:
                if progress:
                    progress(f"{scene_name}: {name} {label} ...")
                cmd = [sys.executable, "-m", "cfframe.compare", "--scene", scene_name, name,
                       json.dumps(opts), repr(float(t_end)), str(Path(tmp) / f"{name}-{label}")]
                records.append(_subprocess_record(cmd, name, label, opts, timeout))
    need_ref = [r for r in records if r.get("_lapse") is not None]
    if need_ref:
        ref = need_ref[-1] if len(solvers) == 1 else \
            [r for r in records if r["solver"] == solvers[0] and r.get("_lapse")][-1]
        for r in need_ref:
            if r is ref:
                continue
            for key, q in (("_lapse", "lapse"), ("_conformal_factor", "conformal_factor")):
                a, b = np.asarray(r[key]), np.asarray(ref[key])
                if a.shape == b.shape:
                    r["errors"][f"{q}_vs_{ref['solver']}_{ref['resolution']}"] = \
                        float(np.max(np.abs(a / b - 1)))
    for r in records:
        r.pop("_lapse", None)
        r.pop("_conformal_factor", None)
    return records


def _slice_ladder(ladder: dict[str, dict], spec: str | None):
    rungs = list(ladder.items())
    if spec:
        lo, _, hi = spec.partition("..")
        labels = [r[0] for r in rungs]
        i0 = labels.index(lo) if lo in labels else 0
        i1 = labels.index(hi) + 1 if hi in labels else len(labels)
        rungs = rungs[i0:i1]
    return rungs


def _subprocess_record(cmd, solver, label, options, timeout):
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return {"solver": solver, "resolution": label, "options": options, "errors": {},
                "seconds": time.perf_counter() - t0, "peak_memory_mb": None,
                "failed": f"timeout after {timeout} s"}
    rec: dict[str, Any] = {"solver": solver, "resolution": label, "options": options}
    try:
        res = json.loads(out.strip().splitlines()[-1])
    except (json.JSONDecodeError, IndexError):
        res = {"errors": {}, "seconds": time.perf_counter() - t0,
               "failed": (err.strip().splitlines() or ["no output"])[-1]}
    rec.update(res)  # peak_memory_mb: the worker's own maximum resident set (ru_maxrss)
    return rec


def _worker(argv: list[str]) -> int:
    """One rung in this (child) process: print its record, peak memory included, as JSON."""
    import resource

    if argv and argv[0] == "--scene":
        scene, solver, options, t_end, out_dir = argv[1], argv[2], json.loads(argv[3]), \
            float(argv[4]), argv[5]
        work = lambda: run_scene_rung(scene, solver, options, t_end, out_dir)  # noqa: E731
    else:
        problem, solver, options = argv[0], argv[1], json.loads(argv[2])
        work = lambda: solve_problem(problem, solver, options)  # noqa: E731
    try:
        res = work()
    except Exception as exc:  # noqa: BLE001 - reported to the parent as a failed rung
        res = {"errors": {}, "seconds": float("nan"),
               "failed": f"{type(exc).__name__}: {exc}".splitlines()[0]}
    res["peak_memory_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(_worker(sys.argv[1:]))


def default_out(problem: str) -> Path:
    return Path("compare") / problem
