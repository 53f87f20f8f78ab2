"""Benchmarks of the multigrid plugin for ``cfframe bench`` (hook ``cfframe_benchmarks``).

All on one BLAS thread, each beside a same-run baseline:

* ``multigrid.setup`` (cells 64, 128; full grid, 7-point Laplacian): building the pyamg
  hierarchy (Ruge-Stuben, the solver default); baseline: the direct DST-I solve of the
  same grid (``scipy.fft.dstn``, :mod:`.direct`);
* ``multigrid.solve`` (cells 64, 128): one AMG solve from zero to relative residual 1e-8
  (plain V-cycles; ``.cg``: CG-accelerated, the solver default); baseline: the same DST
  solve.  The cycles used are recorded in ``extra``;
* ``multigrid.setup.64.sa`` / ``multigrid.solve.64.sa``: the same with smoothed
  aggregation;
* ``multigrid.solve_warm`` (cells 64, CG): the same solve warm-started from the solution
  of a source differing by 0.1% (what a CF iteration or a time step sees);
* ``multigrid.cf_tov`` (cells 32, half grid): the full CF solve of the OV1 star (Gamma = 2,
  M0 = 1, r_s = 6.874, exact matter at the nodes), warm-started from the solution of a
  density 0.1% off; baseline: one two-field Poisson solve on the same grid;
* ``multigrid.evaluate`` (cells 64, 5 fields, 1e5 points in the star): tricubic values
  and gradients; baseline: ``scipy.ndimage.map_coordinates`` (order 3, no prefilter),
  values only, 5 fields.
"""

from __future__ import annotations

import numpy as np

from cfframe.hookspecs import hookimpl

__all__ = ["cfframe_benchmarks", "benchmarks"]


def _poisson_context(cells: int):
    from .direct import dst_solve
    from .grid import CartesianGrid
    from .operators import system_matrix

    g = CartesianGrid((0.0, 0.0, 0.0), 1.0, cells)
    A, key = system_matrix(g, 1, 2)
    m = cells - 1
    x = np.linspace(-1, 1, cells + 1)[1:-1]
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    b = (np.exp(-8.0 * ((X - 0.1) ** 2 + Y**2 + (Z + 0.2) ** 2)) * (1 + X * Y)).ravel()
    b *= (2.0 / cells) ** 2
    return {"grid": g, "A": A, "key": key, "b": b, "shape": (m, m, m), "dst": dst_solve}


def _setup_ctx(cells, method="ruge_stuben"):
    def setup():
        ctx = _poisson_context(cells)
        ctx["method"] = method
        ctx["extra"] = {"unknowns": int(ctx["A"].shape[0])}
        return ctx

    return setup


def _build(ctx):
    from .amg import _build

    return _build(ctx["A"], ctx.get("method", "ruge_stuben"))


def _dst(ctx):
    return ctx["dst"](ctx["b"].reshape(ctx["shape"]), 2)


def _solve_ctx(cells, warm=False, accel="none", method="ruge_stuben"):
    def setup():
        from .amg import AMGSettings, amg_solve, hierarchy

        ctx = _poisson_context(cells)
        ctx["ml"] = hierarchy(ctx["A"], ctx["key"], method)
        ctx["settings"] = AMGSettings(tolerance=1e-8, max_cycles=200, accel=accel)
        ctx["x0"] = None
        if warm:
            x, _, _ = amg_solve(ctx["ml"], 1.001 * ctx["b"], None,
                                AMGSettings(tolerance=1e-12, max_cycles=200))
            ctx["x0"] = x
        _, cycles, rel = amg_solve(ctx["ml"], ctx["b"], ctx["x0"], ctx["settings"])
        ctx["extra"] = {"cycles_to_rtol_1e-8": cycles, "relative_residual": rel,
                        "unknowns": int(ctx["A"].shape[0])}
        return ctx

    return setup


def _solve(ctx):
    from .amg import amg_solve

    return amg_solve(ctx["ml"], ctx["b"], ctx["x0"], ctx["settings"])


