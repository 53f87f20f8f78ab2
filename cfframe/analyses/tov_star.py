"""The ``tov_star`` analysis (runs OV1-OV3, paper Sec. IV A, Figs. 3-4).

N and A at the particles against the exact isotropic OV solution at a comparison time
(headline ``field_errors``: records ``{t, t_requested, label, quantity, error_max,
error_rms}``, label "initial" or "compare"); rho_*max(t) against the equilibrium value;
optionally the oscillation period of rho_*max(t) fitted and printed beside the linear
F-mode period of the radial-pulsation solver.
Registered by name in cfframe's ``pyproject.toml`` (entry-point group ``cfframe.analyses``),
as a third-party analysis would be.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..options import option
from ..records import Symmetry
from .base import Analysis
from .headline import Headline, Records, time_record
from .measures import fit_oscillation_period, relative_errors

__all__ = ["TOVStarAnalysis", "TOVStarOptions"]


@dataclass(frozen=True)
class TOVStarOptions:
    compare_time: float = option(100.0, "time at which N, A at the particles are compared "
                                 "with the exact solution (paper Fig. 3: t/M0 = 100)", min=0.0)
    fit_period: bool = option(False, "fit the period of rho_*max(t) and compare it with the "
                              "linear F-mode (run OV2)")
    fit_skip: float = option(0.0, "ignore t < fit_skip in the period fit", min=0.0)


class TOVStarAnalysis(Analysis):
    """OV-star runs: fields at particles vs exact, rho_*max(t), oscillation period."""

    Options = TOVStarOptions

    def __init__(self, options):
        super().__init__(options)
        self.snapshots: dict[str, dict[str, np.ndarray]] = {}

    def _star(self, run):
        from ..initial_data import tov

        info = run.initial_info
        return tov.solve(run.eos, central_density=float(info["central_density"]))

    def step(self, run, step) -> None:
        for label, when in (("initial", 0.0), ("compare", self.options.compare_time)):
            if label in self.snapshots or step.t < when * (1 - 1e-12):
                continue
            c = (step.state.masses[:, None] * step.state.positions).sum(0) / \
                step.state.masses.sum()
            if Symmetry.of(run.symmetry).mirror:
                c[2] = 0.0
            r = np.linalg.norm(step.state.positions - c, axis=1)
            self.snapshots[label] = {"t": np.array(step.t), "r": r,
                                     "lapse": np.array(step.metric_at.lapse),
                                     "conformal_factor": np.array(step.metric_at.conformal_factor)}

    def state(self) -> dict[str, Any]:
        return {k: dict(v) for k, v in self.snapshots.items()}

    def restore(self, state: dict[str, Any]) -> None:
        self.snapshots = {k: dict(v) for k, v in state.items()}

    def finish(self, run) -> dict[str, Any]:
        star = self._star(run)
        ts = run.timeseries.arrays()
        exact_rho_star_c = float(star.profile(np.zeros(1))["rho_star"][0])
        out = Headline({"exact_central_rho_star": exact_rho_star_c,
                        "exact_central_rho": float(star.central_density),
                        "baryon_mass": float(star.baryon_mass),
                        "adm_mass": float(star.adm_mass)})
        out["particles_baryon_mass"] = float(ts["baryon_mass"][-1])
        out["particles_adm_mass_sph"] = float(ts["adm_mass_sph"][-1])
        # N, A at the particles against the exact OV star: one record per time and field
        records = Records()
        requested = {"initial": 0.0, "compare": float(self.options.compare_time)}
        for label, snap in self.snapshots.items():
            prof = star.profile(snap["r"])
            t = float(snap["t"])
            for f in ("lapse", "conformal_factor"):
                e = relative_errors(snap[f], prof[f])
                records.append(time_record(t, t_requested=requested.get(label, t),
                                           label=label, quantity=f, error_max=e["max"],
                                           error_rms=e["rms"]))
                out.alias(f"{f}_error_max_t{t:g}", e["max"])   # the former flat keys
                out.alias(f"{f}_error_rms_t{t:g}", e["rms"])
        out["field_errors"] = records
        rho_max = ts["rho_star_max"]
        out["rho_star_max_initial"] = float(rho_max[0])
        out["rho_star_max_final"] = float(rho_max[-1])
        if self.options.fit_period:
            try:
                fit = fit_oscillation_period(ts["t"], rho_max, skip=self.options.fit_skip)
                out.update({f"oscillation_{k}": v for k, v in fit.items()})
            except ValueError as exc:
                out["oscillation_fit"] = f"failed: {exc}"
            try:
                from ..initial_data import pulsation

                modes = pulsation.radial_modes(star, n_modes=2)
                out["linear_f_mode_period"] = float(modes.periods[0])
                out["linear_first_overtone_period"] = float(modes.periods[1])
                if "oscillation_period" in out:
                    out["period_ratio_to_linear"] = out["oscillation_period"] / \
                        out["linear_f_mode_period"]
            except (ImportError, AttributeError) as exc:
                out["linear_f_mode_period"] = f"unavailable: {exc}"
        if run.scene.run.figures:
            self._figures(run, star, ts)
        return out

    def _figures(self, run, star, ts) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        name = run.scene.name
        if "compare" in self.snapshots or "initial" in self.snapshots:
            snap = self.snapshots.get("compare", self.snapshots.get("initial"))
            rr = np.linspace(0, 1.5 * star.radius, 400)
            prof = star.profile(rr)
            fig, ax = plt.subplots(figsize=(6, 4.2))
            ax.plot(rr, prof["conformal_factor"], "k-", lw=1, label="exact A")
            ax.plot(rr, prof["lapse"], "k--", lw=1, label="exact N")
            ax.plot(snap["r"], snap["conformal_factor"], "x", ms=2, color="C0",
                    label=f"A at particles, t = {float(snap['t']):g}")
            ax.plot(snap["r"], snap["lapse"], "+", ms=2, color="C3",
                    label=f"N at particles, t = {float(snap['t']):g}")
            ax.axvline(star.radius, color="0.7", lw=0.8)
            ax.set_xlabel("conformal radius r / M0")
            ax.set_ylabel("A, N")
            ax.set_title(f"{name}: lapse and conformal factor vs exact OV (cf. paper Fig. 3)")
            ax.legend(fontsize=8)
            fig.tight_layout()
            fig.savefig(run.out_dir / f"{name}_fields.png", dpi=120)
            plt.close(fig)
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(ts["t"], ts["rho_star_max"], "-", lw=1, label=r"SPH $\max\rho_*$")
        ax.axhline(float(star.profile(np.zeros(1))["rho_star"][0]), color="k", ls="--", lw=0.8,
                   label=r"exact central $\rho_*$ (OV)")
        ax.set_xlabel("t / M0")
        ax.set_ylabel(r"$M_0^2 \max \rho_*$")
        ax.set_title(f"{name}: maximum density (cf. paper Fig. 4)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(run.out_dir / f"{name}_rho_max.png", dpi=120)
        plt.close(fig)
