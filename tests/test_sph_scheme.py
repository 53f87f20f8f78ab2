"""The ``sph`` hydro scheme: plugin registration, storage-order contract, sampling,
Eq. (39)/(40) assembly, time step, checkpoint/restore (bit-identical) and thread count."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from cfframe_eos.polytrope import Polytrope, PolytropeOptions
from cfframe_sph import SPH
from cfframe_sph.density import density, sample

from cfframe import registry
from cfframe.interfaces import HydroScheme, MetricAtPoints, ParticleState
from cfframe.physics import cf

EOS = Polytrope(PolytropeOptions(gamma=2.0, k=0.5))


def analytic_metric(points):
    """A smooth non-flat metric with a rotating shift and exact first derivatives."""
    x = np.asarray(points, dtype=float).reshape(-1, 3)
    f = np.exp(-0.5 * np.sum(x * x, axis=1))
    df = -x * f[:, None]
    w = 0.05
    rot = np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1)
    d_shift = w * df[:, :, None] * rot[:, None, :]
    d_shift[:, 0, 1] += w * f            # d_x N^y
    d_shift[:, 1, 0] -= w * f            # d_y N^x
    return MetricAtPoints(lapse=1 - 0.2 * f, conformal_factor=1 + 0.2 * f,
                          shift=w * f[:, None] * rot, d_lapse=-0.2 * df,
                          d_conformal_factor=0.2 * df, d_shift=d_shift)


def _star(n=1200, seed=3, mirror=False):
    rng = np.random.default_rng(seed)  # fixed seed: reproducible cloud
    x = rng.normal(size=(n, 3)) * 0.7
    if mirror:
        x[:, 2] = np.abs(x[:, 2])
    u = 0.02 * rng.normal(size=(n, 3))
    return ParticleState(np.arange(n) * 3 + 5, x, u, np.full(n, 1.0 / n),
                         np.full(n, 0.25), np.full(n, 0.5))


def _steps(sph, nsteps, dt_prev=0.0, metric=analytic_metric):
    for _ in range(nsteps):
        sph.prepare(metric(sph.positions))
        m_at = metric(sph.positions)
        acc = sph.acceleration(m_at)
        dt = min(sph.timestep(m_at), 0.05)
        sph.kick(0.5 * (dt_prev + dt), acc)
        sph.drift(dt, sph.velocity(m_at))
        dt_prev = dt
    return dt_prev


def test_entry_point_and_interface():
    cls = registry.load("hydro", "sph")
    assert cls is SPH and issubclass(cls, HydroScheme)
    sph = registry.create("hydro", "sph", n_neighbours=40, viscosity=True)
    assert sph.options.n_neighbours == 40 and sph.provenance()["name"] == "sph"


def test_prepare_reorders_and_permutes_the_metric():
    st = _star()
    sph = SPH()
    sph.initialize(st, EOS)
    assert np.array_equal(sph.state().ids, st.ids)       # untouched until prepare
    metric_before = analytic_metric(sph.positions)
    sph.prepare(metric_before)
    ids = sph.state().ids
    assert not np.array_equal(ids, st.ids)               # cell order
    # gamma_n was solved with the metric of each particle, not of its old slot
    pos = sph.positions
    q = sph.particle_quantities()
    sol = cf.lorentz_factor(q["rho_star"], sph.state().entropy, sph.state().u_tilde,
                            analytic_metric(pos).conformal_factor, EOS)
    assert np.array_equal(sol.gamma_n, q["lorentz_factor"])
    assert set(q) >= {"rho_star", "pressure", "lorentz_factor", "enthalpy", "rho"}
    # the density equals the unsorted wrapper's (same sums)
    rho, _, _ = density(st.positions, st.smoothing_length, st.masses, st.ids)
    order = np.argsort(st.ids)
    assert np.allclose(q["rho_star"], rho[np.searchsorted(st.ids[order], ids)], rtol=1e-14)


def test_acceleration_and_velocity_assemble_eqs_39_40():
    st = _star()
    sph = SPH(SPH.Options(t_relax=3.0))
    sph.initialize(st, EOS)
    sph.prepare(analytic_metric(sph.positions))
    m_at = analytic_metric(sph.positions)
    acc = sph.acceleration(m_at)
    q = sph.particle_quantities()
    stt = sph.state()
    # the SPH pressure term alone, recovered without drag in a metric with the same A (so
    # the same gamma_n, rho and P: acceleration re-solves them with its metric), N = 1,
    # no shift and no gradients: there a = pressure_factor [grad P / rho_*]
    twin = SPH()
    twin.initialize(stt, EOS)
    twin.prepare(analytic_metric(twin.positions))
    n = stt.n
    same_a = MetricAtPoints(np.ones(n), m_at.conformal_factor, np.zeros((n, 3)),
                            np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3)))
    f_twin = cf.momentum_factors(same_a, q["lorentz_factor"], q["enthalpy"])
    grad = twin.acceleration(same_a) / f_twin.pressure_factor[:, None]
    f = cf.momentum_factors(m_at, q["lorentz_factor"], q["enthalpy"])
    expect = cf.momentum_rhs(f, grad, stt.u_tilde) - stt.u_tilde / 3.0
    assert np.allclose(acc, expect, rtol=1e-12, atol=1e-14 * np.abs(acc).max())
    v = sph.velocity(m_at)
    sol = cf.lorentz_factor(q["rho_star"], stt.entropy, stt.u_tilde, m_at.conformal_factor, EOS)
    assert np.array_equal(v, cf.coordinate_velocity(m_at, stt.u_tilde, sol.gamma_n,
                                                    sol.state.enthalpy))
    dt = sph.timestep(m_at)
    assert 0 < dt < 1.0


def test_sampling_conventions_mirror_weights_entropy():
    st = _star(mirror=True)
    st.u_tilde[:, 2] = 0.3
    st.entropy[:] = np.where(st.positions[:, 0] > 0, 2.0, 1.0)
    sph = SPH()
    sph.initialize(st, EOS, "equatorial")
    sph.prepare(MetricAtPoints.flat(st.n))
    pts = np.array([[0.1, 0.2, 0.3], [0.1, 0.2, -0.3], [0.0, 0.0, 0.0], [40.0, 0, 0]])
    ms = sph.sample(pts)
    # mirror symmetry of the sampled matter: rho_* even, u~_z odd in z
    assert ms.rho_star[0] == pytest.approx(ms.rho_star[1], rel=1e-14)
    assert ms.u_tilde[1, 2] == pytest.approx(-ms.u_tilde[0, 2], rel=1e-13)
    assert 0.0 < ms.u_tilde[0, 2] < 0.3          # images with u~_z = -0.3 reach z = 0.3
    assert np.allclose(ms.u_tilde[0, :2], ms.u_tilde[1, :2], rtol=1e-13)
    assert abs(ms.u_tilde[2, 2]) < 1e-14
    assert 1.0 < ms.entropy[2] < 2.0
    assert ms.rho_star[3] == 0 and ms.entropy[3] == EOS.reference_entropy
    # weights split the sources linearly
    w = (sph.positions[:, 0] > 0).astype(float)
    a, b = sph.sample(pts, w), sph.sample(pts, 1 - w)
    assert np.allclose(a.rho_star + b.rho_star, ms.rho_star, rtol=1e-14)
    # the mirrored total mass: integral of rho_* over all space = sum m_a
    ref = sample(pts, st.positions, st.smoothing_length, st.masses, st.entropy, st.u_tilde,
                 mirror=True)
    assert np.allclose(ref.rho_star, ms.rho_star, rtol=1e-14)


def test_mirror_mass_normalisation():
    """Under the mirror, integral rho_* d^3x over all space equals sum_a m_a."""
    st = _star(n=400, mirror=True)
    rng = np.random.default_rng(0)  # fixed seed: Monte Carlo points
    pts = rng.uniform(-4, 4, size=(200000, 3))
    ms = sample(pts, st.positions, st.smoothing_length, st.masses, st.entropy, st.u_tilde,
                mirror=True)
    integral = ms.rho_star.mean() * 8.0**3
    assert integral == pytest.approx(st.masses.sum(), rel=0.02)


def test_restore_is_bit_identical_in_any_storage_order():
    st = _star(mirror=True)
    opts = SPH.Options(viscosity=True)
    a = SPH(opts)
    a.initialize(st, EOS, "equatorial")
    dt_prev = _steps(a, 6)
    ckpt, extra = a.state(), a.extra_state()
    _steps(a, 6, dt_prev)
    b = SPH(opts)
    perm = np.random.default_rng(1).permutation(ckpt.n)   # fixed seed: one shuffle
    shuffled = ParticleState(*(getattr(ckpt, f)[perm] for f in
                               ("ids", "positions", "u_tilde", "masses", "smoothing_length",
                                "entropy")))
    b.restore(shuffled, extra, EOS, "equatorial")
    _steps(b, 6, dt_prev)
    sa, sb = a.state().sorted_by_id(), b.state().sorted_by_id()
    for f in ("positions", "u_tilde", "smoothing_length", "entropy"):
        assert np.array_equal(getattr(sa, f), getattr(sb, f)), f


def test_thread_count_does_not_change_results():
    results = []
    old = numba.get_num_threads()
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            s = SPH(SPH.Options(viscosity=True))
            s.initialize(_star(), EOS)
            _steps(s, 4)
            results.append(s.state().sorted_by_id())
    finally:
        numba.set_num_threads(old)
    assert np.array_equal(results[0].positions, results[1].positions)
    assert np.array_equal(results[0].u_tilde, results[1].u_tilde)


def test_methods_need_prepare():
    s = SPH()
    s.initialize(_star(), EOS)
    with pytest.raises(RuntimeError, match="prepare"):
        s.acceleration(MetricAtPoints.flat(1200))
    assert s.particle_quantities() == {}


def test_mirror_half_matches_the_full_star_through_predicted_steps():
    """The predicted mid-step positions reflect particles that cross z = 0 (the image
    stands in, u~_z reversed) and the drift turns them back: the stored z >= 0 half under
    the mirror follows the z >= 0 particles of the full symmetric cloud, including the
    ones that cross the plane during the run."""
    from cfframe.stepping import evolve_in_metric

    rng = np.random.default_rng(11)  # fixed seed: reproducible cloud
    n = 300
    x = rng.normal(size=(n, 3)) * 0.7
    x[:, 2] = np.abs(x[:, 2]) + 1e-3
    u = 0.02 * rng.normal(size=(n, 3))
    near = x[:, 2] < 0.15
    u[near, 2] = -0.3                      # these cross the plane within the run
    half = ParticleState(np.arange(n) * 2, x, u, np.full(n, 2.0 / n), np.full(n, 0.3),
                         np.full(n, 0.5))
    xm, um = x * [1, 1, -1], u * [1, 1, -1]
    full = ParticleState(np.concatenate([half.ids, half.ids + 1]), np.concatenate([x, xm]),
                         np.concatenate([u, um]), np.full(2 * n, 1.0 / n),
                         np.full(2 * n, 0.3), np.full(2 * n, 0.5))
    opts = SPH.Options(adapt_smoothing=False)
    a, b = SPH(opts), SPH(opts)
    a.initialize(half, EOS, "equatorial")
    b.initialize(full, EOS, "none")
    for sph in (a, b):
        evolve_in_metric(sph, 1.0, metric=lambda p, t: analytic_metric(p), dt_fixed=0.05)
    sa = a.state().sorted_by_id()
    sb = b.state().sorted_by_id()
    even = sb.ids % 2 == 0
    upper = np.where((sb.positions[even, 2] >= 0)[:, None], sb.positions[even],
                     sb.positions[~even])               # the z >= 0 one of each pair
    crossed = np.count_nonzero(sb.positions[even, 2] < 0)
    assert crossed > 10
    assert np.all(sa.positions[:, 2] >= 0)
    assert np.allclose(sa.positions, upper, rtol=0, atol=1e-12)
