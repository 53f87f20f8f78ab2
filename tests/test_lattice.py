"""HCP lattice initial data with masses iterated to a target rho_*(x) (paper Sec. III A)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cfframe_sph import SPH
from cfframe_sph.density import density
from scipy.spatial import cKDTree

from cfframe.initial_data.lattice import build_lattice, hcp_number_density, hcp_periodic, hcp_points

#: the scheme whose density the lattice masses are fitted to (passed by a builder in a run)
HYDRO = SPH()


def n1_polytrope(x, radius=1.0, centre=(0.0, 0.0, 0.0)):
    """rho = sin(pi r / R) / (pi r / R): the Newtonian Gamma = 2 star, linear at the surface."""
    r = np.linalg.norm(np.asarray(x) - np.asarray(centre), axis=1)
    q = math.pi * r / radius
    return np.where(r < radius, np.sinc(q / math.pi), 0.0)


def test_hcp_geometry():
    a = 0.7
    pts = hcp_points(a, [-5, -5, -5], [5, 5, 5])
    d, _ = cKDTree(pts).query(pts, k=14)
    inner = np.all(np.abs(pts) < 3, axis=1)
    assert np.allclose(d[inner, 1:13], a, rtol=1e-12)      # 12 nearest neighbours at a
    assert np.all(d[inner, 13] > 1.4 * a)                  # next shell at sqrt(2) a
    vol = 6.0**3
    n_in = np.count_nonzero(np.all(np.abs(pts) < 3, axis=1))
    assert n_in / vol == pytest.approx(hcp_number_density(a), rel=0.03)
    # mirror symmetric in z (A layer on the plane): the reflected lattice is the lattice
    refl = pts * [1, 1, -1]
    dd, _ = cKDTree(pts).query(refl[np.all(np.abs(refl) < 4, axis=1)])
    assert dd.max() < 1e-12
    # a site on the centre
    assert np.min(np.linalg.norm(pts, axis=1)) < 1e-14
    P, box = hcp_periodic(a, 6, 4, 4)
    dp, _ = cKDTree(P, boxsize=box).query(P, k=13)
    assert np.allclose(dp[:, 1:], a, rtol=1e-12)


@pytest.mark.parametrize("symmetry", ["none", "equatorial"])
def test_mass_iteration_reaches_quarter_percent_1e4(symmetry):
    res = build_lattice(n1_polytrope, hydro=HYDRO, radius=1.0, n_particles=10000,
                        symmetry=symmetry, n_neighbours=50)
    print(f"{symmetry}: {res.state.n} particles ({res.removed} sites dropped), "
          f"{res.iterations} iterations, max deviation {res.max_deviation:.3e} rho_c, "
          f"{res.wall_time:.1f} s")
    assert res.converged and res.max_deviation < 0.0025
    st = res.state
    assert np.array_equal(st.ids, np.arange(st.n)) and np.all(st.masses > 0)
    assert 0.85 * 10000 < st.n < 1.05 * 10000
    if symmetry == "equatorial":
        assert np.all(st.positions[:, 2] >= 0)
    # an independent check of the claim with the density wrapper
    rho, _, _ = density(st.positions, st.smoothing_length, st.masses,
                        mirror=symmetry != "none")
    assert np.max(np.abs(rho - n1_polytrope(st.positions))) < 0.0025
    # the total rest mass is the target's to within the SPH surface smearing
    assert st.masses.sum() == pytest.approx(4 / math.pi, rel=0.02)


def test_any_target_two_stars_fields_and_labels():
    """A 'binary': two spheres of different central density; u~ and s from fields."""
    c1, c2 = np.array([-1.5, 0, 0]), np.array([1.5, 0, 0])

    def target(x):
        return n1_polytrope(x, 1.0, c1) + 0.5 * n1_polytrope(x, 0.8, c2)

    def spin(x):
        return 0.1 * np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1)

    res = build_lattice(target, hydro=HYDRO, bounds=([-2.6, -1.1, 0.0], [2.6, 1.1, 1.1]),
                        n_particles=6000, symmetry="equatorial", n_neighbours=50,
                        u_tilde=spin, entropy=lambda x: 1.0 + (x[:, 0] > 0))
    assert res.converged
    st = res.state
    assert np.allclose(st.u_tilde, spin(st.positions))
    assert np.all(st.entropy[st.positions[:, 0] > 0] == 2.0)
    assert res.central_density == pytest.approx(target(c1[None])[0], rel=1e-3)


def test_adapted_smoothing_lengths_reach_n_neighbours():
    res = build_lattice(n1_polytrope, hydro=HYDRO, radius=1.0, n_particles=4000,
                        n_neighbours=50, adapt_smoothing=True)
    st = res.state
    _, _, smooth = density(st.positions, st.smoothing_length, 1.0)
    assert np.max(np.abs(smooth / 50 - 1)) < 1e-6
    assert st.smoothing_length.max() > 1.1 * st.smoothing_length.min()   # bigger at surface
    assert res.converged


def test_failure_is_reported():
    with pytest.raises(RuntimeError, match="mass iteration reached"):
        build_lattice(n1_polytrope, hydro=HYDRO, radius=1.0, n_particles=3000,
                      tolerance=1e-6, max_iterations=3)
    res = build_lattice(n1_polytrope, hydro=HYDRO, radius=1.0, n_particles=3000,
                        tolerance=1e-6, max_iterations=3, raise_on_failure=False)
    assert not res.converged and res.iterations == 3 and len(res.history) >= 4
    with pytest.raises(ValueError, match="not positive at any site"):
        build_lattice(lambda x: np.zeros(len(x)), hydro=HYDRO, radius=1.0, spacing=0.2)


@pytest.mark.slow
def test_mass_iteration_reaches_quarter_percent_1e5():
    res = build_lattice(n1_polytrope, hydro=HYDRO, radius=1.0, n_particles=100000,
                        symmetry="equatorial", n_neighbours=50)
    print(f"1e5: {res.state.n} particles, {res.iterations} iterations, max deviation "
          f"{res.max_deviation:.3e}, {res.wall_time:.1f} s")
    assert res.converged and res.max_deviation < 0.0025
