"""Two orbiting exact OV stars: the shift, K_ij, the rho_2 globals and the surface J
(Eq. 43) against the matter's J (Eq. 44), on spectral, multigrid and fem (issue 15).

Set-up: the OV1 stars of ``_binary_stars`` (R = 8.125, M = 1.400, M_0 = 1.506 each) at
x = +-d/2, d = 3R, equatorial symmetry.  Circular Newtonian orbit about z:
Omega = sqrt(2M/d^3) = 1.3905e-2, v = +-Omega d/2 = 0.16947 along y (star 1 at +x moves
+y, star 2 at -x moves -y).

**u~.**  The consistent u~_i = h A^2 u^0 (v^i - N^i) needs N, A and the shift, i.e. the
solve.  Each star instead gets one uniform u~ (``stars_sampler(velocities=...)``), the
rho_*-weighted mean over the static OV star of h A^2 u^0 v with u^0 = 1/sqrt(N^2 - A^2 v^2)
(the exact formula with the shift neglected): u~_y = +-0.45641.  Uniform, so the matter is
rigidly translating and the matter's J_z = sum_q u~_q (x_q) M_0 is known independently;
opposite signs, so the total momentum is zero (the pair is point-symmetric about the
origin) and the shift is odd about the origin.  Not an equilibrium: a field-solve test.

Probes: the ten points of ``test_binary_identities.probes`` (both centres, inside both
stars, the midpoint, between and beside the stars).  max |N^i| there 0.212, max |K^ij|
7.29e-3.  Numbers in docs/binary-field-solves.md, "Orbiting stars".
"""

from __future__ import annotations

import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from cfframe_multigrid.solver import MultigridSolver
from cfframe_spectral.solver import SpectralSolver

from cfframe import registry
from cfframe.physics import cf

sys.path.insert(0, str(Path(__file__).parent))
from _binary_stars import TOV, binary_layout, stars_sampler  # noqa: E402

EOS = registry.create("eos", "polytrope", gamma=2.0, k=TOV.k)
R = TOV.radius
D = 3.0 * R
OMEGA = np.sqrt(2.0 * TOV.mass / D**3)
V = OMEGA * D / 2
CENTERS = (np.array([D / 2, 0.0, 0.0]), np.array([-D / 2, 0.0, 0.0]))


def uniform_u_tilde():
    """rho_*-weighted mean of h A^2 u^0 v over the static OV star (Gauss-Legendre in r)."""
    x, w = np.polynomial.legendre.leggauss(200)
    r = 0.5 * R * (x + 1)
    w = 0.5 * R * w * 4 * np.pi * r**2
    rho, N, A = TOV.profile(r)
    rs, h = A**3 * rho, 1 + 2 * TOV.k * rho
    return float(w @ (rs * h * A**2 * V / np.sqrt(N**2 - A**2 * V**2)) / (w @ rs))


U = uniform_u_tilde()
VELOCITIES = np.array([[0.0, U, 0.0], [0.0, -U, 0.0]])


def sampler():
    return stars_sampler(CENTERS, velocities=VELOCITIES)


@cache
def spectral(n):
    s = SpectralSolver(SpectralSolver.Options(n_r=n[0], n_theta=n[1], n_phi=n[2]))
    return s.solve(sampler(), EOS, binary_layout(CENTERS))


@cache
def multigrid(cells):
    s = MultigridSolver(MultigridSolver.Options(cells=cells, order=4))
    return s.solve(sampler(), EOS, binary_layout(CENTERS))


@cache
def fem(cells):
    from cfframe_fem.solver import FEMSolver
    s = FEMSolver(FEMSolver.Options(cells=cells, degree=2, outer_radius_factor=3.0))
    return s.solve(sampler(), EOS, binary_layout(CENTERS))


def probes():
    c = D / 2
    return np.array([[c, 0, 0], [c + 0.5 * R, 0.3 * R, 0.2 * R], [c - 0.7 * R, 0, 0.1 * R],
                     [c + 0.9 * R, 0, 0.3 * R], [-c, 0, 0], [-c + 0.5 * R, -0.3 * R, 0.4 * R],
                     [0, 0, 0], [0, 0.5 * R, 0.3 * R], [0, 1.5 * R, 0], [c, 1.5 * R, 0.5 * R]])


