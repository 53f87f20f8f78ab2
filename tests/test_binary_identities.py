"""Two static exact OV stars on the spectral solver's two domain sets: the global
identities, the fields against multigrid, the net force on each star (issue 15).

Set-up: two OV1 stars of ``_binary_stars`` (Gamma = 2, k = 100, isotropic radius
R = 8.125, M_ADM = 1.400 each) at centre distances d = 2.5, 3, 4, 6 R on the x axis,
equatorial symmetry; spectral one domain set per star (nucleus at the surface).

**Identities** (docs/binary-field-solves.md, "Two static stars").  Both are statements
about the continuum solution:

* M_ADM: ``lim r (beta - nu)`` (Eq. 41) = sum over the sets of the partitioned
  ``int A^(5/2) E`` (Eq. 21);
* Komar: ``(1/4 pi) \\oint A d_i N dS_i`` = ``int d_i (A d_i N)`` / 4 pi
  ``= int A^3 N (E + S + K_ij K^ij / 4 pi) d^3x`` (the lapse equation, Eq. 14: ``d_i (A d_i N)
  = A N (Lap nu + d nu . d beta)``); at infinity A -> 1, N -> 1 - M_K / r, so the
  surface side is ``-lim r nu``.

Neither is an identity of the discrete scheme: the surface sides are the 1/r parts of
each set's Poisson solution, which equal -(1/4 pi) times the set's quadrature of its own
(partitioned, non-compact) source only up to the collocation's truncation error
(measured <= 2e-7), and the volume sides use the Hamiltonian / lapse equation, which the
discrete fields satisfy only at the nodes.  What limits them is the set's angular
resolution of its share of the non-compact vacuum terms, which must vanish inside the
other star's sphere (a cap of half-angle asin(R/d) seen from the set's centre): the
identities do not move with n_r from 13 to 33 and converge algebraically in n_theta,
n_phi.  The same error appears with exact analytic fields and no CF iteration at all
(:func:`test_partitioned_quadrature_of_a_non_compact_source_is_angular_limited`).
"""

from __future__ import annotations

import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from cfframe_multigrid.solver import MultigridSolver
from cfframe_spectral.discretization import SpectralDiscretization
from cfframe_spectral.solver import SpectralSolver

from cfframe import registry
from cfframe.exact.weak_field import polytrope_n1_density, polytrope_n1_potential
from cfframe.fields import vacuum_partition
from cfframe.interfaces import Body, Layout
from cfframe.physics import cf

sys.path.insert(0, str(Path(__file__).parent))
from _binary_stars import TOV, binary_layout, stars_sampler  # noqa: E402

EOS = registry.create("eos", "polytrope", gamma=2.0, k=TOV.k)
R = TOV.radius


def centers(d_over_r):
    D = d_over_r * R
    return (np.array([D / 2, 0.0, 0.0]), np.array([-D / 2, 0.0, 0.0]))


@cache
def spectral(d_over_r, n):
    cs = centers(d_over_r)
    solver = SpectralSolver(SpectralSolver.Options(n_r=n[0], n_theta=n[1], n_phi=n[2]))
    return solver, solver.solve(stars_sampler(cs), EOS, binary_layout(cs))


@cache
def multigrid(d_over_r, cells):
    cs = centers(d_over_r)
    solver = MultigridSolver(MultigridSolver.Options(cells=cells, order=4))
    return solver.solve(stars_sampler(cs), EOS, binary_layout(cs))


