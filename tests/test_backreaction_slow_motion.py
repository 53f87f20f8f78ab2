"""The ``slow_motion`` back-reaction (Eqs. 45-53): sign, magnitude, omega estimators.

Case (c) of the issue: two extended particle clumps on a circular orbit that translate
without spinning (irrotational).  For point clumps every estimator is exact; extended
irrotational clumps tell Eq. (53) (low by mu r^2 / (mu r^2 + I_spin)) from the others.
Newtonian limit: the flat metric (N = A = 1), h = gamma_n = 1, so u~ = v.
"""

import numpy as np
import pytest
from cfframe_flat.solver import FlatMetric

from cfframe import quadrupole as qm
from cfframe import registry
from cfframe.errors import OptionError
from cfframe.interfaces import MetricAtPoints, ParticleState

# fixed seeds: the random clumps of the robustness case must be the same on every run
RNG_SEED = 45


class FakeHydro:
    """What the plugin reads: positions, state() in storage order, particle_quantities()."""

    def __init__(self, x, u, m, gamma=1.0, enthalpy=1.0, rho=1.0, pressure=0.0,
                 state_order=None, symmetry="none"):
        self._x = np.array(x, dtype=float)
        self._u = np.array(u, dtype=float)
        self._m = np.array(m, dtype=float)
        n = len(self._m)
        self._pq = {k: np.broadcast_to(np.asarray(v, float), (n,)).copy() for k, v in
                    (("lorentz_factor", gamma), ("enthalpy", enthalpy), ("rho", rho),
                     ("pressure", pressure))}
        self._order = np.arange(n) if state_order is None else np.asarray(state_order)
        self.symmetry = symmetry

    @property
    def positions(self):
        v = self._x.view()
        v.flags.writeable = False
        return v

    def state(self):
        o = self._order
        n = len(self._m)
        return ParticleState(o, self._x[o], self._u[o], self._m[o], np.full(n, 0.1),
                             np.ones(n))

    def particle_quantities(self):
        return {k: v.copy() for k, v in self._pq.items()}


def lattice_ball(radius, spacing):
    """Cubic-lattice points inside a ball: cubic symmetry, so an isotropic own moment."""
    k = int(radius / spacing) + 1
    g = np.arange(-k, k + 1) * spacing
    p = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return p[np.einsum("ai,ai->a", p, p) <= radius ** 2 * (1 + 1e-12)]


def random_ball(radius, n, rng):
    p = rng.normal(size=(4 * n, 3))
    p = p[np.einsum("ai,ai->a", p, p) <= 1.0][:n]
    return radius * (p - p.mean(0))


def irrotational_binary(ball, separation, mass_per_star=1.0, phase=0.7):
    """Two copies of ``ball`` centred at +-separation/2, translating on a circular orbit."""
    mt = 2 * mass_per_star
    omega = np.sqrt(mt / separation ** 3)                # Kepler
    c, s = np.cos(phase), np.sin(phase)
    centres = 0.5 * separation * np.array([[c, s, 0.0], [-c, -s, 0.0]])
    x = np.concatenate([ctr + ball for ctr in centres])
    vel = np.concatenate([np.repeat((omega * qm.ROTATION_GENERATOR_Z @ ctr)[None], len(ball), 0)
                          for ctr in centres])
    m = np.full(len(x), mass_per_star / len(ball))
    return x, vel, m, omega, mass_per_star / 2


def slow_motion(**opts):
    cls = registry.load("backreaction", "slow_motion")
    return registry.create("backreaction", "slow_motion", opts) if opts else cls()


def quadrupole_losses(mu, r, omega):
    """Power and torque of Eqs. (96)-(97) for a circular orbit: -(32/5) mu^2 r^4 omega^(6, 5)."""
    torque = -32 / 5 * mu ** 2 * r ** 4 * omega ** 5
    return torque * omega, torque


