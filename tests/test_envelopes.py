"""Failure envelopes: every failure mode the sweeps of cfframe.envelopes found is detected
and reported (a FieldSolveError / exit code 3, or a one-line error naming the option),
never a silent NaN or a quietly wrong field.  The envelopes themselves are tabulated in
docs/compare.md (``python docs/scripts/failure_envelopes.py``)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import cfframe
from cfframe import registry
from cfframe.compare import _exact_sampler
from cfframe.envelopes import _polytrope, _spherical_layout, run_sweep
from cfframe.errors import CFFrameError, FieldSolveError, OptionError, SceneError
from cfframe.initial_data import tov
from cfframe.interfaces import Body, Layout, MatterSample

SOLVERS = [s for s in cfframe.available("field_solver") if s != "flat"]
# cheap settings per solver for the tests that only need *a* solve
CHEAP = {"multigrid": {"cells": 16}}


@pytest.fixture(scope="module")
def stars():
    eos = _polytrope()
    return {rho: tov.solve(eos, central_density=rho) for rho in (1.28e-3, 3.18e-3, 8e-3)}


# ---------------------------------------------------------------- compactness

def test_spectral_nu_beta_diverges_beyond_maximum_mass_and_says_so(stars):
    """(nu, beta) spectral: exact up to the maximum-mass model, then the iteration diverges;
    the divergence is a FieldSolveError with its residual history, not a NaN field."""
    ok, bad = run_sweep("compactness", "spectral", {"formulation": "nu_beta"},
                        values=[3.18e-3, 8e-3])
    assert ok.status == "ok" and ok.error < 1e-6, ok
    assert bad.status == "not converged" and "diverged" in bad.message, bad
    solver = registry.create("field_solver", "spectral", {"formulation": "nu_beta"})
    star = stars[8e-3]
    with pytest.raises(FieldSolveError) as info:
        solver.solve(_exact_sampler(star), star.eos, _spherical_layout(star.radius))
    assert info.value.iterations and info.value.iterations > 1
    assert len(info.value.residual_history) >= 2
    assert np.all(np.isfinite(info.value.residual_history))


def test_spectral_psi_formulation_converges_where_nu_beta_diverges():
    """The envelope finding: the (psi, N psi) form converges on the rho_c = 8e-3 star
    (beyond the maximum mass) that (nu, beta) cannot iterate."""
    (p,) = run_sweep("compactness", "spectral", {"formulation": "psi"}, values=[8e-3])
    assert p.status == "ok" and p.error < 2e-4, p


def test_multigrid_non_convergence_is_reported(stars):
    """A grid that cannot resolve the rho_c = 8e-3 star: max_iterations reached is a
    FieldSolveError naming the residual, the field and the tolerance."""
    star = stars[8e-3]
    solver = registry.create("field_solver", "multigrid", {"cells": 16, "max_iterations": 12})
    with pytest.raises(FieldSolveError, match=r"did not converge in 12 iterations: "
                                              r"residual of \w+ is .* > tolerance"):
        solver.solve(_exact_sampler(star), star.eos, _spherical_layout(star.radius))


def test_too_compact_star_run_exits_3_with_output(tmp_path):
    """End to end: a scene whose star is beyond the (nu, beta) envelope ends with exit
    code 3, a one-line message with the residuals, and its final snapshot and time series
    on disk."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-c", "import sys; from cfframe.cli import main; "
           "sys.exit(main(sys.argv[1:]))", "run", "ov1", "--out", str(out), "--quiet",
           "--set", "eos.k=100", "--set", "initial_data.central_density=8e-3",
           "--set", "initial_data.particles=600", "--set", "run.t_end=1.0",
           "--set", "field_solver.formulation=nu_beta"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 3, proc.stderr[-2000:]
    assert "field solve failed at t = 0" in proc.stderr
    assert "last residuals" in proc.stderr
    assert (out / "snap_0000.h5").exists() and (out / "timeseries.h5").exists()


# ---------------------------------------------------------------- horizon

def test_spectral_horizon_envelope_warm_started():
    """The exact Oppenheimer-Snyder matter, warm-started slice to slice (the default
    slices, 2-4 M apart): the solve tracks the exact maximal slicing through the horizon
    enclosing the cloud (43.63) and fails detectably at t = 46."""
    pts = {p.value: p for p in run_sweep("horizon", "spectral", {})}
    for t, p in pts.items():
        if t <= 43.63:
            assert p.status == "ok" and p.error < 1e-8, p
    p = pts[46.0]
    assert p.status == "not converged", p
    assert "diverged" in p.message or "did not converge" in p.message


def test_spectral_horizon_envelope_cold_start():
    """Started from flat space the same iteration converges up to t = 38 and diverges from
    38.41 on (the horizon forms at the centre): the envelope is set by the initial guess,
    which is why a run warm-starts every solve."""
    ok, bad = run_sweep("horizon-cold", "spectral", {}, values=[38.0, 38.4118])
    assert ok.status == "ok" and ok.error < 1e-8, ok
    assert bad.status == "not converged", bad


# ---------------------------------------------------------------- boundary / options

