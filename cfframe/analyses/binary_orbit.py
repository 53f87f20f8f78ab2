"""The ``binary_orbit`` analysis (runs QC1-QC3, RR1, RR2; paper Secs. IV C and V, Figs. 7-9
and 17).

Measured from the run's time series (the layout's two star centres, Eq. 29's separation,
M_ADM of Eq. 42, J of Eq. 44, max rho_*), so a resumed run measures the whole run:

* the orbital phase phi(t) of the line joining the two centres, unwrapped; the run's
  orbital period ``2 pi / <dphi/dt>`` (least squares over the whole run, and over the
  first orbit alone) and the time the line first turns by 2 pi, beside the period of the
  quasi-equilibrium data the run started from (TG's 519.7 / 438.0 / 422.8 for QC3 / QC2 /
  QC1);
* the separation wobble over the first two orbits, ``(max d - min d) / d(0)`` (the paper:
  no more than 4 %), and d(t_end)/d(0);
* the radial acceleration of the separation at the start, ``|d''| / (Omega^2 d)`` from a
  quadratic fit over the first ``accel_window`` of an orbit: zero for initial data in
  equilibrium on a circular orbit;
* the drift of M_ADM (Eq. 42, and the surface integral Eq. 41) and of J_z (Eq. 44):
  ``max_t |X(t)/X(0) - 1|`` and ``X(t_end)/X(0) - 1``.

Figures (``run.figures``): the separation with the QE orbital period as ticks (Fig. 7),
M_ADM and J against time (Fig. 8), rho_* contours with the velocity field in the orbital
plane at ``contour_times`` (Fig. 9: two contours per decade of M_ch^2 rho_* from 10^-6.5 to
10^-1), and max rho_* against time (Fig. 17).  Times and lengths are in units of the chirp
mass M_ch (``initial_info["chirp_mass"]``, 1 in the built-in scenes).

The measures are functions of plain arrays (:func:`orbital_phase`, :func:`orbit_measures`)
and are tested on exact Kepler orbits (tests/test_binary_orbit_analysis.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..options import option
from .base import Analysis

__all__ = ["BinaryOrbitAnalysis", "BinaryOrbitOptions", "orbital_phase", "orbit_measures",
           "relative_drift"]


def orbital_phase(centers) -> np.ndarray:
    """The unwrapped angle in the x-y plane of the line from star 1's centre to star 2's.

    ``centers`` (n, 2, 3) (the time series' ``layout_centers``); NaN where a centre is
    missing (after the binary became one body)."""
    c = np.asarray(centers, dtype=float)
    d = c[:, 1, :2] - c[:, 0, :2]
    phi = np.arctan2(d[:, 1], d[:, 0])
    ok = np.isfinite(phi)
    out = np.full(len(phi), np.nan)
    if ok.any():
        out[ok] = np.unwrap(phi[ok])
    return out


def relative_drift(x) -> dict[str, float]:
    """``max |x/x0 - 1|`` and ``x_end/x0 - 1`` over the finite samples of x."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0 or x[0] == 0:
        return {"max": math.nan, "final": math.nan}
    r = x / x[0] - 1.0
    return {"max": float(np.max(np.abs(r))), "final": float(r[-1])}


def _period_fit(t, phi) -> float:
    """2 pi over the least-squares slope of phi(t); NaN for < 3 samples or no turning."""
    ok = np.isfinite(phi)
    if ok.sum() < 3:
        return math.nan
    slope = np.polyfit(t[ok], phi[ok], 1)[0]
    return float(2.0 * math.pi / abs(slope)) if slope != 0 else math.nan


def orbit_measures(t, centers, separation, *, period_hint: float | None = None,
                   accel_window: float = 0.2, orbits: float = 2.0) -> dict[str, float]:
    """The orbit numbers of the module docstring, from arrays of the time series.

    t (n,); centers (n, 2, 3); separation (n,); ``period_hint``: the QE period (sets the
    windows before the run's own period is known; default: the run's whole-run period).
    ``accel_window`` and ``orbits`` are in orbits of ``period_hint``."""
    t = np.asarray(t, dtype=float)
    d = np.asarray(separation, dtype=float)
    phi = orbital_phase(centers)
    binary = np.isfinite(phi) & np.isfinite(d)
    out: dict[str, float] = {}
    tb, pb, db = t[binary], phi[binary], d[binary]
    if tb.size < 3:
        return {"orbital_period": math.nan}
    out["orbital_period"] = _period_fit(tb, pb)
    T = float(period_hint) if period_hint and math.isfinite(period_hint) \
        else out["orbital_period"]
    first = tb <= tb[0] + T
    out["orbital_period_first_orbit"] = _period_fit(tb[first], pb[first]) \
        if first.sum() >= 3 else math.nan
    turned = np.abs(pb - pb[0])
    k = np.nonzero(turned >= 2.0 * math.pi)[0]
    if k.size:
        i = int(k[0])
        f = (2.0 * math.pi - turned[i - 1]) / (turned[i] - turned[i - 1])
        out["first_orbit_time"] = float(tb[i - 1] + f * (tb[i] - tb[i - 1]) - tb[0])
    else:
        out["first_orbit_time"] = math.nan
    out["orbits_covered"] = float((pb[-1] - pb[0]) / (2.0 * math.pi))
    out["binary_until"] = float(tb[-1])
    two = tb <= tb[0] + orbits * T
    out["separation_initial"] = float(db[0])
    out["separation_wobble"] = float((db[two].max() - db[two].min()) / db[0])
    out["separation_min_ratio"] = float(db[two].min() / db[0])
    out["separation_final_ratio"] = float(db[-1] / db[0])
    w = tb <= tb[0] + accel_window * T
    if w.sum() >= 4:
        c2 = np.polyfit(tb[w] - tb[0], db[w], 2)[0]
        omega = 2.0 * math.pi / T
        out["radial_acceleration_ratio"] = float(abs(2.0 * c2) / (omega ** 2 * db[0]))
    else:
        out["radial_acceleration_ratio"] = math.nan
    return out


def _levels():
    """Two contours per decade of M_ch^2 rho_* from 10^-6.5 to 10^-1 (paper Fig. 9)."""
    return 10.0 ** np.arange(-6.5, -0.99, 0.5)


@dataclass(frozen=True)
class BinaryOrbitOptions:
    contour_times: tuple[float, ...] = option(
        (0.0,), "times (in M_ch) of the rho_* contour plots in the orbital plane (Fig. 9); "
        "the final state is always drawn", min=0.0)
    accel_window: float = option(0.2, "the first fraction of an orbit over which the "
                                 "separation's initial acceleration is fitted", min=0.0,
                                 min_inclusive=False, max=1.0)
    wobble_orbits: float = option(2.0, "orbits over which the separation wobble is "
                                  "measured (the paper: the first two)", min=0.0,
                                  min_inclusive=False)


class BinaryOrbitAnalysis(Analysis):
    """Binary orbits: period, separation wobble, M_ADM and J drift (module docstring)."""

    Options = BinaryOrbitOptions

    def __init__(self, options):
        super().__init__(options)
        self.planes: dict[str, dict[str, np.ndarray]] = {}

    def _mch(self, run) -> float:
        return float(run.initial_info.get("chirp_mass", 1.0))

    def _plane(self, run, step) -> dict[str, np.ndarray]:
        st = step.state
        q = step.quantities or {}
        x = np.asarray(st.positions)
        h = np.asarray(st.smoothing_length)
        keep = np.abs(x[:, 2]) < h
        return {"t": np.array(step.t), "x": x[keep, 0].copy(), "y": x[keep, 1].copy(),
                "h": h[keep].copy(),
                "rho_star": np.asarray(q["rho_star"])[keep].copy(),
                "vx": np.asarray(step.velocities)[keep, 0].copy(),
                "vy": np.asarray(step.velocities)[keep, 1].copy()}

    def step(self, run, step) -> None:
        if step.state is None or not step.quantities or "rho_star" not in step.quantities:
            return
        mch = self._mch(run)
        for when in self.options.contour_times:
            label = f"{when:g}"
            if label not in self.planes and step.t >= when * mch * (1 - 1e-12):
                self.planes[label] = self._plane(run, step)
        if step.final:
            self.planes["final"] = self._plane(run, step)

    def state(self) -> dict[str, Any]:
        return {k: dict(v) for k, v in self.planes.items()}

    def restore(self, state: dict[str, Any]) -> None:
        self.planes = {k: dict(v) for k, v in state.items()}

    def finish(self, run) -> dict[str, Any]:
        ts = run.timeseries.arrays()
        mch = self._mch(run)
        info = run.initial_info
        t_qe = info.get("orbital_period_over_chirp_mass")
        t_qe = float(t_qe) * mch if t_qe is not None else None
        m = orbit_measures(ts["t"], ts["layout_centers"], ts["layout_separation"],
                           period_hint=t_qe, accel_window=self.options.accel_window,
                           orbits=self.options.wobble_orbits)
        out: dict[str, Any] = {"chirp_mass": mch}
        for k, v in m.items():
            scale = mch if k in ("orbital_period", "orbital_period_first_orbit",
                                 "first_orbit_time", "binary_until", "separation_initial") \
                else 1.0
            out[k + ("_over_chirp_mass" if scale != 1.0 else "")] = float(v) / scale
        if t_qe is not None:
            out["qe_orbital_period_over_chirp_mass"] = t_qe / mch
            out["orbital_period_vs_qe"] = m["orbital_period"] / t_qe - 1.0
        for key, name in (("adm_mass_sph", "adm_mass"), ("adm_mass_surface",
                                                         "adm_mass_surface")):
            if key in ts:
                dr = relative_drift(ts[key])
                out[f"{name}_drift_max"], out[f"{name}_drift_final"] = dr["max"], dr["final"]
        if "angular_momentum_sph" in ts:
            dr = relative_drift(np.asarray(ts["angular_momentum_sph"])[:, 2])
            out["angular_momentum_drift_max"] = dr["max"]
            out["angular_momentum_drift_final"] = dr["final"]
        if "rho_star_max" in ts:
            r = np.asarray(ts["rho_star_max"])
            out["rho_star_max_final_ratio"] = float(r[-1] / r[0])
        if run.scene.run.figures:
            self._figures(run, ts, mch, t_qe)
        return out

    # ------------------------------------------------------------------ figures
    def _figures(self, run, ts, mch, t_qe) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.tri as mtri

        name = run.scene.name
        t = np.asarray(ts["t"]) / mch
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(t, np.asarray(ts["layout_separation"]) / mch, "-", lw=1)
        if t_qe:
            for k in range(1, int(t[-1] * mch / t_qe) + 1):
                ax.axvline(k * t_qe / mch, color="0.6", lw=0.8, ls=":")
        ax.set_xlabel(r"$t/\mathcal{M}_{ch}$")
        ax.set_ylabel(r"separation $r/\mathcal{M}_{ch}$")
        ax.set_title(f"{name}: binary separation (cf. paper Fig. 7; dotted: QE periods)")
        fig.tight_layout()
        fig.savefig(run.out_dir / f"{name}_separation.png", dpi=120)
        plt.close(fig)

        fig, axs = plt.subplots(2, 1, figsize=(6, 5.5), sharex=True)
        for key, lab in (("adm_mass_sph", "Eq. (42), particles"),
                         ("adm_mass_surface", "Eq. (41), field solver")):
            if key in ts:
                axs[0].plot(t, np.asarray(ts[key]) / mch, lw=1, label=lab)
        axs[0].set_ylabel(r"$M_{ADM}/\mathcal{M}_{ch}$")
        axs[0].legend(fontsize=8)
        for key, lab in (("angular_momentum_sph", "Eq. (44), particles"),
                         ("angular_momentum_surface", "Eq. (43), field solver")):
            if key in ts:
                j = np.asarray(ts[key])
                j = j[:, 2] if j.ndim == 2 else j
                axs[1].plot(t, j / mch ** 2, lw=1, label=lab)
        axs[1].set_ylabel(r"$J/\mathcal{M}_{ch}^2$")
        axs[1].set_xlabel(r"$t/\mathcal{M}_{ch}$")
        axs[1].legend(fontsize=8)
        axs[0].set_title(f"{name}: ADM mass and angular momentum (cf. paper Fig. 8)")
        fig.tight_layout()
        fig.savefig(run.out_dir / f"{name}_adm_mass_angular_momentum.png", dpi=120)
        plt.close(fig)

        if "rho_star_max" in ts:
            fig, ax = plt.subplots(figsize=(6, 4))
            ax.plot(t, np.asarray(ts["rho_star_max"]) * mch ** 2, lw=1)
            ax.set_xlabel(r"$t/\mathcal{M}_{ch}$")
            ax.set_ylabel(r"$\mathcal{M}_{ch}^2 \max\rho_*$")
            ax.set_title(f"{name}: maximum density (cf. paper Fig. 17)")
            fig.tight_layout()
            fig.savefig(run.out_dir / f"{name}_rho_star_max.png", dpi=120)
            plt.close(fig)

        if self.planes:
            labels = sorted(self.planes, key=lambda k: float(self.planes[k]["t"]))
            n = len(labels)
            fig, axs = plt.subplots(1, n, figsize=(4.2 * n, 4.4), squeeze=False)
            lv = _levels()
            for ax, lab in zip(axs[0], labels):
                p = self.planes[lab]
                x, y = p["x"] / mch, p["y"] / mch
                r = np.asarray(p["rho_star"]) * mch ** 2
                if r.size >= 3:
                    use = [v for v in lv if r.min() < v < r.max()]
                    if use:
                        # no contours across vacuum: drop the Delaunay triangles longer
                        # than two smoothing lengths (between the stars, beyond a surface)
                        tri = mtri.Triangulation(x, y)
                        hmax = 2.0 * np.median(p["h"]) / mch if "h" in p else np.inf
                        ex, ey = x[tri.triangles], y[tri.triangles]
                        edge = np.hypot(ex - np.roll(ex, 1, axis=1),
                                        ey - np.roll(ey, 1, axis=1)).max(axis=1)
                        tri.set_mask(edge > hmax)
                        ax.tricontour(tri, r, levels=use, colors="k", linewidths=0.6)
                    step = max(1, r.size // 400)
                    ax.quiver(x[::step], y[::step], p["vx"][::step], p["vy"][::step],
                              color="C0", width=0.003)
                ax.set_aspect("equal")
                ax.set_title(f"t/M_ch = {float(p['t']) / mch:.0f}", fontsize=9)
                ax.set_xlabel(r"$x/\mathcal{M}_{ch}$")
            axs[0][0].set_ylabel(r"$y/\mathcal{M}_{ch}$")
            fig.suptitle(f"{name}: rho_* contours (two per decade, 1e-6.5 to 1e-1 "
                         f"M_ch^-2) and velocities, orbital plane (cf. paper Fig. 9)",
                         fontsize=9)
            fig.tight_layout()
            fig.savefig(run.out_dir / f"{name}_density_contours.png", dpi=120)
            plt.close(fig)