def shift_and_k(metric):
    at = metric.at(probes())
    return at.shift, cf.extrinsic_curvature(at.lapse, at.conformal_factor, at.d_shift)


def diffs(metric, ref):
    """max |dN^i|, max |dK^ij| over the probes, and the relative change of int rho_2."""
    s, k = shift_and_k(metric)
    s0, k0 = shift_and_k(ref)
    rho2 = metric.globals["adm_mass_rho2"] / ref.globals["adm_mass_rho2"] - 1
    return float(np.abs(s - s0).max()), float(np.abs(k - k0).max()), float(rho2)


def matter_angular_momentum():
    """Eq. 44 by quadrature of the sampled matter: int rho_* (x u~_y - y u~_x) d^3x over a
    Gauss-Legendre ball (r 48 x cos theta 32 x phi 48) about each star."""
    xr, wr = np.polynomial.legendre.leggauss(48)
    r, wr = 0.5 * R * (xr + 1), 0.5 * R * wr
    mu, wm = np.polynomial.legendre.leggauss(32)
    ph = 2 * np.pi * np.arange(48) / 48
    s = np.sqrt(1 - mu**2)
    n = np.stack([np.outer(s, np.cos(ph)), np.outer(s, np.sin(ph)),
                  np.outer(mu, np.ones(48))], -1).reshape(-1, 3)
    w = (wr[:, None] * r[:, None] ** 2 * np.outer(wm, np.full(48, 2 * np.pi / 48))
         .ravel()[None]).ravel()
    J = np.zeros(3)
    smp = sampler()
    for c in CENTERS:
        pts = c + (r[:, None, None] * n[None]).reshape(-1, 3)
        m = smp(pts)
        J += w @ (m.rho_star[:, None] * np.cross(pts, m.u_tilde))
    return J


# -- quick ---------------------------------------------------------------------------------
def test_the_sampler_gives_each_star_its_own_velocity():
    """Per-star u~ inside each star, zero outside; weights select a star and its u~; the
    single ``velocity`` of the old API still fills every star; both at once refused."""
    pts = np.array([CENTERS[0], CENTERS[1], [0.0, 0.0, 0.0], CENTERS[0] + [0, 0, 0.9 * R]])
    m = sampler()(pts)
    np.testing.assert_array_equal(m.u_tilde, [VELOCITIES[0], VELOCITIES[1], [0, 0, 0],
                                              VELOCITIES[0]])
    one = sampler()(pts, np.array([0.0, 1.0]))
    np.testing.assert_array_equal(one.u_tilde, [[0, 0, 0], VELOCITIES[1], [0, 0, 0],
                                                [0, 0, 0]])
    assert one.rho_star[0] == 0 and one.rho_star[1] > 0
    old = stars_sampler(CENTERS, velocity=[0.1, 0, 0])(pts)
    np.testing.assert_array_equal(old.u_tilde[:, 0], [0.1, 0.1, 0.0, 0.1])
    np.testing.assert_array_equal(stars_sampler(CENTERS)(pts).u_tilde, 0.0)
    with pytest.raises(ValueError):
        stars_sampler(CENTERS, velocity=[0.1, 0, 0], velocities=VELOCITIES)
    with pytest.raises(ValueError):
        stars_sampler(CENTERS, velocities=VELOCITIES[:1])


def test_matter_angular_momentum_by_quadrature():
    """Eq. 44 by 3-D quadrature: 16.756602 = u~ d M_0 (uniform u~: the closed form), to
    1e-12 relative; J_x = J_y = 0."""
    J = matter_angular_momentum()
    assert J[2] == pytest.approx(U * D * TOV.baryon_mass, rel=1e-10)
    assert np.abs(J[:2]).max() < 1e-12 * J[2]


