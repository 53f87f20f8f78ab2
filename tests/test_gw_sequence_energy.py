"""A quasi-equilibrium sequence's E(f) as GW physics (cfframe.gw.sequence_energy): the fit
of Eq. (92)'s form, dE/df, the break frequency, the first law's energy, the 1PN reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cfframe import gw
from cfframe.gw import sequence_energy as se


def test_energy_fit_recovers_eq92_and_its_break_frequency():
    mch = 0.11859
    rel = gw.paper_relations(mch)
    x = np.linspace(0.0036, 0.0056, 12)                     # d/M_ch ~ 26 .. 19.5
    eb = rel.energy(x / mch) - 2 ** 1.2 * mch + 1e-3         # constant offset: absorbed
    fit = se.energy_fit(x / mch, eb, mch)
    assert fit.c1 == pytest.approx(gw.PAPER_FIT["e1"], rel=1e-8)
    assert fit.c2 == pytest.approx(gw.PAPER_FIT["e2"], rel=1e-8)
    fb = se.break_frequency(fit, 0.5)
    newt = gw.newtonian_energy_spectrum(fb / mch, mch)
    assert -rel.slope(fb / mch) / newt == pytest.approx(0.5, abs=1e-9)
    assert fb == pytest.approx(0.0054570, rel=1e-4)
    # the first law gives the same dE/df when J obeys dM = Omega dJ
    om = np.pi * x / mch
    jz = np.concatenate([[0.0], np.cumsum(np.diff(eb) / (0.5 * (om[1:] + om[:-1])))])
    fl = se.first_law_energy(x / mch, om, jz)
    assert np.allclose(fl, eb - eb[0], rtol=0, atol=1e-15)


def test_the_fit_s_newtonian_part_is_eq90_and_eq91():
    """With c0 = c1 = c2 = 0 the fit is the point-mass binary: its E_b is Eq. (90)'s
    binding energy (gw.newtonian_relations) and its spectrum Eq. (91) exactly."""
    fit = se.EnergyFit(0.0, 0.0, 0.0, 0.0, 0)
    x = np.geomspace(1e-4, 2e-2, 9)
    newton = gw.newtonian_relations(1.0)
    np.testing.assert_allclose(fit.binding_energy(x), newton.energy(x) - 2 ** 1.2,
                               rtol=1e-14)
    np.testing.assert_allclose(fit.energy_spectrum(x), gw.newtonian_energy_spectrum(x),
                               rtol=1e-14)
    np.testing.assert_allclose(fit.ratio_to_newtonian(x), 1.0, rtol=1e-14)
    assert math.isnan(se.break_frequency(fit))        # never falls below half


def test_energy_spectrum_is_minus_the_derivative_of_the_fitted_energy():
    fit = se.EnergyFit(0.01, -0.4905, 231.0, 0.0, 5)
    x = np.linspace(0.003, 0.008, 7)
    h = 1e-7
    num = -(fit.binding_energy(x + h) - fit.binding_energy(x - h)) / (2 * h)
    np.testing.assert_allclose(fit.energy_spectrum(x), num, rtol=1e-7)


def test_pn1_reference_limits_and_slope():
    m1, m2 = 1.3, 1.1
    m, mu = m1 + m2, m1 * m2 / (m1 + m2)
    f = np.geomspace(1e-5, 1e-2, 6)
    v2 = (m * math.pi * f) ** (2 / 3)
    # Newtonian limit: -mu v^2 / 2
    np.testing.assert_allclose(se.pn1_binding_energy(f[:1], m1, m2), -0.5 * mu * v2[:1],
                               rtol=2e-3)
    h = 1e-6 * f
    num = -(se.pn1_binding_energy(f + h, m1, m2) - se.pn1_binding_energy(f - h, m1, m2)) / \
        (2 * h)
    np.testing.assert_allclose(se.pn1_energy_slope(f, m1, m2), num, rtol=1e-7)


def test_finite_difference_slope_is_second_order_on_uneven_frequencies():
    f = np.sort(np.random.default_rng(1).uniform(1.0, 2.0, 40))
    e = -f ** (2 / 3)
    slope = se.sequence_energy_slope(f, e)
    np.testing.assert_allclose(slope[1:-1], (2 / 3) * f[1:-1] ** (-1 / 3), rtol=2e-3)
    assert np.all(np.isnan(se.sequence_energy_slope(f[:1], e[:1])))
