"""fem plugin, the CF equations through the core's iteration: the OV star (exact TOV
matter at the nodes) against the exact isotropic solution in both formulations, its
convergence with the mesh, a rotating star against the spectral solver, the angular
momentum surface integral at a finite radius against Eq. (20), mesh reuse when the star
moves, warm starts, and the checkpoint round trip."""

from __future__ import annotations

import numpy as np
import pytest
from cfframe_eos.polytrope import Polytrope, PolytropeOptions
from cfframe_fem.solver import FEMOptions, FEMSolver

from cfframe import registry
from cfframe.errors import OptionError
from cfframe.fields import solve_cf
from cfframe.fields.options import CFIterationOptions
from cfframe.fields.surface import angular_momentum_at_radius
from cfframe.initial_data import tov
from cfframe.interfaces import Body, Layout, MatterSample
from cfframe.options import build_options

# fixed seed: the probe points are arbitrary, a failure must be reproducible
RNG_SEED = 7


@pytest.fixture(scope="module")
def star():
    """The OV1 star of the paper: Gamma = 2, M0 = 1, r_s = 6.874."""
    return tov.solve(Polytrope(PolytropeOptions(gamma=2.0, k=1.0)), adm_mass=1.0, radius=6.874)


def exact_sampler(star, shift=None, omega=None):
    """The exact static star (rho_* from the TOV profile, entropy k, u~ = 0), centred at
    ``shift``; with ``omega`` the matter rotates (u~ = omega x (x - shift), not an
    equilibrium: the field equations do not need one)."""
    k = star.eos.reference_entropy
    shift = np.zeros(3) if shift is None else np.asarray(shift, dtype=float)

    def sampler(points, weights=None):
        y = points - shift
        r = np.linalg.norm(y, axis=1)
        rs = np.where(r < star.radius, star.profile(r)["rho_star"], 0.0)
        u = np.zeros_like(points) if omega is None else \
            np.cross(omega, y) * (rs > 0)[:, None]
        return MatterSample(rs, np.full(len(r), k), u)

    return sampler


def layout(star, symmetry="spherical", center=None, radius=None):
    r = star.radius if radius is None else radius
    center = np.zeros(3) if center is None else center
    return Layout(bodies=(Body(center=np.asarray(center, dtype=float), surface_radius=r,
                               support_radius=r),), symmetry=symmetry)