def test_surface_angular_momentum_about_the_origin_spectral():
    """Spectral, two sets: J_z (Eq. 43, each set's surface term + centre x its momentum)
    against the matter's 16.756602.  Measured relative: +1.33e-2 (9x7x6), +5.74e-3
    (13x9x8), -1.00e-4 (17x13x12), -7.6e-5 (21x15x14), -5.4e-6 (25x17x16).  Total ADM
    momentum 1e-14 (the pair's momenta cancel)."""
    J = matter_angular_momentum()[2]
    m = spectral((17, 13, 12))
    Js = np.asarray(m.globals["angular_momentum_surface"])
    assert abs(Js[2] / J - 1) < 3e-4
    assert np.abs(Js[:2]).max() < 1e-10 * J
    assert np.abs(m.globals["linear_momentum"]).max() < 1e-10
    m13 = spectral((13, 9, 8))
    e13 = m13.globals["angular_momentum_surface"][2] / J - 1
    assert 2e-3 < e13 < 1e-2  # measured 5.74e-3: the ladder is really resolving J
    assert abs(Js[2] / J - 1) < 0.1 * e13


def test_shift_k_and_rho2_multigrid_coarse_against_spectral():
    """Multigrid 32^3 (order 4) against spectral 17x13x12 at the probes: max |dN^i|
    3.79e-3 (1.8 % of max |N^i|), max |dK^ij| 2.57e-4 (3.5 % of max |K|), int rho_2
    -5.43e-2; spectral 13x9x8 against 17x13x12: 6.18e-4, 6.15e-5, +1.02e-2.  The
    multigrid J_z: -1.57e-2 off the matter's."""
    ref = spectral((17, 13, 12))
    ds, dk, dr = diffs(multigrid(32), ref)
    assert ds < 5e-3 and dk < 3.5e-4 and -7e-2 < dr < -4e-2
    ds13, dk13, dr13 = diffs(spectral((13, 9, 8)), ref)
    assert ds13 < 8e-4 and dk13 < 8e-5 and abs(dr13) < 1.4e-2
    s, k = shift_and_k(ref)
    assert 0.18 < np.abs(s).max() < 0.25 and 6e-3 < np.abs(k).max() < 9e-3
    J = matter_angular_momentum()[2]
    assert abs(multigrid(32).globals["angular_momentum_surface"][2] / J - 1) < 2.2e-2


# -- the rho_2 integrals over a given region, by quadrature of a metric's K ----------------
def rho2_weights(metric, pts, w):
    """[int rho_2, int rho_2 x^2, y^2, z^2] over the points (z >= 0 half, doubled)."""
    at = metric.at(pts)
    K = cf.extrinsic_curvature(at.lapse, at.conformal_factor, at.d_shift)
    r2 = cf.rho_2(at.conformal_factor, cf.k_squared(K, at.conformal_factor))
    return 2 * np.array([w @ r2, *(w @ (r2 * pts[:, i] ** 2) for i in range(3))])


def rho2_in_ball(metric, radius=np.inf, n=16, nt=24, nph=48):
    """Over the ball |x| < radius about the origin (all space for inf): Gauss-Legendre in
    r on intervals split at the stars' surfaces (n points each; beyond 4d r = 4d / s),
    Gauss-Legendre in cos theta on (0, 1), uniform in phi."""
    c = D / 2
    edges = [e for e in (0.0, c - R, c, c + R, 2 * D, 4 * D) if e < radius] + \
        ([radius] if np.isfinite(radius) else [])
    xg, wg = np.polynomial.legendre.leggauss(n)
    rr, wr = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        rr.append(0.5 * (b - a) * (xg + 1) + a)
        wr.append(0.5 * (b - a) * wg)
    if not np.isfinite(radius):
        s = 0.5 * (xg + 1)
        rr.append(4 * D / s)
        wr.append(0.5 * wg * 4 * D / s**2)
    rr, wr = np.concatenate(rr), np.concatenate(wr)
    mu, wm = np.polynomial.legendre.leggauss(nt)
    mu, wm = 0.5 * (mu + 1), 0.5 * wm
    ph = 2 * np.pi * np.arange(nph) / nph
    st = np.sqrt(1 - mu**2)
    n_hat = np.stack([np.outer(st, np.cos(ph)), np.outer(st, np.sin(ph)),
                      np.outer(mu, np.ones(nph))], -1).reshape(-1, 3)
    wa = np.outer(wm, np.full(nph, 2 * np.pi / nph)).ravel()
    pts = (rr[:, None, None] * n_hat[None]).reshape(-1, 3)
    w = (wr[:, None] * rr[:, None] ** 2 * wa[None]).ravel()
    return rho2_weights(metric, pts, w)


