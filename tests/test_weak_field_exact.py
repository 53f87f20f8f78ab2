"""cfframe.exact.weak_field against independent computations.

* n = 1 polytrope: the mass and the potential by direct quadrature (scipy.integrate.quad)
  of the Poisson integral reduced to shells, and symbolically (sympy) the Poisson
  equation, the matching at the surface and the mass normalisation;
* homogeneous ellipsoid (index symbols via Carlson's integrals): inside, the Poisson
  integral in spherical coordinates about the field point, ``-rho int s(Omega)^2 / 2
  dOmega`` (s the distance to the surface along Omega, a quadratic's root; no index
  symbol involved); outside, the 3-D Poisson integral by tensor Gauss-Legendre in the
  ellipsoid's scaled spherical coordinates; the sphere limit; the Laplacian; continuity
  across the surface.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import quad

from cfframe.exact.weak_field import (
    HomogeneousEllipsoid,
    confocal_lambda,
    ellipsoid_index_symbols,
    polytrope_n1_density,
    polytrope_n1_potential,
)


# ------------------------------------------------------------------------------ polytrope
@pytest.mark.parametrize("mass, radius", [(1.0, 1.0), (1.4, 9.7), (1e-14, 2.0)])
def test_polytrope_density_normalisation(mass, radius):
    rho = lambda r: float(polytrope_n1_density(r, mass, radius))  # noqa: E731
    m, _ = quad(lambda r: 4 * np.pi * r**2 * rho(r), 0, radius, epsabs=0, epsrel=1e-13)
    assert m == pytest.approx(mass, rel=1e-12)
    assert rho(0.0) == pytest.approx(np.pi * mass / (4 * radius**3), rel=1e-15)
    np.testing.assert_array_equal(polytrope_n1_density([radius, 1.5 * radius], mass,
                                                       radius), 0.0)


def _shell_potential(r, mass, radius):
    """-4 pi [(1/r) int_0^r rho r'^2 dr' + int_r^R rho r' dr'] (Newton's shells)."""
    rho = lambda x: float(polytrope_n1_density(x, mass, radius))  # noqa: E731
    kw = dict(epsabs=0, epsrel=1e-13, limit=200)
    rin = min(r, radius)
    inner = quad(lambda x: rho(x) * x * x, 0, rin, **kw)[0]
    outer = quad(lambda x: rho(x) * x, rin, radius, **kw)[0] if r < radius else 0.0
    return -4 * np.pi * (inner / r + outer)


@pytest.mark.parametrize("mass, radius", [(1.0, 1.0), (1.4, 9.7)])
def test_polytrope_potential_is_the_poisson_integral(mass, radius):
    r = radius * np.array([1e-3, 0.1, 0.37, 0.7, 0.99, 1.0, 1.01, 1.5, 4.0, 30.0])
    ref = np.array([_shell_potential(x, mass, radius) for x in r])
    np.testing.assert_allclose(polytrope_n1_potential(r, mass, radius), ref, rtol=1e-12)
    # the centre, where the shell formula's 1/r is 0/0
    assert polytrope_n1_potential(0.0, mass, radius) == pytest.approx(-2 * mass / radius,
                                                                      rel=1e-15)


def test_polytrope_potential_symbolically():
    """Lap Phi = 4 pi rho inside and 0 outside; Phi and Phi' continuous at R; the
    mass from rho_c; Phi -> -M/r."""
    r, M, R = sp.symbols("r M R", positive=True)
    x = sp.pi * r / R
    rho_c = sp.pi * M / (4 * R**3)
    rho = rho_c * sp.sin(x) / x
    phi_in = -(M / R) * (1 + sp.sin(x) / x)
    phi_out = -M / r
    lap = lambda f: sp.diff(r**2 * sp.diff(f, r), r) / r**2  # noqa: E731
    assert sp.simplify(lap(phi_in) - 4 * sp.pi * rho) == 0
    assert sp.simplify(lap(phi_out)) == 0
    assert sp.simplify((phi_in - phi_out).subs(r, R)) == 0
    assert sp.simplify(sp.diff(phi_in - phi_out, r).subs(r, R)) == 0
    assert sp.simplify(sp.integrate(4 * sp.pi * r**2 * rho, (r, 0, R)) - M) == 0
    # and the module evaluates these expressions
    f_in = sp.lambdify((r, M, R), phi_in)
    pts = np.array([0.2, 0.5, 0.9])
    np.testing.assert_allclose(polytrope_n1_potential(pts * 3.0, 2.0, 3.0),
                               f_in(pts * 3.0, 2.0, 3.0), rtol=1e-14)


def test_polytrope_rejects_bad_radius():
    with pytest.raises(ValueError, match="radius"):
        polytrope_n1_potential(1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="radius"):
        polytrope_n1_density(1.0, 1.0, -1.0)


# ------------------------------------------------------------------------------ ellipsoid
AXES = (1.0, 0.8, 0.6)
ANGLE = 0.2
CENTER = np.array([0.3, -1.1, 0.25])


def _lab_quadratic_form(axes, angle):
    """Q with x^T Q x = sum (x_i / a_i)^2 for lab x about the centre."""
    c, s = np.cos(angle), np.sin(angle)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ np.diag(1.0 / np.asarray(axes) ** 2) @ Rz.T, Rz


def _ray_potential(x, axes, angle, center, rho, n_mu=64, n_phi=128):
    """-rho int dOmega s(Omega)^2 / 2 for x inside (Gauss-Legendre in cos theta,
    trapezoid in phi: the integrand is smooth and periodic)."""
    Q, _ = _lab_quadratic_form(axes, angle)
    mu, wmu = np.polynomial.legendre.leggauss(n_mu)
    ph = 2 * np.pi * np.arange(n_phi) / n_phi
    st = np.sqrt(1 - mu**2)
    om = np.stack([np.outer(st, np.cos(ph)), np.outer(st, np.sin(ph)),
                   np.outer(mu, np.ones(n_phi))], axis=-1).reshape(-1, 3)
    p = np.asarray(x, dtype=float) - center
    al = np.einsum("ni,ij,nj->n", om, Q, om)
    be = om @ Q @ p
    ga = p @ Q @ p - 1.0
    assert ga < 0, "inside only"
    s = (-be + np.sqrt(be**2 - al * ga)) / al
    w = np.outer(wmu, np.full(n_phi, 2 * np.pi / n_phi)).ravel()
    return -rho * float(w @ (0.5 * s**2))


def _volume_potential(x, axes, angle, center, rho, n=(40, 40, 80)):
    """-rho int_V d^3x' / |x - x'| for x outside: x' = center + Rz (a r sin t cos p,
    b r sin t sin p, c r cos t), Jacobian abc r^2 sin t, tensor Gauss-Legendre."""
    _, Rz = _lab_quadratic_form(axes, angle)
    a = np.asarray(axes)
    r, wr = np.polynomial.legendre.leggauss(n[0])
    r, wr = 0.5 * (r + 1), 0.5 * wr
    mu, wmu = np.polynomial.legendre.leggauss(n[1])
    ph = 2 * np.pi * np.arange(n[2]) / n[2]
    wph = np.full(n[2], 2 * np.pi / n[2])
    R_, MU, PH = np.meshgrid(r, mu, ph, indexing="ij")
    ST = np.sqrt(1 - MU**2)
    body = np.stack([a[0] * R_ * ST * np.cos(PH), a[1] * R_ * ST * np.sin(PH),
                     a[2] * R_ * MU], axis=-1).reshape(-1, 3)
    xp = center + body @ Rz.T
    w = (wr[:, None, None] * wmu[None, :, None] * wph[None, None, :] * R_**2).ravel()
    w *= a.prod()
    dist = np.linalg.norm(xp - np.asarray(x, dtype=float), axis=1)
    return -rho * float(w @ (1.0 / dist))


def test_index_symbols_sphere_and_sum():
    I, A = ellipsoid_index_symbols((2.0, 2.0, 2.0))
    assert I == pytest.approx(2 * 4.0, rel=1e-14)
    np.testing.assert_allclose(A, 2.0 / 3.0, rtol=1e-14)
    I, A = ellipsoid_index_symbols(AXES)
    assert A.sum() == pytest.approx(2.0, rel=1e-14)
    # against the defining integrals by quad
    a = np.array(AXES)
    delta = lambda u: np.sqrt(np.prod(a**2 + u))  # noqa: E731
    kw = dict(epsabs=0, epsrel=1e-12, limit=200)
    assert I == pytest.approx(a.prod() * quad(lambda u: 1 / delta(u), 0, np.inf, **kw)[0],
                              rel=1e-10)
    for i in range(3):
        ref = a.prod() * quad(lambda u, ai=a[i]: 1 / ((ai**2 + u) * delta(u)), 0, np.inf,
                              **kw)[0]
        assert A[i] == pytest.approx(ref, rel=1e-10)


def test_ellipsoid_sphere_limit():
    """a = b = c: -M/(2a) (3 - r^2/a^2) inside, -M/r outside."""
    e = HomogeneousEllipsoid((1.5, 1.5, 1.5), density=0.7, angle=0.9, center=CENTER)
    rng = np.random.default_rng(0)
    pts = CENTER + rng.normal(size=(200, 3)) * 1.5
    r = np.linalg.norm(pts - CENTER, axis=1)
    M, a = e.mass, 1.5
    ref = np.where(r < a, -M / (2 * a) * (3 - r**2 / a**2), -M / r)
    np.testing.assert_allclose(e.potential(pts), ref, rtol=1e-13)
    assert np.any(r < a) and np.any(r > a)


@pytest.mark.parametrize("body_point", [[0.0, 0.0, 0.0], [0.5, 0.2, -0.1],
                                        [-0.3, 0.5, 0.3], [0.9, 0.1, 0.05]])
def test_ellipsoid_interior_against_the_poisson_integral(body_point):
    e = HomogeneousEllipsoid(AXES, density=1.3, angle=ANGLE, center=CENTER)
    x = CENTER + e.rotation @ np.asarray(body_point)
    assert e.inside(x[None])[0]
    ref = _ray_potential(x, AXES, ANGLE, CENTER, 1.3)
    assert e.potential(x[None])[0] == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("offset", [[2.0, 0.3, -0.4], [0.2, 1.6, 0.5], [-0.4, 0.1, 1.3],
                                    [6.0, -5.0, 3.0]])
def test_ellipsoid_exterior_against_the_poisson_integral(offset):
    e = HomogeneousEllipsoid(AXES, density=1.3, angle=ANGLE, center=CENTER)
    x = CENTER + np.asarray(offset)
    assert not e.inside(x[None])[0]
    ref = _volume_potential(x, AXES, ANGLE, CENTER, 1.3)
    assert e.potential(x[None])[0] == pytest.approx(ref, rel=1e-10)


def test_ellipsoid_confocal_root_continuity_and_laplacian():
    e = HomogeneousEllipsoid(AXES, density=1.0, angle=ANGLE, center=CENTER)
    rng = np.random.default_rng(4)
    pts = CENTER + rng.normal(size=(50, 3)) * 0.9
    body = e.body_coordinates(pts)
    lam = confocal_lambda(AXES, body)
    out = ((body / np.array(AXES)) ** 2).sum(1) > 1
    assert out.sum() > 10 and (~out).sum() > 3
    np.testing.assert_allclose((body[out] ** 2 / (np.array(AXES) ** 2 + lam[out, None]))
                               .sum(1), 1.0, rtol=1e-13)
    assert np.all(lam[~out] == 0) and np.all(lam[out] > 0)
    # continuity of the potential across the surface
    u = rng.normal(size=(20, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    surf = u * np.array(AXES)
    for eps in (1e-7,):
        inner = CENTER + (surf * (1 - eps)) @ e.rotation.T
        outer = CENTER + (surf * (1 + eps)) @ e.rotation.T
        np.testing.assert_allclose(e.potential(inner), e.potential(outer), rtol=1e-6)
    # Lap Phi = 4 pi rho inside, 0 outside (second differences, h = 1e-3)
    h = 1e-3
    for p, want in ((CENTER + e.rotation @ [0.2, 0.1, 0.1], 4 * np.pi),
                    (CENTER + [1.7, -0.6, 0.9], 0.0)):
        lap = sum((e.potential((p + h * d)[None])[0] - 2 * e.potential(p[None])[0]
                   + e.potential((p - h * d)[None])[0]) / h**2 for d in np.eye(3))
        assert lap == pytest.approx(want, abs=1e-4)


def test_ellipsoid_rejects_unsorted_axes():
    with pytest.raises(ValueError, match="a >= b >= c"):
        HomogeneousEllipsoid((0.8, 1.0, 0.6), density=1.0)
