"""Benchmarks of the spectral plugin for ``cfframe bench`` (hook ``cfframe_benchmarks``).

Each hot path beside a same-run baseline, on one BLAS thread:

* ``spectral.poisson``: one scalar Poisson solve, 3 domains x 17 x 13 x 12; baseline:
  the two angular-transform GEMMs of the same shapes (the irreducible matrix work);
* ``spectral.cf_tov.cold`` / ``.warm``: the full CF solve of the OV star (Gamma = 2,
  k = 100, M0 = 1.4) in 3D, cold, and warm-started after a small perturbation (density
  x 1.001, centre moved by 1e-3 of the radius); baseline: one two-field Poisson solve;
* ``spectral.evaluate`` / ``.evaluate_values``: 20 fields (with gradients / values only)
  at 1e5 points inside the star; baseline: a plain GEMM of the same shape,
  ``(3m, n_b) x (n_b, 20 n_r)`` (``(m, n_b) x ...`` for values), output preallocated;
* ``spectral.metric_at``: ``CFMetric.at`` (N, A, N^i and derivatives) at 1e5 points of a
  rotating star (5 primitive fields); baseline: the GEMM of its shape.
"""

from __future__ import annotations

import numpy as np

from cfframe.hookspecs import hookimpl

__all__ = ["cfframe_benchmarks", "benchmarks"]

_GRID = {"n_r": 17, "n_theta": 13, "n_phi": 12}


def _disc(radius=8.125, symmetry="none"):
    from .discretization import SpectralDiscretization

    return SpectralDiscretization(np.zeros(3), radius, shell_factors=(2.0,),
                                  symmetry=symmetry, **_GRID)


def _smooth_source(disc):
    r2 = ((disc.nodes / disc.scale) ** 2).sum(1)
    x, y, z = (disc.nodes / disc.scale).T
    return np.exp(-r2) * (1.0 + x * y + 0.5 * z**3)


# ---- Poisson ----------------------------------------------------------------------------
def _poisson_setup():
    d = _disc()
    src = _smooth_source(d)
    ang = d.ops.angular
    rng = np.random.default_rng(0)  # fixed seed: the baseline's data
    vals = rng.normal(size=(d.R, d.n_ang))
    coef = rng.normal(size=(d.R, ang.basis[1].nb))
    return {"disc": d, "source": src, "vals": vals, "coef": coef,
            "A": ang.analysis[1], "Ys": d.ops.synthesis[1]["Y"]}


def _poisson_run(ctx):
    return ctx["disc"].solve_poisson(ctx["source"])


def _transform_gemms(ctx):
    return ctx["vals"] @ ctx["A"], ctx["coef"] @ ctx["Ys"]


# ---- CF solve of the OV star ----------------------------------------------------------
def _tov_setup():
    from cfframe import registry
    from cfframe.initial_data import tov
    from cfframe.interfaces import Body, Layout, MatterSample

    from .solver import SpectralSolver

    eos = registry.create("eos", "polytrope", gamma=2.0, k=100.0)
    star = tov.solve(eos, central_density=1.28e-3)

    def sampler_for(center, factor):
        """The exact rho_* at the nodes; the (slow) profile inversion of the TOV module is
        done once per node set, so the benchmark times the solver, not the sampler."""
        c = np.asarray(center, dtype=float)
        cache = {}

        def sampler(points, weights=None):
            key = (points.shape, points.tobytes()[:4096])
            if key not in cache:
                r = np.linalg.norm(points - c, axis=1)
                cache[key] = MatterSample(factor * star.profile(r)["rho_star"],
                                          np.full(r.size, 100.0), np.zeros((r.size, 3)))
            return cache[key]

        return sampler

    def layout(center):
        return Layout(bodies=(Body(center=np.asarray(center, float), surface_radius=star.radius,
                                   support_radius=star.radius),), symmetry="none")

    solver = SpectralSolver(SpectralSolver.Options(**_GRID))
    c1 = np.array([1e-3 * star.radius, 0.0, 0.0])
    ctx = {"solver": solver, "eos": eos, "sampler0": sampler_for(np.zeros(3), 1.0),
           "layout0": layout(np.zeros(3)), "sampler1": sampler_for(c1, 1.001),
           "layout1": layout(c1)}
    ctx["previous"] = solver.solve(ctx["sampler0"], eos, ctx["layout0"])
    d = solver.discretize(ctx["layout0"])
    ctx["disc"] = d
    ctx["source2"] = np.stack([_smooth_source(d), _smooth_source(d)[::-1]])
    cold = solver.solve(ctx["sampler0"], eos, ctx["layout0"])
    warm = solver.solve(ctx["sampler1"], eos, ctx["layout1"], previous=ctx["previous"])
    ctx["extra"] = {"iterations_cold": cold.record.iterations,
                    "iterations_warm": warm.record.iterations,
                    "adm_mass_error": abs(cold.globals["adm_mass_surface"] / star.adm_mass - 1)}
    return ctx


