"""Figures and numbers of docs/sph.md and docs/lattice.md (the SPH plugin's validation).

Run from the repository root:

    python docs/scripts/sph_figures.py            # everything (~10 min on one core)
    python docs/scripts/sph_figures.py sound sod  # a subset: sound sod tov lattice

Writes docs/figures/sph_*.png and docs/figures/sph_numbers.json.  The runs are the tests'
own functions (tests/test_sph_waves.py, test_sph_shock.py, test_sph_tov.py,
test_lattice.py) at the resolutions quoted in the docs.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
FIG = ROOT / "docs" / "figures"
NUMBERS = FIG / "sph_numbers.json"

from cfframe_eos.polytrope import Polytrope, PolytropeOptions  # noqa: E402
from cfframe_sph import SPH  # noqa: E402
from cfframe_sph.density import density  # noqa: E402
from cfframe_sph.kernel import smoothing_length_for_neighbours  # noqa: E402
from cfframe_sph.smoothing import relax_smoothing_length  # noqa: E402
from sph_helpers import evolve, fcc_lattice, riemann_exact  # noqa: E402

from cfframe.initial_data.lattice import build_lattice, hcp_periodic  # noqa: E402
from cfframe.interfaces import MetricAtPoints, ParticleState  # noqa: E402


def _lattice(kind, cells):
    if kind == "hcp":
        return hcp_periodic(1.0 / cells, cells, 8, 8)
    if kind == "fcc":
        return fcc_lattice(1.0 / cells, (cells, 4, 4))
    g = np.meshgrid(np.arange(cells), np.arange(8), np.arange(8), indexing="ij")
    x = (np.stack([a.ravel() for a in g], axis=1) + 0.5) / cells
    return x, np.array([cells, 8.0, 8.0]) / cells


def static_sound_speed(kind, n_neighbours, cells=32, amplitude=1e-3, k=1e-4, gamma=5 / 3):
    """omega/(k c_s) - 1 from the t = 0 acceleration of a sine displacement, h relaxed."""
    eos = Polytrope(PolytropeOptions(gamma=gamma, k=k))
    x, box = _lattice(kind, cells)
    n = len(x)
    kw = 2 * np.pi / box[0]
    x0 = x.copy()
    x[:, 0] = np.mod(x[:, 0] + amplitude / kw * np.sin(kw * x0[:, 0]), box[0])
    m = np.full(n, np.prod(box) / n)
    h = np.full(n, float(smoothing_length_for_neighbours(n / np.prod(box), n_neighbours)))
    for _ in range(60):
        h = relax_smoothing_length(h, density(x, h, m, periodic_box=(np.zeros(3), box))[2],
                                   n_neighbours)
    sph = SPH(SPH.Options(periodic_box=tuple(box), n_neighbours=n_neighbours))
    sph.initialize(ParticleState(np.arange(n), x, np.zeros((n, 3)), m, h, np.full(n, k)), eos)
    flat = MetricAtPoints.flat(n)
    sph.prepare(flat)
    acc = sph.acceleration(flat)
    w = np.sin(kw * x0[sph.state().ids, 0])
    ak = np.sum(acc[:, 0] * w) / np.sum(w * w)
    rho = sph.particle_quantities()["rho_star"].mean()
    cs = np.sqrt(eos.evaluate(np.array([rho]), np.array([k])).cs2[0])
    return float(np.sqrt(-ak / (amplitude / kw)) / (kw * cs) - 1)


def hcp_growth(n_neighbours, cells=32, amplitude=1e-3, k=1e-4, periods=1.0):
    """Mode amplitude of a sound wave on the HCP lattice over time (pairing test)."""
    eos = Polytrope(PolytropeOptions(gamma=5 / 3, k=k))
    x, box = hcp_periodic(1.0 / cells, cells, 8, 8)
    n = len(x)
    kw = 2 * np.pi / box[0]
    x0 = x.copy()
    x[:, 0] = np.mod(x[:, 0] + amplitude / kw * np.sin(kw * x0[:, 0]), box[0])
    m = np.full(n, np.prod(box) / n)
    h = np.full(n, float(smoothing_length_for_neighbours(n / np.prod(box), n_neighbours)))
    sph = SPH(SPH.Options(periodic_box=tuple(box), n_neighbours=n_neighbours, courant=0.5))
    sph.initialize(ParticleState(np.arange(n), x, np.zeros((n, 3)), m, h, np.full(n, k)), eos)
    ts, amps = [], []
    w = np.sin(kw * x0[:, 0])

    def obs(t, s, acc, dtp):
        st = s.state()
        o = np.argsort(st.ids)
        d = st.positions[o, 0] - x0[:, 0]
        d -= box[0] * np.rint(d / box[0])
        ts.append(t)
        amps.append(np.sum(d * w) / np.sum(w * w))

    cs = np.sqrt(eos.evaluate(np.array([1.0]), np.array([k])).cs2[0])
    evolve(sph, periods * box[0] / cs, observe=obs)
    return np.array(ts) * cs / box[0], np.array(amps) / amps[0]


def sound(numbers):
    from test_sph_waves import sound_wave

    t0 = time.perf_counter()
    nns = [36, 40, 44, 48, 50, 52, 56, 60, 64]
    table = {kind: [static_sound_speed(kind, nn) for nn in nns]
             for kind in ("hcp", "fcc", "cubic")}
    dyn = {}
    for cells in (16, 24, 48):
        e_n, info = sound_wave(cells, 1e-4)
        e_r, info_r = sound_wave(cells, 0.0706)
        dyn[cells] = {"newtonian": e_n, "relativistic": e_r, "steps": info["steps"],
                      "particles": info["n"], "cs_relativistic": info_r["cs"]}
    growth = {nn: hcp_growth(nn) for nn in (48, 56, 64)}
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for kind, errs in table.items():
        ax[0].plot(nns, 100 * np.array(errs), "o-", label=f"{kind.upper()} (t = 0 response)")
    ax[0].plot([50] * 3, [100 * dyn[c]["newtonian"] for c in dyn], "k*", ms=10,
               label="FCC, evolved one period (16, 24, 48 cells)")
    ax[0].axhspan(-1, 1, color="0.9")
    ax[0].set_xlabel("N_N")
    ax[0].set_ylabel("sound speed error [%]")
    ax[0].legend(fontsize=8)
    ax[0].set_title("omega / (k c_s) - 1, adaptive h, M4 kernel")
    for nn, (t, a) in growth.items():
        ax[1].plot(t, a, label=f"N_N = {nn}")
    ax[1].set_xlabel("t c_s / lambda")
    ax[1].set_ylabel("mode amplitude / initial")
    ax[1].set_title("HCP lattice, standing wave: pairing-type growth above N_N ~ 52")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(FIG / "sph_sound_speed.png", dpi=110)
    numbers["sound"] = {"n_neighbours": nns, "static_error": table, "evolved_fcc_nn50": dyn,
                        "hcp_max_growth": {nn: float(np.abs(a).max())
                                           for nn, (t, a) in growth.items()},
                        "seconds": time.perf_counter() - t0}


def sod(numbers):
    import test_sph_shock as T

    t0 = time.perf_counter()
    out = {}
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    for cells in (16, 32):
        l1, info = T.sod(cells)
        out[cells] = {"l1_rho": l1, **info}
    # profiles of the finer run (re-run to keep the particles)
    x, q, st = _sod_particles(T, 32)
    xi = np.linspace(0.5, 1.5, 600)
    r, u, p, _ = riemann_exact((1, 0, 1), (0.125, 0, 0.1), T.GAMMA, (xi - 1) / T.T_SOD)
    sel = (x > 0.5) & (x < 1.5)
    for a, val, ex, lab in ((ax[0], q["rho_star"], r, "rho_*"),
                            (ax[1], st.u_tilde[:, 0] / np.sqrt(T.EPS), u, "u~_x / eps^1/2"),
                            (ax[2], q["pressure"] / T.EPS, p, "P / eps")):
        a.plot(x[sel], val[sel], ".", ms=1.5, color="C0", alpha=0.6)
        a.plot(xi, ex, "k-", lw=1)
        a.set_xlabel("x")
        a.set_ylabel(lab)
    ax[0].set_title(f"Sod, 64 planes per unit length, L1(rho) = {out[32]['l1_rho']:.4f}")
    fig.tight_layout()
    fig.savefig(FIG / "sph_sod.png", dpi=110)
    numbers["sod"] = {**{str(k): v for k, v in out.items()},
                      "seconds": time.perf_counter() - t0}


def _sod_particles(T, cells):
    # the same set-up as T.sod, keeping the final particles
    d_left = 1.0 / cells
    cross = 4
    xl, _ = fcc_lattice(d_left, (cells, 2 * cross, 2 * cross))
    xr, _ = fcc_lattice(2 * d_left, (cells // 2, cross, cross))
    xr[:, 0] += 1.0
    x = np.r_[xl, xr]
    n = len(x)
    box = (2.0, 2 * cross * d_left, 2 * cross * d_left)
    m = np.full(n, d_left**3 / 4)
    left = np.arange(n) < len(xl)
    rho = np.where(left, 1.0, 0.125)
    k = T.EPS * np.where(left, 1.0, 0.1) / rho**T.GAMMA
    h = smoothing_length_for_neighbours(rho / m, 50.0)
    sph = SPH(SPH.Options(periodic_box=box, viscosity=True))
    sph.initialize(ParticleState(np.arange(n), x, np.zeros((n, 3)), m, h, k),
                   Polytrope(PolytropeOptions(gamma=T.GAMMA, k=T.EPS)))
    evolve(sph, T.T_SOD / np.sqrt(T.EPS))
    st = sph.state()
    return st.positions[:, 0], sph.particle_quantities(), st


def tov(numbers):
    import test_sph_tov as T

    t0 = time.perf_counter()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    out = {}
    for n in (2500, 20000):
        res = T.run_star(n, 60.0)
        s = T.summary(res)
        out[n] = s
        rows = res["rows"]
        lab = f"{s['particles']} particles (x2 mirrored)"
        ax[0].plot(rows[:, 0], rows[:, 1] / res["rho_c"] - 1, label=lab)
        ax[1].plot(rows[:, 0], rows[:, 2] / s["cs_c"], label=lab)
    ax[0].set_xlabel("t / M0")
    ax[0].set_ylabel("max rho_* / rho_*c(OV) - 1")
    ax[1].set_xlabel("t / M0")
    ax[1].set_ylabel("mass-weighted rms |u~| / c_s(centre)")
    ax[0].legend()
    ax[0].set_title("OV star (Gamma = 2, M0 = 1, r_s = 6.874) in its exact metric")
    fig.tight_layout()
    fig.savefig(FIG / "sph_tov_equilibrium.png", dpi=110)
    numbers["tov"] = {**{str(k): v for k, v in out.items()},
                      "seconds": time.perf_counter() - t0}


def lattice(numbers):
    from test_lattice import n1_polytrope

    t0 = time.perf_counter()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    out = {}
    for n, sym in ((10000, "none"), (10000, "equatorial"), (100000, "equatorial")):
        res = build_lattice(n1_polytrope, hydro=SPH(), radius=1.0, n_particles=n,
                            symmetry=sym, n_neighbours=50)
        key = f"{n}_{sym}"
        out[key] = {"particles": res.state.n, "removed": res.removed,
                    "iterations": res.iterations, "max_deviation": res.max_deviation,
                    "seconds": res.wall_time, "mass": float(res.state.masses.sum()),
                    "mass_target": 4 / np.pi}
        ax[0].semilogy(res.history, "o-", ms=3, label=f"{n} sites, {sym}")
        if n == 100000:
            r = np.linalg.norm(res.state.positions, axis=1)
            ax[1].plot(r, res.rho_star, ",", alpha=0.3, label="SPH rho_* at particles")
            rr = np.linspace(0, 1, 300)
            ax[1].plot(rr, n1_polytrope(np.c_[rr, 0 * rr, 0 * rr]), "k-", lw=1,
                       label="target")
    ax[0].axhline(0.0025, color="k", ls=":")
    ax[0].set_xlabel("mass iteration")
    ax[0].set_ylabel("max |rho_SPH - rho_target| / rho_c")
    ax[0].legend()
    ax[1].set_xlabel("r / R")
    ax[1].set_ylabel("rho_*")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(FIG / "sph_lattice.png", dpi=110)
    numbers["lattice"] = {**out, "seconds": time.perf_counter() - t0}


def main(argv):
    parts = argv or ["sound", "sod", "tov", "lattice"]
    numbers = json.loads(NUMBERS.read_text()) if NUMBERS.exists() else {}
    for p in parts:
        globals()[p](numbers)
        NUMBERS.write_text(json.dumps(numbers, indent=1, default=float) + "\n")
        print(p, json.dumps(numbers[p], indent=1, default=float)[:2000])


if __name__ == "__main__":
    main(sys.argv[1:])