# ---- the CF solve of the OV1 star --------------------------------------------------------
def _tov_setup():
    from cfframe import registry
    from cfframe.initial_data import tov
    from cfframe.interfaces import Body, Layout, MatterSample

    from .solver import MultigridOptions, MultigridSolver

    eos = registry.create("eos", "polytrope", gamma=2.0, k=1.0)
    star = tov.solve(eos, adm_mass=1.0, radius=6.874)
    k = star.eos.reference_entropy
    cache = {}

    def sampler_for(factor):
        def sampler(points, weights=None):
            key = points.shape
            if key not in cache:  # the TOV profile inversion is slow: once per node set
                cache[key] = star.profile(np.linalg.norm(points, axis=1))["rho_star"]
            n = len(points)
            return MatterSample(factor * cache[key], np.full(n, k), np.zeros((n, 3)))

        return sampler

    solver = MultigridSolver(MultigridOptions(cells=32, box_factor=1.75))
    lay = Layout(bodies=(Body(np.zeros(3), star.radius, star.radius),), symmetry="spherical")
    previous = solver.solve(sampler_for(1.001), star.eos, lay)
    disc = solver.discretize(lay)
    memory = {k: v.copy() for k, v in disc.memory.items()}
    m = solver.solve(sampler_for(1.0), star.eos, lay, previous=previous)
    src = np.stack([np.exp(-((disc.nodes / 4.0) ** 2).sum(1))] * 2)
    return {"solver": solver, "sampler": sampler_for(1.0), "eos": star.eos, "layout": lay,
            "previous": previous, "disc": disc, "source": src, "memory": memory,
            "extra": {"cf_iterations": m.record.iterations,
                      "linear_cycles": m.record.details["linear_cycles"],
                      "nodes": int(disc.grid.size)}}


def _tov_run(ctx):
    ctx["disc"].memory = {k: v.copy() for k, v in ctx["memory"].items()}  # the step before
    return ctx["solver"].solve(ctx["sampler"], ctx["eos"], ctx["layout"],
                               previous=ctx["previous"])


def _two_field_poisson(ctx):
    d = ctx["disc"]
    d.memory.clear()  # a cold solve, not the warm-start memory
    return d.solve_poisson(ctx["source"])


# ---- evaluation at points -----------------------------------------------------------------
def _evaluate_setup():
    from .discretization import GridDiscretization
    from .grid import CartesianGrid

    g = CartesianGrid((0.0, 0.0, 0.0), 12.0, 64)
    d = GridDiscretization(g)
    r2 = (d.nodes**2).sum(1)
    vals = np.stack([np.exp(-r2 / (10.0 * (j + 1))) for j in range(5)])
    rng = np.random.default_rng(1)  # fixed seed: the same points in every run
    pts = rng.uniform(-7.0, 7.0, (100_000, 3))
    ev = d.evaluator(vals)
    coords = ((pts - g.origin) / g.spacing).T.copy()
    return {"ev": ev, "points": pts, "coords": coords, "cube": g.reshape(vals),
            "extra": {"fields": 5, "points": len(pts)}}


def _evaluate(ctx):
    return ctx["ev"].evaluate(ctx["points"], gradient=True)


def _map_coordinates(ctx):
    from scipy.ndimage import map_coordinates

    return [map_coordinates(c, ctx["coords"], order=3, prefilter=False) for c in ctx["cube"]]


def benchmarks():
    from cfframe.bench import Benchmark

    out = []
    for cells in (64, 128):
        out.append(Benchmark(f"multigrid.setup.{cells}", {"cells": cells, "grid": "full"},
                             _setup_ctx(cells), _build, _dst, "DST-I direct solve", threads=1))
        out.append(Benchmark(f"multigrid.solve.{cells}", {"cells": cells, "rtol": 1e-8},
                             _solve_ctx(cells), _solve, _dst, "DST-I direct solve", threads=1))
        out.append(Benchmark(f"multigrid.solve.{cells}.cg", {"cells": cells, "rtol": 1e-8,
                                                             "accel": "cg"},
                             _solve_ctx(cells, accel="cg"), _solve, _dst, "DST-I direct solve",
                             threads=1))
    out.append(Benchmark("multigrid.setup.64.sa", {"cells": 64, "amg": "smoothed_aggregation"},
                         _setup_ctx(64, "smoothed_aggregation"), _build, _dst,
                         "DST-I direct solve", threads=1))
    out.append(Benchmark("multigrid.solve.64.sa", {"cells": 64, "rtol": 1e-8, "accel": "cg",
                                                   "amg": "smoothed_aggregation"},
                         _solve_ctx(64, accel="cg", method="smoothed_aggregation"), _solve, _dst,
                         "DST-I direct solve", threads=1))
    out.append(Benchmark("multigrid.solve_warm.64", {"cells": 64, "rtol": 1e-8,
                                                     "start": "0.1% off"},
                         _solve_ctx(64, warm=True, accel="cg"), _solve, _dst,
                         "DST-I direct solve",
                         threads=1))
    out.append(Benchmark("multigrid.cf_tov", {"cells": 32, "grid": "half", "start": "warm"},
                         _tov_setup, _tov_run, _two_field_poisson,
                         "one cold two-field Poisson solve", threads=1))
    out.append(Benchmark("multigrid.evaluate", {"cells": 64, "fields": 5, "points": 100_000},
                         _evaluate_setup, _evaluate, _map_coordinates,
                         "map_coordinates order 3, values only", threads=1))
    return out


@hookimpl
def cfframe_benchmarks():
    return benchmarks()
