"""Where the stars are: bodies, centres, radii, symmetry (paper Sec. III A, Eqs. 25-38).

Computed from the particles every step and handed to the field solver.  One body for now;
the binary frame (Eqs. 25-29), ellipsoid fits (30-38) and overlap weights (58-66) extend
:func:`compute_layout` when binaries arrive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .interfaces import Body, Layout
from .options import option
from .records import ParticleQuantities, Symmetry

__all__ = ["LayoutOptions", "compute_layout", "single_body", "layout_to_tree",
           "layout_from_tree", "layout_changed"]


@dataclass(frozen=True)
class LayoutOptions:
    density_cut: float = option(1e-4, "particles with rho_* below this fraction of the maximum "
                                "do not set the surface radius (paper: rho_min)", min=0.0,
                                max=1.0)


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


def compute_layout(hydro, symmetry: str = "none", options: LayoutOptions | None = None) -> Layout:
    """The layout of the hydro scheme's current particles (storage order throughout)."""
    state = hydro.state()
    rho_star = ParticleQuantities.of(hydro.particle_quantities()).rho_star
    body = single_body(state.positions, state.masses, state.smoothing_length, rho_star,
                       symmetry=symmetry, options=options)
    return Layout(bodies=(body,), symmetry=symmetry)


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
