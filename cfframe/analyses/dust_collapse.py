"""The ``dust_collapse`` analysis (runs DC5, DC10, DC50, paper Sec. IV B, Figs. 5-6).

Lagrangian tracer radii and N, A at the particles against the exact Oppenheimer-Snyder
collapse in maximal slicing (see :mod:`cfframe.exact.oppenheimer_snyder`).  Registered by
name in cfframe's ``pyproject.toml`` (entry-point group ``cfframe.analyses``), as a
third-party analysis would be.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..options import option
from .base import Analysis
from .headline import Headline, Records, time_record
from .measures import relative_errors

__all__ = ["DustCollapseAnalysis", "DustCollapseOptions"]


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
    fields at the ``field_times`` (headline ``field_errors``: records ``{t, t_requested,
    quantity, error_max, error_rms}``, t the step's time, t_requested the field time).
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
        from ..initial_data.dust import DustBall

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
        out = Headline({"horizon_forms_at_centre": float(t_c),
                        "horizon_encloses_cloud": float(t_s),
                        "exact_t_max": float(exact.t_max),
                        "t_reached": float(self.t[-1]) if self.t else 0.0,
                        "field_solve_failed": bool(run.status == 3)})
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
        # N, A at the particles against the exact collapse: one record per time and field
        records = Records()
        for key, snap in self.fields.items():
            t_snap = float(snap["t"])
            f = exact.fields(np.full(snap["r"].shape, t_snap), snap["r"])
            for name in ("lapse", "conformal_factor"):
                e = relative_errors(snap[name], f[name])
                records.append(time_record(t_snap, t_requested=float(key), quantity=name,
                                           error_max=e["max"], error_rms=e["rms"]))
                out.alias(f"{name}_error_max_t{key}", e["max"])   # the former flat key
        out["field_errors"] = records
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
