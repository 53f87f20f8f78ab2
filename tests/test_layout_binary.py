"""The binary layout (paper Secs. III A-B, Eqs. 25-38 and 58-66; cfframe.layout).

Checked against independent constructions: the frame against a rotation built by hand;
the lag angle and the ellipsoid fit against particle sets with known axes and
orientation; the overlap weight against Eq. 61 as printed (inside both ellipsoids), its
limits, its continuity and smoothness across the surfaces and its unavoidable jump where
the surfaces cross; the close-configuration rescaling against the surface point it must
move; membership through the previous frame for stars in contact, and the binary ->
single switch on the neck density.
"""

from __future__ import annotations

import numpy as np
import pytest

from cfframe.interfaces import Body, Layout
from cfframe.layout import (
    LayoutOptions,
    binary_frame,
    binary_layout,
    ellipsoid_measure,
    fit_ellipsoid,
    lag_angle,
    layout_from_tree,
    layout_row,
    layout_to_tree,
    neck_ratio,
    overlap_weight,
    particle_layout,
    to_frame,
)


def ellipsoid_lattice(axes, angle, center, spacing=0.25):
    """Points of a cubic lattice (centred on the origin, so symmetric under X -> -X and
    Y -> -Y) inside the ellipsoid ``axes``, rotated by ``angle`` about z and shifted."""
    a, b, c = axes
    g = np.arange(-np.ceil(a / spacing), np.ceil(a / spacing) + 1) * spacing
    X, Y, Z = (v.ravel() for v in np.meshgrid(g, g, g, indexing="ij"))
    inside = (X / a) ** 2 + (Y / b) ** 2 + (Z / c) ** 2 <= 1.0
    X, Y, Z = X[inside], Y[inside], Z[inside]
    ca, sa = np.cos(angle), np.sin(angle)
    return np.stack([X * ca - Y * sa, X * sa + Y * ca, Z], 1) + np.asarray(center, float)


def test_frame_puts_the_centres_on_the_x_axis_at_plus_minus_half_the_separation():
    c1, c2 = np.array([3.0, -1.0, 0.0]), np.array([-2.0, 4.0, 0.0])
    angle, center = binary_frame(c1, c2)
    R = np.hypot(*(c2 - c1)[:2])
    np.testing.assert_allclose(to_frame(np.stack([c1, c2]), angle, center),
                               [[-R / 2, 0, 0], [R / 2, 0, 0]], atol=1e-14)
    # the frame is a rotation about z through the midpoint: distances are kept
    p = np.random.default_rng(0).normal(size=(50, 3)) * 5
    q = to_frame(p, angle, center)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), np.linalg.norm(p - center, axis=1))
    # and it is Eqs. 27-28 (a rotation by -phi' of x - x_CoM)
    rot = np.array([[np.cos(angle), np.sin(angle), 0], [-np.sin(angle), np.cos(angle), 0],
                    [0, 0, 1]])
    np.testing.assert_allclose(q, (p - center) @ rot.T, atol=1e-13)


@pytest.mark.parametrize("phi", [0.0, 0.3, -1.2, 1.5])
def test_lag_angle_and_ellipsoid_of_a_rotated_ellipsoid(phi):
    axes = (3.0, 2.0, 1.0)
    x = ellipsoid_lattice(axes, phi, (0, 0, 0))
    m = np.ones(len(x))
    assert lag_angle(x, m) == pytest.approx(phi, abs=1e-12)
    fitted, F0 = fit_ellipsoid(x, phi)
    # the extents are those of the lattice points: within one spacing of the true axes
    assert np.all(fitted <= np.array(axes) * F0 + 1e-12)
    np.testing.assert_allclose(fitted, axes, atol=0.25 * 1.2)
    assert 1.0 <= F0 < 1.1
    # every particle inside, one on the surface (Eq. 38)
    lay = Layout(bodies=(Body(np.zeros(3), 3.0, 3.0, axes=fitted, angle=phi),
                         Body(np.array([100.0, 0, 0]), 1.0, 1.0, axes=np.ones(3))),
                 frame_angle=0.0, frame_center=np.array([50.0, 0, 0]))
    f = ellipsoid_measure(x, lay, 0)
    assert f.max() == pytest.approx(1.0, abs=1e-12)


def two_ellipsoids(d=4.0, axes=(2.6, 1.5, 1.0), phis=(0.2, -0.3)):
    return Layout(bodies=(Body(np.array([-d / 2, 0.0, 0.0]), 2.0, 2.0, axes=np.array(axes),
                               angle=phis[0]),
                          Body(np.array([d / 2, 0.0, 0.0]), 2.0, 2.0, axes=np.array(axes),
                               angle=phis[1])),
                  frame_angle=0.0, frame_center=np.zeros(3))


