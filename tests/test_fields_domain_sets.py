"""The core CF iteration over a list of domain sets (the field-solver seam for binaries).

Each field is the sum of the sets' parts; a set solves its share of the sources (the
matter of its body, the vacuum partition of the non-compact terms) and reads the other
sets' parts at its nodes.  Checked against: the exact OV solution (one star, a second
empty set), the mirror symmetry of an equal-mass binary, a multigrid solve of the same
binary on one grid, the exact identity M_ADM(surface, Eq. 41) = M_ADM(volume, Eq. 21),
and, for a star moving off the origin, J (Eq. 43) = -y P_x with P = int rho_* u~.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from cfframe_multigrid.solver import MultigridSolver
from cfframe_spectral.solver import SpectralSolver

from cfframe import registry
from cfframe.errors import SceneError
from cfframe.fields import check_layout, solve_cf, vacuum_partition
from cfframe.interfaces import Body, DomainSet, Layout, MatterSample

sys.path.insert(0, str(Path(__file__).parent))
from _binary_stars import TOV, binary_layout, stars_sampler  # noqa: E402

EOS = registry.create("eos", "polytrope", gamma=2.0, k=100.0)
SEPARATION = 24.0  # 2.95 stellar radii: a gap of 7.7 between the surfaces
CENTERS = (np.array([SEPARATION / 2, 0.0, 0.0]), np.array([-SEPARATION / 2, 0.0, 0.0]))
#: stars in contact (surfaces overlap: 12 < 2 r_s = 16.3), the partition's hardest case
CONTACT = (np.array([6.0, 0.0, 0.0]), np.array([-6.0, 0.0, 0.0]))


@pytest.fixture(scope="module")
def binary():
    solver = SpectralSolver(SpectralSolver.Options(n_r=17, n_theta=13, n_phi=12))
    return solver.solve(stars_sampler(CENTERS), EOS, binary_layout(CENTERS))


def test_vacuum_partition_is_a_partition_of_unity_continuous_at_the_surfaces():
    c = np.array([[5.0, 0, 0], [-5.0, 0, 0]])
    R = np.array([2.0, 1.0])
    x = np.random.default_rng(0).normal(size=(2000, 3)) * 8
    w = vacuum_partition(x, c, R)
    assert w.shape == (2, 2000) and np.all(w >= 0)
    np.testing.assert_allclose(w.sum(0), 1.0, rtol=0, atol=1e-15)
    # 1 inside its own sphere, 0 inside the other's, and continuous across the surface
    on = c[0] + R[0] * np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]])
    np.testing.assert_allclose(vacuum_partition(on, c, R)[0], 1.0)
    np.testing.assert_allclose(vacuum_partition(on * 1.0 + [1e-3, 0, 0], c, R)[0], 1.0,
                               atol=1e-9)
    np.testing.assert_allclose(vacuum_partition(c, c, R), np.eye(2))


def test_an_empty_second_set_leaves_the_exact_star():
    """One OV star off the origin, and a second set centred in vacuum carrying no matter:
    the sum of the two parts is the exact isolated star (single-set error 2e-11)."""
    c0 = np.array([3.0, 1.0, 0.0])
    layout = binary_layout([c0, np.array([-12.0, 0.0, 0.0])], radii=[TOV.radius, 3.0])

    def sampler(points, weights=None):
        s = stars_sampler([c0])(points)
        w = 1.0 if weights is None else float(weights[0])
        return MatterSample(w * s.rho_star, s.entropy, s.u_tilde)

    solver = SpectralSolver(SpectralSolver.Options(n_r=17, n_theta=13, n_phi=12))
    m = solver.solve(sampler, EOS, layout)
    assert m.record.details["domain_sets"] == 2
    pts = c0 + np.random.default_rng(1).normal(size=(300, 3)) * 6
    pts[:, 2] = np.abs(pts[:, 2])
    at = m.at(pts)
    _, N, A = TOV.profile(np.linalg.norm(pts - c0, axis=1))
    # measured 9.3e-7 (N) and 7.8e-6 (A) at 17x13x12; 1.8e-7 / 1.7e-6 at 25x21x20
    assert np.abs(at.lapse - N).max() < 3e-6
    assert np.abs(at.conformal_factor - A).max() < 3e-5
    assert m.globals["adm_mass_surface"] == pytest.approx(TOV.mass, rel=1e-4)


PROBES = np.array([[12.0, 0, 0], [14, 1, 0.5], [0, 0, 0], [0, 5, 1], [30, 3, 2],
                   [-3, 2, 7]])


def test_equal_mass_binary_is_mirror_symmetric(binary):
    """Two equal stars at x = +-12: N, A at (x, y, z) and (-x, -y, z) agree to round-off
    although each set carries one star."""
    a, b = binary.at(PROBES), binary.at(PROBES * np.array([-1, -1, 1]))
    np.testing.assert_allclose(a.lapse, b.lapse, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.conformal_factor, b.conformal_factor, rtol=0, atol=1e-12)


def test_one_multigrid_grid_converges_to_the_two_set_binary(binary):
    """The same binary on one Cartesian grid (no split of the sources), order-4 stencil:
    its distance to the two-set spectral solution falls at fourth order (measured
    |dN| 4.7e-4 -> 1.35e-4, |dA| 7.0e-4 -> 2.0e-4 from 48^3 to 64^3, order 4.3), so the
    split is not where the error is.  (One spectral set around both stars: 3.8e-3 in N.)
    The spectral solution itself changes by 2e-6 in N from 17x13x12 to 25x21x20."""
    a = binary.at(PROBES)
    err = []
    for cells in (48, 64):
        mg = MultigridSolver(MultigridSolver.Options(cells=cells, order=4, box_factor=1.75))
        g = mg.solve(stars_sampler(CENTERS), EOS, binary_layout(CENTERS)).at(PROBES)
        err.append(max(np.abs(a.lapse - g.lapse).max(),
                       np.abs(a.conformal_factor - g.conformal_factor).max()))
    order = np.log(err[0] / err[1]) / np.log(64 / 48)
    assert order > 3.0, (err, order)
    assert err[1] < 3e-4


def test_globals_compose_over_the_sets(binary):
    """Surface mass (sum of the parts' 1/r terms) = volume mass (partition of unity), an
    exact identity: measured 3.2e-5 relative at 17x13x12, 5e-7 at 21x17x16."""
    g = binary.globals
    assert g["adm_mass_surface"] == pytest.approx(g["adm_mass_volume"], rel=1e-4)
    assert g["rest_mass_volume"] == pytest.approx(2 * TOV.baryon_mass, rel=1e-6)
    assert binary.record.details["domain_sets"] == 2


def test_stars_in_contact_keep_the_mass_identity():
    """Overlapping stars (the vacuum partition shares the overlap equally): surface vs
    volume M_ADM measured 1.9e-4 at 17x13x12, 7e-5 at 21x17x16, 2.3e-5 at 25x21x20 --
    algebraic, the (r - R)^4 contact of the partition limits the spectral order."""
    solver = SpectralSolver(SpectralSolver.Options(n_r=17, n_theta=13, n_phi=12))
    m = solver.solve(stars_sampler(CONTACT), EOS, binary_layout(CONTACT))
    g = m.globals
    assert g["adm_mass_surface"] == pytest.approx(g["adm_mass_volume"], rel=5e-4)
    a, b = m.at(PROBES), m.at(PROBES * np.array([-1, -1, 1]))
    np.testing.assert_allclose(a.lapse, b.lapse, rtol=0, atol=1e-12)


def test_warm_start_reuses_each_sets_part(binary):
    solver = SpectralSolver(SpectralSolver.Options(n_r=17, n_theta=13, n_phi=12))
    again = solver.solve(stars_sampler(CENTERS), EOS, binary_layout(CENTERS), previous=binary)
    assert again.record.details["start"] == "warm (same nodes)"
    assert again.record.iterations <= 2
    state = solver.metric_from_state(binary.to_state())
    q = np.random.default_rng(3).normal(size=(40, 3)) * 9
    np.testing.assert_array_equal(state.at(q).lapse, binary.at(q).lapse)


def test_moving_star_off_the_origin_angular_momentum_about_the_origin():
    """An OV star at (0, 5, 0) with u~_x = 0.05 in the star: J_z (Eq. 43, from the surface
    at infinity about the domain centre plus c x P) = -y P_x, and the ADM momentum
    P = -int S d^3x / 16 pi (S the shift source of Eq. 18, its non-compact part included)
    = int rho_* u~ d^3x, computed here independently (the momentum constraint)."""
    c = np.array([0.0, 5.0, 0.0])
    ux = 0.05
    sampler = stars_sampler([c], velocity=[ux, 0.0, 0.0])
    layout = Layout(bodies=(Body(center=c, surface_radius=TOV.radius,
                                 support_radius=TOV.radius),), symmetry="equatorial")
    m = SpectralSolver(SpectralSolver.Options(n_r=17, n_theta=13, n_phi=12)).solve(
        sampler, EOS, layout)
    # int rho_* d^3x by Gauss-Legendre in r (the profile is smooth inside the star)
    r, w = np.polynomial.legendre.leggauss(200)
    r = 0.5 * TOV.radius * (r + 1.0)
    rho, _, A = TOV.profile(r)
    mass = float((0.5 * TOV.radius * w) @ (4 * np.pi * r**2 * A**3 * rho))
    P = np.array([ux * mass, 0.0, 0.0])
    # measured: P_x 1.5e-4 above int rho_* u~ at n_r = 17, 9.3e-5 at 25, 6.4e-5 at 33
    # (the K grad nu tail of the source); rest mass 4e-13; J_z = -y P_x to 1e-12
    np.testing.assert_allclose(m.globals["linear_momentum"], P, rtol=0,
                               atol=3e-4 * abs(P[0]))
    J = m.globals["angular_momentum_surface"]
    assert J[2] == pytest.approx(-c[1] * m.globals["linear_momentum"][0], rel=1e-10)
    assert J[2] == pytest.approx(-c[1] * P[0], rel=3e-4)


def test_solve_cf_takes_domain_sets_and_a_plain_discretization_alike():
    """solve_cf(disc) is solve_cf([DomainSet(disc, 0)]) for a one-body layout: the same
    metric to the last bit."""
    solver = SpectralSolver(SpectralSolver.Options(n_r=13, n_theta=5, n_phi=4))
    lay = Layout(bodies=(Body(center=np.zeros(3), surface_radius=TOV.radius,
                              support_radius=TOV.radius),), symmetry="equatorial")
    disc = solver.discretize(lay)
    a = solve_cf(disc, stars_sampler([np.zeros(3)]), EOS, layout=lay)
    b = solve_cf([DomainSet(disc, 0)], stars_sampler([np.zeros(3)]), EOS, layout=lay)
    q = np.random.default_rng(5).normal(size=(20, 3)) * 6
    np.testing.assert_array_equal(a.at(q).lapse, b.at(q).lapse)


@pytest.mark.parametrize("name", sorted(registry.available("field_solver")))
def test_every_solver_declares_how_many_bodies_it_solves(name):
    """A solver that does not declare two-body support refuses a binary layout with a
    one-line error naming it; the others accept it (never two bodies solved as one)."""
    cls = registry.load("field_solver", name)
    solver = cls()
    assert cls.max_bodies in (1, 2)
    lay = binary_layout(CENTERS)
    if cls.max_bodies < 2:
        with pytest.raises(SceneError, match=f"'{name}'.*at most 1 body"):
            check_layout(solver, lay)
    else:
        check_layout(solver, lay)
