"""Where the stars are: bodies, centres, radii, symmetry (paper Sec. III A, Eqs. 25-38).

Computed from the particles every step and handed to the field solver.  The bodies are
the connected components of the particles' kernel supports (:func:`find_bodies`), so two
separated stars are two bodies and a solver that declares one body refuses them
(:func:`cfframe.fields.check_layout`) instead of solving them as one; a single star is
one body, computed exactly as :func:`single_body` over every particle.  The binary frame
(Eqs. 25-29), ellipsoid fits (30-38) and overlap weights (58-66) extend
:func:`compute_layout` when binaries arrive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SceneError
from .interfaces import Body, Layout
from .options import option
from .records import ParticleQuantities, Symmetry

__all__ = ["LayoutOptions", "compute_layout", "particle_layout", "find_bodies", "single_body",
           "layout_to_tree", "layout_from_tree", "layout_changed"]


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


def particle_layout(positions, masses, smoothing_length, rho_star=None, *, symmetry="none",
                    ids=None, options: LayoutOptions | None = None) -> Layout:
    """The layout of a set of particles (storage order): one :class:`Body` per body of
    :func:`find_bodies`.  One body is :func:`single_body` of every particle, with no
    weights; several bodies each carry their particles' weights (1 on the body, 0 off)."""
    groups = find_bodies(positions, masses, smoothing_length, symmetry, ids=ids,
                         options=options)
    if len(groups) == 1:
        body = single_body(positions, masses, smoothing_length, rho_star,
                           symmetry=symmetry, options=options)
        return Layout(bodies=(body,), symmetry=symmetry)
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    m = np.asarray(masses, dtype=float).ravel()
    h = np.asarray(smoothing_length, dtype=float).ravel()
    rho = None if rho_star is None else np.asarray(rho_star, dtype=float).ravel()
    bodies = []
    for g in groups:
        b = single_body(x[g], m[g], h[g], None if rho is None else rho[g],
                        symmetry=symmetry, options=options)
        w = np.zeros(len(x))
        w[g] = 1.0
        bodies.append(Body(center=b.center, surface_radius=b.surface_radius,
                           support_radius=b.support_radius, axes=b.axes, weights=w))
    return Layout(bodies=tuple(bodies), symmetry=symmetry)


def compute_layout(hydro, symmetry: str = "none", options: LayoutOptions | None = None) -> Layout:
    """The layout of the hydro scheme's current particles (storage order throughout)."""
    state = hydro.state()
    rho_star = ParticleQuantities.of(hydro.particle_quantities()).rho_star
    return particle_layout(state.positions, state.masses, state.smoothing_length, rho_star,
                           symmetry=symmetry, ids=state.ids, options=options)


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
            "frame_center": np.asarray(layout.frame_center, dtype=float)}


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
                  frame_center=np.asarray(tree["frame_center"], dtype=float))


def layout_changed(before: Layout | None, after: Layout) -> bool:
    """True when the number of bodies changes (binary -> single, or the reverse)."""
    return before is not None and len(before.bodies) != len(after.bodies)