# -- the identities ----------------------------------------------------------------------
def komar(solver, metric, d_over_r):
    """(surface, volume) Komar mass of a two-set spectral solve, and the largest
    difference over the sets and the two scalar fields between the Poisson solution's
    1/r part and -(1/4 pi) times the set's quadrature of its own source."""
    cs = centers(d_over_r)
    layout = binary_layout(cs)
    discs = [s.discretization for s in solver.domain_sets(layout)]
    sampler = stars_sampler(cs)
    c = np.array(cs)
    surface = volume = 0.0
    solve_vs_quadrature = 0.0
    for i, (d, part) in enumerate(zip(discs, metric.parts)):
        nodes = np.asarray(d.nodes)
        x = part.values
        v = np.zeros_like(x)
        g = np.zeros((5, len(nodes), 3))
        for j, other in enumerate(metric.parts):
            if j != i:
                dv, dg = other.expansion.evaluate(nodes, gradient=True)
                v, g = v + dv, g + dg
        total, own = sampler(nodes), sampler(nodes, np.eye(2)[i])
        vac = vacuum_partition(nodes, c, [R, R])[i]
        frac = np.where(total.rho_star > 0,
                        own.rho_star / np.where(total.rho_star > 0, total.rho_star, 1.0), vac)
        dx = d.gradient(x[:2]) + g[:2]
        nu, beta = x[0] + v[0], x[1] + v[1]
        N, A = np.exp(nu), np.exp(beta - nu)
        lor = cf.lorentz_factor(total.rho_star, total.entropy, total.u_tilde, A, EOS)
        E = cf.energy_density(lor.gamma_n, lor.rho, lor.state)
        S = cf.stress_trace(lor.gamma_n, E, lor.state.pressure)
        w = np.asarray(d.volume_weights) * frac
        far = d.far_field(x[:2])
        zero = np.zeros(len(nodes))
        quad = -np.array([w @ cf.source_nu(A, E, S, zero, dx[0], dx[1]),
                          w @ cf.source_beta(A, S, zero, dx[0], dx[1])]) / (4 * np.pi)
        solve_vs_quadrature = max(solve_vs_quadrature, float(np.abs(far - quad).max()))
        surface -= far[0]
        volume += w @ (A**3 * N * (E + S))
    return surface, volume, solve_vs_quadrature


def identities(d_over_r, n):
    solver, m = spectral(d_over_r, n)
    g = m.globals
    ks, kv, svq = komar(solver, m, d_over_r)
    return g["adm_mass_surface"] / g["adm_mass_volume"] - 1, ks / kv - 1, svq / kv, g


def grad_phi(points, cs, mass, radius):
    """Gradient of the Newtonian potential of n = 1 polytropes at ``cs``."""
    g = 0.0
    for c in cs:
        y = points - c
        r = np.linalg.norm(y, axis=1)
        x = np.pi * r / radius
        inside = -(mass / radius) * (np.pi / radius) * (np.cos(x) / x - np.sin(x) / x**2)
        g = g + (np.where(r < radius, inside, mass / r**2) / r)[:, None] * y
    return g


def energy_by_parts(cs, mass, radius):
    """int |grad Phi|^2 d^3x = -4 pi int rho Phi d^3x (compact; Gauss-Legendre in r and
    in the cosine of the angle to the line of centres, exact potentials)."""
    xr, wr = np.polynomial.legendre.leggauss(80)
    r, wr = 0.5 * radius * (xr + 1), 0.5 * radius * wr
    mu, wm = np.polynomial.legendre.leggauss(80)
    D = np.linalg.norm(cs[0] - cs[1]) if len(cs) > 1 else 0.0
    rr, mm = np.meshgrid(r, mu, indexing="ij")
    W = np.outer(wr * r**2, wm) * 2 * np.pi
    rho = polytrope_n1_density(rr, mass, radius)
    phi = polytrope_n1_potential(rr, mass, radius) \
        + (polytrope_n1_potential(np.sqrt(rr**2 + D**2 - 2 * rr * D * mm), mass, radius)
           if len(cs) > 1 else 0.0)
    return -4 * np.pi * len(cs) * float((W * rho * phi).sum())


