"""Where the stars are: bodies, centres, radii, symmetry (paper Sec. III A, Eqs. 25-38).

Computed from the particles every step and handed to the field solver.  The bodies are
the connected components of the particles' kernel supports (:func:`find_bodies`), so two
separated stars are two bodies and a solver that declares one body refuses them
(:func:`cfframe.fields.check_layout`) instead of solving them as one; a single star is
one body, computed exactly as :func:`single_body` over every particle.

A binary (two bodies) carries the paper's geometry (:func:`binary_layout`):

- the binary frame, Eqs. 25-29 (:func:`binary_frame`, :func:`to_frame`): origin midway
  between the two centres, star 1 on the negative x' axis, star 2 on the positive;
- membership, Sec. III B: once a run is binary, particle a belongs to star 1 if
  x'_a < 0 in the *previous* layout's frame and to star 2 otherwise (so the definition
  is not circular); the first binary layout takes the detector's bodies;
- per star, from its members: centre of mass, tidal-lag angle Phi_q (Eq. 30,
  :func:`lag_angle`), and the triaxial ellipsoid through the members above the density
  cut, enlarged by F_0 to enclose all of them (Eqs. 31-38, :func:`fit_ellipsoid`);
- the overlap weights of the sources (Eqs. 58-61, :func:`overlap_weight`) with the
  close-configuration rescaling (Eqs. 65-66, :func:`ellipsoid_measure`);
- the binary -> single switch (:func:`neck_ratio`): when the density at the neck between
  the stars reaches ``merge_neck_ratio`` of the smaller peak density, the layout becomes
  one body, ``merged``, and stays one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import SceneError
from .interfaces import Body, Layout
from .options import option
from .records import ParticleQuantities, Symmetry

__all__ = ["LayoutOptions", "compute_layout", "particle_layout", "find_bodies", "single_body",
           "binary_layout", "binary_frame", "to_frame", "lag_angle", "fit_ellipsoid",
           "ellipsoid_measure", "overlap_weight", "binary_weights", "neck_ratio",
           "layout_row", "layout_geometry", "layout_to_tree", "layout_from_tree", "layout_changed"]


@dataclass(frozen=True)
class LayoutOptions:
    density_cut: float = option(1e-4, "particles with rho_* below this fraction of the maximum "
                                "do not set the surface radius (paper: rho_min)", min=0.0,
                                max=1.0)
    min_body_mass: float = option(1e-3, "a connected group of particles lighter than this "
                                  "fraction of the total mass (ejecta, stray particles) is "
                                  "attached to the nearest body instead of counted as one",
                                  min=0.0, max=1.0)
    cell_factor: float = option(2.0, "cell size of the body detector in units of the median "
                                "kernel support 2h (supports are rounded up to cells)",
                                min=0.0, min_inclusive=False)
    max_cells_per_axis: int = option(7, "a support wider than this many cells is clipped to "
                                     "it in the body detector (a few huge-h particles cannot "
                                     "link distant bodies or cost time)", min=1)
    merge_neck_ratio: float = option(0.5, "a binary becomes one body when the density at "
                                     "the neck between the stars reaches this fraction of "
                                     "the smaller of their peak densities (above 1: never)",
                                     min=0.0, min_inclusive=False)
    neck_width: float = option(1.0, "half-width of the slab |x'| < w about the plane between "
                               "the stars whose densest particle measures the neck, in "
                               "units of the binary's median smoothing length",
                               min=0.0, min_inclusive=False)


def single_body(positions, masses, smoothing_length, rho_star=None, *, symmetry="none",
                options: LayoutOptions | None = None) -> Body:
    """One body: mass-weighted centre, surface radius (density cut) and support radius.

    Under equatorial or spherical symmetry the particles are the z >= 0 half and the
    centre lies in the z = 0 plane.
    """
    options = options or LayoutOptions()
    x = np.asarray(positions, dtype=float)
    m = np.asarray(masses, dtype=float)
    center = (m[:, None] * x).sum(0) / m.sum()
    if Symmetry.of(symmetry).mirror:
        center[2] = 0.0
    r = np.linalg.norm(x - center, axis=1)
    if rho_star is not None and len(r):
        rho_star = np.asarray(rho_star, dtype=float)
        keep = rho_star >= options.density_cut * rho_star.max()
        surface = float(r[keep].max()) if keep.any() else float(r.max())
    else:
        surface = float(r.max()) if len(r) else 0.0
    support = float((r + 2.0 * np.asarray(smoothing_length)).max()) if len(r) else 0.0
    return Body(center=center, surface_radius=surface, support_radius=support,
                axes=np.full(3, surface))


def _pack(ix, base, span):
    return ((ix[..., 0] - base[0]) * span[1] + (ix[..., 1] - base[1])) * span[2] \
        + (ix[..., 2] - base[2])


def _support_components(x, support, cell, mirror, max_cells):
    """Connected components of the particles' supports, linked through cells.

    The particles are binned into cubic cells of side ``cell``; each occupied cell gets
    the bounding box of its particles' support cubes [x - s, x + s]^3 (s the support
    radius, clipped to ``max_cells / 2`` cells), and two cells are linked when their boxes
    intersect.  Two overlapping supports lie in intersecting boxes, so a body whose
    supports overlap is never split; supports farther apart than about sqrt(3) ``cell``
    are never linked.  Under a mirror a cell whose box reaches below z = 0 also stands at
    its mirror image, so matter links with the image of matter across the plane.  The
    candidate pairs of a cell are the cells within the Chebyshev distance its box can
    reach (a sorted-key lookup), so the cost is a sort of the particles' cell keys plus
    O(cells).  Returns (labels (n,) numbered 0.., number of components, touches (n,) True
    where the particle's support reaches the plane z = 0)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(x)
    s = np.minimum(support, 0.5 * max_cells * cell)
    touches = x[:, 2] - s < 0
    own = np.floor(x / cell).astype(np.int64)
    pad = max_cells + 3
    base = own.min(0) - 2 * pad
    span = own.max(0) - base + 2 * pad + 1
    if mirror:  # room for the images' cells, iz -> -1 - iz
        base[2] = min(base[2], -1 - int(own[:, 2].max()) - 2 * pad)
        span[2] = int(own[:, 2].max()) - base[2] + 2 * pad + 1
    if float(span[0]) * float(span[1]) * float(span[2]) >= 2.0 ** 62:
        # matter spread over an enormous box: one component per distinct far cell is not
        # worth a slower path; fall back to coarser cells covering it
        return _support_components(x, support, 2.0 * cell, mirror, max_cells)
    key = _pack(own, base, span)
    order = np.argsort(key, kind="stable")
    skey = key[order]
    first = np.flatnonzero(np.r_[True, skey[1:] != skey[:-1]])
    cell_of = np.empty(n, dtype=np.int64)
    cell_of[order] = np.cumsum(np.r_[True, skey[1:] != skey[:-1]]) - 1
    m_cells = len(first)
    xo, so = x[order], s[order, None]
    box = np.minimum.reduceat(np.concatenate([xo - so, -(xo + so)], axis=1), first, axis=0)
    lo, hi = box[:, :3], -box[:, 3:]
    idx = own[order][first]
    reach = np.maximum(idx * cell - lo, hi - (idx + 1) * cell).max(1)
    node = np.arange(m_cells)
    keys = skey[first]
    if mirror:
        below = np.flatnonzero(lo[:, 2] < 0)
        img_idx = idx[below].copy()
        img_idx[:, 2] = -1 - img_idx[:, 2]
        img_lo, img_hi = lo[below].copy(), hi[below].copy()
        img_lo[:, 2], img_hi[:, 2] = -hi[below, 2], -lo[below, 2]
        lo, hi = np.concatenate([lo, img_lo]), np.concatenate([hi, img_hi])
        node = np.concatenate([node, below])
        keys = np.concatenate([keys, _pack(img_idx, base, span)])
    table = np.argsort(keys, kind="stable")
    sorted_keys = keys[table]
    # a cell searches the cells its box can reach (boxes reaching as far or less)
    # (boxes reaching e_a, e_b beyond their cells meet only within Chebyshev distance
    # floor((e_a + e_b) / cell) + 1)
    radius = np.floor(2.0 * np.maximum(reach, 0.0) / cell).astype(np.int64) + 1
    rows, cols = [np.arange(m_cells)], [np.arange(m_cells)]
    for r in np.unique(radius):
        who = np.flatnonzero(radius == r)
        g = np.arange(-r, r + 1)
        off = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
        off = off[np.any(off != 0, axis=1)]
        cand = _pack(idx[who][:, None, :] + off[None], base, span)
        pos = np.minimum(np.searchsorted(sorted_keys, cand), len(sorted_keys) - 1)
        hit = sorted_keys[pos] == cand
        a = np.broadcast_to(who[:, None], cand.shape)[hit]
        b = table[pos[hit]]
        meet = np.all((lo[a] <= hi[b]) & (lo[b] <= hi[a]), axis=1)
        rows.append(a[meet])
        cols.append(node[b[meet]])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)),
                       shape=(m_cells, m_cells))
    n_comp, labels = connected_components(graph, directed=False)
    return labels[cell_of], int(n_comp), touches


