"""Benchmarks of the sph plugin for ``cfframe bench`` (hook ``cfframe_benchmarks``).

Particles uniform at random in the unit cube, N_N = 64 (constant h), stored in cell order
(the scheme's sort), at 1e4 and 1e5 particles with 1 and 2 numba threads.  Every
benchmark is printed with its ratio to the **bare pair loop** of the same run: a compiled
cell-list kernel sum (cell size 2h, 27 cells, one W per pair, particles in cell order,
nothing else) defined here.

* ``sph.density``: the density pass, cell sort included (``build_grid`` + ``density_sum``:
  symmetrised W_ab, counts, smoothed neighbour number);
* ``sph.forces``: the force pass (``pressure_force``: symmetrised pressure term, signal
  speed);
* ``sph.hydro_step``: density + forces through the scheme (``prepare`` with the EOS and
  Eq. (12), then ``acceleration`` with Eq. (39) assembled), flat metric;
* ``sph.sample``: matter sampling at 3 x 2652 points inside the cloud;
* ``sph.startup``: a fresh process importing the plugin and running a first density sum
  (numba's on-disk cache, ``cache=True``); baseline: a fresh process importing numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from cfframe.hookspecs import hookimpl

__all__ = ["cfframe_benchmarks", "benchmarks", "bare_density_loop"]

N_NEIGHBOURS = 64.0


@njit(parallel=True, cache=True)
def bare_density_loop(pos, m, h, cell, dims, cell_start):
    """The reference: rho_a = sum_b m_b W(r_ab, h), one h, cells of edge >= 2h, 27 cells."""
    n = len(m)
    rho = np.empty(n)
    hinv = 1.0 / h
    norm = hinv * hinv * hinv / math.pi
    r2max = 4.0 * h * h
    for a in prange(n):
        cx = min(int(pos[a, 0] / cell), dims - 1)
        cy = min(int(pos[a, 1] / cell), dims - 1)
        cz = min(int(pos[a, 2] / cell), dims - 1)
        s = 0.0
        for iz in range(max(cz - 1, 0), min(cz + 2, dims)):
            for iy in range(max(cy - 1, 0), min(cy + 2, dims)):
                for ix in range(max(cx - 1, 0), min(cx + 2, dims)):
                    c = ix + dims * (iy + dims * iz)
                    for b in range(cell_start[c], cell_start[c + 1]):
                        dx = pos[a, 0] - pos[b, 0]
                        dy = pos[a, 1] - pos[b, 1]
                        dz = pos[a, 2] - pos[b, 2]
                        r2 = dx * dx + dy * dy + dz * dz
                        if r2 < r2max:
                            q = math.sqrt(r2) * hinv
                            if q < 1.0:
                                w = 1.0 - 1.5 * q * q + 0.75 * q * q * q
                            else:
                                t = 2.0 - q
                                w = 0.25 * t * t * t
                            s += m[b] * w
        rho[a] = s * norm
    return rho


_CONTEXTS: dict[int, dict] = {}


def _context(n: int):
    """The benchmark particles (built once per size and shared by the benchmarks)."""
    if n not in _CONTEXTS:
        _CONTEXTS[n] = _make_context(n)
    return _CONTEXTS[n]


def _make_context(n: int, with_scheme: bool = True):
    from cfframe import registry
    from cfframe.interfaces import MetricAtPoints, ParticleState

    from .kernel import smoothing_length_for_neighbours
    from .neighbours import build_grid
    from .scheme import SPH
    from .sums import density_sum

    rng = np.random.default_rng(12345)  # fixed seed: the same cloud in every run
    x = rng.random((n, 3))
    h = float(smoothing_length_for_neighbours(n, N_NEIGHBOURS))
    hh = np.full(n, h)
    ids = np.arange(n)
    grid = build_grid(x, hh, ids)
    x = np.ascontiguousarray(x[grid.order])
    m = np.full(n, 1.0 / n)
    # the bare loop's own cell list over the same (sorted) particles
    dims = max(1, int(1.0 / (2.0 * h)))
    cell = 1.0 / dims
    c = np.minimum((x / cell).astype(np.int64), dims - 1)
    key = c[:, 0] + dims * (c[:, 1] + dims * c[:, 2])
    order = np.argsort(key, kind="stable")
    xb = np.ascontiguousarray(x[order])
    starts = np.searchsorted(key[order], np.arange(dims**3 + 1)).astype(np.int64)
    ctx = {"x": x, "h": hh, "m": m, "ids": ids, "grid": grid, "xb": xb, "hval": h,
           "cell": cell, "dims": dims, "starts": starts, "build_grid": build_grid,
           "density_sum": density_sum}
    rho, count, _ = density_sum(x, hh, m, *grid.arrays(), False)
    ctx["rho"] = rho
    ctx["extra"] = {"mean_neighbours": float(count.mean()), "cell_levels": grid.n_levels}
    if with_scheme:
        eos = registry.create("eos", "polytrope")
        sph = SPH(SPH.Options(n_neighbours=N_NEIGHBOURS))
        u = 0.01 * rng.normal(size=(n, 3))
        sph.initialize(ParticleState(ids, x, u, m, hh, np.ones(n)), eos)
        ctx["sph"] = sph
        ctx["flat"] = MetricAtPoints.flat(n)
        sph.prepare(ctx["flat"])
        ctx["P"] = sph._pressure
        ctx["v"] = sph._velocity
        ctx["cs"] = sph._sound
        ctx["u"] = sph._u
        ctx["points"] = rng.random((3 * 2652, 3))
    return ctx


def _baseline(ctx):
    return bare_density_loop(ctx["xb"], ctx["m"], ctx["hval"], ctx["cell"], ctx["dims"],
                             ctx["starts"])


def _density(ctx):
    grid = ctx["build_grid"](ctx["x"], ctx["h"], ctx["ids"])
    x = ctx["x"][grid.order]
    return ctx["density_sum"](x, ctx["h"], ctx["m"], *grid.arrays(), False)


def _forces(ctx):
    from .forces import pressure_force

    s = ctx["sph"]
    return pressure_force(s._x, s._h, s._m, s._rho_star, s._pressure, s._velocity, s._u,
                          s._sound, *s.grid.arrays(), False, False, 1.0, 3.0)


def _hydro_step(ctx):
    s = ctx["sph"]
    s.prepare(ctx["flat"])
    return s.acceleration(ctx["flat"])


def _layout(ctx):
    from cfframe.layout import particle_layout

    return particle_layout(ctx["x"], ctx["m"], ctx["h"], ctx["rho"])


def _binary_context(n):
    """Two copies of the n/2-particle bench star 3 radii apart, and the layout of the
    step before (from the labels), as a binary run hands it to the layout."""
    from cfframe.layout import binary_layout

    c = _context(n // 2)
    R = float(np.linalg.norm(c["x"], axis=1).max())
    shift = np.array([1.5 * R, 0.0, 0.0])
    both = {k: np.concatenate([c[k], c[k]]) for k in ("m", "h", "rho")}
    both["x"] = np.concatenate([c["x"] - shift, c["x"] + shift])
    labels = np.repeat([False, True], len(c["x"]))
    both["previous"] = binary_layout(both["x"], both["m"], both["h"], None, labels)
    return both


def _binary_layout(ctx):
    from cfframe.layout import particle_layout

    return particle_layout(ctx["x"], ctx["m"], ctx["h"], ctx["rho"],
                           previous=ctx["previous"])


def _one_body(ctx):
    from cfframe.layout import single_body

    return single_body(ctx["x"], ctx["m"], ctx["h"], ctx["rho"])


def _sample(ctx):
    return ctx["sph"].sample(ctx["points"])


def _startup_context():
    import subprocess
    import sys

    code_sph = ("import numpy as np; from cfframe_sph.neighbours import build_grid; "
                "from cfframe_sph.sums import density_sum; x = np.random.default_rng(0)"
                ".random((2000, 3)); h = np.full(2000, 0.1); g = build_grid(x, h, "
                "np.arange(2000)); density_sum(x[g.order], h, np.ones(2000), *g.arrays(), "
                "False)")
    code_np = "import numpy"
    return {"run": lambda: subprocess.run([sys.executable, "-c", code_sph], check=True),
            "base": lambda: subprocess.run([sys.executable, "-c", code_np], check=True)}


def benchmarks():
    from cfframe.bench import Benchmark

    out = []
    bare = "bare cell-list kernel sum (same particles, 1 W/pair)"
    for n in (10_000, 100_000):
        for threads in (1, 2):
            params = {"n": n, "threads": threads, "N_N": int(N_NEIGHBOURS)}

            def setup(n=n):
                return _context(n)

            out.append(Benchmark("sph.density", params, setup, _density, _baseline, bare,
                                 threads=threads))
            out.append(Benchmark("sph.forces", params, setup, _forces, _baseline, bare,
                                 threads=threads))
            out.append(Benchmark("sph.hydro_step", params, setup, _hydro_step, _baseline,
                                 bare, threads=threads,
                                 notes="prepare (sort, Eq. 8, Eq. 12, EOS) + acceleration"))
    out.append(Benchmark("sph.sample", {"n": 100_000, "points": 3 * 2652, "threads": 1},
                         lambda: _context(100_000), _sample, _baseline, bare, threads=1))
    out.append(Benchmark("layout.bodies", {"n": 100_000}, lambda: _context(100_000), _layout,
                         _one_body, "single_body over all particles (centre and radii)",
                         threads=1, notes="body detector (connected kernel supports) + "
                         "one Body per component, run twice per step"))
    out.append(Benchmark("layout.binary", {"n": 100_000}, lambda: _binary_context(100_000),
                         _binary_layout, _one_body, "single_body over all particles "
                         "(centre and radii)", threads=1, notes="membership by the previous "
                         "frame, lag angles, ellipsoids, overlap weights, neck ratio; run "
                         "twice per step"))
    out.append(Benchmark("sph.startup", {"process": "fresh"}, _startup_context,
                         lambda c: c["run"](), lambda c: c["base"](),
                         "fresh python importing numpy"))
    return out


@hookimpl
def cfframe_benchmarks():
    return benchmarks()
