"""Quasi-equilibrium binaries (cfframe/initial_data/quasi_equilibrium): the solver's own
consistency, physics limits, save/load, particles, bad requests.

Default run: one irrotational equal-mass binary of the paper's stars (Gamma = 2, k = 1,
M_B = 0.14614: M/R = 0.14 in isolation) at d = 4 (d/M = 14.7) on 9 x 7 x 6 points per
domain, shared by the module.  The paper-resolution checks (TG's orbital periods, the
1PN limits, the TOV limit) are marked ``paper`` and use the sequences whose numbers
docs/quasi-equilibrium.md quotes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cfframe import registry
from cfframe.initial_data.quasi_equilibrium.io import load_binary, save_binary
from cfframe.initial_data.quasi_equilibrium.particles import (
    binary_particles,
    particle_field_differences,
)
from cfframe.initial_data.quasi_equilibrium.solver import (
    QEError,
    solve_binary,
    tov_for_baryon_mass,
)
from cfframe.physics import cf, helical

MB = 0.14614
#: the star quadrature with the coarse azimuth (16 phi points) for these tests at d = 4,
#: which check something else than the quadrature (the default 16 x 10 x 36 runs in
#: tests/test_qc_holds_equilibrium.py, through the builder): at d = 4 it gives
#: Omega to 1.1e-5 of the dense 16 x 14 x 36 (measured: 0.05968700 against 0.05968764) and
#: the same virial error (5.8e-5), in half the time; near contact it is too coarse
#: (docs/quasi-equilibrium.md)
WIDE_GRID = (16, 10, 16)


def _eos():
    return registry.create("eos", "polytrope", gamma=2.0, k=1.0)


def _solver(res=(9, 7, 6)):
    n_r, n_t, n_p = res
    return registry.create("field_solver", "spectral", {
        "n_r": n_r, "n_theta": n_t, "n_phi": n_p, "symmetry": "equatorial"})


@pytest.fixture(scope="module")
def binary():
    return solve_binary(_eos(), (MB, MB), 4.0, field_solver=_solver(), tolerance=1e-7,
                        grid=WIDE_GRID)


def test_converged_with_the_requested_baryon_masses(binary):
    assert binary.history[-1] < 1e-7
    for s in binary.stars:
        assert abs(s.baryon_mass / MB - 1) < 1e-5
    summ = binary.summary()
    assert summ["star1_baryon_mass"] == pytest.approx(MB, rel=1e-5)


def test_equal_stars_are_mirror_images_and_the_axis_is_between_them(binary):
    s1, s2 = binary.stars
    # the iteration stops at a relative enthalpy change of 1e-7: the two stars agree
    # to about that (nothing in the solver imposes the symmetry)
    assert abs(binary.axis_x) < 1e-6 * s1.grid.max_radius
    assert s1.log_enthalpy_c == pytest.approx(s2.log_enthalpy_c, rel=1e-6)
    np.testing.assert_allclose(s1.grid.radii, s2.grid.radii[:, _rotated_pi(s2.grid)],
                               rtol=1e-6)
    # Psi of star 2 at the point rotated by pi is the same function (rotation about z)
    rng = np.random.default_rng(0)
    p = s1.center + 0.5 * rng.normal(size=(50, 3)) * np.array([1, 1, 0.3])
    q = -p * np.array([1, 1, -1])  # rotation by pi about the z axis
    g1, _ = s1.basis.gradient(s1.coefficients, p)
    g2, _ = s2.basis.gradient(s2.coefficients, q)
    np.testing.assert_allclose(g2[:, :2], -g1[:, :2], atol=1e-6 * np.abs(g1).max())


def _rotated_pi(grid):
    return (np.arange(grid.n_phi) + grid.n_phi // 2) % grid.n_phi


def test_potential_is_odd_in_y_though_the_basis_is_not(binary):
    """The helical problem is symmetric under y -> -y with time reversal, so Psi is odd in
    y: the basis has the even-in-y terms, the solution does not use them."""
    for s in binary.stars:
        even = s.basis.terms[:, 1] % 2 == 0
        c = np.abs(s.coefficients)
        assert c[even].max() < 1e-6 * c.max()


def test_force_balance_holds_at_each_centre(binary):
    for i, s in enumerate(binary.stars):
        d = 1e-4 * s.grid.max_radius
        p = s.center + np.array([[-d, 0, 0], [d, 0, 0], [0, 0, 0]])
        h = binary._star_enthalpy(i, p)[0]
        slope = (h[1] - h[0]) / (2 * d)
        # d_x h vanishes at the centre, against the scale h_c / R of the profile
        # to the level the iteration converged to (relative enthalpy change 1e-7)
        assert abs(slope) < 1e-5 * (h[2] - 1) / s.grid.max_radius
        assert h[2] == pytest.approx(math.exp(s.log_enthalpy_c), rel=1e-12)


def test_flow_slides_along_the_surface_in_the_rotating_frame(binary):
    """No flux through the surface: the weak form's natural boundary condition.  At
    surface points, the fluid velocity in the rotating frame is tangent to h = 1."""
    qe = binary
    for i, s in enumerate(qe.stars):
        dirs = s.grid.directions.reshape(-1, 3)
        R = s.grid.radii.reshape(-1)
        inner = 0.995 * R  # just inside, where the fluid is
        p = s.center + inner[:, None] * dirs
        m = qe.metric_at(p)
        mt = qe.matter(p)
        lor = cf.lorentz_factor(mt["rho_star"], np.full(len(p), 1.0), mt["u_tilde"],
                                m.conformal_factor, qe.eos)
        v = cf.coordinate_velocity(m, mt["u_tilde"], lor.gamma_n, lor.state.enthalpy)
        v_rot = v - qe.omega * helical.rotation_field(p, qe.axis_x)
        eps = 1e-5
        grad = np.stack([(qe._star_enthalpy(i, p + eps * e)[0]
                          - qe._star_enthalpy(i, p - eps * e)[0]) / (2 * eps)
                         for e in np.eye(3)], axis=1)
        n = grad / np.linalg.norm(grad, axis=1)[:, None]
        normal = np.abs(np.einsum("qi,qi->q", v_rot, n))
        orbital = qe.omega * np.linalg.norm(s.center)
        # relative to the orbital speed: the star moves through the rotating frame at
        # -Omega z x r about its centre (counter-rotation), of order Omega R
        assert normal.max() < 2e-2 * orbital


def test_virial_and_binding_energy_against_1pn(binary):
    summ = binary.summary()
    assert summ["virial_error"] < 1e-3
    m = 2 * tov_for_baryon_mass(_eos(), MB).adm_mass
    d = summ["separation"]
    eta = 0.25
    e_1pn = -eta * m * m / (2 * d) * (1 - (7 - eta) * m / (4 * d))
    # d/M = 14.7: 2PN (+0.3 %) and tidal terms are small here, but on 9 x 7 x 6 points the
    # ADM mass is good to ~4e-4 only (relative), 5 % of E_b (measured: 6 %); the
    # paper-resolution checks at d/M >= 30 are in test_qe_paper.py
    assert summ["binding_energy"] == pytest.approx(e_1pn, rel=0.1)


def test_save_and_load_bit_for_bit(binary, tmp_path):
    path = tmp_path / "qe.h5"
    save_binary(binary, path)
    back = load_binary(path)
    rng = np.random.default_rng(3)
    pts = np.concatenate([s.center + 0.6 * rng.normal(size=(200, 3)) for s in binary.stars])
    a, b = binary.matter(pts), back.matter(pts)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    ma, mb = binary.metric_at(pts), back.metric_at(pts)
    np.testing.assert_array_equal(ma.lapse, mb.lapse)
    np.testing.assert_array_equal(ma.d_shift, mb.d_shift)
    sa, sb = binary.summary(), back.summary()
    assert sa.keys() == sb.keys()
    for k in sa:
        assert sa[k] == sb[k] or (sa[k] != sa[k] and sb[k] != sb[k]), k


def test_load_refuses_another_file(tmp_path):
    p = tmp_path / "x.h5"
    p.write_bytes(b"not hdf5")
    with pytest.raises(ValueError, match="not a readable HDF5 file"):
        load_binary(p)


def test_particles_match_the_density_and_their_field_solve_is_close(binary):
    hydro = registry.create("hydro", "sph")
    lat, labels = binary_particles(binary, hydro=hydro, particles_per_star=800)
    assert lat.info()["max_density_deviation"] < 0.0025
    assert set(np.unique(labels)) == {0, 1}
    # u~ = d Psi at every particle
    st = lat.state
    for i, s in enumerate(binary.stars):
        g, _ = s.basis.gradient(s.coefficients, st.positions[labels == i])
        np.testing.assert_allclose(st.u_tilde[labels == i], g, rtol=0, atol=1e-14)
    d = particle_field_differences(binary, st, labels, hydro=registry.create("hydro", "sph"),
                                   eos=binary.eos, field_solver=_solver())
    # measured (800 particles per star): lapse 0.3 %, shift 0.7 %; the SPH edge adds ~2 %
    # to the baryon mass (the lattice matches rho_* at the sites, the kernels reach out)
    assert d["lapse"]["max"] < 0.01
    assert d["conformal_factor"]["max"] < 0.01
    assert d["shift"]["max"] < 0.03
    assert d["baryon_mass"]["particles"] == pytest.approx(d["baryon_mass"]["qe"], rel=0.03)


def test_corotating_binary_rotates_rigidly(binary):
    qe = solve_binary(_eos(), (MB, MB), 4.0, flow="corotating", field_solver=_solver(),
                      grid=WIDE_GRID, tolerance=1e-5)
    s = qe.stars[0]
    p = s.grid.points()[::7]
    mt = qe.matter(p)
    inside = mt["star"] == 0
    m = qe.metric_at(p[inside])
    lor = cf.lorentz_factor(mt["rho_star"][inside], np.ones(inside.sum()),
                            mt["u_tilde"][inside], m.conformal_factor, qe.eos)
    v = cf.coordinate_velocity(m, mt["u_tilde"][inside], lor.gamma_n, lor.state.enthalpy)
    np.testing.assert_allclose(v, qe.omega * helical.rotation_field(p[inside], qe.axis_x),
                               rtol=0, atol=1e-10)
    # the spins carry angular momentum: J above the irrotational binary's
    assert qe.summary()["angular_momentum"] > binary.summary()["angular_momentum"]


def test_unequal_masses_converge_with_the_axis_near_the_centre_of_mass():
    qe = solve_binary(_eos(), (MB, 0.9 * MB), 4.0, field_solver=_solver(), tolerance=1e-5,
                      grid=WIDE_GRID)
    summ = qe.summary()
    assert summ["star2_baryon_mass"] == pytest.approx(0.9 * MB, rel=1e-4)
    # the stars are placed about the baryon-mass centre (x = 0); the lighter star is
    # less bound, so the centre of the gravitational masses lies on its side, and the
    # axis force balance finds is close to it (1PN terms move it by ~10 %)
    m1, m2 = (tov_for_baryon_mass(_eos(), m).adm_mass for m in (MB, 0.9 * MB))
    x1, x2 = (s.center[0] for s in qe.stars)
    x_cm = (m1 * x1 + m2 * x2) / (m1 + m2)
    assert x_cm > 0
    assert 0.7 < qe.axis_x / x_cm < 1.3


def test_a_baryon_mass_above_the_maximum_is_refused():
    with pytest.raises(QEError, match="above the maximum of the stable branch"):
        solve_binary(_eos(), (0.3, MB), 4.0, field_solver=_solver())


def test_touching_stars_are_refused():
    with pytest.raises(QEError, match="would touch"):
        solve_binary(_eos(), (MB, MB), 1.5, field_solver=_solver())


def test_beyond_mass_shedding_ends_with_a_clear_error():
    # d = 1.8 (gap 0.16, well inside the cusp of this sequence at d ~ 2.3)
    with pytest.raises(QEError, match="mass shedding|fills its region|did not converge"):
        solve_binary(_eos(), (MB, MB), 1.8, field_solver=_solver(), max_iterations=40)