def test_overlap_weight_is_eq_61_inside_both_and_one_or_zero_inside_one():
    lay = two_ellipsoids()
    p = np.random.default_rng(1).uniform(-3, 3, size=(20000, 3))
    p[:, 2] *= 0.3
    f1, f2 = ellipsoid_measure(p, lay, 0), ellipsoid_measure(p, lay, 1)
    w = overlap_weight(f1, f2)
    assert np.all((w >= 0) & (w <= 1))
    lens = (f1 < 1) & (f2 < 1)
    assert lens.sum() > 100
    eq61 = (1 - f1) ** 3 / ((1 - f1) ** 3 + (1 - f2) ** 3)  # as printed
    np.testing.assert_allclose(w[lens], eq61[lens], rtol=1e-12)
    np.testing.assert_array_equal(w[(f1 < 1) & (f2 >= 1)], 1.0)
    np.testing.assert_array_equal(w[(f2 < 1) & (f1 >= 1)], 0.0)
    # the printed form is singular (its denominator changes sign) outside both
    out = (f1 > 1) & (f2 > 1)
    den = (1 - f1[out]) ** 3 + (1 - f2[out]) ** 3
    assert np.all(den < 0) and np.all(np.isfinite(w[out]))
    # an equal-mass pair mirrored through the plane x' = 0 swaps the shares
    mirror = p * np.array([-1, -1, 1])
    lay_m = two_ellipsoids(phis=(0.2, 0.2))
    wa = overlap_weight(ellipsoid_measure(p, lay_m, 0), ellipsoid_measure(p, lay_m, 1))
    wb = overlap_weight(ellipsoid_measure(mirror, lay_m, 0),
                        ellipsoid_measure(mirror, lay_m, 1))
    np.testing.assert_allclose(wa + wb, 1.0, atol=1e-12)


def test_overlap_weight_is_smooth_across_the_surfaces_and_jumps_only_where_they_cross():
    """Along lines crossing a surface away from the crossing curve the weight's first
    differences fall like the step (C^1 at least; the cube makes it C^2); where both
    surfaces meet, the weight along the two surfaces' normals tends to 1 and to 0."""
    lay = two_ellipsoids()
    rng = np.random.default_rng(2)
    b = lay.bodies[0]
    for _ in range(20):
        # a point on star 1's surface, away from the other star's surface
        th, ph = rng.uniform(0.3, 2.8), rng.uniform(0, 2 * np.pi)
        n = np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])
        X = n * b.axes / np.linalg.norm(n)
        c, s = np.cos(b.angle), np.sin(b.angle)
        on = b.center + np.array([X[0] * c - X[1] * s, X[0] * s + X[1] * c, X[2]])
        f2 = ellipsoid_measure(on[None], lay, 1)[0]
        if abs(f2 - 1) < 0.2:
            continue
        radial = (on - b.center) / np.linalg.norm(on - b.center)
        slopes = []
        for eps in (1e-2, 5e-3):
            t = np.linspace(-4 * eps, 4 * eps, 9)
            pts = on + t[:, None] * radial
            w = overlap_weight(ellipsoid_measure(pts, lay, 0), ellipsoid_measure(pts, lay, 1))
            slopes.append(np.abs(np.diff(w)).max() / eps)
        # a jump would give slope ~ 1/eps; C^1 gives slope -> 0 at least like eps
        assert slopes[1] <= 0.6 * slopes[0] + 1e-12
    # where the surfaces cross: a point on both, approached from the two "only" regions
    lay2 = two_ellipsoids(phis=(0.0, 0.0))
    a, bb = lay2.bodies[0].axes[:2]
    # in the x-y plane, the crossing of (x + 2)^2/a^2 + y^2/b^2 = 1 with its mirror: x = 0
    y0 = bb * np.sqrt(1 - (2.0 / a) ** 2)
    cross = np.array([0.0, y0, 0.0])
    inside1 = cross + [-1e-6, 0, 0] - [0, 1e-9, 0]
    w = overlap_weight(ellipsoid_measure(np.stack([cross + [-1e-5, 1e-7, 0],
                                                   cross + [1e-5, 1e-7, 0]]), lay2, 0),
                       ellipsoid_measure(np.stack([cross + [-1e-5, 1e-7, 0],
                                                   cross + [1e-5, 1e-7, 0]]), lay2, 1))
    assert w[0] == 1.0 and w[1] == 0.0  # either side of x' = 0 just outside the lens
    assert overlap_weight(np.array([1.0]), np.array([1.0]))[0] == 0.5
    del inside1