@pytest.mark.parametrize("estimator", ["inertia", "quadrupole_phase", "centers_of_mass"])
def test_irrotational_extended_clumps_power_and_torque(estimator):
    radius, sep = 1.0, 3.0                                # near contact (r = 2R)
    ball = lattice_ball(radius, 0.25)
    x, v, m, omega, mu = irrotational_binary(ball, sep)
    hydro = FakeHydro(x, v, m)
    br = slow_motion(omega_estimator=estimator)
    res = br.acceleration(0.0, hydro, FlatMetric(), MetricAtPoints.flat(len(m)))
    power, torque = res.record["backreaction_power"], res.record["backreaction_torque"]
    p_q, t_q = quadrupole_losses(mu, sep, omega)
    # E and J decrease
    assert power < 0 and torque[2] < 0
    assert np.allclose(torque[:2], 0.0, atol=1e-12 * abs(t_q))
    ratio_p, ratio_t = power / p_q, torque[2] / t_q
    # the stars' own moment of inertia about their centres (in the orbital plane)
    i_spin = 2 * np.sum(m[:len(ball)] * (ball[:, 0] ** 2 + ball[:, 1] ** 2))
    low = mu * sep ** 2 / (mu * sep ** 2 + i_spin)       # Eq. (53) / true omega
    print(f"{estimator}: omega/omega_true = {res.record['backreaction_omega'] / omega:.6f}, "
          f"power ratio {ratio_p:.6f}, torque ratio {ratio_t:.6f} (Eq. 53 predicted "
          f"{low:.6f}, ^4 = {low ** 4:.6f})")
    if estimator == "inertia":
        assert res.record["backreaction_omega"] == pytest.approx(low * omega, rel=1e-12)
        assert ratio_p == pytest.approx(low ** 4, rel=1e-10)
        assert ratio_t == pytest.approx(low ** 4, rel=1e-10)
        assert ratio_t < 0.9                              # the paper's underestimate (Fig. 20)
    else:
        assert ratio_p == pytest.approx(1.0, abs=0.05)
        assert ratio_t == pytest.approx(1.0, abs=0.05)
        # in fact exact: Q of these clumps is the point-mass one, and so is its rotation
        assert ratio_t == pytest.approx(1.0, rel=1e-10)
        assert ratio_p == pytest.approx(1.0, rel=1e-10)


@pytest.mark.parametrize("estimator", ["quadrupole_phase", "centers_of_mass"])
def test_random_clumps_better_estimators_within_5_percent(estimator):
    # random clumps have a static own quadrupole that does not turn with the orbit
    rng = np.random.default_rng(RNG_SEED)
    ball = random_ball(1.0, 400, rng)
    x, v, m, omega, mu = irrotational_binary(ball, 3.0)
    res = slow_motion(omega_estimator=estimator).acceleration(
        0.0, FakeHydro(x, v, m), FlatMetric(), MetricAtPoints.flat(len(m)))
    p_q, t_q = quadrupole_losses(mu, 3.0, omega)
    print(f"random clumps, {estimator}: power ratio {res.record['backreaction_power'] / p_q:.5f}"
          f", torque ratio {res.record['backreaction_torque'][2] / t_q:.5f}")
    assert res.record["backreaction_power"] / p_q == pytest.approx(1.0, abs=0.05)
    assert res.record["backreaction_torque"][2] / t_q == pytest.approx(1.0, abs=0.05)


def test_point_clumps_every_estimator_exact():
    x, v, m, omega, mu = irrotational_binary(np.zeros((1, 3)), 10.0)
    rec = slow_motion().acceleration(0.0, FakeHydro(x, v, m), FlatMetric(),
                                     MetricAtPoints.flat(2)).record
    for name in qm.OMEGA_ESTIMATORS:
        assert rec[f"backreaction_omega_{name}"] == pytest.approx(omega, rel=1e-13)
    p_q, t_q = quadrupole_losses(mu, 10.0, omega)
    assert rec["backreaction_power"] == pytest.approx(p_q, rel=1e-12)
    assert rec["backreaction_torque"][2] == pytest.approx(t_q, rel=1e-12)


def test_acceleration_is_minus_rho_tilde_grad_chi():
    """Eq. (45) with the ERRATA sign and the weight rho~ of Q_1 (Eq. 42; derived from
    dM_ADM/dt = sum m v.a, tests/test_backreaction_energy.py), against a finite-difference
    gradient of chi (Eq. 46) built from the recorded Q^[5]; rho~ enters Q as well."""
    ball = lattice_ball(1.0, 0.5)
    x, v, m, omega, mu = irrotational_binary(ball, 4.0)
    n = len(m)
    lapse, conf, gamma, h, rho, p = 0.8, 1.1, 1.05, 1.2, 1e-3, 2e-4
    metric_at = MetricAtPoints(np.full(n, lapse), np.full(n, conf), np.zeros((n, 3)),
                               np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3)))
    u = v * conf ** 2 * h * gamma / lapse                # so that Eq. (40) gives v back
    hydro = FakeHydro(x, u, m, gamma=gamma, enthalpy=h, rho=rho, pressure=p)
    rho2 = np.diag([0.01, 0.02, -0.03])
    class _Metric(FlatMetric):
        pass
    metric = _Metric()
    metric.globals = {"rho2_moment": rho2}
    res = slow_motion(omega_estimator="quadrupole_phase").acceleration(0.0, hydro, metric,
                                                                       metric_at)
    q5 = res.record["backreaction_quadrupole_fifth"]
    rho_tilde = (gamma ** 2 * h - p / rho) / (gamma * np.sqrt(conf))   # rho_1/rho_*, Eq. 42
    expect = qm.step_quadrupole(m, x, v, rho_tilde, rho2, omega_estimator="quadrupole_phase")
    assert np.allclose(res.record["backreaction_quadrupole_dot"], expect["quadrupole_dot"],
                       rtol=1e-12, atol=1e-15)
    assert np.allclose(q5, 16 * expect["omega"] ** 4 * expect["quadrupole_dot"], rtol=1e-12)

    def chi(pts):
        return 0.2 * np.einsum("ak,kl,al->a", pts, q5, pts)

    eps = 1e-4
    grad = np.stack([(chi(x + eps * e) - chi(x - eps * e)) / (2 * eps) for e in np.eye(3)], -1)
    assert np.allclose(res.acceleration, -rho_tilde * grad, rtol=1e-7,
                       atol=1e-9 * np.abs(res.acceleration).max())


