"""Benchmarks of the fem plugin for ``cfframe bench`` (hook ``cfframe_benchmarks``).

All on one BLAS thread, each beside a same-run baseline; meshes of about 1e4 and 1e5
degrees of freedom (P1: half-ball 8 cells = 9009, ball 14 cells = 90273; P2: octant 6
cells = 8763, half-ball 9 cells = 97309; R_out = 3 R_in, radial aspect 1.5):

* ``fem.assembly``: every matrix of :class:`~.spaces.FEMOperators` (K, M, three gradient
  matrices, outer-sphere mass and multipole moments) from the mesh; baseline: scikit-fem
  assembling the stiffness matrix alone (``asm(laplace, Basis(mesh, element))``);
* ``fem.poisson``: one Poisson solve (DtN condition, source a Gaussian with l = 0, 2 parts)
  from zero to relative residual 1e-12 with the set-up AMG / p-multigrid preconditioned
  CG; baseline: at 1e4 the direct sparse solve of the same matrix (SuperLU,
  ``scipy.sparse.linalg.splu`` factor + solve, Robin part only); at 1e5 the direct solve
  is out of reach (measured: 422 s to factor the 68705-unknown P2 matrix), so
  Jacobi-preconditioned CG to the same residual.  CG iterations and the preconditioner
  set-up time are in ``extra``;
* ``fem.poisson_warm`` (1e4): the same solve warm-started from the solution for a source
  0.1% off (what a CF iteration sees);
* ``fem.evaluate`` (P2, 1e4 and 1e5, 5 fields, 1e5 points in the core): values and
  recovered gradients at the points (KD-tree start, walk, Newton on curved elements);
  baseline: the KD-tree nearest-centroid query of the same points alone;
* ``fem.cf_ov`` (P2 octant, 6 cells): the full CF solve of the OV1 star (Gamma = 2, M0 = 1,
  r_s = 6.874, exact matter at the nodes) from cold; baseline: one two-field Poisson
  solve on the same mesh.
"""

from __future__ import annotations

import numpy as np

from cfframe.hookspecs import hookimpl

__all__ = ["cfframe_benchmarks", "benchmarks"]

#: (degree, sector, cells) with about 1e4 and 1e5 unknowns
SIZES = {(1, "1e4"): ("half", 8), (1, "1e5"): ("ball", 14),
         (2, "1e4"): ("octant", 6), (2, "1e5"): ("half", 9)}


def _mesh(degree, size):
    from .mesh import BallMeshSpec, build_ball_mesh

    sector, cells = SIZES[(degree, size)]
    return build_ball_mesh(BallMeshSpec(1.0, 3.0, cells, 1.5, sector))


def _operators(degree, size):
    from .spaces import FEMOperators

    return FEMOperators(_mesh(degree, size), degree, "dtn", 6)


def _assembly(degree, size):
    def setup():
        from skfem import Basis, ElementTetP1, ElementTetP2

        mesh = _mesh(degree, size)
        sk = mesh.skfem_mesh(degree)
        elem = ElementTetP1() if degree == 1 else ElementTetP2()
        return {"mesh": mesh, "sk": sk, "elem": elem, "Basis": Basis}

    def run(ctx):
        from .spaces import FEMOperators

        ops = FEMOperators(ctx["mesh"], degree, "dtn", 6)
        ctx["extra"] = {"unknowns": ops.N}
        return ops

    def baseline(ctx):
        from skfem import asm
        from skfem.models.poisson import laplace

        return asm(laplace, ctx["Basis"](ctx["sk"], ctx["elem"]))

    return setup, run, baseline


def _source(ops):
    x = ops.nodes
    r2 = (x**2).sum(1)
    return np.exp(-r2 / 0.25) * (1.0 + (x[:, 0] ** 2 - x[:, 1] ** 2) / 0.25)


def _poisson(degree, size, warm=False):
    def setup():
        import time

        ops = _operators(degree, size)
        sig = ops.scalar_signature()
        sysm = ops.system(sig)
        t0 = time.perf_counter()
        sysm.preconditioner()
        setup_time = time.perf_counter() - t0
        f = _source(ops)
        x0 = None
        if warm:
            x0 = ops.solve_poisson(1.001 * f[None], [sig])
        n0 = len(sysm.iterations)
        ops.solve_poisson(f[None], [sig], x0)
        ctx = {"ops": ops, "sig": sig, "f": f, "x0": x0, "sys": sysm,
               "extra": {"unknowns": ops.N, "cg_iterations": sysm.iterations[n0],
                         "preconditioner_setup_s": setup_time}}
        b = -(ops.M @ f)[sysm.free]
        ctx["b"] = b
        if size == "1e4":
            import scipy.sparse.linalg as spla

            ctx["direct"] = lambda: spla.splu(sysm.A.tocsc()).solve(b)
        else:
            from .spaces import pcg_columns

            A = sysm.A
            dinv = 1.0 / A.diagonal()
            ctx["direct"] = lambda: pcg_columns(A, b[:, None], np.zeros((len(b), 1)), dinv,
                                                1e-12, 100000)
        return ctx

    def run(ctx):
        return ctx["ops"].solve_poisson(ctx["f"][None], [ctx["sig"]], ctx["x0"])

    def baseline(ctx):
        return ctx["direct"]()

    return setup, run, baseline


