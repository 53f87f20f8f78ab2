"""The energy the radiation reaction removes, in a relativistic metric (issue 14, item 4).

Two OV1 stars (Gamma = 2, M = 1, r_s = 6.874) of SPH particles, centres at +-1.5 r_s on
the x axis (3 r_s apart), u~ = the Kepler velocity +-omega_K d/2 along y, equatorial
symmetry; the CF fields from the spectral solver on two domain sets.

* ``dM_ADM/du~_a = m_a v_a`` (v of Eq. 40): the central difference of M_ADM after
  perturbing u~ by +-eps du~ and re-solving, against ``sum m v.du~`` -- for du~ along the
  back-reaction acceleration and along a smooth random field.  With it,
  ``dM_ADM/dt = sum m v.a`` for any force added to du~/dt.
* with the force weight rho~ (the weight of Q_1, Eq. 48) the power ``sum m v.a`` is
  exactly the quadrupole formula's particle part ``-(1/5) Q^[5] : dQ_1/dt``; what the force
  lacks of the full formula is the rho_2 part ``-(1/5) Q^[5] : dQ_2/dt`` (1 % here); the
  paper's weight N h gamma_n removes 11 % less.
"""

from __future__ import annotations

import numpy as np
import pytest

tov = pytest.importorskip("cfframe.initial_data.tov")
lattice = pytest.importorskip("cfframe.initial_data.lattice")
sph_scheme = pytest.importorskip("cfframe_sph.scheme")

from cfframe_backreaction.slow_motion import SlowMotion  # noqa: E402
from cfframe_eos.polytrope import Polytrope, PolytropeOptions  # noqa: E402
from cfframe_spectral.solver import SpectralSolver  # noqa: E402

from cfframe import quadrupole as qm  # noqa: E402
from cfframe.interfaces import (  # noqa: E402
    Body,
    Layout,
    MetricAtPoints,
    ParticleQuantities,
    ParticleState,
)

PARTICLES_PER_STAR = 600     # target of the lattice: 463 stored (z >= 0) particles per star
SOLVER = SpectralSolver.Options(n_r=17, n_theta=13, n_phi=12, tolerance=1e-12)
SYMMETRY = "equatorial"


class Binary:
    """The two stars, their solved metric and the hydro prepared in it."""

    def __init__(self):
        star = tov.solve(Polytrope(PolytropeOptions(gamma=2.0, k=100.0)), adm_mass=1.0,
                         radius=6.874)
        self.star, self.eos = star, star.eos
        sph = sph_scheme.SPH(sph_scheme.SPH.Options())
        lat = lattice.build_lattice(
            lambda p: star.profile(np.linalg.norm(p, axis=1))["rho_star"], hydro=sph,
            radius=star.radius, n_particles=PARTICLES_PER_STAR, symmetry=SYMMETRY,
            entropy=self.eos.reference_entropy, max_iterations=200, raise_on_failure=False)
        one = lat.state
        n1 = len(one.ids)
        d = 3.0 * star.radius
        self.omega_kepler = np.sqrt(2.0 * star.adm_mass / d**3)
        v = self.omega_kepler * d / 2
        self.center = np.array([d / 2, 0.0, 0.0])
        self.n1 = n1
        self.state = ParticleState(
            np.arange(2 * n1), np.concatenate([one.positions + self.center,
                                               one.positions - self.center]),
            np.concatenate([np.tile([0.0, v, 0.0], (n1, 1)), np.tile([0.0, -v, 0.0], (n1, 1))]),
            np.concatenate([one.masses] * 2), np.concatenate([one.smoothing_length] * 2),
            np.concatenate([one.entropy] * 2))
        self.solver = SpectralSolver(SOLVER)
        self.hydro, self.metric = self.solve(self.state.u_tilde)
        self.metric_at = self.metric.at(self.hydro.positions)
        self.hydro.prepare(self.metric_at)          # thermodynamics in the solved metric
        st = self.hydro.state()
        self.ids, self.masses, self.positions = st.ids, st.masses, st.positions
        self.velocity = self.hydro.velocity(self.metric_at)      # Eq. (40)

    def _guess(self, x):
        """Product of the isolated stars' N and A: the hydro's first thermodynamics only
        (the sampled sources rho_*, s, u~ do not depend on it)."""
        a = self.star.profile(np.linalg.norm(x - self.center, axis=1))
        b = self.star.profile(np.linalg.norm(x + self.center, axis=1))
        z3 = np.zeros((len(x), 3))
        return MetricAtPoints(a["lapse"] * b["lapse"],
                              a["conformal_factor"] * b["conformal_factor"], z3, z3, z3,
                              np.zeros((len(x), 3, 3)))

    def _layout(self, hydro):
        st = hydro.state()
        bodies = []
        for sign in (1.0, -1.0):
            w = ((st.ids < self.n1) == (sign > 0)).astype(float)
            on = w > 0
            r = np.linalg.norm(st.positions[on] - sign * self.center, axis=1)
            bodies.append(Body(center=sign * self.center, surface_radius=self.star.radius,
                               support_radius=float((r + 2 * st.smoothing_length[on]).max()),
                               weights=w))
        return Layout(bodies=tuple(bodies), symmetry=SYMMETRY)

    def solve(self, u_tilde_by_id, previous=None):
        """Hydro with these u~ (rows by particle id) and the CF fields it sources."""
        st = self.state
        hydro = sph_scheme.SPH(sph_scheme.SPH.Options())
        hydro.initialize(ParticleState(st.ids, st.positions, u_tilde_by_id, st.masses,
                                       st.smoothing_length, st.entropy), self.eos, SYMMETRY)
        hydro.prepare(self._guess(hydro.positions))
        metric = self.solver.solve(hydro.sample, self.eos, self._layout(hydro),
                                   previous=previous)
        return hydro, metric

    def by_id(self, storage):
        out = np.empty_like(storage)
        out[self.ids] = storage
        return out

    def rho_tilde(self):
        pq = ParticleQuantities.of(self.hydro.particle_quantities())
        return SlowMotion._rho_tilde(pq.lorentz_factor, pq, pq.enthalpy, self.metric_at)


