"""The time step is second order (cfframe.stepping), driven by the code's own step.

A test particle (dust, one SPH particle: no pressure) orbits in a stationary, axisymmetric
CF metric with frame dragging: isotropic Schwarzschild lapse and conformal factor plus a
Lense-Thirring-like azimuthal shift N^i = w(r) (z x x)^i.  Its geodesic conserves
E = -u_t = N gamma_n + N^i u~_i (u_t = -N^2 u^0 - N^i u_i in the paper's convention
v^i = N^i + u~_i / (A^2 h u^0)) and L_z = x u~_y - y u~_x, computed here from their
definitions, independently of the scheme.  Their drift over one orbit must fall as dt^2.
"""

from __future__ import annotations

import numpy as np
import pytest
from cfframe_eos.dust import Dust
from cfframe_sph import SPH

from cfframe.interfaces import MetricAtPoints, ParticleState
from cfframe.stepping import evolve_in_metric

M, J = 1.0, 2.0


def kerr_like(points, t=0.0):
    """N = (1 - M/2r)/(1 + M/2r), A = (1 + M/2r)^2, N^i = (2J/r^3)(z x x)^i, exact
    first derivatives (d_shift[a, i, j] = d_i N^j)."""
    x = np.asarray(points, dtype=float).reshape(-1, 3)
    r = np.linalg.norm(x, axis=1)
    n_hat = x / r[:, None]
    q = M / (2 * r)
    dq = -q / r                                   # dq/dr
    lapse = (1 - q) / (1 + q)
    d_lapse = (-2 / (1 + q) ** 2 * dq)[:, None] * n_hat
    a = (1 + q) ** 2
    d_a = (2 * (1 + q) * dq)[:, None] * n_hat
    w = 2 * J / r**3
    dw = -3 * w / r
    rot = np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1)
    d_rot = np.zeros((3, 3))
    d_rot[0, 1], d_rot[1, 0] = 1.0, -1.0          # d_x (z x x)^y = 1, d_y (z x x)^x = -1
    d_shift = (dw[:, None] * n_hat)[:, :, None] * rot[:, None, :] + w[:, None, None] * d_rot
    return MetricAtPoints(lapse, a, w[:, None] * rot, d_lapse, d_a, d_shift)


def invariants(state, metric):
    u = state.u_tilde
    gamma = np.sqrt(1 + np.sum(u * u, axis=1) / metric.conformal_factor**2)
    e = metric.lapse * gamma + np.sum(metric.shift * u, axis=1)
    lz = state.positions[:, 0] * u[:, 1] - state.positions[:, 1] * u[:, 0]
    return float(e[0]), float(lz[0])


def orbit(dt, r0=10.0, orbits=1.0):
    """Drift of E (relative to the binding energy 1 - E) and of L_z over ``orbits``."""
    # a mildly eccentric prograde orbit in the plane (u~ ~ the Newtonian circular speed)
    u0 = 0.95 * np.sqrt(M / r0)
    state = ParticleState(np.array([1]), np.array([[r0, 0.0, 0.0]]), np.array([[0.0, u0, 0.0]]),
                          np.array([1e-6]), np.array([1.0]), np.array([0.0]))
    sph = SPH(SPH.Options(adapt_smoothing=False))
    sph.initialize(state, Dust())
    period = 2 * np.pi * np.sqrt(r0**3 / M)
    seen = []

    def observe(t, hydro, acc, v):
        seen.append(invariants(hydro.state(), kerr_like(hydro.positions)))

    steps = evolve_in_metric(sph, orbits * period, metric=kerr_like, observe=observe,
                             dt_fixed=dt)
    e = np.array([s[0] for s in seen])
    lz = np.array([s[1] for s in seen])
    return {"steps": steps, "dE": abs(e[-1] - e[0]) / (1 - e[0]),
            "dL": abs(lz[-1] - lz[0]) / abs(lz[0]), "r_end": float(np.linalg.norm(
                sph.state().positions[0]))}


def _order(dts, errs):
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