def test_state_in_another_order_is_refused():
    x, v, m, *_ = irrotational_binary(lattice_ball(1.0, 0.5), 4.0)
    perm = np.random.default_rng(RNG_SEED).permutation(len(m))
    with pytest.raises(ValueError, match="not in the storage order"):
        slow_motion().acceleration(0.0, FakeHydro(x, v, m, state_order=perm), FlatMetric(),
                                   MetricAtPoints.flat(len(m)))


def test_equatorial_half_gives_the_mirrored_force():
    ball = lattice_ball(1.0, 0.25)
    x, v, m, omega, mu = irrotational_binary(ball, 3.0)
    up = x[:, 2] > 1e-12
    on = np.abs(x[:, 2]) <= 1e-12
    keep = up | on
    # stored half: z > 0 particles stand for a pair (twice the mass), z = 0 ones for
    # themselves and their coincident mirror (also the full mass)
    m_half = np.where(up, 2 * m, m)[keep]
    full = slow_motion(omega_estimator="quadrupole_phase").acceleration(
        0.0, FakeHydro(x, v, m), FlatMetric(), MetricAtPoints.flat(len(m)))
    half = slow_motion(omega_estimator="quadrupole_phase").acceleration(
        0.0, FakeHydro(x[keep], v[keep], m_half, symmetry="equatorial"), FlatMetric(),
        MetricAtPoints.flat(int(keep.sum())))
    assert np.allclose(half.acceleration, full.acceleration[keep], rtol=1e-12,
                       atol=1e-14 * np.abs(full.acceleration).max())


def test_options_history_and_registry():
    cls = registry.load("backreaction", "slow_motion")
    assert cls.__module__ == "cfframe_backreaction.slow_motion"
    assert cls().options.omega_estimator == "inertia"           # the paper's Eq. (53)
    with pytest.raises(OptionError, match="allowed values are"):
        registry.create("backreaction", "slow_motion", {"omega_estimator": "guess"})
    br = cls()
    assert br.extra_state() == {}
    br.restore({})
    with pytest.raises(ValueError, match="keeps no history"):
        br.restore({"phase": np.zeros(1)})
    # stateless: a fresh instance (as after a resume) gives bit-identical results
    x, v, m, *_ = irrotational_binary(lattice_ball(1.0, 0.5), 4.0)
    a1 = br.acceleration(1.0, FakeHydro(x, v, m), FlatMetric(), MetricAtPoints.flat(len(m)))
    a2 = cls().acceleration(1.0, FakeHydro(x, v, m), FlatMetric(), MetricAtPoints.flat(len(m)))
    assert np.array_equal(a1.acceleration, a2.acceleration)
    # switched off before enabled_from
    late = registry.create("backreaction", "slow_motion", {"enabled_from": 5.0})
    off = late.acceleration(1.0, FakeHydro(x, v, m), FlatMetric(), MetricAtPoints.flat(len(m)))
    assert not np.any(off.acceleration)


def test_slow_motion_in_the_run_loop_records_and_resumes(standin, tmp_path):
    """The plugin inside the core loop: its record lands in timeseries.h5, and a resumed
    run continues bit-identically (no history to checkpoint)."""
    from conftest import STANDIN_SCENE

    from cfframe.evolve import Run
    from cfframe.io import read_timeseries
    from cfframe.scene import loads_scene

    scene = STANDIN_SCENE + '\n[backreaction]\nname = "slow_motion"\n' \
                            'omega_estimator = "quadrupole_phase"\n'
    full = Run(loads_scene(scene, ["run.t_end=2.0", "run.checkpoint_every=1.0"]),
               tmp_path / "full", quiet=True)
    assert full.execute() == 0
    ts = read_timeseries(tmp_path / "full")
    for key in ("backreaction_power", "backreaction_torque", "backreaction_omega",
                "backreaction_omega_inertia", "backreaction_quadrupole_fifth"):
        assert key in ts, key
    assert ts["backreaction_quadrupole_fifth"].shape[1:] == (3, 3)
    assert np.all(np.isfinite(ts["backreaction_power"]))
    first = Run(loads_scene(scene, ["run.t_end=1.0", "run.checkpoint_every=1.0"]),
                tmp_path / "resumed", quiet=True)
    assert first.execute() == 0
    resumed = Run(loads_scene(scene, ["run.t_end=2.0", "run.checkpoint_every=1.0"]),
                  tmp_path / "resumed", resume=True, quiet=True)
    assert resumed.execute() == 0
    ts2 = read_timeseries(tmp_path / "resumed")
    assert np.array_equal(ts2["backreaction_power"], ts["backreaction_power"])


