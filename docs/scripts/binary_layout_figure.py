"""The paper's Fig. 2 from a real configuration: frames, ellipsoids, overlap weights, rescaling.

Run from the repository root:

    python docs/scripts/binary_layout_figure.py [RUN_DIR]

RUN_DIR is a finished run of docs/scripts/tov_pair_collision.toml (two OV1 stars released
from rest at d = 15.8 = 2.3 r_s: they fall together, touch and merge); without it the
script runs that scene into /tmp/cfframe-tov-pair-collision first (about 6 minutes on one
core).  The figure takes the last snapshot whose layout is still a binary, with the
layout the run's field solve used (the snapshot's /Layout group), and writes
docs/figures/binary_layout.png and docs/figures/binary_layout.json (every number quoted
in docs/binary-field-solves.md).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cfframe.io import read_timeseries  # noqa: E402
from cfframe.io.snapshots import read_snapshot  # noqa: E402
from cfframe.layout import binary_weights, ellipsoid_measure, layout_from_tree, to_frame  # noqa: E402

HERE = Path(__file__).resolve().parent
OUT = HERE.parent / "figures"


def run_dir() -> Path:
    if len(sys.argv) > 1:
        return Path(sys.argv[1])
    out = Path("/tmp/cfframe-tov-pair-collision")
    if not (out / "timeseries.h5").exists():
        subprocess.run(["cfframe", "run", str(HERE / "tov_pair_collision.toml"), "--out",
                        str(out), "--overwrite"], check=True)
    return out


def last_binary(out: Path):
    snaps = sorted(out.glob("snap_*.h5"))
    chosen = None
    for p in snaps:
        s = read_snapshot(p)
        if s.layout is not None and len(s.layout["bodies"]) == 2:
            chosen = s
    if chosen is None:
        raise SystemExit(f"{out}: no snapshot with a binary layout")
    return chosen


def ellipse(body, layout, n=400):
    """The z = 0 section of a star's ellipsoid in the binary frame (no rescaling)."""
    t = np.linspace(0, 2 * np.pi, n)
    a, b, _ = body.axes
    X, Y = a * np.cos(t), b * np.sin(t)
    c, s = np.cos(body.angle), np.sin(body.angle)
    cq = to_frame(body.center, layout.frame_angle, layout.frame_center)[0]
    return cq[0] + X * c - Y * s, cq[1] + X * s + Y * c