def _tov_cold(ctx):
    return ctx["solver"].solve(ctx["sampler0"], ctx["eos"], ctx["layout0"])


def _tov_warm(ctx):
    return ctx["solver"].solve(ctx["sampler1"], ctx["eos"], ctx["layout1"],
                               previous=ctx["previous"])


def _two_field_poisson(ctx):
    return ctx["disc"].solve_poisson(ctx["source2"])


# ---- CF solve of a binary on two domain sets -------------------------------------------
def _binary_setup(separation: float = 24.0):
    from cfframe import registry
    from cfframe.initial_data import tov
    from cfframe.interfaces import Body, Layout, MatterSample

    from .solver import SpectralSolver

    eos = registry.create("eos", "polytrope", gamma=2.0, k=100.0)
    star = tov.solve(eos, central_density=1.28e-3)
    centers = np.array([[separation / 2, 0.0, 0.0], [-separation / 2, 0.0, 0.0]])
    cache = {}

    def sampler(points, weights=None):
        """Exact rho_* of both stars (weights select them); cached per node set so the
        benchmark times the solver, not the TOV profile inversion."""
        key = (points.shape, points.tobytes()[:4096])
        if key not in cache:
            cache[key] = [star.profile(np.linalg.norm(points - c, axis=1))["rho_star"]
                          for c in centers]
        w = (1.0, 1.0) if weights is None else weights
        rho = w[0] * cache[key][0] + w[1] * cache[key][1]
        return MatterSample(rho, np.full(len(points), 100.0), np.zeros((len(points), 3)))

    def body(i, weights):
        return Body(center=centers[i], surface_radius=star.radius,
                    support_radius=star.radius, weights=weights)

    solver = SpectralSolver(SpectralSolver.Options(**_GRID))
    binary = Layout(bodies=(body(0, np.array([1.0, 0.0])), body(1, np.array([0.0, 1.0]))),
                    symmetry="equatorial")
    singles = [Layout(bodies=(body(i, None),), symmetry="equatorial") for i in (0, 1)]
    alone = [_one_star(sampler, i) for i in (0, 1)]
    ctx = {"solver": solver, "eos": eos, "sampler": sampler, "binary": binary,
           "singles": singles, "alone": alone}
    m = _binary_run(ctx)
    ctx["extra"] = {"iterations": m.record.iterations,
                    "mass_surface_vs_volume": abs(m.globals["adm_mass_surface"]
                                                  / m.globals["adm_mass_volume"] - 1)}
    return ctx


def _one_star(sampler, i):
    w = np.eye(2)[i]
    return lambda points, weights=None: sampler(points, w)


def _binary_run(ctx):
    return ctx["solver"].solve(ctx["sampler"], ctx["eos"], ctx["binary"])


def _two_single_solves(ctx):
    return [ctx["solver"].solve(s, ctx["eos"], lay)
            for s, lay in zip(ctx["alone"], ctx["singles"])]