def energy_partitioned(cs, n, mass, radius):
    """The same integral as the two-set scheme takes it: each set's volume weights times
    its vacuum-partition share (outside both stars; 1 / 0 inside them)."""
    total = 0.0
    c = np.array(cs)
    for i in range(len(cs)):
        d = SpectralDiscretization(cs[i], radius, n_r=n[0], n_theta=n[1], n_phi=n[2],
                                   symmetry="equatorial")
        nodes = np.asarray(d.nodes)
        w = vacuum_partition(nodes, c, np.full(len(cs), radius))[i]
        total += d.volume_weights @ (w * (grad_phi(nodes, cs, mass, radius) ** 2).sum(1))
    return total


def test_partitioned_quadrature_of_a_non_compact_source_is_angular_limited():
    """int |grad Phi|^2 for two n = 1 polytropes (R = 8.125, d = 3R), exact fields, no CF
    iteration, against the compact -4 pi int rho Phi.  One star in one set: 1.2e-14.  Two
    sets with the vacuum partition: -1.95e-4 at 17x13x12, the same (to 5e-7) at 33x13x12,
    5.1e-6 at 17x21x20, -4.5e-7 at 17x29x28: the radial quadrature is converged, the
    angular one is algebraic.  (|d ln A|^2 / 8 pi carries 15 % of M_ADM of the OV pair,
    so this is the -3.0e-5 of the M_ADM identity at 17x13x12 below.)"""
    M = 1.0
    one = (np.zeros(3),)
    assert abs(energy_partitioned(one, (17, 13, 12), M, R) / energy_by_parts(one, M, R)
               - 1) < 1e-12
    cs = centers(3.0)
    exact = energy_by_parts(cs, M, R)
    err = {n: energy_partitioned(cs, n, M, R) / exact - 1
           for n in ((17, 13, 12), (33, 13, 12), (17, 21, 20), (17, 29, 28))}
    assert 1e-4 < abs(err[17, 13, 12]) < 3e-4
    assert abs(err[33, 13, 12] - err[17, 13, 12]) < 1.5e-6
    assert abs(err[17, 21, 20]) < 1e-5
    assert abs(err[17, 29, 28]) < 1e-6


def test_mass_and_komar_identities_at_17x13x12_are_angular_limited():
    """d = 3R.  M_ADM surface/volume - 1: -2.99e-5 at 17x13x12, -2.99e-5 at 33x13x12
    (n_r does not matter: 9e-8 apart), -9.6e-7 at 17x17x16, 7.1e-7 at 17x21x20; Komar:
    1.25e-6, 1.26e-6, 3.7e-7, -7.8e-8.  The Poisson solutions' 1/r parts against the sets'
    quadratures of their sources: 7.7e-8 relative at 17x13x12, 2.3e-9 at 33x13x12 (the
    collocation's truncation, not a limit here).  The 1e-8 of the
    issue is not reached at 17x13x12 (a single star: 1e-11): see the module docstring."""
    adm, kom, svq, g = identities(3.0, (17, 13, 12))
    adm33, kom33, _, _ = identities(3.0, (33, 13, 12))
    adm_a, kom_a, _, _ = identities(3.0, (17, 17, 16))
    assert 1e-5 < abs(adm) < 5e-5
    assert abs(kom) < 2.5e-6
    assert svq < 3e-7
    assert abs(adm33 - adm) < 3e-7 and abs(kom33 - kom) < 1e-7
    assert abs(adm_a) < 2e-6 and abs(kom_a) < 1e-6
    assert g["rest_mass_volume"] == pytest.approx(2 * TOV.baryon_mass, rel=1e-10)