def probe_points(star, m=2000, center=None):
    center = np.zeros(3) if center is None else center
    rng = np.random.default_rng(RNG_SEED)
    d = rng.normal(size=(m, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return center + d * (star.radius * rng.uniform(0, 1, m) ** (1 / 3))[:, None]


def solver(**kw) -> FEMSolver:
    return FEMSolver(build_options(FEMOptions, kw, where="field_solver"))


def metric_errors(metric, star, pts, center=None):
    center = np.zeros(3) if center is None else center
    at = metric.at(pts)
    prof = star.profile(np.linalg.norm(pts - center, axis=1))
    return (float(np.abs(at.lapse - prof["lapse"]).max()),
            float(np.abs(at.conformal_factor - prof["conformal_factor"]).max()))


def test_entry_point_and_options():
    assert registry.load("field_solver", "fem") is FEMSolver
    assert issubclass(FEMOptions, CFIterationOptions)
    o = FEMOptions()
    assert o.formulation == "psi" and o.degree == 2 and o.boundary == "dtn"
    assert FEMSolver(o).cf_options().formulation == "psi"
    assert FEMSolver(o).cf_options().tolerance == CFIterationOptions().tolerance
    with pytest.raises(OptionError, match="degree"):
        build_options(FEMOptions, {"degree": 3})
    with pytest.raises(OptionError, match="unknown key 'n_r'"):
        build_options(FEMOptions, {"n_r": 17})
    with pytest.raises(OptionError, match="boundary"):
        build_options(FEMOptions, {"boundary": "dirichlet"})


@pytest.mark.parametrize("formulation", ["psi", "nu_beta"])
def test_ov_star_matches_the_exact_solution(star, formulation):
    """P2, 6 cells, octant.  psi: compact sources, the outer condition is exact and the
    surface mass equals the volume integral (discrete Gauss law).  nu_beta: the source
    of beta ~ r^-4 outside the star is cut at R_out, an O(M^2/R_out) error."""
    s = solver(cells=6, formulation=formulation)
    m = s.solve(exact_sampler(star), star.eos, layout(star))
    dN, dA = metric_errors(m, star, probe_points(star))
    g = m.globals
    print(f"{formulation}: |dN| {dN:.2e} |dA| {dA:.2e}, M surface {g['adm_mass_surface']:.6f}, "
          f"volume {g['adm_mass_volume']:.6f}, {m.record.iterations} iterations")
    assert m.record.converged and m.record.formulation == formulation
    assert m.record.details["shift"].startswith("identically zero")
    if formulation == "psi":
        # measured: 5.3e-4, 7.8e-4, M 1.00384 (surface = volume to 3e-12)
        assert dN < 1e-3 and dA < 1.5e-3
        # the same star from the spectral solver (exact to 2e-11 here): they agree to the
        # fem error
        from cfframe_spectral.solver import SpectralSolver

        ref = SpectralSolver().solve(exact_sampler(star), star.eos, layout(star))
        pts = probe_points(star)
        assert np.abs(ref.at(pts).lapse - m.at(pts).lapse).max() < 1e-3
        assert g["adm_mass_surface"] == pytest.approx(g["adm_mass_volume"], rel=1e-9)
        assert g["adm_mass_surface"] == pytest.approx(star.adm_mass, rel=6e-3)
    else:
        assert dN < 3e-3 and dA < 3e-3
        assert g["adm_mass_surface"] == pytest.approx(star.adm_mass, rel=3e-2)
    assert g["rest_mass_volume"] == pytest.approx(star.baryon_mass, rel=6e-3)


def test_ov_star_converges_with_the_mesh(star):
    """The lapse error falls with the core resolution; Gamma = 2 gives rho_* a kink at the
    surface, which no mesh surface follows, so the order is below P2's 3 (measured
    1.9e-3, 5.3e-4, 2.5e-4 for 4, 6, 8 cells: order 2.9)."""
    cells = [4, 6, 8]
    errs = []
    for c in cells:
        m = solver(cells=c).solve(exact_sampler(star), star.eos, layout(star))
        errs.append(metric_errors(m, star, probe_points(star))[0])
    order = -np.polyfit(np.log(cells), np.log(errs), 1)[0]
    assert errs[0] > errs[1] > errs[2]
    assert order > 2.0, (errs, order)


def test_rotating_star_against_spectral_and_eq20(star):
    """A star rotating about z under equatorial symmetry (half-ball): N, A and the shift
    agree with the spectral solver; the angular momentum surface integral at R_out
    (exact at a finite radius) equals Eq. (20) and is the same on a smaller sphere."""
    from cfframe_spectral.solver import SpectralSolver

    omega = np.array([0.0, 0.0, 0.01])
    sampler = exact_sampler(star, omega=omega)
    lay = layout(star, "equatorial")
    s = solver(cells=4)
    m = s.solve(sampler, star.eos, lay)
    ref = SpectralSolver().solve(sampler, star.eos, lay)
    pts = probe_points(star)
    a, b = m.at(pts), ref.at(pts)
    shift_scale = np.abs(b.shift).max()
    # measured at 4 cells: 1.9e-3, 2.9e-3, 2.0e-4 (shift up to 5.0e-3), d_shift 1.3e-4 of
    # 2.0e-3 (u~ jumps to 0 at the surface: the shift has a kinked gradient there)
    assert np.abs(a.lapse - b.lapse).max() < 3e-3
    assert np.abs(a.conformal_factor - b.conformal_factor).max() < 4e-3
    assert np.abs(a.shift - b.shift).max() < 0.06 * shift_scale
    assert np.abs(a.d_shift - b.d_shift).max() < 0.1 * np.abs(b.d_shift).max()
    disc = s.discretize(lay)
    smp = sampler(disc.nodes)
    J_vol = (disc.volume_weights[:, None] * smp.rho_star[:, None]
             * np.cross(disc.nodes, smp.u_tilde)).sum(0)
    J = m.globals["angular_momentum_surface"]
    assert J[0] == 0.0 and J[1] == 0.0
    # the identity of surface (43) and volume (20) integrals holds on the mesh (measured
    # 0.3-0.5%); both differ from the spectral value by the quadrature of rho_* r^2 on
    # 4 cells, whose surface kink costs 5.5% here (0.1238 vs 0.1173)
    assert J[2] == pytest.approx(J_vol[2], rel=1e-2)
    assert J[2] == pytest.approx(ref.globals["angular_momentum_surface"][2], rel=7e-2)

    class Inner:  # the same integral on a sphere of 0.6 R_out
        center, symmetry, far_radius = disc.center, disc.symmetry, 0.6 * disc.far_radius

    assert angular_momentum_at_radius(m, Inner)[2] == pytest.approx(J[2], rel=5e-3)


def test_mesh_reuse_translation_and_limits(star):
    s = solver(cells=4)
    d0 = s.discretize(layout(star))
    c = np.array([0.31, -0.2, 0.0])
    d1 = s.discretize(layout(star, center=c))
    assert d1.ops is d0.ops  # translated: nothing re-assembled
    np.testing.assert_array_equal(d1.nodes, d0.nodes + c)
    d2 = s.discretize(layout(star, radius=1.02 * star.radius))
    assert d2.ops is d0.ops  # inside the same radius cell of the (1 + 0.1)^j grid
    d3 = s.discretize(layout(star, radius=1.3 * star.radius))
    assert d3.ops is not d0.ops and d3.ops.mesh.spec.inner_radius >= 1.3 * star.radius
    # hysteresis: a radius fluctuating about a grid value keeps the previous mesh
    grid = d0.ops.mesh.spec.inner_radius  # (1.1)^j just above r_s
    above = s.mesh_spec(layout(star, radius=1.001 * grid))
    assert above.inner_radius == pytest.approx(1.1 * grid)
    assert s.mesh_spec(layout(star, radius=0.999 * grid), above) == above
    assert s.mesh_spec(layout(star, radius=0.999 * grid)).inner_radius == grid
    assert s.mesh_spec(layout(star, radius=0.8 * grid), above).inner_radius < grid
    with pytest.raises(ValueError, match="beyond the outer sphere"):
        solver(inner_radius_factor=0.5, outer_radius_factor=1.2).discretize(Layout(bodies=(
            Body(np.zeros(3), star.radius, 1.5 * star.radius),), symmetry="spherical"))
    # two bodies are one binary mesh (tests/test_fem_binary.py), never under l = 0 only
    with pytest.raises(ValueError, match="two-body layout cannot be solved under spherical"):
        s.discretize(Layout(bodies=(Body(np.zeros(3), 1.0, 1.0),
                                    Body(np.array([5.0, 0, 0]), 1.0, 1.0)),
                            symmetry="spherical"))


def test_warm_start_after_the_star_moved(star):
    """The star drifts by 0.02 (a few time steps; the mesh follows its centre): the previous
    node values carried with the mesh start at the converged solution -- the problem is
    the same in mesh coordinates -- unlike the previous fields interpolated at the new
    nodes (the core's generic warm start) or a cold start; all give the same fields."""
    s = solver(cells=4, symmetry="none", degree=1)
    m0 = s.solve(exact_sampler(star), star.eos, layout(star, "none"))
    c = np.array([0.02, 0.0, 0.0])
    lay = layout(star, "none", center=c)
    cold = s.solve(exact_sampler(star, c), star.eos, lay)
    warm = s.solve(exact_sampler(star, c), star.eos, lay, previous=m0)
    assert warm.record.details["start"] == "warm (node values carried with the mesh)"
    # the core's generic warm start: the previous metric evaluated at the new nodes
    interp = solve_cf(s.discretize(lay), exact_sampler(star, c), star.eos, layout=lay,
                      previous=m0, options=s.cf_options())
    assert interp.record.details["start"] == "warm (evaluated at new nodes)"
    print("first residuals: cold", cold.record.residual_history[0], "interpolated",
          interp.record.residual_history[0], "carried", warm.record.residual_history[0])
    print("iterations: cold", cold.record.iterations, "interpolated", interp.record.iterations,
          "carried", warm.record.iterations)
    assert warm.record.residual_history[0] < 1e-6 * interp.record.residual_history[0]
    assert warm.record.iterations <= 2 < cold.record.iterations - 3
    pts = probe_points(star, 500, c)
    for m in (warm, interp):
        assert np.abs(m.at(pts).lapse - cold.at(pts).lapse).max() < 1e-8


def test_checkpoint_state_round_trip(star):
    s = solver(cells=4)
    lay = layout(star, "equatorial")
    m = s.solve(exact_sampler(star, omega=np.array([0.0, 0.0, 0.01])), star.eos, lay)
    state = m.to_state()
    m2 = FEMSolver(s.options).metric_from_state(state)  # a fresh solver: rebuilds the mesh
    pts = probe_points(star, 300)
    a, b = m.at(pts), m2.at(pts)
    for f in ("lapse", "conformal_factor", "shift", "d_lapse", "d_conformal_factor", "d_shift"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert m2.warm_start() is not None
    other = FEMSolver(build_options(FEMOptions, {"cells": 4, "degree": 1}))
    assert other.metric_from_state(state) is None  # another discretization: start cold