@pytest.mark.parametrize("estimator", ["inertia", "quadrupole_phase", "centers_of_mass"])
def test_displaced_binary_same_losses_omega_and_force(estimator):
    """Issue 14, item 6: moving an (extended, irrotational) binary off the origin, and
    giving it a uniform velocity on top, changes neither the power, the torque about its
    centre of mass, omega (every estimator) nor the force on each particle; the net force
    stays zero.  Before, Eq. (53) about the origin gave a lower omega and the potential
    about the origin an oscillating net force."""
    ball = lattice_ball(1.0, 0.25)
    x, v, m, omega, mu = irrotational_binary(ball, 3.0)
    flat = MetricAtPoints.flat(len(m))
    ref = slow_motion(omega_estimator=estimator).acceleration(0.0, FakeHydro(x, v, m),
                                                              FlatMetric(), flat)
    shift = np.array([4.0, -7.0, 0.0])
    moved = slow_motion(omega_estimator=estimator).acceleration(
        0.0, FakeHydro(x + shift, v, m), FlatMetric(), flat)
    rec, rec0 = moved.record, ref.record
    np.testing.assert_allclose(rec["backreaction_center"], shift, rtol=0, atol=1e-13)
    for name in ("backreaction_omega", "backreaction_omega_inertia",
                 "backreaction_omega_quadrupole_phase", "backreaction_omega_centers_of_mass"):
        assert rec[name] == pytest.approx(rec0[name], rel=1e-12), name
    assert rec["backreaction_power"] == pytest.approx(rec0["backreaction_power"], rel=1e-11)
    scale = np.abs(ref.acceleration).max()
    np.testing.assert_allclose(moved.acceleration, ref.acceleration, rtol=0, atol=1e-11 * scale)
    # torque about the centre of mass; the total force is zero, so about any point
    t_com = np.einsum("a,ai->i", m, np.cross(x + shift - rec["backreaction_center"],
                                             moved.acceleration))
    np.testing.assert_allclose(t_com, rec0["backreaction_torque"], rtol=0,
                               atol=1e-11 * abs(rec0["backreaction_torque"][2]))
    for res in (ref, moved):
        net = m @ res.acceleration
        assert np.abs(net).max() <= 1e-13 * scale * m.sum()
    # the quadrupole diagnostics of the run see the same
    a = qm.step_quadrupole(m, x, v, omega_estimator=estimator, all_estimators=True)
    b = qm.step_quadrupole(m, x + shift, v + np.array([0.01, 0.02, 0.0]),
                           omega_estimator=estimator, all_estimators=True)
    for key in ("omega", "gw_luminosity"):
        assert b[key] == pytest.approx(a[key], rel=1e-11), key
    np.testing.assert_allclose(b["gw_torque"], a["gw_torque"], rtol=0,
                               atol=1e-11 * abs(a["gw_torque"][2]))
    np.testing.assert_allclose(b["quadrupole"], a["quadrupole"], rtol=0,
                               atol=1e-12 * np.abs(a["quadrupole"]).max())


def test_run_records_the_back_reactions_omega_and_the_alternatives(standin, tmp_path):
    """Issue 14, item 5: with omega_estimator = "quadrupole_phase" the recorded omega (and
    so gw_luminosity, gw_torque and the rho_2 part of quadrupole_dot) is that estimator's,
    the alternatives are recorded as omega_<name>."""
    from conftest import STANDIN_SCENE

    from cfframe.evolve import Run
    from cfframe.io import read_timeseries
    from cfframe.scene import loads_scene

    scene = STANDIN_SCENE + '\n[backreaction]\nname = "slow_motion"\n' \
                            'omega_estimator = "quadrupole_phase"\n'
    assert Run(loads_scene(scene, ["run.t_end=1.0"]), tmp_path / "run", quiet=True).execute() == 0
    ts = read_timeseries(tmp_path / "run")
    for name in qm.OMEGA_ESTIMATORS:
        assert f"omega_{name}" in ts, name
    np.testing.assert_array_equal(ts["omega"], ts["omega_quadrupole_phase"])
    assert qm.omega_estimator_of(None) == "inertia"
