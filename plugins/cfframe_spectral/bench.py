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

Binaries (two exact OV stars, centres d = 3 R apart on x, equatorial symmetry, one
domain set of 3 x 17 x 13 x 12 per star):

* ``spectral.cf_binary.cold`` / ``.warm``: the CF solve at rest, cold, and warm-started
  from it after density x 1.001 and the centres moved by +-1e-3 R in y; baseline: the two
  stars solved alone on one set each, cold / warm from their own solves the same way;
* ``spectral.sample_binary``: the SPH matter at both sets' nodes from 1e5 stored particles
  (half per star, z > 0 with mirror ghosts), as the CF driver samples it: per set the
  total and the set's own star (its body weights); baseline: one unweighted sample at
  all the nodes of both sets (one kernel sum per node);
* ``spectral.comp_binary``: one CF iteration's "comp" evaluation of a binary: each set's
  (nu, beta) and their gradients at the other set's 7956 nodes, through
  ``Discretization.at_points`` built once per solve (its construction is not timed; its
  time is in ``extra``); baseline: the GEMM floor of that contraction, per set one GEMM
  ``(2 n_r, n_b+)(n_b+, 3m)`` over the other set's nodes, output preallocated (on one
  thread this orientation of the thin product runs 1.5-2.3x faster than ``(3m, n_b+)(n_b+,
  2 n_r)``, measured here: the floor is the faster one);
* ``spectral.metric_at_binary``: ``CFMetric.at`` (N, A, N^i and first derivatives) at 1e5
  points, half in each star, of the binary moving with u~ = Omega z x r: 5 primitive
  fields (nu, beta, N^x, N^y, N^z) in each set's expansion, the sum of both; baseline: the
  GEMM floor of that contraction, per set one GEMM per z-parity over all 3m rows,
  ``(3m, n_b+)(n_b+, 4 n_r)`` (nu, beta, N^x, N^y) and ``(3m, n_b-)(n_b-, n_r)`` (N^z).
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


# ---- binaries on two domain sets -------------------------------------------------------
def _ov_star():
    """The OV star of the CF benchmarks (Gamma = 2, k = 100, rho_c = 1.28e-3)."""
    from cfframe import registry
    from cfframe.initial_data import tov

    eos = registry.create("eos", "polytrope", gamma=2.0, k=100.0)
    return eos, tov.solve(eos, central_density=1.28e-3)


def _stars_sampler(star, centers, factor=1.0, omega=0.0):
    """Exact rho_* of OV stars at ``centers`` (times ``factor``); ``weights`` (one per
    star) select them, as a body's particle weights do.  ``omega``: u~ = omega z x r in
    the stars (a rigid rotation about the origin, for a moving binary; not an
    equilibrium).  The TOV profile inversion is cached per node set, so the benchmarks
    time the solver, not the sampler."""
    from cfframe.interfaces import MatterSample

    centers = [np.asarray(c, dtype=float) for c in centers]
    cache = {}

    def sampler(points, weights=None):
        key = (points.shape, hash(np.ascontiguousarray(points).tobytes()))
        if key not in cache:
            cache[key] = [factor * star.profile(np.linalg.norm(points - c, axis=1))["rho_star"]
                          for c in centers]
        w = np.ones(len(centers)) if weights is None else np.asarray(weights, dtype=float)
        rho = sum(wq * rq for wq, rq in zip(w, cache[key]))
        u = np.zeros((len(points), 3))
        if omega:
            u = np.where((rho > 0)[:, None], np.cross([0.0, 0.0, omega], points), 0.0)
        return MatterSample(rho, np.full(len(points), 100.0), u)

    return sampler


def _pair_centers(star, separation=3.0, shift=0.0):
    """Centres ``separation`` radii apart on x; ``shift`` (in radii) moves them along +-y
    (a small orbital step)."""
    a, b = 0.5 * separation * star.radius, shift * star.radius
    return [np.array([a, b, 0.0]), np.array([-a, -b, 0.0])]