# -- the net force -----------------------------------------------------------------------
def star_ball(c, nr=32, nt=24, nphi=48):
    """Gauss-Legendre in r (0..R) x Gauss-Legendre in cos theta x uniform phi about c."""
    xr, wr = np.polynomial.legendre.leggauss(nr)
    r, wr = 0.5 * R * (xr + 1), 0.5 * R * wr
    mu, wm = np.polynomial.legendre.leggauss(nt)
    ph = 2 * np.pi * np.arange(nphi) / nphi
    s = np.sqrt(1 - mu**2)
    n = np.stack([np.outer(s, np.cos(ph)), np.outer(s, np.sin(ph)),
                  np.outer(mu, np.ones(nphi))], -1).reshape(-1, 3)
    pts = c + (r[:, None, None] * n[None]).reshape(-1, 3)
    w = (wr[:, None] * r[:, None] ** 2 * np.outer(wm, np.full(nphi, 2 * np.pi / nphi))
         .ravel()[None]).ravel()
    return pts, w


def metric_at(metric, pts):
    """N, A, grad N, grad A at any points (z < 0 by the equatorial mirror)."""
    pm = pts.copy()
    pm[:, 2] = np.abs(pm[:, 2])
    sgn = np.where(pts[:, 2] < 0, -1.0, 1.0)
    at = metric.at(pm)
    dN, dA = at.d_lapse.copy(), at.d_conformal_factor.copy()
    dN[:, 2] *= sgn
    dA[:, 2] *= sgn
    return at.lapse, at.conformal_factor, dN, dA


def net_force(metric, c):
    """F_i = int_star rho_* du~_i/dt d^3x at rest (Eq. 39 with u~ = 0, gamma_n = 1):
    ``-N A^3 d_i P - rho_* h d_i N``; the pressure term by parts (P = 0 on the surface):
    ``F_i = int [P d_i (N A^3) - rho_* h d_i N]``, with the exact OV rho_* of the star
    about ``c``, P and h at rho = rho_* / A^3 (the solver's A) and the solver's N, A and
    their gradients.  Also returns the star's rest mass ``int rho_*``."""
    pts, w = star_ball(c)
    rho, _, a_iso = TOV.profile(np.linalg.norm(pts - c, axis=1))
    rs = a_iso**3 * rho
    N, A, dN, dA = metric_at(metric, pts)
    rb = rs / A**3
    P, h = TOV.k * rb**2, 1 + 2 * TOV.k * rb
    f = P[:, None] * (dN * A[:, None] ** 3 + 3 * (N * A**2)[:, None] * dA) \
        - (rs * h)[:, None] * dN
    return w @ f, w @ rs


def test_an_isolated_star_feels_no_force():
    """One OV star on one spectral set (17x13x12): rho_* du~_x/dt integrated over the half
    ball x > 0 (no cancellation by symmetry; d_i P by centred differences of the exact
    rho_*) is -2.7e-12 against 1.0e-2 for its gravity term alone (2.6e-10): the
    integrand is the TOV equilibrium, zero pointwise."""
    c0 = np.zeros(3)
    lay = Layout(bodies=(Body(center=c0, surface_radius=R, support_radius=R),),
                 symmetry="equatorial")
    m = SpectralSolver(SpectralSolver.Options(n_r=17, n_theta=13, n_phi=12)).solve(
        stars_sampler([c0]), EOS, lay)
    pts, w = star_ball(c0)
    step = 1e-5 * R

    def rs_of(p):
        rho, _, a = TOV.profile(np.linalg.norm(p, axis=1))
        return a**3 * rho

    grad_rs = np.stack([(rs_of(pts + step * e) - rs_of(pts - step * e)) / (2 * step)
                        for e in np.eye(3)], 1)
    rs = rs_of(pts)
    N, A, dN, dA = metric_at(m, pts)
    rb = rs / A**3
    grad_p = (2 * TOV.k * rb)[:, None] * (grad_rs / A[:, None] ** 3
                                          - 3 * rs[:, None] * dA / A[:, None] ** 4)
    f = -(N * A**3)[:, None] * grad_p - (rs * (1 + 2 * TOV.k * rb))[:, None] * dN
    half = pts[:, 0] > 0
    gravity = w[half] @ np.abs(rs * (1 + 2 * TOV.k * rb) * dN[:, 0])[half]
    assert abs(w[half] @ f[half, 0]) < 1e-8 * gravity
    assert np.abs(net_force(m, c0)[0]).max() < 1e-12


