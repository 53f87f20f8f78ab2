"""The ``fem`` solver on two-body layouts: one mesh around both stars (no split of the
sources), graded around each star (``cfframe_fem.binary_mesh``).

Two static exact OV stars (paper OV1 matter, isotropic TOV reference) at x = +-12, the
binary of ``test_fields_domain_sets``, against the two-set spectral solution at 17x13x12
(its own change to 25x21x20 is 2e-6 in N).  P2, psi formulation, DtN outer condition.
``outer_radius_factor = 1.5`` keeps the meshes small: the sources of static stars are
compact, so the DtN condition makes the solution independent of R_out (measured at 3
cells: max |dN| 8.549e-4 with R_out = 3 R_enc, 8.580e-4 with 1.5 R_enc).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from cfframe_fem.binary_mesh import BinaryMeshSpec
from cfframe_fem.mesh import BallMeshSpec
from cfframe_fem.solver import FEMSolver
from cfframe_spectral.solver import SpectralSolver

from cfframe import registry
from cfframe.interfaces import Body, Layout
from cfframe.testing import check_field_solver

sys.path.insert(0, str(Path(__file__).parent))
from _binary_stars import TOV, binary_layout, stars_sampler  # noqa: E402

EOS = registry.create("eos", "polytrope", gamma=2.0, k=100.0)
CENTERS = (np.array([12.0, 0.0, 0.0]), np.array([-12.0, 0.0, 0.0]))
MIRROR = np.array([-1.0, -1.0, 1.0])


def fem(cells, **kw):
    return FEMSolver(FEMSolver.Options(cells=cells, outer_radius_factor=1.5, **kw))


def probes():
    """100 points in a ball of 1.2 r_s about each star (z >= 0), fixed seed."""
    rng = np.random.default_rng(7)
    pts = []
    for c in CENTERS:
        d = rng.normal(size=(100, 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        pts.append(c + d * (TOV.radius * rng.uniform(0, 1.2, 100) ** (1 / 3))[:, None])
    p = np.concatenate(pts)
    p[:, 2] = np.abs(p[:, 2])
    return p


@pytest.fixture(scope="module")
def spectral():
    solver = SpectralSolver(SpectralSolver.Options(n_r=17, n_theta=13, n_phi=12))
    return solver.solve(stars_sampler(CENTERS), EOS, binary_layout(CENTERS))


@pytest.fixture(scope="module")
def coarse():
    """The binary on the 3-cell P2 mesh (shared by the tests below)."""
    return fem(3).solve(stars_sampler(CENTERS), EOS, binary_layout(CENTERS))


def test_two_ov_stars_converge_to_the_two_set_spectral_solution(spectral, coarse):
    """Max |dN|, |dA| over the probes against the spectral solution, P2 (fine size
    r/cells, r = 8.14 the rounded support radius).  Measured at 2, 3, 4, 5, 6 cells
    (4539, 13023, 21837, 49707, 83791 unknowns):

        |dN| 2.453e-3, 8.580e-4, 6.165e-4, 2.643e-4, 1.066e-4
        |dA| 3.671e-3, 1.334e-3, 9.351e-4, 4.622e-4, 1.774e-4

    Run here: 3 and 5 cells (the 5-cell solve is ~25 s on an idle core), order 2.30 in
    N and 2.07 in A between them; the least-squares order on 3, 4, 5 is 2.25 / 2.03, on
    2, 3, 4 2.03 / 2.01.  The steps are uneven -- 3 -> 4 is 1.15 / 1.23, 4 -> 5 3.8 / 3.2,
    5 -> 6 5.0 / 5.3 -- because the equidistributed grids are not nested and the stars'
    surface kink (rho_* ~ distance to the surface) falls differently between the nodes on
    each: pre-asymptotic, like the single star's P2 meshes.  Asserted: the error falls,
    at an order above 1.8 for both fields, and the 5-cell errors.  The surface mass
    (Eq. 41) is +1.5e-3 (3 cells) and -2.8e-4 (5 cells) relative off the spectral one."""
    p = probes()
    ref = spectral.at(p)
    cells = [3, 5]
    errs = []
    for n in cells:
        m = coarse if n == 3 else fem(n).solve(stars_sampler(CENTERS), EOS,
                                               binary_layout(CENTERS))
        assert m.record.converged
        assert m.record.details["discretization"]["mesh"] == "binary"  # one mesh
        at = m.at(p)
        errs.append((np.abs(at.lapse - ref.lapse).max(),
                     np.abs(at.conformal_factor - ref.conformal_factor).max()))
    errs = np.array(errs)
    orders = np.log(errs[0] / errs[1]) / np.log(cells[1] / cells[0])
    assert np.all(orders > 1.8), (errs, orders)
    assert errs[-1, 0] < 3e-4 and errs[-1, 1] < 5e-4, errs


def test_equal_mass_binary_is_mirror_symmetric(coarse):
    """The mesh is invariant under (x, y, z) -> (-x, -y, z) -- the graded grid is
    symmetric about the mesh centre, the Kuhn cells are mirrored octant by octant and the
    shell's prisms are split by a reflection-invariant vertex order (vertices and
    element centroids map onto each other exactly, distance 0.0) -- so the solution is
    symmetric to the AMG-CG tolerance: measured 1.6e-14 in N, 2.4e-14 in A and 2.4e-15 in
    grad N at 3 cells (1.4e-14 / 2.5e-14 at 4 cells with R_out = 3 R_enc)."""
    from scipy.spatial import cKDTree

    mesh = fem(3).discretize(binary_layout(CENTERS)).ops.mesh  # the mesh of ``coarse``
    for pts in (mesh.p.T, mesh.p[:, mesh.t].mean(axis=1).T):
        dist, _ = cKDTree(pts).query(pts * MIRROR)
        assert dist.max() == 0.0
    assert coarse.record.details["discretization"]["vertices"] == mesh.nvertices
    p = np.concatenate([probes(), [[0.0, 0.0, 0.0], [0.0, 5.0, 1.0], [27.0, 3.0, 2.0]]])
    a, b = coarse.at(p), coarse.at(p * MIRROR)
    np.testing.assert_allclose(a.lapse, b.lapse, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.conformal_factor, b.conformal_factor, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.d_lapse, b.d_lapse * MIRROR, rtol=0, atol=1e-12)


def test_checkpoint_round_trip_of_a_binary_metric(coarse, tmp_path):
    """metric_from_state(to_state()) on a fresh solver -- directly, and through the HDF5
    tree of a checkpoint -- rebuilds the binary mesh from its description and gives the
    same metric to the bit, inside the mesh and beyond R_out."""
    import h5py

    from cfframe.io.checkpoint import read_tree, write_tree

    state = coarse.to_state()
    assert state["discretization"]["mesh"] == "binary"
    with h5py.File(tmp_path / "metric.h5", "w") as f:
        write_tree(f.create_group("metric"), state)
    with h5py.File(tmp_path / "metric.h5", "r") as f:
        saved = read_tree(f["metric"])
    p = np.concatenate([probes(), [[0.0, 0.0, 0.0], [40.0, 5.0, 3.0]]])
    a = coarse.at(p)
    for st in (state, saved):
        b = fem(3).metric_from_state(st).at(p)
        for name in ("lapse", "conformal_factor", "shift", "d_lapse", "d_conformal_factor",
                     "d_shift"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_warm_start_keeps_the_binary_mesh(coarse):
    """Both stars drift by (0.02, 0.01, 0): the mesh is kept, translated with its centre
    (no re-assembly), and the previous node values start the iteration -- measured 1
    iteration against 8 from cold; a drift that takes a star out of its fine ball, or a
    single star after the binary (the binary -> single switch), gets a new mesh."""
    s = fem(3)
    m0 = s.solve(stars_sampler(CENTERS), EOS, binary_layout(CENTERS))
    shift = np.array([0.02, 0.01, 0.0])
    moved = [c + shift for c in CENTERS]
    lay = binary_layout(moved)
    disc = s.domain_sets(lay, m0)[0].discretization
    assert disc.ops is s.domain_sets(binary_layout(CENTERS))[0].discretization.ops
    np.testing.assert_allclose(disc.center, shift, rtol=0, atol=1e-15)
    warm = s.solve(stars_sampler(moved), EOS, lay, previous=m0)
    assert warm.record.details["start"] == "warm (node values carried with the mesh)"
    assert warm.record.iterations < m0.record.iterations
    assert warm.record.iterations <= 2
    p = probes() + shift
    np.testing.assert_allclose(warm.at(p).lapse, coarse.at(p - shift).lapse, rtol=0,
                               atol=1e-8)
    # one star moving out of its fine ball: a new mesh around the new positions
    spec0 = s.mesh_spec(binary_layout(CENTERS))
    apart = [CENTERS[0] + [1.0, 0, 0], CENTERS[1]]
    assert s.mesh_spec(binary_layout(apart), spec0) != spec0
    assert s.mesh_spec(binary_layout([c + shift for c in CENTERS]), spec0) == spec0
    # the remnant after the binary: a ball mesh (the previous binary mesh does not apply)
    one = Layout(bodies=(Body(np.zeros(3), TOV.radius, TOV.radius),), symmetry="equatorial")
    assert isinstance(s.mesh_spec(one, spec0), BallMeshSpec)
    assert isinstance(spec0, BinaryMeshSpec)


def test_binary_mesh_geometry_and_refusals():
    """The mesh centre is half-way between the far ends of the two stars (the centre of
    the smallest enclosing sphere), R_out = outer_radius_factor x R_enc about it; a binary
    under spherical symmetry and stars beyond R_out are refused."""
    s = FEMSolver(FEMSolver.Options(cells=3))
    lay = binary_layout([np.array([10.0, 4.0, 0.0]), np.array([-6.0, 4.0, 0.0])],
                        radii=[4.0, 2.0])
    spec, c0 = s.binary_mesh_spec(lay)
    # far ends at x = 14 and x = -8 (radii rounded up by less than 10%)
    np.testing.assert_allclose(c0, [3.0, 4.0, 0.0])
    assert spec.outer_radius == pytest.approx(3.0 * spec.enclosing_radius)
    assert 11.0 <= spec.enclosing_radius <= 11.0 * 1.1
    np.testing.assert_allclose(np.asarray(spec.centers)[:, 1], 0.0)
    with pytest.raises(ValueError, match="spherical symmetry"):
        s.binary_mesh_spec(binary_layout(CENTERS, symmetry="spherical"))
    wide = Layout(bodies=tuple(Body(c, 2.0, 30.0) for c in CENTERS), symmetry="equatorial")
    with pytest.raises(ValueError, match="outer_radius_factor"):
        FEMSolver(FEMSolver.Options(cells=3, inner_radius_factor=0.5,
                                    outer_radius_factor=1.2)).binary_mesh_spec(wide)


def test_the_solver_contract_with_two_bodies():
    """cfframe.testing.check_field_solver on the fem class (smallest rung): with
    max_bodies = 2 it checks that three bodies are refused with a SceneError and that a
    binary's domain sets carry both bodies (here one set, body None)."""
    assert FEMSolver.max_bodies == 2
    measured = check_field_solver(FEMSolver)
    assert measured["binary_domain_sets"] == 1