@pytest.fixture(scope="module")
def binary():
    return Binary()


def test_adm_mass_derivative_is_sum_m_v_du(binary):
    """(M(+eps) - M(-eps)) / 2 eps = sum m v.du~ after re-solving the fields.

    Measured relative differences (du~ along the back-reaction force / a smooth random
    field), surface M_ADM: -4.3e-4 / -4.4e-4 here (463 particles per star, 17x13x12); the
    volume M_ADM -3.7e-4 / -3.8e-4.  With 1788 particles per star 1.4e-4; at 25x17x16
    8e-4, and 9e-5 against the kernel average of v (int W_a v d^3x, the exact derivative of
    the sampled sources), which differs from v at the particle by 9e-4 at this h: the
    residual is the discretisation (kernel average, quadrature of the kernels on the
    nodes), not the physics.  Linear in eps (1e-3 and 1e-4 agree to 1e-7).  The shift term
    of Eq. (40) is half of v here: dropping it or flipping its sign misses by ~50 % or
    ~100 %."""
    b = binary
    res = SlowMotion(SlowMotion.Options(omega_estimator="centers_of_mass")).acceleration(
        0.0, b.hydro, b.metric, b.metric_at)
    rng = np.random.default_rng(20240614)
    gen = rng.normal(size=(3, 3)) * np.array([1.0, 1.0, 0.0])[:, None]
    smooth = 0.01 * b.positions @ gen.T + 0.1 * rng.normal(size=3) * np.array([1, 1, 0])
    eps = 1e-3
    for name, du in (("back-reaction", res.acceleration), ("smooth random", smooth)):
        du = du / np.abs(du).max()
        masses = []
        for sign in (1.0, -1.0):
            _, m = b.solve(b.state.u_tilde + sign * eps * b.by_id(du), previous=b.metric)
            masses.append([m.globals["adm_mass_surface"], m.globals["adm_mass_volume"]])
        fd = (np.array(masses[0]) - np.array(masses[1])) / (2 * eps)
        predicted = float(np.sum(b.masses * np.einsum("ai,ai->a", b.velocity, du)))
        shift_part = float(np.sum(b.masses * np.einsum("ai,ai->a", b.metric_at.shift, du)))
        print(f"{name}: dM/deps surface {fd[0]:.8g} volume {fd[1]:.8g}, sum m v.du "
              f"{predicted:.8g} (shift part {shift_part:.4g}): rel. {fd / predicted - 1}")
        np.testing.assert_allclose(fd, predicted, rtol=1e-3)
        assert abs(shift_part) > 0.3 * abs(predicted)     # the test sees the shift term


