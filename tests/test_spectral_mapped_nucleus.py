"""Spectral solver with a surface-fitted (ellipsoidal) nucleus, ``nucleus_shape``.

(a) ``"sphere"`` is today's path bit for bit (asserted against the default, explicitly);
(b) an ellipsoid with all axes equal to the surface radius reproduces the sphere to
    round-off (the mapping degenerates to the identity);
(c) the homogeneous ellipsoid 1 : 0.8 : 0.6, lag 0.2, M/R = 1e-14: the density jump lies on
    the nucleus boundary and the error converges geometrically (numbers in the docstrings);
(d) Poisson with a smooth source (an off-centre Plummer potential) on the mapped domains,
    values at the nodes, gradients at the nodes and at points: geometric convergence;
(e) checkpoint round trip (describe -> discretization_from_state);
plus the closed-form mapping derivatives against finite differences, exact volume weights,
and the refusals.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from cfframe_eos.polytrope import Polytrope, PolytropeOptions
from cfframe_spectral.discretization import SpectralDiscretization
from cfframe_spectral.mapped import EllipsoidSurface, MappedNucleus
from cfframe_spectral.solver import SpectralSolver

from cfframe.interfaces import Body, Layout, MatterSample

sys.path.insert(0, str(Path(__file__).parent))
import test_binary_weak_field as wf  # noqa: E402
from _spectral_tov_reference import exact_sampler, isotropic_tov  # noqa: E402

TOV = isotropic_tov(k=100.0, gamma=2.0, rho_c=1.28e-3)
EOS = Polytrope(PolytropeOptions(gamma=2.0, k=100.0))
AXES = (1.0, 0.8, 0.6)


def _tov_layout(symmetry="none", axes=None, angle=0.0, frame_angle=0.0):
    return Layout(bodies=(Body(center=np.zeros(3), surface_radius=TOV.radius,
                               support_radius=TOV.radius,
                               axes=None if axes is None else np.asarray(axes, float),
                               angle=angle),), symmetry=symmetry, frame_angle=frame_angle)


def _fields(metric, pts):
    at = metric.at(pts)
    return np.concatenate([at.lapse, at.conformal_factor])


def _probe_points(n=300, scale=1.0, seed=3):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3)) * scale
    pts[0] = 0.0
    return pts


# ------------------------------------------------------------------------ (a), (b)
def test_sphere_is_todays_path_bit_for_bit():
    """nucleus_shape = "sphere" given explicitly == the default options, bit for bit, on the
    OV star (3D grid): the same nodes, the same fields at points, the same ADM mass, and
    no mapping anywhere."""
    opts = dict(n_r=11, n_theta=7, n_phi=8)
    default = SpectralSolver(SpectralSolver.Options(**opts))
    sphere = SpectralSolver(SpectralSolver.Options(nucleus_shape="sphere", **opts))
    layout = _tov_layout(axes=(9.0, 8.0, 7.0), angle=0.4)  # axes must be ignored
    d0 = default.domain_sets(layout)[0].discretization
    d1 = sphere.domain_sets(layout)[0].discretization
    assert d0.mapped is None and d1.mapped is None
    np.testing.assert_array_equal(d0.nodes, d1.nodes)
    np.testing.assert_array_equal(d0.volume_weights, d1.volume_weights)
    assert d0.describe() == d1.describe() and "nucleus_shape" not in d1.describe()
    m0 = default.solve(exact_sampler(TOV), EOS, layout)
    m1 = sphere.solve(exact_sampler(TOV), EOS, layout)
    pts = _probe_points(scale=TOV.radius)
    np.testing.assert_array_equal(_fields(m0, pts), _fields(m1, pts))
    np.testing.assert_array_equal(m0.at(pts).d_lapse, m1.at(pts).d_lapse)
    assert m0.globals["adm_mass_surface"] == m1.globals["adm_mass_surface"]
    assert m0.record.iterations == m1.record.iterations
    # and the sphere's solve and gradient are the spherical pipeline itself, spelled out:
    # angular analysis -> per-l Green's matrices -> synthesis (no mapped code involved)
    src = exact_sampler(TOV)(d1.nodes).rho_star[None]
    C = d1._analyse(src, 1)
    explicit = d1._synthesise(d1._apply_green(C, 1), 1) * d1.scale**2
    np.testing.assert_array_equal(d1.solve_poisson(src), explicit)
    syn = d1.ops.synthesis[1]
    DC = d1._radial_op(d1.ops.d_dr, C, 1)
    OC = d1._radial_op(d1.ops.over_r, C, 1)
    R, k, nb = C.shape
    g = DC.reshape(R * k, nb) @ syn["grad_r"] + OC.reshape(R * k, nb) @ syn["grad_o"]
    g = g.reshape(R, k, 3, d1.n_ang).transpose(1, 0, 3, 2).reshape(k, -1, 3) / d1.scale
    np.testing.assert_array_equal(d1.gradient(src), g)


@pytest.mark.parametrize("symmetry", ["none", "equatorial"])
def test_round_ellipsoid_is_the_sphere_to_round_off(symmetry):
    """Axes all equal to the surface radius (any lag angle): the mapping is the identity,
    the geometric terms vanish to round-off, GMRES stops at its start G s, and the OV
    solve agrees with the spherical nucleus to ~1e-15 (measured 2e-16 in N, A)."""
    opts = dict(n_r=11, n_theta=7, n_phi=8)
    sphere = SpectralSolver(SpectralSolver.Options(**opts))
    ell = SpectralSolver(SpectralSolver.Options(nucleus_shape="ellipsoid", **opts))
    layout = _tov_layout(symmetry, axes=np.full(3, TOV.radius), angle=0.7)
    ds = sphere.domain_sets(layout)[0].discretization
    de = ell.domain_sets(layout)[0].discretization
    assert de.mapped is not None
    np.testing.assert_allclose(de.nodes, ds.nodes, rtol=0, atol=1e-14 * TOV.radius)
    np.testing.assert_allclose(de.volume_weights, ds.volume_weights, rtol=1e-13)
    for c in de.mapped.c:
        assert np.abs(c).max() < 1e-12 * max(1.0, np.abs(de.mapped.c[4]).max())
    m0 = sphere.solve(exact_sampler(TOV), EOS, layout)
    m1 = ell.solve(exact_sampler(TOV), EOS, layout)
    pts = _probe_points(scale=TOV.radius)
    if symmetry == "equatorial":
        pts[:, 2] = np.abs(pts[:, 2])
    f0, f1 = _fields(m0, pts), _fields(m1, pts)
    print(np.abs(f0 - f1).max())
    assert np.abs(f0 - f1).max() < 1e-13
    g0, g1 = m0.at(pts).d_lapse, m1.at(pts).d_lapse
    assert np.abs(g0 - g1).max() < 1e-13 * np.abs(g0).max() * 10
    assert m1.globals["adm_mass_surface"] == pytest.approx(m0.globals["adm_mass_surface"],
                                                           rel=1e-13)


# ------------------------------------------------------------------------ mapping
@pytest.mark.parametrize("domain", [0, 1])
def test_closed_form_mapping_derivatives(domain):
    """grad xi and Lap xi of the nucleus (xi = sqrt(y^T Q y)) and of the blended first
    shell against central differences (h = 1e-4: truncation ~1e-8)."""
    ops = SpectralDiscretization(np.zeros(3), 1.0, n_r=9, n_theta=5, n_phi=6).ops
    mp = MappedNucleus(ops, EllipsoidSurface(AXES, 0.2))
    rng = np.random.default_rng(0)
    n = rng.normal(size=(20, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    R = mp.surface.radius(n)
    t = rng.uniform(0.2, 0.9, 20)
    r = t * R if domain == 0 else R + t * (2.0 - R)
    y = r[:, None] * n
    xi, g, lap = mp.xi_and_gradient(y, domain)
    h = 1e-4
    fd_g = np.zeros_like(g)
    fd_lap = -6.0 * xi
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        p, m = mp.xi_and_gradient(y + e, domain)[0], mp.xi_and_gradient(y - e, domain)[0]
        fd_g[:, i] = (p - m) / (2 * h)
        fd_lap += p + m
    fd_lap /= h * h
    np.testing.assert_allclose(g, fd_g, atol=1e-7)
    np.testing.assert_allclose(lap, fd_lap, atol=2e-5 * np.abs(lap).max())
    # the mapped nodes sit on the right coordinate surfaces
    np.testing.assert_allclose(mp.xi_and_gradient(y, domain)[0],
                               t if domain == 0 else 2 * t - 1, atol=1e-14)


def test_volume_weights_of_the_mapped_domains():
    """Nucleus + first shell weights sum to the ball of radius 2 exactly (the ellipsoid's
    R^3 cancels between them: 1.6e-15); the nucleus alone gives the ellipsoid's volume
    4 pi abc / 3 to the angular quadrature of R^3, geometric in n_phi: -2.8e-6, -4.6e-8,
    6e-13 at n_phi = 12, 16, 24 (17 x 13)."""
    vol = 4 * np.pi / 3 * np.prod(2.5 * np.array(AXES))
    ball = 4 * np.pi / 3 * (2 * 2.5) ** 3
    rel = []
    for n_phi in (12, 16, 24):
        d = SpectralDiscretization(np.array([1.0, 2.0, 0.0]), 2.5, n_r=17, n_theta=13,
                                   n_phi=n_phi, symmetry="equatorial",
                                   nucleus_shape="ellipsoid", axes=2.5 * np.array(AXES),
                                   angle=0.2)
        w = d.volume_weights.reshape(d.R, d.n_ang)
        n = d.ops.n_r
        assert w[:2 * n].sum() == pytest.approx(ball, rel=1e-14)
        rel.append(abs(w[:n].sum() / vol - 1))
    print(rel)
    assert rel[0] < 5e-6 and rel[1] < 1e-7 and rel[2] < 1e-11, rel
    # every nucleus node is inside (or on) the ellipsoid, every shell node outside
    e = wf.HomogeneousEllipsoid(tuple(2.5 * np.array(AXES)), 1.0, angle=0.2,
                                center=np.array([1.0, 2.0, 0.0]))
    body = ((e.body_coordinates(d.nodes) / np.array(e.axes)) ** 2).sum(1).reshape(d.R, -1)
    assert body[:n - 1].max() < 1 and abs(body[n - 1] - 1).max() < 1e-13
    assert body[n + 1:2 * n].min() > 1


# ------------------------------------------------------------------------ (d) Poisson
X0 = np.array([0.3, 0.2, 0.0])


def plummer(p):
    return 1.0 / np.sqrt(1.0 + ((p - X0) ** 2).sum(1))


def plummer_source(p):
    return -3.0 * (1.0 + ((p - X0) ** 2).sum(1)) ** -2.5


def plummer_gradient(p):
    return -(p - X0) * (1.0 + ((p - X0) ** 2).sum(1))[:, None] ** -1.5


@pytest.mark.parametrize("symmetry", ["none", "equatorial"])
def test_mapped_poisson_converges_geometrically(symmetry):
    """Lap u = -3 (1 + |x - x0|^2)^(-5/2), u = (1 + |x - x0|^2)^(-1/2), x0 = (0.3, 0.2, 0),
    on a nucleus fitted to the ellipsoid 1 : 0.8 : 0.6 (lag 0.2), n_r = n_phi = n.  Max
    errors (equatorial, n = 9, 13, 17, 21): nodes 5.2e-4, 3.8e-5, 3.5e-6, 3.2e-7;
    gradient at the nodes 8.7e-3, 1.5e-3, 2.1e-4, 2.6e-5; values and gradients at 500
    points in |x| < 2.5 2.2e-3, 3.4e-4, 2.7e-5, 6.5e-6 (no symmetry: within 20 % of
    these).  Fitted -0.27 dex per point at the nodes; GMRES 20 iterations at every n."""
    ns = (9, 13, 17, 21)
    err, gerr, perr, its = [], [], [], []
    rng = np.random.default_rng(0)
    pts = rng.uniform(-2.5, 2.5, (500, 3))
    pts[0] = 0.0
    if symmetry == "equatorial":
        pts[:, 2] = np.abs(pts[:, 2])
    for n in ns:
        nt = n if symmetry == "none" else (n + 1) // 2 + 2
        d = SpectralDiscretization(np.zeros(3), 1.0, n_r=n, n_theta=nt, n_phi=n,
                                   symmetry=symmetry, nucleus_shape="ellipsoid", axes=AXES,
                                   angle=0.2)
        u = d.solve_poisson(plummer_source(d.nodes))
        err.append(np.abs(u - plummer(d.nodes)).max())
        gerr.append(np.abs(d.gradient(u) - plummer_gradient(d.nodes)).max())
        v, g = d.evaluator(u).evaluate(pts)
        perr.append(max(np.abs(v[0] - plummer(pts)).max(),
                        np.abs(g[0] - plummer_gradient(pts)).max()))
        its.append(d.mapped.last_iterations[0])
    print(err, gerr, perr, its)
    for e in (err, gerr, perr):
        s = np.diff(np.log10(e)) / np.diff(ns)
        assert np.all(s < -0.15), (e, s)
        assert np.polyfit(ns, np.log10(e), 1)[0] < -0.2, e
    assert err[-1] < 1e-6 and perr[-1] < 2e-5
    assert max(its) <= 30


def test_mapped_poisson_vector_batch_with_odd_parity():
    """The gradient of the Plummer potential as a vector batch under equatorial symmetry
    (its z component odd in z: the l + m odd harmonics), Lap d_i u = 15 (x - x0)_i
    (1 + |x - x0|^2)^(-7/2), on a strongly flattened nucleus (1 : 0.9 : 0.4, lag -0.5)
    at 17 x 11 x 16: max errors measured 8.8e-6, 6.1e-6, 4.3e-6 (x, y, z), 41 GMRES
    iterations (20 for 1 : 0.8 : 0.6)."""
    d = SpectralDiscretization(np.zeros(3), 1.0, n_r=17, n_theta=11, n_phi=16,
                               symmetry="equatorial", nucleus_shape="ellipsoid",
                               axes=(1.0, 0.9, 0.4), angle=-0.5)
    p = d.nodes
    u = plummer_gradient(p).T
    s = (15.0 * (p - X0) * (1.0 + ((p - X0) ** 2).sum(1))[:, None] ** -3.5).T
    sol = d.solve_poisson(s, vector=True)
    err = np.abs(sol - u).max(axis=1)
    print(err, d.mapped.last_iterations)
    assert err.max() < 1.5e-5, err
    assert max(d.mapped.last_iterations) <= 60


# ------------------------------------------------------------------------ (c) ellipsoid
def ellipsoid_errors(resolutions, shape="ellipsoid"):
    """max |nu - Phi| / |Phi(0)| at the 400 points of ``test_binary_weak_field`` and
    M_ADM / M - 1, the homogeneous ellipsoid as one body, per (n_r, n_theta, n_phi)."""
    e = wf.ELLIPSOID

    def sampler(points, weights=None):
        return MatterSample(e.density_at(points), np.full(len(points), wf.K_EQ),
                            np.zeros((len(points), 3)))

    layout = Layout(bodies=(Body(center=e.center, surface_radius=e.axes[0],
                                 support_radius=e.axes[0], axes=np.array(e.axes),
                                 angle=e.angle),), symmetry="equatorial")
    rng = np.random.default_rng(1)
    n = 400
    pts = rng.normal(size=(n, 3))
    pts /= np.linalg.norm(pts, axis=1)[:, None]
    pts *= 2.0 * e.axes[0] * rng.uniform(0, 1, n)[:, None] ** (1 / 3)
    pts[:, 2] = np.abs(pts[:, 2])
    exact = e.potential(pts)
    scale = abs(float(e.potential(e.center[None])[0]))
    err, mass = [], []
    for n_r, n_theta, n_phi in resolutions:
        solver = SpectralSolver(SpectralSolver.Options(
            n_r=n_r, n_theta=n_theta, n_phi=n_phi, nucleus_shape=shape, **wf.WEAK))
        m = solver.solve(sampler, wf.EOS, layout)
        assert m.record.converged
        err.append(float(np.abs(wf.lapse_log(m, pts) - exact).max() / scale))
        mass.append(m.globals["adm_mass_surface"] / e.mass - 1.0)
    return np.array(err), np.array(mass)


#: the spherical-nucleus baseline of test_binary_weak_field (recorded there)
BASELINE = np.array([1.52e-2, 9.97e-3, 5.06e-3, 3.25e-3, 2.67e-3])


def test_ellipsoid_fitted_nucleus_on_the_ladder():
    """The ladder 9x7x6 ... 25x17x16, nucleus on the ellipsoid:

    =========  =========  ===========  ==============
    rung       error      M_ADM / M-1  sphere (base)
    =========  =========  ===========  ==============
    9x7x6      7.73e-3    -2.1e-3      1.52e-2
    13x9x8     2.47e-3    +2.5e-4      9.97e-3
    17x13x12   2.84e-4    +1.6e-5      5.06e-3
    21x15x14   6.37e-5    +2.5e-6      3.25e-3
    25x17x16   3.96e-5    +3.4e-7      2.67e-3
    =========  =========  ===========  ==============

    67x below the baseline at the finest rung, a reduction of 195 over the ladder (the
    baseline: 5.7).  The ladder's n_phi sets the limit (m <= (n_phi - 1)/2, and the
    ellipsoid has even m only, so 14 -> 16 adds nothing): see the next test."""
    labels = ("9x7x6", "13x9x8", "17x13x12", "21x15x14", "25x17x16")
    res = [tuple(int(v) for v in k.split("x")) for k in labels]
    err, mass = ellipsoid_errors(res)
    print(err, mass)
    assert np.all(err < BASELINE), err
    assert err[-1] < 1e-4 and err[-1] < BASELINE[-1] / 30, err
    assert err[0] / err[-1] > 100, err
    assert np.abs(mass[2:]).max() < 3e-5, mass


def test_ellipsoid_fitted_nucleus_converges_geometrically_in_phi():
    """17 x 13 x n_phi, n_phi = 8, 12, 16, 20, 24, 28 (even m_max = 2 ... 12):
    errors 2.47e-3, 2.84e-4, 3.96e-5, 3.48e-6, 3.30e-7, 4.78e-8 (M_ADM / M - 1 down to
    4e-11): a factor ~9 per two m, fitted -0.236 dex per point of n_phi, the halves
    (8-16, 16-28) -0.224 and -0.243 -- geometric.  (17 x 13 x 20 and 25 x 17 x 20 give
    the same 3.48e-6: n_r and n_theta are converged there.)"""
    nph = np.array([8, 12, 16, 20, 24, 28])
    err, mass = ellipsoid_errors([(17, 13, int(p)) for p in nph])
    print(err, mass)
    lg = np.log10(err)
    slope = np.polyfit(nph, lg, 1)[0]
    first = (lg[2] - lg[0]) / 8.0
    second = (lg[5] - lg[2]) / 12.0
    assert slope < -0.2, (err, slope)
    assert 0.75 < second / first < 1.33, (first, second)  # algebraic would shrink
    assert err[-1] < 1e-7, err
    assert np.abs(mass[-2:]).max() < 1e-9, mass


# ------------------------------------------------------------------------ (e) checkpoint
def test_checkpoint_round_trip_of_a_mapped_discretization():
    """describe() -> discretization_from_state gives the same nodes, weights, solves and
    evaluations bit for bit; the frame angle and the lag add up."""
    solver = SpectralSolver(SpectralSolver.Options(n_r=9, n_theta=6, n_phi=8,
                                                   nucleus_shape="ellipsoid"))
    layout = Layout(bodies=(Body(center=np.array([1.0, -2.0, 0.0]), surface_radius=2.0,
                                 support_radius=2.2, axes=np.array([2.0, 1.7, 1.3]),
                                 angle=0.05),), symmetry="equatorial", frame_angle=0.15)
    d = solver.domain_sets(layout)[0].discretization
    desc = d.describe()
    assert desc["nucleus_shape"] == "ellipsoid" and desc["angle"] == pytest.approx(0.2)
    assert desc["axes"] == [2.0, 1.7, 1.3] and desc["nucleus_radius"] == 2.0
    d2 = solver.discretization_from_state(desc, {})
    np.testing.assert_array_equal(d.nodes, d2.nodes)
    np.testing.assert_array_equal(d.volume_weights, d2.volume_weights)
    assert d2.describe() == desc
    src = plummer_source((d.nodes - d.center) / 2.0)
    u1, u2 = d.solve_poisson(src), d2.solve_poisson(src)
    np.testing.assert_array_equal(u1, u2)
    pts = _probe_points(50, 3.0) + d.center
    pts[:, 2] = np.abs(pts[:, 2])
    for a, b in zip(d.evaluator(u1).evaluate(pts), d2.evaluator(u2).evaluate(pts)):
        np.testing.assert_array_equal(a, b)
    # the same ellipsoid given as frame 0, lag 0.2
    same = Layout(bodies=(Body(center=np.array([1.0, -2.0, 0.0]), surface_radius=2.0,
                               support_radius=2.2, axes=np.array([2.0, 1.7, 1.3]),
                               angle=0.2),), symmetry="equatorial")
    np.testing.assert_allclose(solver.domain_sets(same)[0].discretization.nodes, d.nodes,
                               atol=1e-14)


# ------------------------------------------------------------------------ refusals
def test_refusals():
    with pytest.raises(ValueError, match="spherical"):
        SpectralDiscretization(np.zeros(3), 1.0, n_r=9, symmetry="spherical",
                               nucleus_shape="ellipsoid", axes=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="first shell"):
        SpectralDiscretization(np.zeros(3), 1.0, n_r=9, n_theta=5, n_phi=6,
                               nucleus_shape="ellipsoid", axes=(2.5, 1.0, 1.0))
    with pytest.raises(ValueError, match="semi-axes"):
        SpectralDiscretization(np.zeros(3), 1.0, n_r=9, n_theta=5, n_phi=6,
                               nucleus_shape="ellipsoid", axes=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="nucleus_shape"):
        SpectralDiscretization(np.zeros(3), 1.0, n_r=9, nucleus_shape="cube")


def test_binary_with_ellipsoidal_nuclei():
    """Two weak-field n = 1 polytropes at 3 R (test_binary_weak_field), each on its own
    ellipsoidal set: round axes (= R) give the spherical result (measured 8e-16 of
    max |Phi| apart at 13x9x8, error 4.50e-9 both); enclosing non-fitted ellipsoids
    (1.1 : 1 : 1, lag 0.3, frame angle 0.1) run through the same binary path, with the
    polytrope's surface kink now inside the mapped nucleus: 1.97e-3, 3.99e-4 at 9x7x6,
    13x9x8 (converging, algebraically as for any kink inside a domain)."""
    import dataclasses

    d = 3.0
    lay = wf.binary_layout(wf.centers_at(d))
    tilted = dataclasses.replace(lay, frame_angle=0.1, bodies=tuple(
        dataclasses.replace(b, axes=np.array([1.1, 1.0, 1.0]), angle=0.3)
        for b in lay.bodies))
    pts = wf.probes(d)
    ex = wf.newtonian(d, pts)
    sampler = wf.polytrope_sampler(wf.centers_at(d))
    scale = np.abs(ex).max()
    nu = {}
    for label in ("9x7x6", "13x9x8"):
        for key, shape, layout in (("s", "sphere", lay), ("e", "ellipsoid", lay),
                                   ("t", "ellipsoid", tilted)):
            m = wf.solve("spectral", label, sampler, layout, {"nucleus_shape": shape})
            nu[label, key] = wf.lapse_log(m, pts)
    e13 = np.abs(nu["13x9x8", "e"] - nu["13x9x8", "s"]).max() / scale
    t9 = np.abs(nu["9x7x6", "t"] - ex).max() / scale
    t13 = np.abs(nu["13x9x8", "t"] - ex).max() / scale
    print(e13, t9, t13)
    assert e13 < 1e-12
    assert t13 < 1e-3 and t13 < t9 / 3
