"""Field solver ``spectral``: multidomain spectral solution of the CF equations (LORENE-like).

:class:`SpectralSolver` builds a :class:`~.discretization.SpectralDiscretization` around
each body of the layout every step -- centred on its centre of mass, the nucleus boundary
at its surface radius, the first shell out to twice that radius (paper Sec. III A), a
compactified domain to infinity -- and the core's CF iteration
(:class:`cfframe.fields.CFFieldSolver`) runs over these domain sets: one for a star, two
for a binary, each field the sum of the sets' parts.  Operators are cached per resolution and shell
ratios, so re-centring and rescaling every step costs nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cfframe.fields import CFFieldSolver
from cfframe.fields.options import CFIterationOptions
from cfframe.interfaces import DomainSet, Layout
from cfframe.options import option

from .discretization import SpectralDiscretization

__all__ = ["SpectralSolver", "SpectralOptions"]


@dataclass(frozen=True)
class SpectralOptions(CFIterationOptions):
    n_r: int = option(17, "radial collocation points per domain (paper: 17)", min=5, max=129)
    n_theta: int = option(13, "points in theta per domain (paper: 13); in [0, pi/2] under "
                          "equatorial symmetry", min=2, max=128)
    n_phi: int = option(12, "points in phi per domain (paper: 12)", min=1, max=256)
    shell_factors: tuple[float, ...] = option((2.0,), "outer radii of the shells in units of "
                                              "the nucleus radius (paper: one shell to 2x)",
                                              min=1.0, min_inclusive=False)
    nucleus_boundary: str = option("surface", "nucleus radius from the body's 'surface' "
                                   "radius (density cut) or 'support' radius",
                                   choices=("surface", "support"))
    nucleus_factor: float = option(1.0, "nucleus radius = factor x the chosen body radius",
                                   min=0.1, max=10.0)
    symmetry: str = option("layout", "angular grid symmetry: 'layout' takes the layout's",
                           choices=("layout", "none", "equatorial", "spherical"))
    nucleus_shape: str = option("sphere", "nucleus boundary: 'sphere' (radius from "
                                "nucleus_boundary) or 'ellipsoid' (the body's fitted "
                                "ellipsoid, Eq. 31: axes x nucleus_factor, the first shell's "
                                "factors then relative to the longest axis)",
                                choices=("sphere", "ellipsoid"))

    def validate(self):
        from cfframe.errors import OptionError

        f = self.shell_factors
        if len(f) == 0 or any(b <= a for a, b in zip((1.0, *f), f)):
            raise OptionError(f"shell_factors = {list(f)!r}: need at least one factor, each "
                              f"> 1 and increasing")


class SpectralSolver(CFFieldSolver):
    """Multidomain spectral field solver (nucleus + shells + compactified domain), one
    domain set per body."""

    Options = SpectralOptions
    max_bodies = 2

    @classmethod
    def resolution_ladder(cls) -> dict[str, dict[str, Any]]:
        """Points per domain (r x theta x phi), coarse to fine; 17x13x12 is the paper's."""
        return {f"{r}x{t}x{p}": {"n_r": r, "n_theta": t, "n_phi": p}
                for r, t, p in ((9, 7, 6), (13, 9, 8), (17, 13, 12), (21, 15, 14),
                                (25, 17, 16))}

    def _symmetry(self, layout: Layout) -> str:
        return layout.symmetry if self.options.symmetry == "layout" else self.options.symmetry

    def discretize_body(self, body, symmetry: str,
                        frame_angle: float = 0.0) -> SpectralDiscretization:
        """The domain set of one body: nucleus at its surface (or support) radius, or --
        ``nucleus_shape = "ellipsoid"`` -- on its fitted ellipsoid, whose a axis points
        along ``frame_angle + body.angle`` (the binary frame's angle plus the lag)."""
        o = self.options
        if o.nucleus_shape == "ellipsoid":
            return self._ellipsoidal_body(body, symmetry, frame_angle)
        radius = body.surface_radius if self.options.nucleus_boundary == "surface" \
            else body.support_radius
        radius *= self.options.nucleus_factor
        if not np.isfinite(radius) or radius <= 0:
            raise ValueError(f"spectral: body {self.options.nucleus_boundary} radius "
                             f"{radius!r} cannot be a nucleus radius")
        return SpectralDiscretization(body.center, radius, n_r=o.n_r, n_theta=o.n_theta,
                                      n_phi=o.n_phi, shell_factors=o.shell_factors,
                                      symmetry=symmetry)

    def _ellipsoidal_body(self, body, symmetry, frame_angle):
        """Nucleus on the ellipsoid (a, b, c) x nucleus_factor; the domain set's scale is the
        longest axis (so the first shell, to shell_factors[0] x that, encloses it).  A body
        without fitted axes (``axes is None``) gets the sphere of its chosen radius."""
        o = self.options
        if body.axes is None:
            r = body.surface_radius if o.nucleus_boundary == "surface" else body.support_radius
            axes = np.full(3, float(r))
        else:
            axes = np.asarray(body.axes, dtype=float).reshape(3)
        axes = axes * o.nucleus_factor
        if not np.all(np.isfinite(axes)) or np.any(axes <= 0):
            raise ValueError(f"spectral: body axes {axes.tolist()!r} cannot bound a nucleus")
        angle = float(frame_angle) + float(body.angle)
        return SpectralDiscretization(body.center, float(axes.max()), n_r=o.n_r,
                                      n_theta=o.n_theta, n_phi=o.n_phi,
                                      shell_factors=o.shell_factors, symmetry=symmetry,
                                      nucleus_shape="ellipsoid", axes=axes, angle=angle)

    def domain_sets(self, layout: Layout, previous=None) -> list[DomainSet]:
        """One domain set per body, centred on it (a binary: two, paper Sec. II B)."""
        symmetry = self._symmetry(layout)
        return [DomainSet(self.discretize_body(body, symmetry, layout.frame_angle), i)
                for i, body in enumerate(layout.bodies)]

    def discretization_from_state(self, description, state):
        d = description
        shape = d.get("nucleus_shape", "sphere")
        extra = {} if shape == "sphere" else {
            "nucleus_shape": shape, "axes": np.asarray(d["axes"], dtype=float),
            "angle": float(d["angle"])}
        return SpectralDiscretization(np.asarray(d["center"], dtype=float),
                                      float(d["nucleus_radius"]), n_r=d["n_r"],
                                      n_theta=d["n_theta"], n_phi=d["n_phi"],
                                      shell_factors=tuple(float(f) for f in d["shell_factors"]),
                                      symmetry=d["symmetry"], **extra)