def test_close_configuration_rescaling_moves_the_surface_to_three_quarters_R():
    """An ellipsoid reaching beyond 3R/4 towards its companion (Eqs. 65-66) has its
    surface there at exactly 3R/4 from its centre; its far side is untouched and f is
    continuous across x' = 0."""
    R = 4.0
    lay = two_ellipsoids(d=R, axes=(3.6, 1.5, 1.0), phis=(0.0, 0.0))
    c1 = lay.bodies[0].center
    # star 1 at x' = -2 reaches to x' = 1.6 (> R/4 = 1 across the plane)
    near = c1 + np.array([[0.75 * R, 0, 0]])
    far = c1 - np.array([[3.6, 0, 0]])
    assert ellipsoid_measure(near, lay, 0)[0] == pytest.approx(1.0, abs=1e-12)
    assert ellipsoid_measure(far, lay, 0)[0] == pytest.approx(1.0, abs=1e-12)
    x = np.array([[-1e-9, 0.3, 0.2], [1e-9, 0.3, 0.2]])
    f = ellipsoid_measure(x, lay, 0)
    assert abs(f[1] - f[0]) < 1e-8
    # star 2 the same by symmetry, to the other side
    assert ellipsoid_measure(lay.bodies[1].center - [[0.75 * R, 0, 0]], lay, 1)[0] \
        == pytest.approx(1.0, abs=1e-12)
    # an ellipsoid within 3R/4 is not touched
    lay_n = two_ellipsoids(d=R, axes=(2.9, 1.5, 1.0), phis=(0.0, 0.0))
    assert ellipsoid_measure(c1 + [[2.9, 0, 0]], lay_n, 0)[0] == pytest.approx(1.0)


def star_particles(center, radius=2.0, spacing=0.25, stretch=(1.0, 1.0, 1.0), phi=0.0):
    """A lattice star with rho_* = 1 - (r/R)^2 (positive inside) and h = spacing."""
    x = ellipsoid_lattice(tuple(radius * s for s in stretch), phi, center, spacing)
    rel = x - np.asarray(center)
    c, s = np.cos(phi), np.sin(phi)  # into the star's own axes
    own = np.stack([rel[:, 0] * c + rel[:, 1] * s, -rel[:, 0] * s + rel[:, 1] * c, rel[:, 2]], 1)
    rho = np.maximum(1.0 - (np.linalg.norm(own / np.asarray(stretch), axis=1) / radius) ** 2,
                     1e-3)
    return x, np.full(len(x), spacing**3) * rho, np.full(len(x), spacing), rho


def pair(d, **kw):
    a = star_particles([-d / 2, 0.0, 0.0], **kw)
    b = star_particles([d / 2, 0.0, 0.0], **kw)
    return tuple(np.concatenate([u, v]) for u, v in zip(a, b)), len(a[0])


def test_detached_pair_gets_frame_axes_and_exact_one_zero_weights():
    (x, m, h, rho), n1 = pair(6.0, stretch=(1.2, 1.0, 0.8))
    ids = np.arange(len(x))
    lay = particle_layout(x, m, h, rho, ids=ids)
    assert lay.kind == "binary" and lay.separation == pytest.approx(6.0)
    assert lay.frame_angle == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(lay.bodies[0].center, [-3, 0, 0], atol=1e-12)
    np.testing.assert_allclose(lay.bodies[0].axes, [2.4, 2.0, 1.6], atol=0.3)
    np.testing.assert_array_equal(lay.bodies[0].weights[:n1], 1.0)
    np.testing.assert_array_equal(lay.bodies[0].weights[n1:], 0.0)
    np.testing.assert_array_equal(lay.bodies[0].weights + lay.bodies[1].weights, 1.0)
    assert lay.neck_ratio == 0.0
    row = layout_row(lay)
    assert row["layout_bodies"] == 2 and row["layout_separation"] == pytest.approx(6.0)
    np.testing.assert_allclose(row["layout_centers"], [[-3, 0, 0], [3, 0, 0]], atol=1e-12)
    back = layout_from_tree(layout_to_tree(lay))
    assert back.neck_ratio == lay.neck_ratio and not back.merged
    np.testing.assert_array_equal(back.bodies[1].weights, lay.bodies[1].weights)