def _layouts(star, centers):
    """The binary layout (body q: weights e_q) and each star's single-body layout."""
    from cfframe.interfaces import Body, Layout

    def body(c, weights):
        return Body(center=c, surface_radius=star.radius, support_radius=star.radius,
                    axes=np.full(3, star.radius), weights=weights)

    binary = Layout(bodies=tuple(body(c, np.eye(2)[q]) for q, c in enumerate(centers)),
                    symmetry="equatorial")
    singles = [Layout(bodies=(body(c, None),), symmetry="equatorial") for c in centers]
    return binary, singles


_BINARY: dict = {}


def _binary_setup():
    """Two exact OV stars at rest, d = 3 R, 2 sets x 3 domains x 17 x 13 x 12, equatorial:
    the cold solve, and the warm re-solve after density x 1.001 and the centres moved by
    +-1e-3 R in y; beside them each star alone (one set), cold and warm the same way.
    Built once for the cold and warm benchmarks."""
    if _BINARY:
        return _BINARY
    from .solver import SpectralSolver

    eos, star = _ov_star()
    c0, c1 = _pair_centers(star), _pair_centers(star, shift=1e-3)
    (bin0, singles0), (bin1, singles1) = _layouts(star, c0), _layouts(star, c1)
    solver = SpectralSolver(SpectralSolver.Options(**_GRID))
    ctx = {"solver": solver, "eos": eos,
           "cold": (_stars_sampler(star, c0), bin0),
           "warm": (_stars_sampler(star, c1, 1.001), bin1),
           "cold_singles": [(_stars_sampler(star, [c]), lay) for c, lay in zip(c0, singles0)],
           "warm_singles": [(_stars_sampler(star, [c], 1.001), lay)
                            for c, lay in zip(c1, singles1)]}
    ctx["previous"] = _solve(ctx, *ctx["cold"])
    ctx["previous_singles"] = [_solve(ctx, *sl) for sl in ctx["cold_singles"]]
    cold = _solve(ctx, *ctx["cold"])
    warm = _binary_warm(ctx)
    singles = _singles_warm(ctx)
    g = cold.globals
    ctx["extra"] = {"iterations_cold": cold.record.iterations,
                    "iterations_warm": warm.record.iterations,
                    "start_warm": warm.record.details["start"],
                    "iterations_singles_warm": [m.record.iterations for m in singles],
                    "mass_surface_vs_volume": abs(g["adm_mass_surface"]
                                                  / g["adm_mass_volume"] - 1)}
    _BINARY.update(ctx)
    return _BINARY


def _solve(ctx, sampler, layout, previous=None):
    return ctx["solver"].solve(sampler, ctx["eos"], layout, previous=previous)


def _binary_cold(ctx):
    return _solve(ctx, *ctx["cold"])


def _binary_warm(ctx):
    return _solve(ctx, *ctx["warm"], previous=ctx["previous"])


def _singles_cold(ctx):
    return [_solve(ctx, *sl) for sl in ctx["cold_singles"]]


def _singles_warm(ctx):
    return [_solve(ctx, *sl, previous=p)
            for sl, p in zip(ctx["warm_singles"], ctx["previous_singles"])]


def _binary_particles(star, n_particles: int, centers):
    """SPH particles of two OV stars: an HCP lattice per star in z > 0 (equatorial
    symmetry, the mirror images are ghosts), masses rho_* x the lattice cell volume,
    constant h for about 64 neighbours; ``n_particles`` stored in all."""
    from cfframe.initial_data.lattice import hcp_number_density, hcp_points

    R = star.radius
    spacing = (2 * np.pi / 3 * R**3 * np.sqrt(2.0) / (n_particles / 2)) ** (1 / 3)
    xs, ms = [], []
    for c in centers:
        pts = hcp_points(spacing, c - R, c + R, center=c + [0.0, 0.0, 0.3 * spacing])
        r = np.linalg.norm(pts - c, axis=1)
        keep = (r < R) & (pts[:, 2] > 0)
        xs.append(pts[keep])
        ms.append(star.profile(r[keep])["rho_star"] / hcp_number_density(spacing))
    x, m = np.concatenate(xs), np.concatenate(ms)
    h = 0.5 * (48.0 / (np.pi * hcp_number_density(spacing))) ** (1 / 3)
    side = np.array([np.sum(np.linalg.norm(x - c, axis=1) < R) for c in centers])
    return x, m, np.full(len(m), h), side


