"""The rho_2 moment of Eq. (48) with its divergent momentum part removed (issue 14, item 3).

Checked against: an independent quadrature of the Bowen-York K_ij K^ij over a shell
(the rate D = (3/40)(7 P^2 delta + 4 P P), STF part (3/10) STF(P P)); a boosted OV star
whose moment must not depend on the spectral resolution (it grew like the radius reached:
STF Q_2,xx = 11.7, 17.9, 30.9, 43.3 at n_r = 13, 17, 25, 33 before); a rotating star,
whose moment converges without regularisation and must equal the plain full-space
quadrature of rho_2 x x (recomputed here from the metric at the nodes).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from cfframe_spectral.solver import SpectralSolver

from cfframe import registry
from cfframe.fields.moments import momentum_moment_rate, rho2_far_tail
from cfframe.interfaces import Body, Layout, MatterSample
from cfframe.physics import cf
from cfframe.quadrupole import stf

sys.path.insert(0, str(Path(__file__).parent))
from _spectral_tov_reference import isotropic_tov  # noqa: E402

TOV = isotropic_tov()
EOS = registry.create("eos", "polytrope", gamma=2.0, k=100.0)
LAYOUT = Layout(bodies=(Body(center=np.zeros(3), surface_radius=TOV.radius,
                             support_radius=TOV.radius),), symmetry="equatorial")


def star(kind, amp):
    def sampler(points, weights=None):
        rho, _, A = TOV.profile(np.linalg.norm(points, axis=1))
        rs = A**3 * rho
        u = np.zeros((len(points), 3))
        if kind == "boost":
            u[rs > 0] = [amp, 0.0, 0.0]
        else:
            u[rs > 0] = amp * np.cross([0.0, 0.0, 1.0], points[rs > 0])
        return MatterSample(rs, np.full(len(points), TOV.k), u)
    return sampler


def _sphere(n_theta=16, n_phi=32):
    x, w = np.polynomial.legendre.leggauss(n_theta)
    phi = 2 * np.pi * np.arange(n_phi) / n_phi
    s = np.sqrt(1 - x**2)
    n = np.stack([np.outer(s, np.cos(phi)), np.outer(s, np.sin(phi)),
                  np.outer(x, np.ones(n_phi))], -1).reshape(-1, 3)
    return n, np.outer(w, np.full(n_phi, 2 * np.pi / n_phi)).ravel()


def test_bowen_york_shell_rate_is_three_tenths_stf_pp():
    """K_ij of the Bowen-York momentum term, built as a tensor and squared numerically,
    integrated over a shell of radius R: d/dR int rho_2 y y = D at every R."""
    P = np.array([0.3, -0.2, 0.5])
    n, w = _sphere()
    for R in (3.0, 70.0):
        K = 1.5 / R**2 * (P[None, :, None] * n[:, None, :] + n[:, :, None] * P[None, None, :]
                          - (np.eye(3)[None] - n[:, :, None] * n[:, None, :])
                          * (n @ P)[:, None, None])
        KK = np.einsum("aij,aij->a", K, K)
        np.testing.assert_allclose(KK, 4.5 / R**4 * (P @ P + 2 * (n @ P) ** 2), rtol=1e-13)
        rate = R**2 * np.einsum("a,a,ak,al->kl", w, KK / (16 * np.pi), R * n, R * n)
        np.testing.assert_allclose(rate, momentum_moment_rate(P), rtol=0, atol=1e-14)
    np.testing.assert_allclose(stf(momentum_moment_rate(P)), 0.3 * stf(np.outer(P, P)),
                               atol=1e-15)
    # the c c part of the tail: int_{|y|>R} rho_2 = (15/8) P^2 / R
    c = np.array([1.0, 2.0, 0.0])
    t = rho2_far_tail(P, [c], [4.0])
    np.testing.assert_allclose(t, -4.0 * momentum_moment_rate(P)
                               + 15 / 8 * (P @ P) * np.outer(c, c) / 4.0, rtol=1e-14)


@pytest.fixture(scope="module")
def boosted():
    out = {}
    for n_r in (13, 17, 25, 33):
        m = SpectralSolver(SpectralSolver.Options(n_r=n_r, n_theta=13, n_phi=12)).solve(
            star("boost", 0.05), EOS, LAYOUT)
        out[n_r] = m
    return out


def test_boosted_star_rho2_moment_is_resolution_independent(boosted):
    """u~_x = 0.05: STF Q_2,xx measured -1.29329e-2, -1.29307e-2, -1.29290e-2,
    -1.29285e-2 at n_r = 13, 17, 25, 33 (spread 3.4e-4 relative); xx = -2 yy = -2 zz
    to the same accuracy (axisymmetric about x)."""
    q = np.array([stf(boosted[n].globals["rho2_moment"]) for n in (13, 17, 25, 33)])
    xx = q[:, 0, 0]
    assert np.ptp(xx) <= 1e-3 * abs(xx[-1])
    np.testing.assert_allclose(q[:, 1, 1], -0.5 * xx, rtol=1e-3)
    np.testing.assert_allclose(q[:, 2, 2], -0.5 * xx, rtol=1e-3)
    # the subtraction is a sizeable part of the answer: D R_b = 1.84e-2 (STF xx)
    P = boosted[33].globals["linear_momentum"]
    R = boosted[33].globals["rho2_moment_radius"]
    assert R == pytest.approx(2 * TOV.radius)
    assert stf(momentum_moment_rate(P))[0, 0] * R > abs(xx[-1])


@pytest.mark.parametrize("n_r", [13, 25])
def test_rotating_star_rho2_moment_is_the_full_space_quadrature(n_r):
    """P = 0: the moment converges without regularisation; the regularised one equals the
    plain quadrature of rho_2 x x over all nodes (rho_2 recomputed from the metric)."""
    solver = SpectralSolver(SpectralSolver.Options(n_r=n_r, n_theta=13, n_phi=12))
    m = solver.solve(star("rotate", 0.01), EOS, LAYOUT)
    disc = solver.domain_sets(LAYOUT)[0].discretization
    at = m.at(disc.nodes)
    K = cf.extrinsic_curvature(at.lapse, at.conformal_factor, at.d_shift)
    rho2 = cf.rho_2(at.conformal_factor, cf.k_squared(K, at.conformal_factor))
    plain = np.einsum("q,qk,ql->kl", disc.volume_weights * rho2, disc.nodes, disc.nodes)
    assert np.max(np.abs(m.globals["linear_momentum"])) < 1e-12
    np.testing.assert_allclose(stf(m.globals["rho2_moment"]), stf(plain), rtol=0,
                               atol=1e-9 * abs(stf(plain)[2, 2]))
    assert stf(plain)[2, 2] == pytest.approx(-2.3147475e-3, rel=1e-6)