def test_the_pull_on_each_star_two_sets_against_multigrid():
    """d = 3R, star 1 at +x.  F_x: spectral two sets -2.920795e-3 (17x13x12), -2.920815e-3
    (25x17x16; 13x9x8 -2.920628e-3); multigrid order 4 -2.93459e-3, -2.91994e-3 (48^3,
    64^3): spectral - multigrid(64) = 2.9e-4 relative, within multigrid's own change
    48 -> 64 (5.0e-3).  The pull is equal and opposite on star 2 (mirror symmetry)."""
    _, m = spectral(3.0, (17, 13, 12))
    cs = centers(3.0)
    F1, mb = net_force(m, cs[0])
    F2, _ = net_force(m, cs[1])
    assert mb == pytest.approx(TOV.baryon_mass, rel=1e-10)
    assert F1[0] < 0 and F2[0] == pytest.approx(-F1[0], rel=1e-9)
    mg = [net_force(multigrid(3.0, c), cs[0])[0][0] for c in (48, 64)]
    assert abs(mg[1] / F1[0] - 1) < 1e-3
    assert abs(mg[1] / F1[0] - 1) < abs(mg[0] / mg[1] - 1)
    F25 = net_force(spectral(3.0, (25, 17, 16))[1], cs[0])[0][0]
    assert abs(F25 / F1[0] - 1) < 2e-5


def test_one_expansion_around_both_stars_pulls_too_weakly():
    """The same pair on one spectral set about the centre of mass (nucleus radius
    d/2 + R, all the matter): F_x = -2.679e-3 at 17x13x12, 8.3 % weaker than the two
    sets' -2.921e-3 (-2.899e-3 at 25x17x16, -2.928e-3 at 33x25x24)."""
    cs = centers(3.0)
    rad = 1.5 * R + R
    one = Layout(bodies=(Body(center=np.zeros(3), surface_radius=rad, support_radius=rad),),
                 symmetry="equatorial")
    m = SpectralSolver(SpectralSolver.Options(n_r=17, n_theta=13, n_phi=12)).solve(
        stars_sampler(cs), EOS, one)
    F = net_force(m, cs[0])[0][0]
    two = net_force(spectral(3.0, (17, 13, 12))[1], cs[0])[0][0]
    assert 0.05 < 1 - F / two < 0.12


# -- slow: the table over separations, the fields against multigrid ----------------------
#: measured (ADM, Komar) identity at 17x13x12 and 25x17x16 per d/R
IDENTITY_TABLE = {2.5: ((-5.70e-5, 5.59e-6), (8.17e-6, -5.00e-7)),
                  3.0: ((-2.99e-5, 1.25e-6), (-9.10e-7, 3.83e-7)),
                  4.0: ((-1.50e-6, -7.70e-7), (-1.04e-6, -7.99e-9)),
                  6.0: ((2.00e-6, -1.27e-7), (2.07e-6, -1.66e-7))}


@pytest.mark.slow
@pytest.mark.parametrize("d_over_r", sorted(IDENTITY_TABLE))
def test_identities_over_the_separations(d_over_r):
    """The M_ADM and Komar identities at 17x13x12 and 25x17x16 (table in
    docs/binary-field-solves.md; measured values in IDENTITY_TABLE): within 1.5x of the
    measured values, and below 1e-4 (M_ADM) / 1e-5 (Komar) everywhere; the sets' 1/r
    parts against their source quadratures at most 3.6e-7 relative (6R)."""
    for n, (adm_m, kom_m) in zip(((17, 13, 12), (25, 17, 16)), IDENTITY_TABLE[d_over_r]):
        adm, kom, svq, _ = identities(d_over_r, n)
        assert abs(adm) < max(1.5 * abs(adm_m), 1e-7) and abs(adm) < 1e-4
        assert abs(kom) < max(1.5 * abs(kom_m), 5e-8) and abs(kom) < 1e-5
        assert svq < 6e-7  # measured at most 3.6e-7 (6R)


