"""The ``spectral`` plugin as a component: entry point, options, re-centring, state."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from cfframe_eos.polytrope import Polytrope, PolytropeOptions
from cfframe_spectral.solver import SpectralSolver

from cfframe import registry
from cfframe.errors import OptionError
from cfframe.interfaces import Body, Layout
from cfframe.options import build_options

sys.path.insert(0, str(Path(__file__).parent))
from _spectral_tov_reference import exact_sampler, isotropic_tov  # noqa: E402


def test_entry_point_and_defaults():
    cls = registry.load("field_solver", "spectral")
    assert cls is SpectralSolver
    o = SpectralSolver.Options()
    assert (o.n_r, o.n_theta, o.n_phi, o.shell_factors) == (17, 13, 12, (2.0,))
    assert o.tolerance == 1e-9 and o.acceleration == "anderson"


def test_options_are_validated():
    with pytest.raises(OptionError, match="shell_factors"):
        build_options(SpectralSolver.Options, {"shell_factors": [2.0, 1.5]}, where="fs")
    with pytest.raises(OptionError, match="n_rr"):
        build_options(SpectralSolver.Options, {"n_rr": 3}, where="fs")
    o = build_options(SpectralSolver.Options, {"n_r": 9, "shell_factors": [2, 4]}, where="fs")
    assert o.shell_factors == (2.0, 4.0)


def test_domains_follow_the_body():
    s = SpectralSolver(SpectralSolver.Options(n_r=7, n_theta=4, n_phi=4, shell_factors=(2, 5)))
    body = Body(center=np.array([1.0, 2.0, 0.0]), surface_radius=3.0, support_radius=4.0)
    d = s.discretize(Layout(bodies=(body,), symmetry="equatorial"))
    np.testing.assert_allclose(d.center, [1, 2, 0])
    np.testing.assert_allclose(d.radii, [3.0, 6.0, 15.0])
    assert d.symmetry == "equatorial" and np.all(d.nodes[:, 2] > 0)
    assert d.describe()["domains"] == 4
    s2 = SpectralSolver(SpectralSolver.Options(nucleus_boundary="support", nucleus_factor=1.5))
    assert s2.discretize(Layout(bodies=(body,))).radii[0] == pytest.approx(6.0)
    # a binary: one domain set per body, centred on it, carrying that body's matter
    other = Body(center=np.array([-4.0, 0.0, 0.0]), surface_radius=2.0, support_radius=2.5)
    sets = s.domain_sets(Layout(bodies=(body, other), symmetry="equatorial"))
    assert [st.body for st in sets] == [0, 1]
    np.testing.assert_allclose(sets[1].discretization.center, [-4, 0, 0])
    np.testing.assert_allclose(sets[1].discretization.radii, [2.0, 4.0, 10.0])
    with pytest.raises(ValueError, match="2 domain sets"):
        s.discretize(Layout(bodies=(body, other)))


def test_metric_state_round_trip():
    tov = isotropic_tov()
    eos = Polytrope(PolytropeOptions(gamma=2.0, k=100.0))
    layout = Layout(bodies=(Body(center=np.array([0.1, 0.0, 0.0]), surface_radius=tov.radius,
                                 support_radius=tov.radius),), symmetry="none")
    # shell factors whose product with the radius does not divide back exactly
    solver = SpectralSolver(SpectralSolver.Options(n_theta=5, n_phi=4,
                                                   shell_factors=(2.1, 3.7)))
    sampler = exact_sampler(tov, center=(0.1, 0.0, 0.0))
    m = solver.solve(sampler, eos, layout)
    again = solver.metric_from_state(m.to_state())
    pts = np.random.default_rng(4).normal(size=(30, 3)) * 5  # fixed seed
    a, b = m.at(pts), again.at(pts)
    for f in ("lapse", "conformal_factor", "d_lapse", "shift"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert again.globals["adm_mass_surface"] == m.globals["adm_mass_surface"]
    assert again.record.iterations == m.record.iterations
    warm = solver.solve(sampler, eos, layout, previous=again)
    assert warm.record.details["start"] == "warm (same nodes)"