def main():
    out = run_dir()
    snap = last_binary(out)
    lay = layout_from_tree(snap.layout)
    x = snap.state.positions
    rho = snap["Density"]
    thin = np.abs(x[:, 2]) < 1.5  # the particles near the orbital plane
    xp = to_frame(x, lay.frame_angle, lay.frame_center)
    R = lay.separation
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    # (a) inertial frame
    a = ax[0, 0]
    a.scatter(x[thin, 0], x[thin, 1], s=3, c=np.log10(rho[thin]), cmap="viridis")
    for b in lay.bodies:
        a.plot(*b.center[:2], "r+", ms=14, mew=2)
    e = np.array([np.cos(lay.frame_angle), np.sin(lay.frame_angle)])
    c0 = lay.frame_center[:2]
    a.plot(*np.stack([c0 - 1.2 * R * e, c0 + 1.2 * R * e]).T, "k--", lw=0.8, label="x' axis")
    a.set(aspect="equal", xlabel="x", ylabel="y",
          title=f"inertial frame, t = {snap.time:.1f} (centres +)")
    a.legend(loc="upper right", fontsize=8)
    # (b) binary frame with the fitted ellipsoids and their lag axes
    a = ax[0, 1]
    a.scatter(xp[thin, 0], xp[thin, 1], s=3, c=np.log10(rho[thin]), cmap="viridis")
    for b in lay.bodies:
        a.plot(*ellipse(b, lay), "r-", lw=1.5)
        cq = to_frame(b.center, lay.frame_angle, lay.frame_center)[0]
        d = b.axes[0] * np.array([np.cos(b.angle), np.sin(b.angle)])
        a.plot([cq[0] - d[0], cq[0] + d[0]], [cq[1] - d[1], cq[1] + d[1]], "r:", lw=1)
    a.axvline(0, color="k", lw=0.6)
    a.set(aspect="equal", xlabel="x'", ylabel="y'",
          title="binary frame (Eqs. 25-29), ellipsoids (31-38)")
    # (c) f_1, f_2 contours and the overlap region; the weight of star 1
    a = ax[1, 0]
    g = np.linspace(-R, R, 321)
    GX, GY = np.meshgrid(g, 0.75 * g)
    pts_p = np.stack([GX.ravel(), GY.ravel(), np.zeros(GX.size)], 1)
    ca, sa = np.cos(lay.frame_angle), np.sin(lay.frame_angle)
    pts = np.stack([pts_p[:, 0] * ca - pts_p[:, 1] * sa, pts_p[:, 0] * sa + pts_p[:, 1] * ca,
                    np.zeros(len(pts_p))], 1) + lay.frame_center
    f1 = ellipsoid_measure(pts, lay, 0).reshape(GX.shape)
    f2 = ellipsoid_measure(pts, lay, 1).reshape(GX.shape)
    w1, _ = binary_weights(pts, lay)
    w1 = w1.reshape(GX.shape)
    im = a.contourf(GX, GY, w1, levels=np.linspace(0, 1, 11), cmap="coolwarm_r")
    fig.colorbar(im, ax=a, label="w_1 (star 1's share)")
    a.contour(GX, GY, f1, levels=[0.25, 0.5, 1.0, 2.0], colors="k", linewidths=0.7)
    a.contour(GX, GY, f2, levels=[0.25, 0.5, 1.0, 2.0], colors="k", linewidths=0.7,
              linestyles="dashed")
    lens = ((f1 < 1) & (f2 < 1)).astype(float)
    if lens.any():
        a.contour(GX, GY, lens, levels=[0.5], colors="m", linewidths=2.5)
    a.set(aspect="equal", xlabel="x'", ylabel="y'",
          title="f_1 (solid), f_2 (dashed), overlap (magenta)")
    # (d) the close-configuration rescaling: the same ellipsoids at a separation where
    # star 2 reaches past 3R/4
    a = ax[1, 1]
    b2 = lay.bodies[1]
    x_max = float(np.hypot(b2.axes[0] * np.cos(b2.angle), b2.axes[1] * np.sin(b2.angle)))
    Rc = x_max  # star 2 reaches the companion's centre, R/2 past x' = 0: rescaled to R/4
    from cfframe.interfaces import Body, Layout

    bodies = tuple(Body(center=lay.frame_center + s * 0.5 * Rc * np.r_[ca, sa, 0.0],
                        surface_radius=b.surface_radius, support_radius=b.support_radius,
                        axes=b.axes, angle=b.angle)
                   for s, b in zip((-1, 1), lay.bodies))
    close = Layout(bodies=bodies, symmetry=lay.symmetry, frame_angle=lay.frame_angle,
                   frame_center=lay.frame_center)
    gx = np.linspace(-1.5 * Rc, 1.5 * Rc, 481)
    GX, GY = np.meshgrid(gx, 0.75 * gx)
    pts_p = np.stack([GX.ravel(), GY.ravel(), np.zeros(GX.size)], 1)
    pts = np.stack([pts_p[:, 0] * ca - pts_p[:, 1] * sa, pts_p[:, 0] * sa + pts_p[:, 1] * ca,
                    np.zeros(len(pts_p))], 1) + lay.frame_center
    f2c = ellipsoid_measure(pts, close, 1).reshape(GX.shape)
    ex, ey = ellipse(close.bodies[1], close)
    a.plot(ex, ey, "k:", lw=1, label="fitted surface")
    a.contour(GX, GY, f2c, levels=[1.0], colors="r", linewidths=1.5)
    a.plot([], [], "r-", label="rescaled (Eqs. 65-66)")
    a.axvline(0, color="k", lw=0.6)
    a.axvline(-0.25 * Rc, color="g", lw=0.8, ls="--", label="x' = -R/4")
    a.plot(0.5 * Rc, 0, "k+", ms=12)
    a.set(aspect="equal", xlabel="x'", ylabel="y'",
          title=f"star 2 moved to R = {Rc:.2f}: rescaled past x' = 0")
    a.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    OUT.mkdir(exist_ok=True)
    fig.savefig(OUT / "binary_layout.png", dpi=110)
    ts = read_timeseries(out)
    merged = np.flatnonzero(ts["layout_merged"] > 0)
    numbers = {
        "run": out.name, "snapshot_time": snap.time, "separation": R,
        "frame_angle": lay.frame_angle, "neck_ratio": lay.neck_ratio,
        "axes": [list(map(float, b.axes)) for b in lay.bodies],
        "lag_angles": [float(b.angle) for b in lay.bodies],
        "overlap_fraction_of_plane_box": float(lens.mean()),
        "merge_time": float(ts["t"][merged[0]]) if len(merged) else None,
        "separation_at_merge": float(ts["layout_separation"][merged[0] - 1])
        if len(merged) else None,
        "neck_ratio_before_merge": float(ts["layout_neck_ratio"][merged[0] - 1])
        if len(merged) else None,
    }
    (OUT / "binary_layout.json").write_text(json.dumps(numbers, indent=1) + "\n")
    print(json.dumps(numbers, indent=1))


if __name__ == "__main__":
    main()