def _sample_setup(n_particles: int = 100_000):
    """1e5 SPH particles in two OV stars at d = 3 R and the nodes of their two domain sets
    (2 x 3 x 17 x 13 x 12, equatorial); each star's body weights are 1 on its particles."""
    from cfframe import registry
    from cfframe.interfaces import MetricAtPoints, ParticleState

    from .solver import SpectralSolver

    eos, star = _ov_star()
    centers = _pair_centers(star)
    x, m, h, counts = _binary_particles(star, n_particles, centers)
    n = len(m)
    sph = registry.create("hydro", "sph")
    sph.initialize(ParticleState(np.arange(n), x, np.zeros((n, 3)), m, h,
                                 np.full(n, 100.0)), eos, "equatorial")
    sph.prepare(MetricAtPoints.flat(n))
    xs = np.asarray(sph.positions)  # storage order (the weights are per stored particle)
    w = [(np.linalg.norm(xs - c, axis=1) < star.radius).astype(float) for c in centers]
    binary, _ = _layouts(star, centers)
    solver = SpectralSolver(SpectralSolver.Options(**_GRID))
    nodes = [np.asarray(ds.discretization.nodes) for ds in solver.domain_sets(binary)]
    return {"sph": sph, "nodes": nodes, "weights": w, "all_nodes": np.concatenate(nodes),
            "extra": {"particles": n, "per_star": counts.tolist(),
                      "nodes_per_set": len(nodes[0])}}


def _sample_sets(ctx):
    """What the CF driver samples for two sets: at each set's nodes the total matter and
    the set's own star (its body weights)."""
    s = ctx["sph"]
    return [(s.sample(q), s.sample(q, w)) for q, w in zip(ctx["nodes"], ctx["weights"])]


def _sample_once(ctx):
    return ctx["sph"].sample(ctx["all_nodes"])


