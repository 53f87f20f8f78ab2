"""The ``binary_orbit`` analysis' measures on exact Kepler orbits (period, first-orbit time,
separation wobble, initial radial acceleration, drifts), and the analysis registered by
name with the binary scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import newton

from cfframe.analyses import get_analysis
from cfframe.analyses.binary_orbit import orbit_measures, orbital_phase, relative_drift
from cfframe.scene import load_scene


def kepler_orbit(a, e, M, t, phase0=0.3):
    """Relative orbit of two equal point masses M/2 (total M), started at apocentre:
    centres (n, 2, 3) and separation (n,), from Kepler's equation."""
    n = math.sqrt(M / a ** 3)
    mean = n * t + math.pi                     # apocentre at t = 0
    E = np.array([newton(lambda E, m=m: E - e * math.sin(E) - m, m) for m in mean])
    r = a * (1 - e * np.cos(E))
    nu = 2 * np.arctan2(math.sqrt(1 + e) * np.sin(E / 2), math.sqrt(1 - e) * np.cos(E / 2))
    phi = nu + phase0
    rel = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros_like(r)], axis=1)
    centers = np.stack([-0.5 * rel, 0.5 * rel], axis=1)
    return centers, r, 2 * math.pi / n


def test_circular_orbit_period_and_no_wobble():
    a, M = 20.0, 2.0
    T = 2 * math.pi * math.sqrt(a ** 3 / M)
    t = np.linspace(0, 2.3 * T, 900)
    centers, d, T_exact = kepler_orbit(a, 0.0, M, t)
    m = orbit_measures(t, centers, d, period_hint=T)
    assert m["orbital_period"] == pytest.approx(T_exact, rel=1e-10)
    assert m["orbital_period_first_orbit"] == pytest.approx(T_exact, rel=1e-10)
    assert m["first_orbit_time"] == pytest.approx(T_exact, rel=1e-9)   # phase linear in t
    assert m["separation_wobble"] < 1e-10
    assert m["radial_acceleration_ratio"] < 1e-8
    assert m["orbits_covered"] == pytest.approx(2.3, rel=1e-3)


@pytest.mark.parametrize("e", [0.02, 0.05])
def test_eccentric_orbit_wobble_first_orbit_and_apocentre_acceleration(e):
    a, M = 20.0, 2.0
    T = 2 * math.pi * math.sqrt(a ** 3 / M)
    t = np.linspace(0, 2.5 * T, 4001)
    centers, d, T_exact = kepler_orbit(a, e, M, t)
    m = orbit_measures(t, centers, d, period_hint=T, accel_window=0.01)
    # the line of centres turns by 2 pi in exactly one period, whatever e
    assert m["first_orbit_time"] == pytest.approx(T_exact, rel=2e-4)
    # started at apocentre: (max - min)/d0 = 2e/(1+e) over two orbits
    assert m["separation_wobble"] == pytest.approx(2 * e / (1 + e), rel=1e-4)
    assert m["separation_min_ratio"] == pytest.approx((1 - e) / (1 + e), rel=1e-4)
    # d'' at apocentre = -M e / (a^2 (1+e)^2); Omega^2 d = M (1+e) / a^2
    assert m["radial_acceleration_ratio"] == pytest.approx(e / (1 + e) ** 3, rel=2e-2)


def test_phase_unwraps_and_stops_at_a_missing_centre():
    t = np.linspace(0, 10, 200)
    c = np.zeros((200, 2, 3))
    c[:, 1, 0], c[:, 1, 1] = np.cos(2 * t), np.sin(2 * t)
    c[150:, 1] = np.nan                                # merged: one body
    phi = orbital_phase(c)
    assert np.all(np.isnan(phi[150:]))
    np.testing.assert_allclose(phi[:150], 2 * t[:150], atol=1e-12)
    m = orbit_measures(t, c, np.where(np.isnan(c[:, 1, 0]), np.nan, 1.0))
    assert m["binary_until"] == pytest.approx(t[149])
    assert m["orbital_period"] == pytest.approx(math.pi, rel=1e-10)


def test_relative_drift():
    dr = relative_drift([2.0, 2.02, 1.97, 2.01])
    assert dr["max"] == pytest.approx(0.015)
    assert dr["final"] == pytest.approx(0.005)


@pytest.mark.parametrize("name", ["qc1", "qc2", "qc3", "rr1", "rr2"])
def test_binary_scenes_run_the_orbit_analysis(name):
    sc = load_scene(name)
    assert sc.analysis.kind == "binary_orbit"
    assert get_analysis("binary_orbit").__name__ == "BinaryOrbitAnalysis"