def probes(d_over_r):
    """Ten points: both centres, inside both stars (facing, away, off-axis), the midpoint,
    between the stars and beside them (z >= 0)."""
    c = d_over_r * R / 2
    return np.array([[c, 0, 0], [c + 0.5 * R, 0.3 * R, 0.2 * R], [c - 0.7 * R, 0, 0.1 * R],
                     [c + 0.9 * R, 0, 0.3 * R], [-c, 0, 0], [-c + 0.5 * R, -0.3 * R, 0.4 * R],
                     [0, 0, 0], [0, 0.5 * R, 0.3 * R], [0, 1.5 * R, 0], [c, 1.5 * R, 0.5 * R]])


@pytest.mark.slow
def test_fields_and_force_against_multigrid_richardson():
    """d = 3R, ten probes.  Multigrid order 4 at 48^3, 64^3, 96^3 against spectral
    33x25x24: max |dN|, |dA| 8.5e-4, 2.9e-4, 4.0e-5 (order 3.7, then 4.9).  Richardson
    from 64^3 and 96^3 (order 4): |Richardson - spectral| = 1.6e-5 (N), 2.3e-5 (A),
    inside multigrid's own error estimate |X96 - X64| / (1.5^4 - 1) = 3.8e-5, 6.2e-5.
    Spectral self-convergence against 33x25x24: 1.5e-4 (9x7x6), 1.1e-4 (13x9x8), 2.9e-5
    (17x13x12), 8.5e-6 (21x15x14), 2.7e-6 (25x17x16); n_r alone 9 -> 25 at 13x12:
    3.3e-5 -> 2.9e-5 (the angular floor): algebraic in the angles (about order 7 in
    n_theta), the radial part converged from n_r = 13.
    Force F_x on star 1: multigrid -2.93459e-3, -2.91994e-3, -2.91972e-3, Richardson
    -2.91966e-3; spectral -2.920795e-3 (17x13x12), -2.920813e-3 (33x25x24): 3.9e-4 apart
    (multigrid's 64 -> 96 change is 7e-5: its error is not all captured by Richardson;
    well inside the 1 %)."""
    P = probes(3.0)
    _, ref = spectral(3.0, (33, 25, 24))
    r = ref.at(P)
    mg = [multigrid(3.0, c) for c in (48, 64, 96)]
    at = [m.at(P) for m in mg]
    err = [max(np.abs(a.lapse - r.lapse).max(), np.abs(a.conformal_factor - r.conformal_factor)
               .max()) for a in at]
    assert err[0] > err[1] > err[2]
    assert np.log(err[1] / err[2]) / np.log(1.5) > 3.0
    f = 1.5**4 - 1
    for x64, x96, xr in ((at[1].lapse, at[2].lapse, r.lapse),
                         (at[1].conformal_factor, at[2].conformal_factor, r.conformal_factor)):
        rich = x96 + (x96 - x64) / f
        assert np.abs(rich - xr).max() < np.abs(x96 - x64).max() / f
    lo = spectral(3.0, (17, 13, 12))[1].at(P)
    assert max(np.abs(lo.lapse - r.lapse).max(),
               np.abs(lo.conformal_factor - r.conformal_factor).max()) < 4e-5
    cs = centers(3.0)
    F = [net_force(m, cs[0])[0][0] for m in mg]
    F_rich = F[2] + (F[2] - F[1]) / f
    F_spec = net_force(spectral(3.0, (17, 13, 12))[1], cs[0])[0][0]
    F_ref = net_force(ref, cs[0])[0][0]
    assert abs(F_spec / F_rich - 1) < 1e-2
    assert abs(F_spec / F_ref - 1) < 1e-5
