"""Figures and numbers of docs/gw.md: the analytic checks of the GW diagnostics.

Run from the repository root:

    python docs/scripts/gw_checks.py

Writes docs/figures/gw_*.png and docs/figures/gw_numbers.json (about a minute on one core).
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from cfframe_flat.solver import FlatMetric  # noqa: E402

from cfframe import gw  # noqa: E402
from cfframe import quadrupole as qm  # noqa: E402
from cfframe.cli import gw as gw_cli  # noqa: E402
from cfframe.interfaces import MetricAtPoints, ParticleState  # noqa: E402
from cfframe.registry import create  # noqa: E402
from cfframe.units import Units  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
FIG = ROOT / "docs" / "figures"
MCH = 1.0
MT, MU = 2 ** 1.2, 2 ** -0.8
SEED = 2004          # fixed: the jittered sample times are part of the documented numbers
numbers: dict[str, object] = {}


def tau_of_f(f):
    return 5 / 256 * MCH ** (-5 / 3) * (np.pi * f) ** (-8 / 3)


def log_bins(f, y, law, lo, hi, width=0.05):
    edges = np.exp(np.arange(np.log(lo), np.log(hi) + 1e-12, width))
    centres, ratios = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        s = (f >= a) & (f < b)
        centres.append(np.sqrt(a * b))
        ratios.append(y[s].mean() / law[s].mean())
    return np.array(centres), np.array(ratios)


# ----------------------------------------------------------------------------------------
# (a) Newtonian point-mass inspiral: spectrum against Eq. (91), Parseval
# ----------------------------------------------------------------------------------------
def newtonian_spectrum():
    f0, f1 = 0.002, 0.009
    tc = tau_of_f(f0)
    n = int(tc - tau_of_f(f1)) + 1
    rng = np.random.default_rng(SEED)
    t = np.linspace(0.0, tc - tau_of_f(f1), n)
    t[1:-1] += (rng.random(n - 2) - 0.5) * 0.4 * (t[1] - t[0])
    _, qd, f = gw.point_mass_inspiral(t, total_mass=MT, reduced_mass=MU, t_coalescence=tc)
    fig, (ax, axr) = plt.subplots(2, 1, sharex=True, figsize=(7, 6),
                                  gridspec_kw={"height_ratios": [2, 1]})
    out = {}
    for label, rel, style in (("calculated signal only (tapered start, ringdown tail)", None,
                               "C0"),
                              ("with Newtonian inspiral precursor", gw.newtonian_relations(MCH),
                               "C1")):
        res = gw.gw_spectrum(t, qd, relations=rel, match_time=t[0])
        law = gw.newtonian_energy_spectrum(res.f[1:], MCH)
        xc, ratio = log_bins(res.f[1:], res.de_df[1:], law, 1.5 * f0, f1 / 1.5)
        key = "precursor" if rel else "raw"
        out[key] = {"max_abs_bin_error": float(np.max(np.abs(ratio - 1))),
                    "energy_parseval": res.energy_parseval,
                    "energy_luminosity": res.energy_luminosity,
                    "parseval_relative_difference":
                        res.energy_parseval / res.energy_luminosity - 1,
                    "kappa": res.info.get("kappa")}
        xb, yb = gw_cli.log_binned(res.f, res.de_df, 0.5 * f0, 3 * f1)
        ax.loglog(xb, yb, color=style, lw=1.6 if rel else 1.0, label=label, zorder=1 if rel else 2)
        axr.semilogx(xc, ratio - 1, "o-", color=style, ms=3)
    xs = np.geomspace(0.5 * f0, 3 * f1, 100)
    ax.loglog(xs, gw.newtonian_energy_spectrum(xs), "--", color="0.5", lw=0.8, zorder=0,
              label="Eq. (91)")
    for a in (ax, axr):
        a.axvspan(1.5 * f0, f1 / 1.5, color="0.92", zorder=0)
    ax.set_ylim(0.3, 20)
    ax.set_ylabel(r"$\mathcal{M}_{ch}^{-2} dE/df$")
    ax.legend(fontsize=8)
    axr.axhline(0, color="k", lw=0.5)
    axr.axhline(0.02, color="r", lw=0.5, ls=":")
    axr.axhline(-0.02, color="r", lw=0.5, ls=":")
    axr.set_ylabel("bin average / Eq. (91) - 1")
    axr.set_xlabel(r"$\mathcal{M}_{ch} f_{GW}$")
    fig.suptitle("Point-mass inspiral, M_ch f = 0.002 - 0.009, jittered samples")
    fig.tight_layout()
    fig.savefig(FIG / "gw_newtonian_spectrum.png", dpi=110)
    plt.close(fig)
    rad = gw.radiated(t, qd, 5)
    e = gw.newtonian_relations(MCH).energy
    out["radiated_energy_run"] = float(rad.energy[-1])
    out["peters_energy_change"] = float(e(f[0]) - e(f[-1]))
    numbers["newtonian_spectrum"] = out


# ----------------------------------------------------------------------------------------
# (b) rigid rotation: strain amplitude/frequency, stencil convergence on non-uniform steps
# ----------------------------------------------------------------------------------------
def stencil_convergence():
    rng = np.random.default_rng(SEED)
    x0 = rng.normal(size=(30, 3))
    m = rng.random(30) + 0.5
    omega = 0.05
    duration = 4 * np.pi / omega

    def at(tt):
        c, s = np.cos(omega * tt), np.sin(omega * tt)
        x = x0 @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]).T
        return x, omega * x @ qm.ROTATION_GENERATOR_Z.T

    fig, ax = plt.subplots(figsize=(6, 4.5))
    out = {}
    for points, marker in ((3, "o"), (5, "s")):
        for kind, ls in (("stretched", "-"), ("jittered", "--")):
            errs, steps = [], []
            for n in (100, 200, 400, 800, 1600, 3200):
                s = np.linspace(0, 1, n)
                if kind == "stretched":
                    t = duration * (s + 0.2 * np.sin(2 * np.pi * s) / (2 * np.pi))
                else:
                    t = duration * s
                    t[1:-1] += (rng.random(n - 2) - 0.5) * 0.5 * duration / (n - 1)
                qd = np.array([qm.particle_quadrupole_dot(m, *at(tt)) for tt in t])
                st = gw.strain(t, qd, points)
                q2 = np.array([qm.rotation_derivative(qm.particle_quadrupole(m, at(tt)[0]),
                                                      omega, 2) for tt in t])
                ex_p, ex_x = q2[:, 0, 0] - q2[:, 1, 1], 2 * q2[:, 0, 1]
                errs.append(max(np.abs(st.h_plus - ex_p).max(), np.abs(st.h_cross - ex_x).max())
                            / np.abs(ex_p).max())
                steps.append(np.max(np.diff(t)))
            order = np.polyfit(np.log(steps[2:]), np.log(errs[2:]), 1)[0]
            out[f"{points}pt_{kind}"] = {"order": float(order), "errors": errs,
                                         "max_steps": steps}
            ax.loglog(steps, errs, marker + ls, label=f"{points}-point, {kind}: order "
                                                      f"{order:.2f}")
    ax.set_xlabel(r"largest step $\Delta t$")
    ax.set_ylabel(r"max $|d h - d h_{exact}|$ / amplitude")
    ax.legend(fontsize=8)
    ax.set_title("Strain of a rigidly rotating cloud (Eqs. 54-55)")
    fig.tight_layout()
    fig.savefig(FIG / "gw_stencil_convergence.png", dpi=110)
    plt.close(fig)
    numbers["stencil_convergence"] = out


# ----------------------------------------------------------------------------------------
# (c) slow_motion on irrotational extended clumps: torque/power per omega estimator
# ----------------------------------------------------------------------------------------
class _Hydro:
    def __init__(self, x, u, m):
        self.x, self.u, self.m = x, u, m

    @property
    def positions(self):
        return self.x

    def state(self):
        n = len(self.m)
        return ParticleState(np.arange(n), self.x, self.u, self.m, np.ones(n), np.ones(n))

    def particle_quantities(self):
        n = len(self.m)
        return {"lorentz_factor": np.ones(n), "enthalpy": np.ones(n), "rho": np.ones(n),
                "pressure": np.zeros(n)}


def lattice_ball(radius, spacing, profile):
    k = int(radius / spacing) + 1
    g = np.arange(-k, k + 1) * spacing
    p = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    r = np.sqrt(np.einsum("ai,ai->a", p, p))
    keep = r <= radius
    p, r = p[keep], r[keep]
    w = np.ones(len(r)) if profile == "uniform" else np.sinc(r / radius)  # n = 1 polytrope
    return p, w / w.sum()


def estimators():
    seps = np.linspace(2.0, 6.0, 9)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    out = {}
    for profile, ls in (("uniform", "-"), ("n=1 polytrope", "--")):
        ball, w = lattice_ball(1.0, 0.2, profile)
        res = {name: [] for name in qm.OMEGA_ESTIMATORS}
        predicted = []
        for sep in seps:
            omega = np.sqrt(2.0 / sep ** 3)
            ctr = np.array([[sep / 2, 0, 0], [-sep / 2, 0, 0]])
            x = np.concatenate([c + ball for c in ctr])
            v = np.concatenate([np.repeat((omega * qm.ROTATION_GENERATOR_Z @ c)[None],
                                          len(ball), 0) for c in ctr])
            m = np.concatenate([w, w])
            torque_q = -32 / 5 * 0.5 ** 2 * sep ** 4 * omega ** 5
            i_spin = 2 * np.sum(w * (ball[:, 0] ** 2 + ball[:, 1] ** 2))
            predicted.append((0.5 * sep ** 2 / (0.5 * sep ** 2 + i_spin)) ** 4)
            for name in qm.OMEGA_ESTIMATORS:
                br = create("backreaction", "slow_motion", {"omega_estimator": name})
                rec = br.acceleration(0.0, _Hydro(x, v, m), FlatMetric(),
                                      MetricAtPoints.flat(len(m))).record
                res[name].append(rec["backreaction_torque"][2] / torque_q)
        for name, color in zip(qm.OMEGA_ESTIMATORS, ("C0", "C1", "C2")):
            ax.plot(seps, res[name], ls, color=color, marker="o", ms=3,
                    label=f"{name} ({profile})")
        ax.plot(seps, predicted, ls, color="k", lw=0.6,
                label=f"(mu r^2/(mu r^2 + I_spin))^4 ({profile})")
        out[profile] = {"separation_over_radius": seps.tolist(),
                        **{f"torque_ratio_{k}": v for k, v in res.items()},
                        "predicted_inertia": predicted}
    ax.set_xlabel("separation / stellar radius  (contact at 2)")
    ax.set_ylabel("slow_motion torque / $-(32/5)\\mu^2 r^4\\omega^5$")
    ax.set_ylim(0, 1.1)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title("Irrotational binary of extended stars: omega estimators")
    fig.tight_layout()
    fig.savefig(FIG / "gw_backreaction_estimators.png", dpi=110)
    plt.close(fig)
    numbers["estimators"] = out


# ----------------------------------------------------------------------------------------
# QE attachment: spectrum of a run that follows Eq. (92); pile-up when matched at t = 0
# ----------------------------------------------------------------------------------------
def qe_times(duration):
    rng = np.random.default_rng(SEED)
    t = np.cumsum(0.5 + 0.3 * rng.random(int(duration / 0.65) + 10))
    return np.concatenate([[0.0], t[t < duration]])


def attachment_and_pileup():
    rel = gw.paper_relations(MCH)
    fig, ax = plt.subplots(figsize=(7, 4.8))
    out = {}
    t = qe_times(1490.0)
    qd, f = gw.quasi_equilibrium_signal(rel, t, f_initial=0.004)
    cases = [("follows Eq. (92), matched at t = 250", t, qd, f, 250.0, "k")]
    t2 = qe_times(1585.0)
    qd2, f2 = gw.quasi_equilibrium_signal(rel, t2, f_initial=0.004,
                                          sweep_factor=lambda s: 1 - np.exp(-s / 100))
    cases += [("sweep starts late, matched at t = 0", t2, qd2, f2, 0.0, "C3"),
              ("sweep starts late, matched at t = 250", t2, qd2, f2, 250.0, "C0")]
    for label, tt, q, ff, tm, color in cases:
        res = gw.gw_spectrum(tt, q, relations=rel, match_time=tm)
        xb, yb = gw_cli.log_binned(res.f, res.de_df, 0.0015, 0.012)
        ax.loglog(xb, yb, color=color, lw=1, label=label)
        lo = 1.5 * res.info["f_start"]
        xc, ratio = log_bins(res.f[1:], res.de_df[1:], -rel.slope(res.f[1:]), lo, ff[-1] / 1.5)
        near = (xc > 0.95 * ff[0]) & (xc < 1.15 * ff[0])
        out[label] = {"max_abs_bin_error": float(np.max(np.abs(ratio - 1))),
                      "max_excess_near_f0": float(np.max(ratio[near] - 1)),
                      "kappa": res.info["kappa"], "f_match": res.info["f_match"]}
    xs = np.geomspace(0.0015, 0.0085, 200)
    ax.loglog(xs, -rel.slope(xs), "--", color="C2", dashes=(8, 3), label="-dE/df of Eq. (92)")
    ax.loglog(xs, gw.newtonian_energy_spectrum(xs), ":", color="0.4", label="Eq. (91)")
    ax.axvline(0.004, color="0.8", lw=0.5)
    ax.set_ylim(0.5, 10)
    ax.set_xlabel(r"$\mathcal{M}_{ch} f_{GW}$")
    ax.set_ylabel(r"$\mathcal{M}_{ch}^{-2} dE/df$")
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title("Quasi-equilibrium precursor: matching time and energy pile-up")
    fig.tight_layout()
    fig.savefig(FIG / "gw_pileup.png", dpi=110)
    plt.close(fig)
    numbers["attachment"] = out


def write_synthetic_run(run: Path, t, qd) -> Path:
    """A run directory holding only the ``timeseries.h5`` that ``cfframe gw`` reads: t and
    dQ/dt in units of M_ch for two 1.4 M_sun stars (also used by readback_figures.py)."""
    run.mkdir(parents=True, exist_ok=True)
    with h5py.File(run / "timeseries.h5", "w") as h5:
        h5["t"], h5["quadrupole_dot"] = t, qd
        for k, v in Units(1.4 * 2 ** -0.2).as_attrs().items():
            h5.attrs[k] = v
    return run


def cli_example():
    """`cfframe gw` on a synthetic quasi-equilibrium run (the figures it writes)."""
    rel = gw.paper_relations(MCH)
    t = qe_times(1490.0)
    qd, f = gw.quasi_equilibrium_signal(rel, t, f_initial=0.004)
    with tempfile.TemporaryDirectory() as tmp:
        run = write_synthetic_run(Path(tmp) / "run", t, qd)
        rc = gw_cli.main([str(run)])
        if rc != 0:
            sys.exit(f"cfframe gw failed with exit code {rc}")
        shutil.copy(run / "gw_strain.png", FIG / "gw_cli_strain.png")
        shutil.copy(run / "gw_spectrum.png", FIG / "gw_cli_spectrum.png")


def main():
    FIG.mkdir(parents=True, exist_ok=True)
    newtonian_spectrum()
    stencil_convergence()
    estimators()
    attachment_and_pileup()
    cli_example()
    (FIG / "gw_numbers.json").write_text(json.dumps(numbers, indent=1, default=float))
    print(json.dumps(numbers, indent=1, default=float))


if __name__ == "__main__":
    main()