@pytest.mark.parametrize("solver, key, value", [
    ("multigrid", "box_factor", 1.0),          # box edge inside the matter
    ("multigrid", "cells", 4),                 # coarser than any stencil
    ("fem", "outer_radius_factor", 1.1),       # outer sphere hugging the star
    ("spectral", "n_r", 3),                    # fewer radial points than the matching needs
])
def test_out_of_range_resolution_or_boundary_option_names_the_key(solver, key, value):
    if solver not in SOLVERS:
        pytest.skip(f"{solver} not installed")
    with pytest.raises(OptionError, match=key):
        registry.create("field_solver", solver, {key: value})


def test_multigrid_matter_outside_fixed_box_is_an_error(stars):
    star = stars[1.28e-3]
    solver = registry.create("field_solver", "multigrid",
                             {"cells": 16, "half_width": 0.9 * star.radius})
    with pytest.raises(ValueError, match="does not fit in the box.*half_width"):
        solver.solve(_exact_sampler(star), star.eos, _spherical_layout(star.radius))


def test_fem_outer_sphere_inside_matter_is_an_error(stars):
    star = stars[1.28e-3]
    solver = registry.create("field_solver", "fem",
                             {"inner_radius_factor": 0.5, "outer_radius_factor": 1.2})
    with pytest.raises(ValueError, match="beyond the outer sphere.*outer_radius_factor"):
        solver.solve(_exact_sampler(star), star.eos, _spherical_layout(star.radius))


def test_multigrid_evaluation_outside_grid_is_an_error(stars):
    star = stars[1.28e-3]
    solver = registry.create("field_solver", "multigrid", {"cells": 16})
    metric = solver.solve(_exact_sampler(star), star.eos, _spherical_layout(star.radius))
    with pytest.raises(ValueError, match="outside the grid"):
        metric.at(np.array([[100.0 * star.radius, 0.0, 0.0]]))


# ---------------------------------------------------------------- generic, every solver

@pytest.mark.parametrize("solver", SOLVERS)
def test_non_finite_matter_is_rejected_before_the_solve(solver, stars):
    star = stars[1.28e-3]
    base = _exact_sampler(star)

    def sampler(points, weights=None):
        m = base(points, weights)
        rho = m.rho_star.copy()
        rho[len(rho) // 3] = np.nan
        return MatterSample(rho, m.entropy, m.u_tilde)

    s = registry.create("field_solver", solver, CHEAP.get(solver, {}))
    with pytest.raises((ValueError, CFFrameError), match="finite"):
        s.solve(sampler, star.eos, _spherical_layout(star.radius))


@pytest.mark.parametrize("solver", SOLVERS)
def test_two_body_layout_is_solved_or_refused_clearly(solver, stars):
    """Strongly non-spherical matter: a solver either handles a two-body layout or refuses
    it with a one-line error (its declared ``max_bodies``), never by solving about one
    body.  Each body's weights select its star (as particle weights select particles)."""
    star = stars[1.28e-3]
    r = star.radius
    d = 3.0 * r
    bodies = tuple(Body(center=np.array([sx * d / 2, 0.0, 0.0]), surface_radius=r,
                        support_radius=r, axes=np.full(3, r), weights=np.eye(2)[i])
                   for i, sx in enumerate((-1, 1)))
    layout = Layout(bodies=bodies, symmetry="equatorial")
    one = _exact_sampler(star)

    def sampler(points, weights=None):
        wa, wb = (1.0, 1.0) if weights is None else weights
        a = one(points - bodies[0].center)
        b = one(points - bodies[1].center)
        return MatterSample(wa * a.rho_star + wb * b.rho_star, a.entropy,
                            wa * a.u_tilde + wb * b.u_tilde)

    s = registry.create("field_solver", solver, CHEAP.get(solver, {}))
    if type(s).max_bodies < 2:
        with pytest.raises(SceneError, match="at most 1 body"):
            s.solve(sampler, star.eos, layout)
        return
    metric = s.solve(sampler, star.eos, layout)
    m = metric.at(np.array([[0.0, 0.0, 0.0], [d / 2, 0.0, 0.0]]))
    assert np.all(np.isfinite(m.lapse))
    assert m.lapse[1] < m.lapse[0] < 1.0  # deeper at a star's centre than between them


def test_two_gaussians_on_two_spectral_sets_at_every_separation():
    """The separation sweep's failure (one expansion: 8.4e-2 at d = 6) is the single
    set's, not the method's: on the binary's two domain sets the same Gaussians are
    solved to round-off at every separation (measured 1.4e-10 .. 2.2e-10), and a grid
    covering both is the same one grid either way."""
    one = {p.value: p for p in run_sweep("separation", "spectral", {})}
    two = {p.value: p for p in run_sweep("separation-sets", "spectral", {})}
    assert one[6.0].error > 1e-2 and one[6.0].status == "inaccurate"
    assert all(p.status == "ok" and p.error < 1e-6 for p in two.values()), two
    grid_one = run_sweep("separation", "multigrid", {}, values=[3.0])[0]
    grid_two = run_sweep("separation-sets", "multigrid", {}, values=[3.0])[0]
    assert grid_two.error == grid_one.error