def test_power_is_the_particle_quadrupole_loss_in_a_relativistic_metric(binary):
    """With the weight rho~, sum m v.a = -(1/5) Q^[5] : dQ_1/dt (and the torque
    -(2/5) eps Q_1 Q^[5]) to round-off; the ratio to the full quadrupole formula
    (gw_luminosity, gw_torque of step_quadrupole) is 1 minus the rho_2 part.

    Measured with the exact omega (centers_of_mass 0.011786, quadrupole_phase 0.011830;
    Eq. 53 gives 0.010829): power ratio 0.98998 (rho_2 part 1.002 %), torque ratio 0.98628
    with centers_of_mass (Eq. 49's dQ_1/dt is not exactly omega [W, Q_1] for these
    translating stars), 0.98994 = the power ratio with quadrupole_phase.  The paper's
    weight N h gamma_n (0.886-0.910 of rho~) gives 0.888 / 0.885."""
    b = binary
    rho_tilde = b.rho_tilde()
    pq = b.hydro.particle_quantities()
    nhg = b.metric_at.lapse * pq["enthalpy"] * pq["lorentz_factor"]
    ratio_w = nhg / rho_tilde
    print(f"N h gamma / rho~: {ratio_w.min():.4f} .. {ratio_w.max():.4f}")
    assert ratio_w.max() < 0.95                       # the paper's weight is not rho~ here
    rho2 = b.metric.globals["rho2_moment"]
    for estimator in ("centers_of_mass", "quadrupole_phase"):
        res = SlowMotion(SlowMotion.Options(omega_estimator=estimator)).acceleration(
            0.0, b.hydro, b.metric, b.metric_at)
        rec, a = res.record, res.acceleration
        diag = qm.step_quadrupole(b.masses, b.positions, b.velocity, rho_tilde, rho2,
                                  omega_estimator=estimator, symmetry=SYMMETRY)
        omega, q5 = diag["omega"], rec["backreaction_quadrupole_fifth"]
        np.testing.assert_array_equal(rec["backreaction_quadrupole_dot"],
                                      diag["quadrupole_dot"])
        np.testing.assert_allclose(a, -0.4 * rho_tilde[:, None]
                                   * ((b.positions - diag["quadrupole_center"]) @ q5),
                                   rtol=1e-13, atol=1e-13 * np.abs(a).max())
        power = float(np.sum(b.masses * np.einsum("ai,ai->a", b.velocity, a)))
        torque = np.einsum("a,ai->i", b.masses, np.cross(b.positions, a))
        assert power == pytest.approx(rec["backreaction_power"], rel=1e-13)
        # independent particle part: Eq. (48)-(49) summed here about X
        x = b.positions - diag["quadrupole_center"]
        w = b.masses * rho_tilde
        xv = np.einsum("a,ak,al->kl", w, x, b.velocity)
        q1_dot = qm.stf(xv + xv.T)
        q1 = qm.stf(np.einsum("a,ak,al->kl", w, x, x))
        q1_dot[:2, 2] = q1_dot[2, :2] = q1[:2, 2] = q1[2, :2] = 0.0     # mirror images
        assert power == pytest.approx(-0.2 * np.sum(q5 * q1_dot), rel=1e-12)
        lev = np.zeros((3, 3, 3))
        lev[0, 1, 2] = lev[1, 2, 0] = lev[2, 0, 1] = 1.0
        lev[0, 2, 1] = lev[2, 1, 0] = lev[1, 0, 2] = -1.0
        assert torque[2] == pytest.approx(
            -0.4 * np.einsum("ijk,jl,kl->i", lev, q1, q5)[2], rel=1e-12)
        # net force zero: the weights of the force are those of X
        assert np.abs(np.einsum("a,ai->i", b.masses, a)).max() < 1e-12 * np.abs(
            b.masses[:, None] * a).sum()
        # ratio to the full formula: 1 - the rho_2 part (m = 2: L = -(1/5) Q5 : dQ)
        q2_dot = qm.rho2_quadrupole_dot(qm.stf(rho2), omega)
        full = -0.2 * np.sum(q5 * diag["quadrupole_dot"])
        rho2_part = -0.2 * np.sum(q5 * q2_dot) / full
        assert -diag["gw_luminosity"] == pytest.approx(full, rel=1e-12)
        ratio_p = power / -diag["gw_luminosity"]
        ratio_t = torque[2] / diag["gw_torque"][2]
        old = a * (nhg / rho_tilde)[:, None]
        old_p = float(np.sum(b.masses * np.einsum("ai,ai->a", b.velocity, old)))
        print(f"{estimator}: omega {omega:.6g} (Kepler {b.omega_kepler:.6g}); power ratio "
              f"{ratio_p:.5f}, torque ratio {ratio_t:.5f}, rho_2 part {rho2_part:.5f}; "
              f"weight N h gamma: power ratio {old_p / -diag['gw_luminosity']:.5f}")
        assert ratio_p == pytest.approx(1.0 - rho2_part, rel=1e-12)
        assert 0.0 < rho2_part < 0.05          # a 1PN correction, not a leading term
        if estimator == "quadrupole_phase":     # pattern and rate consistent: torque too
            assert ratio_t == pytest.approx(ratio_p, rel=1e-9)
