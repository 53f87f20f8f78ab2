"""Quadrupole moment, its derivatives and the omega estimators (Eqs. 47-53, 96-97)."""

import numpy as np
import pytest
import sympy as sp

from cfframe import quadrupole as qm

# fixed seeds: the configurations are arbitrary but must be the same on every run
RNG_SEED = 20040115


def rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def random_cloud(n=40, seed=RNG_SEED):
    rng = np.random.default_rng(seed)
    return rng.random(n) + 0.5, rng.normal(size=(n, 3)), rng.random(n) * 0.3 + 0.9


def test_stf_is_symmetric_trace_free_and_idempotent():
    t = np.random.default_rng(RNG_SEED).normal(size=(4, 3, 3))
    s = qm.stf(t)
    assert np.allclose(s, np.swapaxes(s, -1, -2))
    assert np.allclose(np.trace(s, axis1=1, axis2=2), 0.0, atol=1e-15)
    assert np.allclose(qm.stf(s), s)
    # removing the STF part leaves an antisymmetric part plus a multiple of the identity
    rest = t - s
    sym_rest = 0.5 * (rest + np.swapaxes(rest, -1, -2))
    assert np.allclose(sym_rest, np.trace(t, axis1=1, axis2=2)[:, None, None] / 3 * np.eye(3))


def test_particle_quadrupole_is_eq48_sum():
    m, x, rt = random_cloud()
    q = qm.particle_quadrupole(m, x, rt)
    direct = np.zeros((3, 3))
    for a in range(len(m)):
        direct += m[a] * rt[a] * (np.outer(x[a], x[a]) - np.dot(x[a], x[a]) / 3 * np.eye(3))
    assert np.allclose(q, direct, rtol=1e-13, atol=1e-13)


def test_quadrupole_dot_eq49_is_time_derivative_along_straight_motion():
    # x(t) = x0 + v t with fixed rho~: Eq. (49) is the exact derivative of Eq. (48)
    m, x0, rt = random_cloud()
    v = np.random.default_rng(RNG_SEED + 1).normal(size=x0.shape)
    h = 1e-4
    num = (qm.particle_quadrupole(m, x0 + h * v, rt) - qm.particle_quadrupole(m, x0 - h * v, rt)) \
        / (2 * h)
    assert np.allclose(qm.particle_quadrupole_dot(m, x0, v, rt), num, rtol=1e-8, atol=1e-9)


def test_rotation_derivative_matches_exactly_rotating_tensor_and_fixes_eq50_sign():
    q0 = qm.stf(np.random.default_rng(RNG_SEED).normal(size=(3, 3)))
    omega = 0.37
    th = sp.symbols("t", real=True)
    c, s = sp.cos(omega * th), sp.sin(omega * th)
    rot = sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    qt = rot * sp.Matrix(q0) * rot.T
    t0 = 0.8
    for order in range(0, 6):
        exact = np.array(sp.diff(qt, th, order).subs(th, t0).evalf(), dtype=float)
        qnow = rotation(omega * t0) @ q0 @ rotation(omega * t0).T
        assert np.allclose(qm.rotation_derivative(qnow, omega, order), exact, atol=1e-12), order
    # Eqs. (50)-(51): (dQ)_xx = -(dQ)_yy = -2 omega Q_xy (printed sign is +), (dQ)_xy = omega
    # (Q_xx - Q_yy)
    d = qm.rho2_quadrupole_dot(q0, omega)
    assert d[0, 0] == pytest.approx(-2 * omega * q0[0, 1], rel=1e-13)
    assert d[1, 1] == pytest.approx(2 * omega * q0[0, 1], rel=1e-13)
    assert d[0, 1] == pytest.approx(omega * (q0[0, 0] - q0[1, 1]), rel=1e-13)


def test_fifth_derivative_rules():
    omega = 0.21
    # an m = 2 pattern: both rules give 16 omega^4 dQ/dt, equal to the exact 5th derivative
    qm2 = np.array([[1.0, 0.3, 0.0], [0.3, -1.0, 0.0], [0.0, 0.0, 0.0]])
    qdot = qm.rotation_derivative(qm2, omega, 1)
    exact = qm.rotation_derivative(qm2, omega, 5)
    assert np.allclose(qm.fifth_derivative(qdot, omega, "paper"), exact, atol=1e-15)
    assert np.allclose(qm.fifth_derivative(qdot, omega, "rigid_rotation"), exact, atol=1e-15)
    # an m = 1 pattern turns at omega: only "rigid_rotation" is exact
    qm1 = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.2], [0.5, 0.2, 0.0]])
    qdot1 = qm.rotation_derivative(qm1, omega, 1)
    exact1 = qm.rotation_derivative(qm1, omega, 5)
    assert np.allclose(qm.fifth_derivative(qdot1, omega, "rigid_rotation"), exact1, atol=1e-15)
    assert np.allclose(qm.fifth_derivative(qdot1, omega, "paper"), 16 * exact1, atol=1e-15)
    with pytest.raises(ValueError, match="rule 'bogus' unknown"):
        qm.fifth_derivative(qdot, omega, "bogus")