def test_stars_in_contact_stay_two_through_the_previous_frame_then_merge():
    """Stars whose supports touch are one body to the detector; after a binary layout
    they stay two (members by the sign of x' in the previous frame) until the neck
    density reaches merge_neck_ratio of the peaks; the merged body stays one."""
    (x0, m0, h0, rho0), _ = pair(6.0)
    prev = particle_layout(x0, m0, h0, rho0)
    assert prev.kind == "binary"
    (x, m, h, rho), n1 = pair(3.6)  # surfaces overlap by 0.4: a lens of the ellipsoids
    assert particle_layout(x, m, h, rho).kind == "single"  # no history: one body
    lay = particle_layout(x, m, h, rho, previous=prev)
    assert lay.kind == "binary"
    np.testing.assert_allclose(lay.bodies[0].center[0], -((x[:, 0] < 0) * m * x[:, 0]).sum()
                               / -((x[:, 0] < 0) * m).sum(), rtol=1e-12)
    w = lay.bodies[0].weights
    # shared (beyond a share of 1e-3: a particle just outside its own ellipsoid has
    # e_2^3 / (e_1^3 + e_2^3) ~ 1e-6 of the other) only near the plane between them; the
    # equal pair splits the mass equally
    shared = (w > 1e-3) & (w < 1 - 1e-3)
    assert shared.any() and np.abs(x[shared, 0]).max() < 1.0
    np.testing.assert_allclose(w[x[:, 0] < -1.0], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(w[x[:, 0] > 1.0], 0.0, rtol=0, atol=1e-12)
    assert (m * w).sum() == pytest.approx((m * (1 - w)).sum(), rel=1e-12)
    assert 0 < lay.neck_ratio < 0.5  # measured 0.234: the particles at |x'| < h
    # deep overlap: the neck is as dense as the cores -> one merged body, for ever
    (xc, mc, hc, rhoc), _ = pair(1.0)
    merged = particle_layout(xc, mc, hc, rhoc, previous=lay)
    assert merged.kind == "merged" and len(merged.bodies) == 1
    # the remnant's own ellipsoid: long along the line of the former centres (x)
    a, b, c = merged.bodies[0].axes
    assert a > 1.1 * b and merged.bodies[0].angle == pytest.approx(0.0, abs=1e-9)
    assert np.all(ellipsoid_measure(xc, Layout(bodies=(merged.bodies[0],
                                                       Body(np.array([1e3, 0, 0]), 1, 1,
                                                            axes=np.ones(3))),
                                               frame_center=np.array([500.0, 0, 0])),
                                    0) <= 1 + 1e-12)
    assert particle_layout(x0, m0, h0, rho0, previous=merged).kind == "merged"
    # the threshold is an option: above 1 a binary never merges on the neck
    keep = particle_layout(xc, mc, hc, rhoc, previous=lay,
                           options=LayoutOptions(merge_neck_ratio=2.0))
    assert keep.kind == "binary"


def test_neck_ratio_definition():
    x = np.array([-3.0, -0.1, 0.05, 3.0])
    rho = np.array([2.0, 0.4, 0.6, 1.5])
    assert neck_ratio(x, rho, x > 0, 0.2) == pytest.approx(0.6 / 1.5)
    assert neck_ratio(x, rho, x > 0, 0.01) == 0.0
    assert np.isnan(neck_ratio(x, None, x > 0, 0.2))


def test_binary_layout_of_a_lagging_pair():
    """Two elongated stars each rotated by its own lag angle in a frame turned by 0.7:
    the frame angle, the lag angles (relative to the frame) and the axes come back."""
    rot = 0.7
    d = 7.0
    e = np.array([np.cos(rot), np.sin(rot), 0.0])
    a = star_particles(-d / 2 * e, stretch=(1.3, 1.0, 0.8), phi=rot + 0.25)
    b = star_particles(d / 2 * e, stretch=(1.3, 1.0, 0.8), phi=rot + 0.25)
    x, m, h, rho = (np.concatenate([u, v]) for u, v in zip(a, b))
    member_2 = np.r_[np.zeros(len(a[0]), bool), np.ones(len(b[0]), bool)]
    lay = binary_layout(x, m, h, rho, member_2)
    assert lay.frame_angle == pytest.approx(rot, abs=1e-9)
    for body in lay.bodies:
        # the lattice is symmetric in the star's own axes, up to the density weights
        assert body.angle == pytest.approx(0.25, abs=1e-9)
        np.testing.assert_allclose(body.axes, [2.6, 2.0, 1.6], atol=0.35)