def _metric_binary_setup(n_particles: int = 100_000):
    """A moving binary (the stars of the cold solve with u~ = Omega z x r, Omega the
    Kepler rate of the pair) and 1e5 points, half in each star (z >= 0, where the stored
    particles are), the GEMM baseline in the shapes of its contraction."""
    from .solver import SpectralSolver

    eos, star = _ov_star()
    centers = _pair_centers(star)
    binary, _ = _layouts(star, centers)
    d = np.linalg.norm(centers[0] - centers[1])
    omega = float(np.sqrt(2 * star.adm_mass / d**3))
    solver = SpectralSolver(SpectralSolver.Options(**_GRID))
    metric = solver.solve(_stars_sampler(star, centers, omega=omega), eos, binary)
    rng = np.random.default_rng(2)  # fixed seed: the same points every run
    pts = []
    for c in centers:
        u = rng.normal(size=(n_particles // 2, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        p = u * (star.radius * rng.uniform(0, 1, len(u)) ** (1 / 3))[:, None]
        p[:, 2] = np.abs(p[:, 2])
        pts.append(p + c)
    pts = np.concatenate(pts)
    # the floor: per set, one GEMM per z-parity over all 3m rows (values, d/dtheta,
    # d/dphi harmonics): even (nu, beta, N^x, N^y), odd (N^z); outputs preallocated
    ops = solver.domain_sets(binary)[0].discretization.ops
    rows = 3 * len(pts)
    gemms = []
    for _ in range(2):  # two sets
        for par, k in ((1, 4), (-1, 1)):
            nb = ops.angular.basis[par].nb
            Y = rng.normal(size=(rows, nb))
            C = rng.normal(size=(nb, k * ops.n_r))
            gemms.append((Y, C, np.empty((rows, C.shape[1]))))
    return {"metric": metric, "points": pts, "gemms": gemms,
            "extra": {"n_b_even": ops.angular.basis[1].nb, "n_b_odd": ops.angular.basis[-1].nb,
                      "n_r": ops.n_r, "shift": metric.record.details["shift"],
                      "omega": omega}}


def _metric_binary_run(ctx):
    return ctx["metric"].at(ctx["points"])


def _binary_gemms(ctx):
    return [np.matmul(Y, C, out=out) for Y, C, out in ctx["gemms"]]


def _comp_setup():
    """The cold binary's node values of both sets and, per ordered pair, the other set's
    fields prepared at a set's nodes (``at_points``), as the CF iteration builds them."""
    import time

    ctx = _binary_setup()
    metric = _binary_cold(ctx)
    discs = [ds.discretization for ds in ctx["solver"].domain_sets(ctx["cold"][1])]
    sets = metric.to_state()["sets"]
    xs = [np.ascontiguousarray(sets[str(i)]["values"][:2]) for i in range(len(discs))]
    t0 = time.perf_counter()
    pairs = [(dj.at_points(np.asarray(di.nodes), gradient=True), xs[j])
             for i, di in enumerate(discs) for j, dj in enumerate(discs) if j != i]
    t_build = time.perf_counter() - t0
    for pe, x in pairs:  # first use (a discretization may prepare lazily)
        pe.evaluate(x)
    t_first = time.perf_counter() - t0
    ops = discs[0].ops
    nb = ops.angular.basis[1].nb
    rng = np.random.default_rng(3)  # fixed seed: the baseline's data
    gemms = []  # the faster orientation of this thin product on one thread (measured)
    for d in discs:
        C = rng.normal(size=(2 * ops.n_r, nb))
        Y = rng.normal(size=(nb, 3 * len(d.nodes)))
        gemms.append((C, Y, np.empty((C.shape[0], Y.shape[1]))))
    return {"pairs": pairs, "gemms": gemms,
            "extra": {"at_points_build_seconds": t_build,
                      "build_and_first_evaluation_seconds": t_first,
                      "at_points": type(pairs[0][0]).__name__,
                      "nodes_per_set": len(discs[0].nodes), "n_b_even": nb,
                      "n_r": ops.n_r}}


def _comp_run(ctx):
    return [pe.evaluate(x) for pe, x in ctx["pairs"]]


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
        Benchmark("spectral.cf_binary.cold", dict(grid, sets=2, separation="3 R",
                                                  symmetry="equatorial"),
                  _binary_setup, _binary_cold, _singles_cold,
                  "the two stars alone (one set each), cold", threads=1),
        Benchmark("spectral.cf_binary.warm", dict(grid, sets=2, separation="3 R",
                                                  perturbation="rho x1.001, +-1e-3 R in y"),
                  _binary_setup, _binary_warm, _singles_warm,
                  "the two stars alone, each warm from its own solve", threads=1),
        Benchmark("spectral.sample_binary", dict(grid, sets=2, particles=100_000,
                                                 symmetry="equatorial"),
                  _sample_setup, _sample_sets, _sample_once,
                  "one unweighted sample at both sets' nodes", threads=1,
                  notes="per set: total + own star (the driver's two calls)"),
        Benchmark("spectral.comp_binary", dict(grid, sets=2, fields=2, gradients=True),
                  _comp_setup, _comp_run, _binary_gemms,
                  "2 sets x GEMM (2 n_r, n_b+)x(n_b+, 3m) at the other set's nodes",
                  threads=1, notes="at_points built once (not timed, see extra)"),
        Benchmark("spectral.metric_at_binary", {"sets": 2, "fields": 5, "points": 100_000},
                  _metric_binary_setup, _metric_binary_run, _binary_gemms,
                  "2 sets x GEMMs (3m, n_b+-)x(n_b+-, {4,1} n_r)", threads=1),
    ]
    return out


@hookimpl
def cfframe_benchmarks():
    return benchmarks()