def test_all_estimators_exact_for_rigid_rotation():
    # Eq. (53) holds exactly for a synchronised (rigidly rotating) configuration, and so
    # do the two alternatives
    m, x, rt = random_cloud()
    omega = 0.123
    v = omega * x @ qm.ROTATION_GENERATOR_Z.T
    out = qm.step_quadrupole(m, x, v, rt, all_estimators=True)
    for name in qm.OMEGA_ESTIMATORS:
        assert out[f"omega_{name}"] == pytest.approx(omega, rel=1e-12), name


def test_phase_estimator_self_consistent_with_rotating_rho2_part():
    # Q = Q1 + Q2 rotating together at omega; dQ1/dt known exactly, dQ2/dt not supplied:
    # the closed form of omega_quadrupole_phase recovers omega exactly
    omega = 0.05
    q1 = qm.stf(np.array([[2.0, 0.4, 0.1], [0.4, -0.5, 0.0], [0.1, 0.0, 0.3]]))
    q2 = qm.stf(np.array([[0.3, -0.2, 0.0], [-0.2, 0.1, 0.0], [0.0, 0.0, 0.0]]))
    q1_dot = qm.rotation_derivative(q1, omega, 1)
    assert qm.omega_quadrupole_phase(q1, q1_dot, q2) == pytest.approx(omega, rel=1e-13)
    # ignoring Q2 would be wrong
    assert abs(qm.omega_quadrupole_phase(q1 + q2, q1_dot) / omega - 1) > 1e-3
    # no m = 2 pattern: no phase
    assert qm.omega_quadrupole_phase(np.diag([1.0, 1.0, -2.0]), np.zeros((3, 3))) is None


def test_inertia_estimator_low_for_irrotational_extended_bodies():
    # two spherical shells of 6 points each (cubic symmetry: isotropic own moments) moving
    # without spin on a circular orbit: Eq. (53) = omega mu r^2 / (mu r^2 + I_spin)
    shell = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    radius, sep, omega = 0.8, 3.0, 0.2
    centres = np.array([[sep / 2, 0, 0], [-sep / 2, 0, 0]]) @ rotation(0.4).T
    x = np.concatenate([c + radius * shell for c in centres])
    v = np.concatenate([np.repeat((omega * qm.ROTATION_GENERATOR_Z @ c)[None], 6, 0)
                        for c in centres])
    m = np.full(12, 0.25)
    mu = 1.5 * 1.5 / 3.0
    i_spin = 2 * 0.25 * 4 * radius ** 2          # 4 of 6 points per shell at radius^2 from z
    expected = omega * mu * sep ** 2 / (mu * sep ** 2 + i_spin)
    assert qm.omega_inertia(m, x, v) == pytest.approx(expected, rel=1e-13)
    q1 = qm.particle_quadrupole(m, x)
    assert qm.omega_quadrupole_phase(q1, qm.particle_quadrupole_dot(m, x, v)) == \
        pytest.approx(omega, rel=1e-12)
    assert qm.omega_centers_of_mass(m, x, v, q1) == pytest.approx(omega, rel=1e-12)


def test_quadrupole_formulas_for_circular_binary_sympy():
    # point masses on a circular orbit: Eq. (96) L = (32/5) mu^2 r^4 omega^6, Eq. (97)
    # dJ_z/dt = -(32/5) mu^2 r^4 omega^5, from symbolic derivatives of Q(t)
    th, mu, r, w = sp.symbols("t mu r omega", positive=True)
    n = sp.Matrix([sp.cos(w * th), sp.sin(w * th), 0])
    q = mu * r ** 2 * (n * n.T - sp.eye(3) / 3)
    vals = {mu: 0.7, r: 5.0, w: 0.09, th: 1.3}
    q2 = np.array(sp.diff(q, th, 2).subs(vals).evalf(), dtype=float)
    q3 = np.array(sp.diff(q, th, 3).subs(vals).evalf(), dtype=float)
    lum = 32 / 5 * 0.7 ** 2 * 5.0 ** 4 * 0.09 ** 6
    assert qm.quadrupole_luminosity(q3) == pytest.approx(lum, rel=1e-13)
    torque = qm.quadrupole_torque(q2, q3)
    assert torque[2] == pytest.approx(-lum / 0.09, rel=1e-13)
    assert np.allclose(torque[:2], 0.0, atol=1e-15)
    # the per-step rigid-rotation estimates of step_quadrupole give the same numbers
    m = np.array([0.7 * 2, 0.7 * 2])               # m1 = m2 = 1.4: mu = 0.7
    xa = np.array([[2.5, 0.0, 0.0], [-2.5, 0.0, 0.0]]) @ rotation(0.09 * 1.3).T
    va = 0.09 * xa @ qm.ROTATION_GENERATOR_Z.T
    out = qm.step_quadrupole(m, xa, va)
    assert out["omega"] == pytest.approx(0.09, rel=1e-13)
    assert out["gw_luminosity"] == pytest.approx(lum, rel=1e-12)
    assert out["gw_torque"][2] == pytest.approx(-lum / 0.09, rel=1e-12)
    q_exact = np.array(q.subs(vals).evalf(), dtype=float)
    assert np.allclose(out["quadrupole"], q_exact, rtol=1e-12, atol=1e-12)
    q1_exact = np.array(sp.diff(q, th).subs(vals).evalf(), dtype=float)
    assert np.allclose(out["quadrupole_dot"], q1_exact, rtol=1e-12, atol=1e-12)