def find_bodies(positions, masses, smoothing_length, symmetry="none", *, ids=None,
                options: LayoutOptions | None = None) -> list[np.ndarray]:
    """The particles of each body: storage indices, one sorted array per body.

    A body is a connected component of the particles' kernel supports (radius 2h; see
    :func:`_support_components` for the cell rounding) with at least ``min_body_mass`` of
    the total mass; a lighter component (ejecta, a stray particle) joins the body whose
    centre of mass is nearest to its own.  Bodies are ordered by their smallest particle
    id (``ids``, storage order if None), so the order is the same from step to step.
    Under a mirror symmetry a body must reach the plane z = 0 (a body above it and its
    image are two bodies that particle weights cannot separate): SceneError otherwise.
    """
    options = options or LayoutOptions()
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    n = len(x)
    if n == 0:
        return [np.arange(0)]
    m = np.asarray(masses, dtype=float).ravel()
    support = 2.0 * np.asarray(smoothing_length, dtype=float).ravel()
    ids = np.arange(n) if ids is None else np.asarray(ids)
    sym = Symmetry.of(symmetry)
    # the median support sets the cell (of at most 4096 particles: cheap at any n)
    cell = options.cell_factor * float(np.median(support[::max(1, n // 4096)]))
    labels, n_comp, touches = _support_components(x, support, cell, sym.mirror,
                                                  options.max_cells_per_axis)
    if n_comp == 1 and (not sym.mirror or touches.any()):
        return [np.arange(n)]
    mass = np.bincount(labels, weights=m, minlength=n_comp)
    centre = np.stack([np.bincount(labels, weights=m * x[:, j], minlength=n_comp)
                       for j in range(3)], 1) / mass[:, None]
    heavy = np.flatnonzero(mass >= options.min_body_mass * mass.sum())
    if len(heavy) == 0:
        heavy = np.array([int(np.argmax(mass))])
    if sym.mirror:
        in_plane = np.bincount(labels, weights=touches, minlength=n_comp) > 0
        for c in heavy[~in_plane[heavy]]:
            g = np.flatnonzero(labels == c)
            i = int(g[np.argmin(x[g, 2])])
            raise SceneError(f"layout: under symmetry = {sym.value!r} a body lies off the "
                             f"plane z = 0 (its lowest particle, id {int(ids[i])}, at z = "
                             f"{x[i, 2]:.6g}): it and its mirror image are two bodies the "
                             f"mirror cannot separate")
        # with its mirror image, a body reaching the plane has its centre in it
        centre[in_plane, 2] = 0.0
    host = np.arange(n_comp)
    light = np.setdiff1d(np.arange(n_comp), heavy)
    if len(light):
        d = np.linalg.norm(centre[light, None, :] - centre[None, heavy, :], axis=2)
        host[light] = heavy[np.argmin(d, axis=1)]
    if len(heavy) == 1:
        return [np.arange(n)]
    member = host[labels]
    groups = [np.flatnonzero(member == c) for c in heavy]
    groups.sort(key=lambda g: int(ids[g].min()))
    return groups


# -- the binary: frame, membership, ellipsoids, overlap weights (Eqs. 25-38, 58-66) -------

def binary_frame(center_1, center_2) -> tuple[float, np.ndarray]:
    """The binary frame (Eqs. 25-26): rotation angle phi' of the line from star 1 to star
    2 in the x-y plane, and the origin midway between the centres."""
    c1, c2 = np.asarray(center_1, dtype=float), np.asarray(center_2, dtype=float)
    return float(np.arctan2(c2[1] - c1[1], c2[0] - c1[0])), 0.5 * (c1 + c2)


def to_frame(points, angle: float, center) -> np.ndarray:
    """Coordinates in the binary frame (Eqs. 27-28; z' = z - z_centre): star 1 at
    (-R/2, 0, 0), star 2 at (+R/2, 0, 0) when both lie in one z plane (Eq. 29)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3) - np.asarray(center, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = np.empty_like(p)
    out[:, 0] = p[:, 0] * c + p[:, 1] * s
    out[:, 1] = p[:, 1] * c - p[:, 0] * s
    out[:, 2] = p[:, 2]
    return out


def lag_angle(relative, masses) -> float:
    """Tidal-lag angle Phi_q (Eq. 30) of a star's particles at ``relative`` (n, 3) to its
    centre in the binary frame: the direction of the largest in-plane second moment,
    Phi = atan2(2 I_xy, I_xx - I_yy) / 2 in (-pi/2, pi/2] (the branch of the major axis).
    Under a mirror the stored half has the whole star's I_xx, I_yy, I_xy up to a factor."""
    r = np.asarray(relative, dtype=float).reshape(-1, 3)
    m = np.asarray(masses, dtype=float).ravel()
    ixx, iyy = (m * r[:, 0] ** 2).sum(), (m * r[:, 1] ** 2).sum()
    ixy = (m * r[:, 0] * r[:, 1]).sum()
    return 0.5 * float(np.arctan2(2.0 * ixy, ixx - iyy))


def _rotate_in_plane(relative, angle):
    """(X, Y, Z) of Eqs. 59-60: ``relative`` rotated into the ellipsoid's own axes."""
    c, s = np.cos(angle), np.sin(angle)
    X = relative[:, 0] * c + relative[:, 1] * s
    Y = -relative[:, 0] * s + relative[:, 1] * c
    return X, Y, relative[:, 2]


def fit_ellipsoid(relative, angle: float, floor: float = 0.0) -> tuple[np.ndarray, float]:
    """Semi-axes (a, b, c) of the star's triaxial ellipsoid and its factor F_0 (Eqs. 35-38).

    ``relative`` are the positions, relative to the star's centre in the binary frame, of
    the particles above the density cut; ``angle`` the lag angle Phi_q.  a_0, b_0, c_0 are
    their largest extents along the ellipsoid's axes (Eqs. 35-37, the surface of these
    particles taken through the particles themselves), and F_0 >= 1 the smallest factor
    that puts every one of them inside the ellipsoid (Eq. 38); (a, b, c) = F_0 (a_0, b_0,
    c_0).  An extent below ``floor`` (a star one particle thick along an axis) is raised to
    it, so the ellipsoid is never degenerate."""
    r = np.asarray(relative, dtype=float).reshape(-1, 3)
    X, Y, Z = _rotate_in_plane(r, angle)
    ext = np.array([np.abs(X).max(), np.abs(Y).max(), np.abs(Z).max()]) if len(r) \
        else np.zeros(3)
    ext = np.maximum(ext, floor)
    if not np.all(ext > 0):
        raise ValueError("fit_ellipsoid: a star without extent (give a positive floor)")
    F0 = float(np.sqrt((X / ext[0]) ** 2 + (Y / ext[1]) ** 2 + (Z / ext[2]) ** 2).max()) \
        if len(r) else 1.0
    F0 = max(F0, 1.0)
    return F0 * ext, F0


def _star_side(layout: Layout, q: int) -> tuple[np.ndarray, float]:
    """Star q's centre in the binary frame and the sign of the direction to its companion."""
    c = to_frame(layout.bodies[q].center, layout.frame_angle, layout.frame_center)[0]
    return c, (1.0 if q == 0 else -1.0)


def ellipsoid_measure(points, layout: Layout, q: int) -> np.ndarray:
    """f_q of Eq. 58 at ``points`` (m, 3): (X/a)^2 + (Y/b)^2 + (Z/c)^2 in the axes of star
    q's ellipsoid (Eqs. 59-60): 0 at its centre, 1 on its surface.

    Close configurations (Eqs. 65-66): when the ellipsoid reaches farther than 3R/4 from
    its centre towards the companion (R the separation), i.e. more than R/4 across the
    plane x' = 0, its part across that plane is compressed linearly to end at 3R/4: a
    point at distance xi > R/2 from the centre towards the companion is measured at
    kappa(xi) = R/2 + (xi - R/2) (x_max - R/2) / (R/4), x_max = sqrt(a^2 cos^2 Phi +
    b^2 sin^2 Phi) the ellipsoid's extent along x'.  f_q is continuous across x' = 0 and
    its x' derivative jumps there by the factor (x_max - R/2) / (R/4)."""
    body = layout.bodies[q]
    a, b, c = np.asarray(body.axes, dtype=float)
    cq, sigma = _star_side(layout, q)
    rel = to_frame(points, layout.frame_angle, layout.frame_center) - cq
    R = layout.separation
    x_max = float(np.hypot(a * np.cos(body.angle), b * np.sin(body.angle)))
    if x_max > 0.75 * R:
        xi = sigma * rel[:, 0]
        half = 0.5 * R
        rel[:, 0] = sigma * np.where(xi > half, half + (xi - half) * (x_max - half) / (0.25 * R),
                                     xi)
    X, Y, Z = _rotate_in_plane(rel, body.angle)
    return (X / a) ** 2 + (Y / b) ** 2 + (Z / c) ** 2


def overlap_weight(f1, f2) -> np.ndarray:
    """Star 1's share of the sources at points with ellipsoid measures f1, f2 (star 2's
    share is one minus it), with e_q = f_q - 1 (< 0 inside ellipsoid q):

    - inside ellipsoid 1 only: 1; inside ellipsoid 2 only: 0;
    - inside both (the overlap region), Eq. 61: (-e_1)^3 / ((-e_1)^3 + (-e_2)^3), which is
      0 on star 1's surface and 1 on star 2's;
    - outside both, where Eq. 61 as printed is singular: e_2^3 / (e_1^3 + e_2^3), which is
      1 on star 1's surface and 0 on star 2's (the closer surface, relatively, wins;
      1/2 on the plane of an equal-mass pair).

    So the weight lies in [0, 1] and is continuous with continuous first and second
    derivatives across each surface, everywhere except on the curve where the two
    surfaces cross (it exists only once the ellipsoids overlap): there any weight that is
    1 inside ellipsoid 1 only and 0 inside ellipsoid 2 only must jump, since that curve
    bounds both regions; a point on it gets 1/2."""
    e1 = np.asarray(f1, dtype=float) - 1.0
    e2 = np.asarray(f2, dtype=float) - 1.0
    in1, in2 = e1 < 0, e2 < 0
    c1, c2 = e1 * e1 * e1, e2 * e2 * e2
    with np.errstate(invalid="ignore", divide="ignore"):
        shared = np.where(in1, c1, c2) / (c1 + c2)  # inside both: Eq. 61; outside both
    w = np.where(in1 != in2, in1.astype(float), shared)
    return np.where(np.isfinite(w), w, 0.5)


def binary_weights(points, layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """The two stars' shares (w_1, w_2 = 1 - w_1) at ``points`` (Eqs. 58-61, 65-66)."""
    w1 = overlap_weight(ellipsoid_measure(points, layout, 0),
                        ellipsoid_measure(points, layout, 1))
    return w1, 1.0 - w1


def neck_ratio(frame_x, rho_star, member_2, width: float) -> float:
    """The switch criterion: the largest rho_* of the particles in the slab |x'| < width
    about the plane between the stars, over the smaller of the two stars' largest rho_*
    (0 when no particle is in the slab; NaN without densities)."""
    if rho_star is None:
        return float("nan")
    rho = np.asarray(rho_star, dtype=float).ravel()
    slab = np.abs(np.asarray(frame_x, dtype=float)) < width
    peak = min(float(rho[~member_2].max()), float(rho[member_2].max()))
    if not slab.any() or peak <= 0:
        return 0.0
    return float(rho[slab].max()) / peak


def binary_layout(positions, masses, smoothing_length, rho_star, member_2, *,
                  symmetry="none", options: LayoutOptions | None = None) -> Layout:
    """The layout of two stars whose members are given (``member_2`` True for star 2):
    centres and radii of each star's members (:func:`single_body`), the frame through the
    centres, lag angles, fitted ellipsoids, the overlap weights of every particle and the
    neck ratio (module docstring)."""
    options = options or LayoutOptions()
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    m = np.asarray(masses, dtype=float).ravel()
    h = np.asarray(smoothing_length, dtype=float).ravel()
    rho = None if rho_star is None else np.asarray(rho_star, dtype=float).ravel()
    member_2 = np.asarray(member_2, dtype=bool)
    groups = [np.flatnonzero(~member_2), np.flatnonzero(member_2)]
    singles = [single_body(x[g], m[g], h[g], None if rho is None else rho[g],
                           symmetry=symmetry, options=options) for g in groups]
    angle, center = binary_frame(singles[0].center, singles[1].center)
    xp = to_frame(x, angle, center)
    floor = 2.0 * float(np.median(h))
    shapes = [_fitted_shape(xp[g] - to_frame(b.center, angle, center)[0], m[g],
                            None if rho is None else rho[g], options, floor)
              for g, b in zip(groups, singles)]
    bodies = tuple(Body(center=b.center, surface_radius=b.surface_radius,
                        support_radius=b.support_radius, axes=axes, angle=phi)
                   for b, (axes, phi) in zip(singles, shapes))
    layout = Layout(bodies=bodies, symmetry=symmetry, frame_angle=angle, frame_center=center)
    w1, w2 = binary_weights(x, layout)
    bodies = tuple(Body(center=b.center, surface_radius=b.surface_radius,
                        support_radius=b.support_radius, axes=b.axes, angle=b.angle,
                        weights=w) for b, w in zip(bodies, (w1, w2)))
    neck = neck_ratio(xp[:, 0], rho, member_2, options.neck_width * float(np.median(h)))
    return Layout(bodies=bodies, symmetry=symmetry, frame_angle=angle, frame_center=center,
                  neck_ratio=neck)


def _fitted_shape(relative, masses, rho_star, options, floor) -> tuple[np.ndarray, float]:
    """(axes, lag angle) of the particles at ``relative`` to their centre: Eq. 30 and the
    ellipsoid through those above the density cut (Eqs. 35-38)."""
    phi = lag_angle(relative, masses)
    keep = np.ones(len(relative), dtype=bool) if rho_star is None \
        else rho_star >= options.density_cut * rho_star.max()
    axes, _ = fit_ellipsoid(relative[keep], phi, floor)
    return axes, phi


def _merged(positions, masses, smoothing_length, rho_star, symmetry, options) -> Layout:
    """The one body a binary became, with its fitted ellipsoid (a bar, usually) and lag
    angle measured from the x axis (the frame of a merged layout is the inertial one)."""
    body = single_body(positions, masses, smoothing_length, rho_star, symmetry=symmetry,
                       options=options)
    axes, phi = _fitted_shape(np.asarray(positions, dtype=float) - body.center, masses,
                              rho_star, options, 2.0 * float(np.median(smoothing_length)))
    body = Body(center=body.center, surface_radius=body.surface_radius,
                support_radius=body.support_radius, axes=axes, angle=phi)
    return Layout(bodies=(body,), symmetry=symmetry, merged=True)


def particle_layout(positions, masses, smoothing_length, rho_star=None, *, symmetry="none",
                    ids=None, options: LayoutOptions | None = None,
                    previous: Layout | None = None) -> Layout:
    """The layout of a set of particles (storage order).

    Without a previous binary layout: one :class:`Body` per body of :func:`find_bodies`;
    one body is :func:`single_body` of every particle, with no weights; two bodies are a
    :func:`binary_layout` of the detector's two groups (body 0, the one with the smallest
    particle id, is star 1); more bodies each carry their particles' weights (1 on the
    body, 0 off) for a solver to refuse.  After a binary (``previous``): the members are
    the two sides of the plane x' = 0 of the previous frame, whatever the kernel supports
    do (stars in contact stay two), until the neck ratio reaches
    ``options.merge_neck_ratio``; then, and for ever after, one ``merged`` body."""
    options = options or LayoutOptions()
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    m = np.asarray(masses, dtype=float).ravel()
    h = np.asarray(smoothing_length, dtype=float).ravel()
    rho = None if rho_star is None else np.asarray(rho_star, dtype=float).ravel()
    if previous is not None and previous.merged:
        return _merged(x, m, h, rho, symmetry, options)
    member_2 = None
    if previous is not None and len(previous.bodies) == 2:
        member_2 = to_frame(x, previous.frame_angle, previous.frame_center)[:, 0] > 0
        light = options.min_body_mass * m.sum()
        if m[member_2].sum() < light or m[~member_2].sum() < light:
            member_2 = None  # one side is (almost) empty: detect afresh
    if member_2 is None:
        groups = find_bodies(x, m, h, symmetry, ids=ids, options=options)
        if len(groups) == 1:
            if previous is not None and len(previous.bodies) == 2:
                return _merged(x, m, h, rho, symmetry, options)
            body = single_body(x, m, h, rho, symmetry=symmetry, options=options)
            return Layout(bodies=(body,), symmetry=symmetry)
        if len(groups) > 2:
            return _separate_bodies(x, m, h, rho, groups, symmetry, options)
        member_2 = np.zeros(len(x), dtype=bool)
        member_2[groups[1]] = True
    layout = binary_layout(x, m, h, rho, member_2, symmetry=symmetry, options=options)
    if layout.neck_ratio >= options.merge_neck_ratio:
        return _merged(x, m, h, rho, symmetry, options)
    return layout


def _separate_bodies(x, m, h, rho, groups, symmetry, options) -> Layout:
    """More than two bodies: each with its particles' weights (no solver takes them)."""
    bodies = []
    for g in groups:
        b = single_body(x[g], m[g], h[g], None if rho is None else rho[g],
                        symmetry=symmetry, options=options)
        w = np.zeros(len(x))
        w[g] = 1.0
        bodies.append(Body(center=b.center, surface_radius=b.surface_radius,
                           support_radius=b.support_radius, axes=b.axes, weights=w))
    return Layout(bodies=tuple(bodies), symmetry=symmetry)


def compute_layout(hydro, symmetry: str = "none", options: LayoutOptions | None = None,
                   previous: Layout | None = None) -> Layout:
    """The layout of the hydro scheme's current particles (storage order throughout);
    ``previous`` is the last layout of the run (binary membership and the switch)."""
    state = hydro.state()
    rho_star = ParticleQuantities.of(hydro.particle_quantities()).rho_star
    return particle_layout(state.positions, state.masses, state.smoothing_length, rho_star,
                           symmetry=symmetry, ids=state.ids, options=options,
                           previous=previous)


def layout_row(layout: Layout) -> dict[str, Any]:
    """The layout as time-series columns: ``layout_bodies``, ``layout_merged``,
    ``layout_separation`` (Eq. 29), ``layout_frame_angle`` (Eq. 25), ``layout_neck_ratio``,
    and per star (NaN for a missing second body) ``layout_centers`` (2, 3),
    ``layout_axes`` (2, 3) and ``layout_lag_angles`` (2,) (Eq. 30)."""
    centers = np.full((2, 3), np.nan)
    axes = np.full((2, 3), np.nan)
    lags = np.full(2, np.nan)
    for q, b in enumerate(layout.bodies[:2]):
        centers[q] = b.center
        axes[q] = b.axes if b.axes is not None else b.surface_radius
        lags[q] = b.angle
    return {"layout_bodies": len(layout.bodies), "layout_merged": int(layout.merged),
            "layout_separation": layout.separation, "layout_frame_angle": layout.frame_angle,
            "layout_neck_ratio": layout.neck_ratio, "layout_centers": centers,
            "layout_axes": axes, "layout_lag_angles": lags}


def layout_to_tree(layout: Layout) -> dict:
    """The layout as arrays and scalars (checkpoints): bodies, symmetry, frame."""
    bodies = {}
    for i, b in enumerate(layout.bodies):
        d = {"center": np.asarray(b.center, dtype=float), "surface_radius": b.surface_radius,
             "support_radius": b.support_radius, "angle": b.angle}
        if b.axes is not None:
            d["axes"] = np.asarray(b.axes, dtype=float)
        if b.weights is not None:
            d["weights"] = np.asarray(b.weights, dtype=float)
        bodies[str(i)] = d
    return {"bodies": bodies, "symmetry": layout.symmetry,
            "frame_angle": layout.frame_angle,
            "frame_center": np.asarray(layout.frame_center, dtype=float),
            "merged": int(layout.merged), "neck_ratio": float(layout.neck_ratio)}


def layout_geometry(layout: Layout) -> dict:
    """:func:`layout_to_tree` without the per-particle weights (snapshots store this: the
    weights follow from the positions, :func:`binary_weights`)."""
    tree = layout_to_tree(layout)
    for body in tree["bodies"].values():
        body.pop("weights", None)
    return tree


def layout_from_tree(tree: dict) -> Layout:
    """Inverse of :func:`layout_to_tree` (exact: the same arrays and floats)."""
    bodies = []
    for key in sorted(tree["bodies"], key=int):
        d = tree["bodies"][key]
        bodies.append(Body(center=np.asarray(d["center"], dtype=float),
                           surface_radius=float(d["surface_radius"]),
                           support_radius=float(d["support_radius"]),
                           axes=None if "axes" not in d else np.asarray(d["axes"], dtype=float),
                           angle=float(d["angle"]),
                           weights=None if "weights" not in d
                           else np.asarray(d["weights"], dtype=float)))
    sym = tree["symmetry"]
    sym = sym.decode() if isinstance(sym, bytes) else str(sym)
    return Layout(bodies=tuple(bodies), symmetry=sym, frame_angle=float(tree["frame_angle"]),
                  frame_center=np.asarray(tree["frame_center"], dtype=float),
                  merged=bool(tree.get("merged", 0)),
                  neck_ratio=float(tree.get("neck_ratio", np.nan)))


def layout_changed(before: Layout | None, after: Layout) -> bool:
    """True when the number of bodies changes (binary -> single, or the reverse)."""
    return before is not None and len(before.bodies) != len(after.bodies)
