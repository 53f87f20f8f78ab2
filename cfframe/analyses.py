"""Built-in scene analyses: the paper's comparisons, figures and headline numbers.

* ``tov_star`` (runs OV1-OV3, paper Sec. IV A, Figs. 3-4): N and A at the particles
  against the exact isotropic OV solution at a comparison time; rho_*max(t) against the
  equilibrium value; optionally the oscillation period of rho_*max(t) fitted and printed
  beside the linear F-mode period of the radial-pulsation solver.
* ``dust_collapse`` (runs DC5, DC10, DC50, Sec. IV B, Figs. 5-6): Lagrangian tracer radii
  and N, A at the particles against the exact Oppenheimer-Snyder collapse in maximal
  slicing (see :mod:`cfframe.exact.oppenheimer_snyder`).

Both are registered by name in cfframe's ``pyproject.toml`` (entry-point group
``cfframe.analyses``), as a third-party analysis would be.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .analysis import Analysis
from .options import option
from .records import Symmetry

__all__ = ["TOVStarAnalysis", "fit_oscillation_period", "relative_errors"]


def relative_errors(value, exact) -> dict[str, float]:
    """Max and rms of |value - exact| / |exact|."""
    rel = np.abs(np.asarray(value) - np.asarray(exact)) / np.abs(np.asarray(exact))
    return {"max": float(rel.max()), "rms": float(np.sqrt(np.mean(rel**2)))}


def fit_oscillation_period(t, y, *, skip: float = 0.0) -> dict[str, float]:
    """Period of a (possibly damped, drifting) oscillation y(t), by least squares.

    Model ``y = a + b t + A exp(-t/tau) sin(2 pi t / T + phi)``, started from the period of
    the strongest peak of the detrended series' periodogram.  Returns ``period``, its
    standard error ``period_error`` (from the fit covariance), ``amplitude``, ``damping_time``
    and ``cycles`` (how many periods the series covers).
    """
    from scipy.optimize import curve_fit
    from scipy.signal import lombscargle

    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = t >= skip
    t, y = t[keep], y[keep]
    if len(t) < 8:
        raise ValueError("fit_oscillation_period: too few samples")
    span = t[-1] - t[0]
    yd = y - np.polyval(np.polyfit(t, y, 1), t)
    periods = np.linspace(span / 20, span, 2000)
    power = lombscargle(t, yd, 2 * np.pi / periods, precenter=True)
    t0 = periods[np.argmax(power)]
    amp0 = np.sqrt(2) * yd.std()

    def model(tt, a, b, amp, inv_tau, period, phi):
        return a + b * tt + amp * np.exp(-inv_tau * tt) * np.sin(2 * np.pi * tt / period + phi)

    best = None
    for phi0 in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        try:
            p, cov = curve_fit(model, t, y, p0=[y.mean(), 0.0, amp0, 0.0, t0, phi0],
                               maxfev=20000)
        except RuntimeError:
            continue
        res = np.sum((model(t, *p) - y) ** 2)
        if best is None or res < best[0]:
            best = (res, p, cov)
    if best is None:
        raise ValueError("fit_oscillation_period: the fit did not converge")
    _, p, cov = best
    period = abs(p[4])
    return {"period": float(period), "period_error": float(np.sqrt(abs(cov[4, 4]))),
            "amplitude": float(abs(p[2])),
            "damping_time": float(1 / p[3]) if p[3] != 0 else math.inf,
            "cycles": float(span / period)}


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
        from .initial_data import tov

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
        out: dict[str, Any] = {"exact_central_rho_star": exact_rho_star_c,
                               "exact_central_rho": float(star.central_density),
                               "baryon_mass": float(star.baryon_mass),
                               "adm_mass": float(star.adm_mass)}
        out["particles_baryon_mass"] = float(ts["baryon_mass"][-1])
        out["particles_adm_mass_sph"] = float(ts["adm_mass_sph"][-1])
        for snap in self.snapshots.values():
            prof = star.profile(snap["r"])
            for f in ("lapse", "conformal_factor"):
                e = relative_errors(snap[f], prof[f])
                out[f"{f}_error_max_t{float(snap['t']):g}"] = e["max"]
                out[f"{f}_error_rms_t{float(snap['t']):g}"] = e["rms"]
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
                from .initial_data import pulsation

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


@dataclass(frozen=True)
class DustCollapseOptions:
    tracers: int = option(8, "Lagrangian tracers, equally spaced in initial conformal radius "
                          "(paper Fig. 5)", min=1, max=64)
    field_times: tuple[float, ...] = option((0.0, 20.0, 30.0, 40.0), "times at which N, A at "
                                            "the particles are compared with exact (Fig. 6)",
                                            min=0.0)
    agreement_until: float = option(30.0, "report the largest tracer error up to this time "
                                    "(the paper: good agreement until t/M0 = 30)", min=0.0)
    tolerance: float = option(0.02, "tracer error counted as agreement", min=0.0,
                              min_inclusive=False)


class DustCollapseAnalysis(Analysis):
    """Dust-cloud collapse against the exact Oppenheimer-Snyder solution in maximal slicing.

    Tracers are the particles whose initial conformal radii are nearest to
    ``k r_s / n`` (k = 1..n); their radius is compared every step with the exact
    ``tracer_radius(t, r0)`` of their own initial radius; the relative error is
    ``|r - r_exact| / r_exact``.  N and A at every particle are compared with the exact
    fields at the ``field_times``.
    """

    Options = DustCollapseOptions

    def __init__(self, options):
        super().__init__(options)
        self.tracer_ids = None
        self.tracer_r0 = None
        self.t: list[float] = []
        self.r: list[np.ndarray] = []
        self.fields: dict[str, dict[str, np.ndarray]] = {}

    def _exact(self, run):
        from .initial_data.dust import DustBall

        info = run.initial_info
        if not hasattr(self, "_ball"):
            self._ball = DustBall(float(info["adm_mass"]), float(info["areal_radius"]))
        return self._ball.exact

    def step(self, run, step) -> None:
        st = step.state
        r = np.linalg.norm(st.positions, axis=1)
        if self.tracer_ids is None:
            rs = float(run.initial_info["radius"])
            targets = rs * np.arange(1, self.options.tracers + 1) / self.options.tracers
            idx = [int(np.argmin(np.abs(r - t0))) for t0 in targets]
            self.tracer_ids = st.ids[idx].copy()
            self.tracer_r0 = r[idx].copy()
        pos = {int(i): k for k, i in enumerate(st.ids)}
        self.t.append(step.t)
        self.r.append(np.array([r[pos[int(i)]] for i in self.tracer_ids]))
        for when in self.options.field_times:
            key = f"{when:g}"
            if key not in self.fields and step.t >= when * (1 - 1e-12):
                self.fields[key] = {"t": np.array(step.t), "r": r.copy(),
                                    "lapse": np.array(step.metric_at.lapse),
                                    "conformal_factor": np.array(
                                        step.metric_at.conformal_factor)}

    def state(self) -> dict[str, Any]:
        return {"tracer_ids": self.tracer_ids, "tracer_r0": self.tracer_r0,
                "t": np.array(self.t), "r": np.array(self.r), "fields": self.fields}

    def restore(self, state: dict[str, Any]) -> None:
        self.tracer_ids = state.get("tracer_ids")
        self.tracer_r0 = state.get("tracer_r0")
        self.t = list(np.asarray(state.get("t", [])))
        self.r = list(np.asarray(state.get("r", np.zeros((0, 0)))))
        self.fields = {k: dict(v) for k, v in state.get("fields", {}).items()}

    def tracer_errors(self, run):
        exact = self._exact(run)
        t = np.asarray(self.t)
        r = np.asarray(self.r)
        ok = t <= exact.t_max
        re = exact.tracer_radius(t[ok][:, None], self.tracer_r0[None, :])
        return t[ok], r[ok], re

    def finish(self, run) -> dict[str, Any]:
        exact = self._exact(run)
        t_c, t_s = exact.horizon_times()
        out: dict[str, Any] = {"horizon_forms_at_centre": float(t_c),
                               "horizon_encloses_cloud": float(t_s),
                               "exact_t_max": float(exact.t_max),
                               "t_reached": float(self.t[-1]) if self.t else 0.0,
                               "field_solve_failed": bool(run.status == 3)}
        if not self.t:
            return out
        t, r, re = self.tracer_errors(run)
        err = np.abs(r - re) / re
        worst = err.max(axis=1)
        early = t <= self.options.agreement_until
        out["tracer_error_max_until"] = float(worst[early].max()) if early.any() else np.nan
        out["agreement_until_time"] = self.options.agreement_until
        bad = np.flatnonzero(worst > self.options.tolerance)
        out["tracers_within_tolerance_until"] = float(t[bad[0]]) if len(bad) else float(t[-1])
        out["tracer_error_final"] = float(worst[-1])
        for key, snap in self.fields.items():
            f = exact.fields(np.full(snap["r"].shape, float(snap["t"])), snap["r"])
            for name in ("lapse", "conformal_factor"):
                e = relative_errors(snap[name], f[name])
                out[f"{name}_error_max_t{key}"] = e["max"]
        if run.scene.run.figures:
            self._figures(run, exact, t, r, re)
        return out

    def _figures(self, run, exact, t, r, re) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        name = run.scene.name
        t_c, t_s = exact.horizon_times()
        fig, ax = plt.subplots(figsize=(6, 4.5))
        tt = np.linspace(0, min(exact.t_max, max(self.t[-1], t_s) * 1.02), 400)
        for k in range(len(self.tracer_r0)):
            ax.plot(tt, exact.tracer_radius(tt, self.tracer_r0[k]), "k-", lw=0.8)
            ax.plot(np.asarray(self.t), np.asarray(self.r)[:, k], "--", color="C0", lw=1)
        th = np.linspace(t_c, t_s, 100)
        ax.plot(th, exact.event_horizon_radius(th), ":", color="C3", lw=2,
                label="event horizon")
        ax.axvline(t_s, color="C3", lw=0.8)
        ax.plot([], [], "k-", lw=0.8, label="exact (maximal slicing)")
        ax.plot([], [], "--", color="C0", label="SPH tracers")
        ax.set_xlabel("t / M0")
        ax.set_ylabel("conformal radius r / M0")
        ax.set_title(f"{name}: Lagrangian tracers (cf. paper Fig. 5)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(run.out_dir / f"{name}_tracers.png", dpi=120)
        plt.close(fig)
        if self.fields:
            fig, ax = plt.subplots(figsize=(6, 4.5))
            rmax = max(float(np.max(s["r"])) for s in self.fields.values()) * 1.3
            rr = np.linspace(0, rmax, 300)
            for i, snap in enumerate(self.fields.values()):
                ts_ = float(snap["t"])
                if ts_ > exact.t_max:
                    continue
                f = exact.fields(np.full(rr.shape, ts_), rr)
                ax.plot(rr, f["lapse"], "--", color=f"C{i}", lw=1)
                ax.plot(rr, f["conformal_factor"], "--", color=f"C{i}", lw=1)
                ax.plot(snap["r"], snap["lapse"], ".", ms=1.5, color=f"C{i}",
                        label=f"t = {ts_:.3g}")
                ax.plot(snap["r"], snap["conformal_factor"], ".", ms=1.5, color=f"C{i}")
            ax.set_xlabel("conformal radius r / M0")
            ax.set_ylabel("N (< 1), A (> 1)")
            ax.set_title(f"{name}: N and A at the particles vs exact (cf. paper Fig. 6)")
            ax.legend(fontsize=8, markerscale=6)
            fig.tight_layout()
            fig.savefig(run.out_dir / f"{name}_fields.png", dpi=120)
            plt.close(fig)