def test_step_quadrupole_adds_rho2_part_and_its_rotation():
    m, x, rt = random_cloud()
    # about the centre of the weights m rho~ (step_quadrupole takes Q_1 about it)
    x = x - (m * rt) @ x / (m * rt).sum()
    omega = 0.07
    v = omega * x @ qm.ROTATION_GENERATOR_Z.T
    rho2 = np.array([[0.5, 0.1, 0.0], [0.1, 0.2, 0.0], [0.0, 0.0, 0.9]])
    out = qm.step_quadrupole(m, x, v, rt, rho2)
    q1 = qm.particle_quadrupole(m, x, rt)
    assert np.allclose(out["quadrupole"], q1 + qm.stf(rho2))
    # everything rotates rigidly: dQ/dt is the exact derivative of the total
    assert np.allclose(out["quadrupole_dot"],
                       qm.rotation_derivative(q1 + qm.stf(rho2), omega, 1), atol=1e-13)


def test_equatorial_symmetry_equals_mirrored_sum():
    m, x, rt = random_cloud()
    x[:, 2] = np.abs(x[:, 2])
    v = np.random.default_rng(RNG_SEED + 2).normal(size=x.shape)
    flip = np.array([1.0, 1.0, -1.0])
    xm, vm = np.concatenate([x, x * flip]), np.concatenate([v, v * flip])
    mm, rtm = np.concatenate([m, m]) * 0.5, np.concatenate([rt, rt])
    full = qm.step_quadrupole(mm, xm, vm, rtm, all_estimators=True)
    half = qm.step_quadrupole(m, x, v, rt, symmetry="equatorial", all_estimators=True)
    for key in ("quadrupole", "quadrupole_dot", "gw_luminosity", "gw_torque", "omega",
                "omega_quadrupole_phase", "omega_centers_of_mass"):
        assert np.allclose(half[key], full[key], rtol=1e-12, atol=1e-14), key


def test_errors_are_loud():
    m, x, rt = random_cloud()
    with pytest.raises(ValueError, match="omega_estimator 'nope' unknown"):
        qm.step_quadrupole(m, x, x, rt, omega_estimator="nope")
    with pytest.raises(ValueError, match="masses has 3 entries"):
        qm.particle_quadrupole(m[:3], x)
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(FloatingPointError, match="non-finite quadrupole"):
        qm.step_quadrupole(m, bad, x, rt)


def test_quadrupole_diagnostics_uses_step_kinematics_rho_tilde_and_symmetry():
    from types import SimpleNamespace

    from cfframe_eos.polytrope import Polytrope

    from cfframe.interfaces import MetricAtPoints, ParticleState
    from cfframe.physics import cf

    m, x, _ = random_cloud()
    x[:, 2] = np.abs(x[:, 2])
    n = len(m)
    v = np.random.default_rng(RNG_SEED + 3).normal(size=x.shape) * 0.1
    rho = np.full(n, 0.02)
    gamma = 1.0 + 0.01 * np.arange(n) / n
    eos = Polytrope()
    metric_at = MetricAtPoints(np.full(n, 0.9), np.full(n, 1.2), np.zeros((n, 3)),
                               np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3)))
    state = ParticleState(np.arange(n), x, v, m, np.full(n, 0.1), np.full(n, 1.0))
    rho2 = np.diag([0.1, 0.2, -0.3])
    step = SimpleNamespace(state=state, velocities=v, lorentz_factor=gamma,
                           quantities={"rho": rho}, metric_at=metric_at,
                           metric=SimpleNamespace(globals={"rho2_moment": rho2}))
    run = SimpleNamespace(eos=eos, symmetry="equatorial",
                          backreaction=SimpleNamespace(options=SimpleNamespace(
                              omega_estimator="quadrupole_phase")))
    out = qm.quadrupole_diagnostics(run, step)
    # rho~ = (gamma^2 h - P/rho) / (gamma A^(1/2)) with the polytrope's h, P at rho
    st = eos.evaluate(rho, np.ones(n))
    rt = (gamma ** 2 * st.enthalpy - st.pressure / rho) / (gamma * np.sqrt(1.2))
    assert np.allclose(rt, cf.rho1_over_rho_star(gamma, rho, st, np.full(n, 1.2)))
    ref = qm.step_quadrupole(m, x, v, rt, rho2, omega_estimator="quadrupole_phase",
                             symmetry="equatorial")
    for key, val in ref.items():
        assert np.allclose(out[key], val, rtol=1e-13, atol=1e-15), key
    assert out["quadrupole"][0, 2] == 0.0