def rho2_in_cube(metric, half_width, n=10):
    """Over the cube |x_i| < half_width (the multigrid grid): tensor Gauss-Legendre on
    blocks split at the stars' extents."""
    c = D / 2
    L = half_width
    bx = [-L, -c - R, -c, -c + R, c - R, c, c + R, L]
    by = [-L, -R, 0.0, R, L]
    bz = [0.0, R, L]
    xg, wg = np.polynomial.legendre.leggauss(n)

    def nodes(b):
        p = [0.5 * (hi - lo) * (xg + 1) + lo for lo, hi in zip(b[:-1], b[1:])]
        q = [0.5 * (hi - lo) * wg for lo, hi in zip(b[:-1], b[1:])]
        return np.concatenate(p), np.concatenate(q)

    (x, wx), (y, wy), (z, wz) = nodes(bx), nodes(by), nodes(bz)
    X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
    W = np.einsum("i,j,k->ijk", wx, wy, wz)
    return rho2_weights(metric, np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1), W.ravel())


# -- slow: the ladders ---------------------------------------------------------------------
REF = (25, 17, 16)  # 55 s on a loaded core; 33x25x24 (11 min) moves its probes by 5.1e-5

#: fem P2 (R_out = 3 R_enc) against spectral 25x17x16, measured: cells -> (max |dN^i|,
#: max |dK^ij|, int rho_2 vs the spectral K over r < R_out, J_z vs the matter's)
FEM_TABLE = {3: (8.63e-4, 1.70e-4, -1.75e-3, 1.13e-3),
             4: (6.13e-4, 1.19e-4, -1.17e-3, 5.59e-4),
             5: (3.82e-4, 7.52e-5, -3.68e-4, 1.15e-3)}


@pytest.mark.slow
def test_spectral_ladder_shift_k_rho2_and_j():
    """Spectral against 25x17x16 at the probes, max |dN^i| / max |dK^ij|: 6.55e-4 / 4.24e-5
    (13x9x8), 2.46e-4 / 1.91e-5 (17x13x12), 4.93e-5 / 1.32e-5 (21x15x14) -- K, a
    derivative of the shift, converges more slowly than the shift (the sets' angular
    resolution, as for N and A of the static pair).  int rho_2 (globals) against the
    all-space quadrature of the same metric's K: +4.9e-3 (13x9x8), -4.4e-4 (17x13x12),
    -3.5e-5 (25x17x16); J_z
    against the matter's within 1e-4 from 17x13x12 on (-1.0e-4, -7.6e-5, -5.4e-6)."""
    ref = spectral(REF)
    J = matter_angular_momentum()[2]
    d = {n: diffs(spectral(n), ref) for n in ((13, 9, 8), (17, 13, 12), (21, 15, 14))}
    ds = [v[0] for v in d.values()]
    dk = [v[1] for v in d.values()]
    assert ds[0] > ds[1] > ds[2] and dk[0] > dk[1] > dk[2]
    assert ds[0] < 9e-4 and ds[1] < 3.5e-4 and ds[2] < 7.5e-5
    assert dk[0] < 6e-5 and dk[1] < 2.7e-5 and dk[2] < 2e-5
    for n in ((17, 13, 12), (21, 15, 14), REF):
        assert abs(spectral(n).globals["angular_momentum_surface"][2] / J - 1) < 1.5e-4
    for n, bound in (((13, 9, 8), 7e-3), ((17, 13, 12), 7e-4), (REF, 1e-4)):
        m = spectral(n)
        assert abs(m.globals["adm_mass_rho2"] / rho2_in_ball(m)[0] - 1) < bound