# ---- evaluation at points -------------------------------------------------------------
def _eval_setup(gradient: bool, n_points: int = 100_000, n_fields: int = 20):
    d = _disc()
    rng = np.random.default_rng(1)  # fixed seed: reproducible fields and points
    vals = rng.normal(size=(n_fields, len(d.nodes)))
    # points uniformly in the nucleus (where the particles are)
    u = rng.normal(size=(n_points, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    pts = u * (d.scale * rng.uniform(0, 1, n_points) ** (1 / 3))[:, None]
    ev = d.evaluator(vals)
    nb = d.ops.angular.basis[1].nb
    rows = (3 if gradient else 1) * n_points
    Y = rng.normal(size=(rows, nb))
    C = rng.normal(size=(nb, n_fields * d.ops.n_r))
    out = np.empty((rows, C.shape[1]))
    return {"ev": ev, "points": pts, "gradient": gradient, "Y": Y, "C": C, "out": out,
            "extra": {"n_b": nb, "n_r": d.ops.n_r}}


def _eval_run(ctx):
    return ctx["ev"].evaluate(ctx["points"], gradient=ctx["gradient"])


def _gemm(ctx):
    return np.matmul(ctx["Y"], ctx["C"], out=ctx["out"])


def _metric_setup(n_points: int = 100_000):
    from cfframe import registry
    from cfframe.interfaces import Body, Layout, MatterSample

    from .solver import SpectralSolver

    eos = registry.create("eos", "polytrope", gamma=2.0, k=100.0)
    R = 8.0

    def sampler(points, weights=None):
        r = np.linalg.norm(points, axis=1)
        rho = np.where(r < R, 1e-3 * np.sinc(r / R), 0.0)  # n = 1 polytrope-like profile
        u = np.cross([0.0, 0.0, 0.02], points) * (r < R)[:, None]
        return MatterSample(rho, np.full(r.size, 100.0), u)

    layout = Layout(bodies=(Body(center=np.zeros(3), surface_radius=R, support_radius=R),))
    metric = SpectralSolver(SpectralSolver.Options(**_GRID)).solve(sampler, eos, layout)
    ctx = _eval_setup(True, n_points, 5)
    ctx["metric"] = metric
    return ctx


def _metric_run(ctx):
    return ctx["metric"].at(ctx["points"])


def benchmarks():
    from cfframe.bench import Benchmark

    grid = dict(_GRID, domains=3)
    out = [
        Benchmark("spectral.poisson", dict(grid, fields=1), _poisson_setup, _poisson_run,
                  _transform_gemms, "analysis + synthesis GEMMs", threads=1),
        Benchmark("spectral.evaluate", {"fields": 20, "points": 100_000, "gradients": True},
                  lambda: _eval_setup(True), _eval_run, _gemm, "GEMM (3m, n_b)x(n_b, 20 n_r)",
                  threads=1),
        Benchmark("spectral.evaluate_values", {"fields": 20, "points": 100_000,
                                               "gradients": False},
                  lambda: _eval_setup(False), _eval_run, _gemm, "GEMM (m, n_b)x(n_b, 20 n_r)",
                  threads=1),
        Benchmark("spectral.metric_at", {"fields": 5, "points": 100_000}, _metric_setup,
                  _metric_run, _gemm, "GEMM (3m, n_b)x(n_b, 5 n_r)", threads=1),
    ]
    try:
        from cfframe.initial_data import tov  # noqa: F401
    except ImportError:  # the OV benchmarks need the project's TOV solver
        return out
    out += [
        Benchmark("spectral.cf_tov.cold", dict(grid, star="OV Gamma=2 M0=1.4"), _tov_setup,
                  _tov_cold, _two_field_poisson, "one two-field Poisson solve", threads=1),
        Benchmark("spectral.cf_tov.warm", dict(grid, perturbation="rho x1.001, shift 1e-3 R"),
                  _tov_setup, _tov_warm, _two_field_poisson, "one two-field Poisson solve",
                  threads=1),
        Benchmark("spectral.cf_binary", dict(grid, sets=2, separation="24 (2.95 r_s)",
                                             symmetry="equatorial"),
                  _binary_setup, _binary_run, _two_single_solves,
                  "the two stars solved alone (one set each, cold)", threads=1),
    ]
    return out


@hookimpl
def cfframe_benchmarks():
    return benchmarks()
