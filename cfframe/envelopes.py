"""Failure envelopes of the field solvers: where each breaks down or becomes useless.

Each sweep pushes one parameter toward a known failure and records, per value, whether the
CF solve converged (or how it failed: :class:`~cfframe.errors.FieldSolveError`, a
``ValueError`` naming the problem, ...), its iterations and its error against an exact
answer.  ``python docs/scripts/failure_envelopes.py`` runs them all and writes the table of
docs/compare.md.

Sweeps
------
``compactness``
    OV stars of increasing central density, through the maximum-mass model
    (rho_c = 3.18e-3 for k = 100): exact TOV matter at the nodes, N and A against exact.
``horizon``
    the exact Oppenheimer-Snyder dust collapse (R0 = 10) at maximal times through horizon
    formation to the late slices: the exact matter (rho_*, u~) of each slice at the nodes,
    N and the shift against the exact slice.
``horizon-cold``
    the same slices, every solve started from flat space (what a first solve, or a restart
    without the stored metric, faces).
``boundary``
    the OV star with the grid's box half-width / the FEM ball radius shrinking toward the
    star (no effect on a spectral solver, which compactifies to infinity).
``resolution``
    every rung of the solver's ladder on the OV star.
``separation``
    two Gaussians at increasing separation in one expansion centred between them (the
    non-spherical case a single spectral domain set handles badly).
``separation-sets``
    the same Gaussians on the solver's own domain sets of a two-body layout (spectral:
    one set per Gaussian; multigrid, fem: one grid or mesh around both).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import FieldSolveError
from .interfaces import Body, Layout, MatterSample

__all__ = ["EnvelopePoint", "SWEEPS", "run_sweep", "classify"]


@dataclass
class EnvelopePoint:
    sweep: str
    solver: str
    value: float
    status: str                    # "ok", "inaccurate", "not converged", "error"
    error: float = float("nan")
    iterations: int = 0
    seconds: float = 0.0
    message: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("sweep", "solver", "value", "status", "error",
                                                "iterations", "seconds", "message", "extra")}


def classify(error: float, threshold: float) -> str:
    return "ok" if error <= threshold else "inaccurate"


def _solve(solver, sampler, eos, layout):
    t0 = time.perf_counter()
    metric = solver.solve(sampler, eos, layout)
    return metric, time.perf_counter() - t0


def _attempt(sweep, solver_name, value, fn, threshold) -> EnvelopePoint:
    t0 = time.perf_counter()
    try:
        err, iters, extra = fn()
    except FieldSolveError as exc:
        return EnvelopePoint(sweep, solver_name, value, "not converged",
                             iterations=int(exc.iterations or 0),
                             seconds=time.perf_counter() - t0,
                             message=str(exc).splitlines()[0][:160])
    except (ValueError, NotImplementedError, FloatingPointError) as exc:
        return EnvelopePoint(sweep, solver_name, value, "error",
                             seconds=time.perf_counter() - t0,
                             message=f"{type(exc).__name__}: {exc}".splitlines()[0][:160])
    return EnvelopePoint(sweep, solver_name, value, classify(err, threshold), error=err,
                         iterations=iters, seconds=time.perf_counter() - t0, extra=extra)


def _polytrope(k=100.0):
    from . import registry

    return registry.create("eos", "polytrope", gamma=2.0, k=k)


def _spherical_layout(radius, symmetry="spherical"):
    return Layout(bodies=(Body(center=np.zeros(3), surface_radius=radius,
                               support_radius=radius, axes=np.full(3, radius)),),
                  symmetry=symmetry)


def _tov_case(solver, star, symmetry="spherical"):
    from .compare import _exact_sampler, _probe_points

    metric, _ = _solve(solver, _exact_sampler(star), star.eos,
                       _spherical_layout(star.radius, symmetry))
    pts = _probe_points(1.5 * star.radius, n=600, symmetry="spherical")
    m = metric.at(pts)
    prof = star.profile(np.linalg.norm(pts, axis=1))
    err = float(max(np.max(np.abs(m.lapse / prof["lapse"] - 1)),
                    np.max(np.abs(m.conformal_factor / prof["conformal_factor"] - 1))))
    return err, metric.record.iterations, {"compactness": star.adm_mass / star.radius,
                                           "central_lapse": float(star.profile(
                                               np.zeros(1))["lapse"][0])}


def sweep_compactness(solver_name, options, values=None, threshold=1e-4):
    from . import registry
    from .initial_data import tov

    values = values or [2e-4, 8e-4, 1.28e-3, 2e-3, 3.18e-3, 5e-3, 8e-3, 1.5e-2]
    out = []
    for rho_c in values:
        solver = registry.create("field_solver", solver_name, options)
        star = tov.solve(_polytrope(), central_density=rho_c)
        out.append(_attempt("compactness", solver_name, rho_c,
                            lambda s=solver, st=star: _tov_case(s, st), threshold))
    return out


def sweep_boundary(solver_name, options, values=None, threshold=1e-3):
    """Grid box half-width / FEM outer radius in units of the stellar radius."""
    from . import registry
    from .initial_data import tov

    star = tov.solve(_polytrope(), central_density=1.28e-3)
    values = values or [1.1, 1.5, 2.0, 3.0, 4.0, 6.0]
    key = {"multigrid": "box_factor", "fem": "outer_radius_factor"}.get(solver_name)
    out = []
    for v in values:
        opts = dict(options)
        if key:
            opts[key] = v
        elif v != values[0]:
            continue  # no outer boundary to move: one point suffices
        try:
            solver = registry.create("field_solver", solver_name, opts)
        except Exception as exc:  # noqa: BLE001 - an option out of range is a finding
            out.append(EnvelopePoint("boundary", solver_name, v, "error",
                                     message=str(exc).splitlines()[0][:160]))
            continue
        out.append(_attempt("boundary", solver_name, v,
                            lambda s=solver: _tov_case(s, star), threshold))
    return out


def sweep_resolution(solver_name, options, values=None, threshold=1e-3):
    from . import registry
    from .initial_data import tov

    star = tov.solve(_polytrope(), central_density=1.28e-3)
    out = []
    ladder = registry.load("field_solver", solver_name).resolution_ladder()
    for i, (label, rung) in enumerate(ladder.items()):
        solver = registry.create("field_solver", solver_name, {**options, **rung})
        p = _attempt("resolution", solver_name, float(i),
                     lambda s=solver: _tov_case(s, star), threshold)
        p.extra["rung"] = label
        out.append(p)
    return out


def sweep_horizon(solver_name, options, values=None, threshold=1e-2, areal_radius=10.0,
                  warm=True):
    """The exact dust collapse's own matter at maximal times t (R0 = 10: horizon at 38.4 at
    the centre, 43.6 at the surface, t_max = 59.4), each solve warm-started from the
    previous time's metric as in a dynamical run (``warm=False``: every solve starts from
    flat space, the ``horizon-cold`` sweep)."""
    from . import registry
    from .exact import OppenheimerSnyder

    ex = OppenheimerSnyder(1.0, areal_radius)
    t_c, t_s = ex.horizon_times()
    values = values or [0.0, 10.0, 20.0, 30.0, 34.0, 36.0, 38.0, t_c, 40.0, 42.0, t_s, 46.0,
                        50.0, 55.0, ex.t_max - 1.0]
    eos = registry.create("eos", "dust")
    solver = registry.create("field_solver", solver_name, options)
    out = []
    state = {"previous": None}
    for t in values:
        rs = float(ex.surface_radius(t)[0])

        def case(s=solver, t=t, rs=rs):
            def sampler(pts, w=None):
                r = np.linalg.norm(pts, axis=1)
                m = ex.matter(np.full(r.shape, t), r)
                inside = r < rs
                nhat = np.where(r[:, None] > 0, pts / np.where(r > 0, r, 1)[:, None], 0)
                return MatterSample(np.where(inside, m["rho_star"], 0.0), np.zeros(len(r)),
                                    np.where(inside, m["u_tilde_r"], 0.0)[:, None] * nhat)

            metric = s.solve(sampler, eos, _spherical_layout(rs),
                             previous=state["previous"] if warm else None)
            state["previous"] = metric
            rr = np.linspace(0.05, 1.5, 40) * rs
            pts = np.stack([rr, np.zeros_like(rr), np.zeros_like(rr)], axis=1)
            m = metric.at(pts)
            f = ex.fields(np.full(rr.shape, t), rr)
            err_n = float(np.max(np.abs(m.lapse / f["lapse"] - 1)))
            scale = float(np.max(np.abs(f["shift_r"])))
            err_s = float(np.max(np.abs(m.shift[:, 0] - f["shift_r"]))) / scale \
                if scale > 1e-8 else float(np.max(np.abs(m.shift[:, 0])))
            return max(err_n, err_s), metric.record.iterations, {
                "lapse_error": err_n, "shift_error": err_s,
                "central_lapse": float(ex.central_lapse(t))}

        p = _attempt("horizon", solver_name, float(t), case, threshold)
        out.append(p)
        if p.status in ("not converged", "error"):
            state["previous"] = None  # the next attempt starts cold
    return out


def sweep_horizon_cold(solver_name, options, values=None, threshold=1e-2):
    return sweep_horizon(solver_name, options, values, threshold, warm=False)


def sweep_separation(solver_name, options, values=None, threshold=1e-3, *, sets=False):
    """Two unit Gaussians at the separations ``values``: in one expansion centred between
    them (:func:`cfframe.compare._linear`), or with ``sets`` on the solver's own domain
    sets of a two-body layout (:func:`cfframe.compare._linear_sets`)."""
    from . import registry
    from .compare import _linear, _linear_sets

    linear = _linear_sets if sets else _linear
    name = "separation-sets" if sets else "separation"
    values = values or [0.0, 1.0, 2.0, 3.0, 4.0, 6.0]
    out = []
    for d in values:
        solver = registry.create("field_solver", solver_name, options)

        def case(s=solver, d=d):
            res = linear(s, [[-d / 2, 0.0, 0.0], [d / 2, 0.0, 0.0]], [1.0, 1.0],
                         "equatorial", 2.0 + d / 2)
            return res["potential"], 0, {}

        out.append(_attempt(name, solver_name, d, case, threshold))
    return out


def sweep_separation_sets(solver_name, options, values=None, threshold=1e-3):
    return sweep_separation(solver_name, options, values, threshold, sets=True)


SWEEPS = {
    "compactness": (sweep_compactness, "central density rho_c (k = 100, Gamma = 2; maximum "
                    "mass at 3.18e-3)", 1e-4),
    "horizon": (sweep_horizon, "maximal time t of the exact R0 = 10 dust collapse (horizon "
                "38.4 -> 43.6), each solve warm-started from the previous slice", 1e-2),
    "horizon-cold": (sweep_horizon_cold, "as horizon, every solve started from flat space",
                     1e-2),
    "boundary": (sweep_boundary, "outer boundary / stellar radius (grids, FEM)", 1e-3),
    "resolution": (sweep_resolution, "rung of the resolution ladder", 1e-3),
    "separation": (sweep_separation, "separation of two unit Gaussians (s = 1) in one "
                   "expansion", 1e-3),
    "separation-sets": (sweep_separation_sets, "separation of the two Gaussians on the "
                        "solver's two-body domain sets", 1e-3),
}


def run_sweep(name: str, solver_name: str, options: dict[str, Any] | None = None,
              values=None) -> list[EnvelopePoint]:
    fn, _, threshold = SWEEPS[name]
    return fn(solver_name, dict(options or {}), values, threshold)