@pytest.mark.slow
def test_multigrid_ladder_shift_k_rho2_and_j():
    """Multigrid (order 4) 32^3, 48^3, 64^3 (h = 2.86, 1.90, 1.43; box half-width 45.7)
    against spectral 25x17x16: max |dN^i| 3.81e-3, 8.72e-4, 3.59e-4 (order 3.6, 3.1);
    max |dK^ij| 2.55e-4, 1.73e-4, 3.20e-5 (uneven: 1.0, then 5.9).  The multigrid rho_2
    globals integrate over its cube only, so they are compared with the spectral metric's
    K integrated over the same cube: int rho_2 -4.12e-2, -9.68e-3, -2.82e-3 (order 3.6,
    4.3); the rho_2 moment (xx, yy, zz) at 64^3 -1.7e-3, -4.2e-3, -4.4e-3.  J_z against
    the matter's: -1.57e-2, -3.87e-3, -1.02e-3 (order 3.5, 4.6)."""
    ref = spectral(REF)
    J = matter_angular_momentum()[2]
    cells = (32, 48, 64)
    mg = [multigrid(c) for c in cells]
    L = mg[0].record.details["discretization"]["half_width"]
    cube = rho2_in_cube(ref, L)
    d = [diffs(m, ref) for m in mg]
    ds = [v[0] for v in d]
    dk = [v[1] for v in d]
    assert ds[0] > ds[1] > ds[2] and dk[0] > dk[1] > dk[2]
    assert np.log(ds[1] / ds[2]) / np.log(64 / 48) > 2.5
    assert ds[2] < 5e-4 and dk[2] < 4.5e-5
    e_rho2 = [m.globals["adm_mass_rho2"] / cube[0] - 1 for m in mg]
    assert e_rho2[0] < e_rho2[1] < e_rho2[2] < 0 and abs(e_rho2[2]) < 4e-3
    mom = np.diag(mg[2].globals["rho2_moment"])
    assert np.abs(mom / cube[1:] - 1).max() < 6e-3
    e_j = [abs(m.globals["angular_momentum_surface"][2] / J - 1) for m in mg]
    assert e_j[0] > e_j[1] > e_j[2] and e_j[2] < 1.5e-3


@pytest.mark.slow
def test_fem_ladder_shift_k_rho2_and_j():
    """fem P2, R_out = 3 R_enc (60.98; the default: the shift's source is not compact and
    at R_out = 1.5 R_enc the shift error stops at 2.0e-3, 2.3e-3 at 3, 4 cells), 3, 4, 5
    cells, against spectral 25x17x16: FEM_TABLE (the fields at order 1.2, then 2.1, still
    pre-asymptotic; J_z stays at +0.6 to +1.2e-3, not converging with the cells -- the
    exterior / DtN side, not investigated).  Its rho_2 globals integrate over the mesh
    (r < R_out) and are compared with the spectral K over that ball."""
    ref = spectral(REF)
    J = matter_angular_momentum()[2]
    ms = {c: fem(c) for c in (3, 4, 5)}
    R_out = ms[3].record.details["discretization"]["outer_radius"]
    ball = rho2_in_ball(ref, R_out)
    for c, (ds_m, dk_m, rho2_m, j_m) in FEM_TABLE.items():
        ds, dk, _ = diffs(ms[c], ref)
        e_rho2 = ms[c].globals["adm_mass_rho2"] / ball[0] - 1
        e_j = ms[c].globals["angular_momentum_surface"][2] / J - 1
        assert ds < 1.3 * ds_m and dk < 1.3 * dk_m, (c, ds, dk)
        assert abs(e_rho2) < 1.3 * abs(rho2_m) and abs(e_j) < 1.3 * abs(j_m), (c, e_rho2, e_j)
    d = [diffs(ms[c], ref) for c in (3, 4, 5)]
    assert d[0][0] > d[1][0] > d[2][0] and d[0][1] > d[1][1] > d[2][1]


def test_spectral_rho2_moment_is_the_all_space_integral():
    """The total momentum is zero, so int rho_2 x^k x^l converges (rho_2 ~ r^-6) and
    Q_2 is the plain integral: each of the two sets takes its share of rho_2 of the total
    field everywhere (cfframe.fields.iteration._rho2_moment).  Against the spectral K
    integrated over all space (diag 31.50, 18.35, 10.51 at 17x13x12): measured 7.7e-3,
    1.2e-3, 1.5e-4 at 13x9x8, 17x13x12, 25x17x16.  (Before, outside each set's ball only
    the part of K odd about that set's centre was kept -- the companion's field is not
    -- and the globals gave 50.29, 14.86, 8.65, drifting with resolution.)"""
    m = spectral((17, 13, 12))
    brute = rho2_in_ball(m)
    assert np.abs(np.diag(m.globals["rho2_moment"]) / brute[1:] - 1).max() < 2e-3