@pytest.mark.filterwarnings("ignore")
def test_test_particle_orbit_with_frame_dragging_is_second_order(caplog):
    caplog.set_level("ERROR", logger="cfframe.sph")   # one particle: "isolated" every step
    dts = np.array([0.8, 0.4, 0.2])
    runs = [orbit(dt) for dt in dts]
    de = np.array([r["dE"] for r in runs])
    dl = np.array([r["dL"] for r in runs])
    print("dt", dts, "dE/E_bind", de, "dL/L", dl, "steps", [r["steps"] for r in runs])
    # the orbit is genuinely relativistic and dragged (E_bind ~ 5 %, shift term matters)
    assert 0.5 < runs[-1]["r_end"] / 10.0 < 1.5
    assert _order(dts, de) >= 1.8, de
    assert _order(dts, dl) >= 1.8, dl
    assert de[-1] < 1e-4 and dl[-1] < 1e-4


# ----------------------------------------------------------------------------------------
# A rotating and a boosted star with the full step (spectral field solves): positions and
# max rho_* at t = 50 at three dt (dividing 50), the differences of successive runs fitted
# for the order.  Slow (about 10 min each on one core):
# python -m pytest -m slow tests/test_step_order.py
# (Against a run at dt/16 instead, the boosted star gives the same orders, 2.04 and 1.99;
# for the rotating star the dt/16 run's particles nearest the centre end 1.7e-4 from
# every coarser run's, an offset independent of dt, so the particle maximum saturates
# there while max rho_* still converges at order 2.01: docs/sph.md.)
# ----------------------------------------------------------------------------------------
MOVING_STAR = """\
[scene]
name = "moving_star"
description = "OV1-like Gamma = 2 star, rotating or boosted (step-order test)"
[eos]
name = "polytrope"
gamma = 2.0
k = 1.0
[hydro]
name = "sph"
# the paper's h relaxation is a per-step map (h moves toward N_N by a fixed fraction every
# step, whatever dt), so h lags its target by an amount proportional to dt: a first-order
# term of its own (positions converge at order 1.2 with it on: docs/sph.md).  The step's
# order is measured with h held fixed.
adapt_smoothing = false
[field_solver]
name = "spectral"
tolerance = 1e-9
[field_solver.spectral]
n_r = 13
[backreaction]
name = "none"
[initial_data]
kind = "tov"
adm_mass = 1.0
radius = 6.874
particles = 500
[run]
t_end = 50.0
symmetry = "equatorial"
output_every = 50.0
checkpoint_every = 0
figures = false
"""

#: the motions tested: a rigid spin (period ~630) and a boost along x
MOTIONS = {"rotating": ["initial_data.rotation=0.01"],
           "boosted": ["initial_data.velocity=[0.05, 0.0, 0.0]"]}


def star_convergence(motion, out, dts=(0.625, 0.3125, 0.15625)):
    """Max position difference (over particles) and relative difference of max rho_* at
    t = 50 between runs at successive dt.  Returns a dict of arrays (len(dts) - 1)."""
    import logging

    from cfframe.evolve import run
    from cfframe.io.snapshots import read_snapshot
    from cfframe.scene import load_scene

    logging.getLogger("cfframe").setLevel(logging.ERROR)
    out.mkdir(parents=True, exist_ok=True)
    (out / "moving_star.toml").write_text(MOVING_STAR)
    finals = []
    for dt in dts:
        scene = load_scene(out / "moving_star.toml", [*MOTIONS[motion], f"run.dt_fixed={dt!r}",
                                                      "run.dt_fixed_over_cfl=true"])
        r = run(scene, out / f"{motion}-{dt:g}", overwrite=True)
        assert r.status == 0, r.message
        snap = read_snapshot(sorted((out / f"{motion}-{dt:g}").glob("snap_*.h5"))[-1])
        assert snap.time == pytest.approx(50.0)
        finals.append(snap)        # particles sorted by id
    dx = np.array([np.max(np.linalg.norm(a.state.positions - b.state.positions, axis=1))
                   for a, b in zip(finals, finals[1:])])
    drho = np.array([abs(a["Density"].max() / b["Density"].max() - 1)
                     for a, b in zip(finals, finals[1:])])
    return {"dt": np.array(dts[:-1]), "dx": dx, "drho": drho}


@pytest.mark.slow
@pytest.mark.parametrize("motion", sorted(MOTIONS))
def test_moving_star_converges_at_second_order(motion, tmp_path):
    res = star_convergence(motion, tmp_path)
    print(motion, res)
    assert _order(res["dt"], res["dx"]) >= 1.8, res
    assert _order(res["dt"], res["drho"]) >= 1.8, res