def _evaluate(size):
    def setup():
        from scipy.spatial import cKDTree

        from .discretization import FEMDiscretization
        from .mesh import SECTORS

        ops = _operators(2, size)
        sym = {"ball": "none", "half": "equatorial", "octant": "spherical"}[ops.sector]
        disc = FEMDiscretization(ops, np.zeros(3), sym)
        rng = np.random.default_rng(5)  # fixed seed: reproducible points
        d = rng.normal(size=(100000, 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        pts = d * (rng.uniform(0, 1, len(d)) ** (1 / 3))[:, None]
        for ax in SECTORS[ops.sector]:
            pts[:, ax] = np.abs(pts[:, ax])
        f = _source(ops)
        vals = np.stack([f * (1 + 0.1 * k) for k in range(5)])
        ev = disc.evaluator(vals)
        _ = ops.locator  # built once per mesh (not timed)
        tree = cKDTree(ops.mesh.p[:, ops.skmesh.t].mean(axis=1).T)
        return {"ev": ev, "pts": pts, "tree": tree,
                "extra": {"unknowns": ops.N, "points": len(pts), "fields": 5}}

    def run(ctx):
        return ctx["ev"].evaluate(ctx["pts"], gradient=True)

    def baseline(ctx):
        return ctx["tree"].query(ctx["pts"])

    return setup, run, baseline


def _cf_ov():
    def setup():
        from cfframe import registry
        from cfframe.initial_data import tov
        from cfframe.interfaces import Body, Layout, MatterSample

        from .solver import FEMOptions, FEMSolver

        star = tov.solve(registry.create("eos", "polytrope", gamma=2.0, k=1.0), adm_mass=1.0,
                         radius=6.874)
        k = star.eos.reference_entropy

        def sampler(points, weights=None):
            r = np.linalg.norm(points, axis=1)
            rs = np.where(r < star.radius, star.profile(r)["rho_star"], 0.0)
            return MatterSample(rs, np.full(len(r), k), np.zeros_like(points))

        lay = Layout(bodies=(Body(np.zeros(3), star.radius, star.radius),),
                     symmetry="spherical")
        solver = FEMSolver(FEMOptions(cells=6, degree=2))
        disc = solver.discretize(lay)
        src = np.stack([_source(disc.ops), 0.5 * _source(disc.ops)])
        m = solver.solve(sampler, star.eos, lay)
        return {"solver": solver, "sampler": sampler, "eos": star.eos, "layout": lay,
                "disc": disc, "src": src,
                "extra": {"unknowns": disc.ops.N, "iterations": m.record.iterations}}

    def run(ctx):
        return ctx["solver"].solve(ctx["sampler"], ctx["eos"], ctx["layout"])

    def baseline(ctx):
        ops = ctx["disc"].ops
        return ops.solve_poisson(ctx["src"], [ops.scalar_signature()] * 2)

    return setup, run, baseline


def benchmarks():
    """The fem benchmarks (module docstring)."""
    from cfframe.bench import Benchmark

    out = []
    for degree in (1, 2):
        for size in ("1e4", "1e5"):
            sector, cells = SIZES[(degree, size)]
            params = {"degree": degree, "dofs": size, "sector": sector, "cells": cells,
                      "threads": 1}
            s, r, b = _assembly(degree, size)
            out.append(Benchmark("fem.assembly", dict(params), s, r, b,
                                 "skfem stiffness assembly alone", threads=1))
            s, r, b = _poisson(degree, size)
            out.append(Benchmark("fem.poisson", dict(params), s, r, b,
                                 "SuperLU factor + solve" if size == "1e4"
                                 else "Jacobi-PCG to the same residual", threads=1))
    for degree in (1, 2):
        sector, cells = SIZES[(degree, "1e4")]
        s, r, b = _poisson(degree, "1e4", warm=True)
        out.append(Benchmark("fem.poisson_warm", {"degree": degree, "dofs": "1e4",
                                                  "sector": sector, "cells": cells,
                                                  "threads": 1},
                             s, r, b, "SuperLU factor + solve", threads=1))
    for size in ("1e4", "1e5"):
        sector, cells = SIZES[(2, size)]
        s, r, b = _evaluate(size)
        out.append(Benchmark("fem.evaluate", {"degree": 2, "dofs": size, "sector": sector,
                                              "cells": cells, "points": 100000, "fields": 5,
                                              "threads": 1},
                             s, r, b, "cKDTree nearest-centroid query", threads=1))
    s, r, b = _cf_ov()
    out.append(Benchmark("fem.cf_ov", {"degree": 2, "cells": 6, "sector": "octant",
                                       "threads": 1}, s, r, b,
                         "one two-field Poisson solve", threads=1))
    return out


@hookimpl
def cfframe_benchmarks():
    return benchmarks()
