"""Two exact OV stars for binary field-solver tests (not a test file): the sampler and the
layout shared by ``test_fields_domain_sets`` and ``test_fem_binary``."""

from __future__ import annotations

import numpy as np
from _spectral_tov_reference import isotropic_tov

from cfframe.interfaces import Body, Layout, MatterSample

TOV = isotropic_tov()


def stars_sampler(centers, velocity=None, velocities=None):
    """Exact OV stars at ``centers``; ``weights`` (one per star) select them, as the
    per-particle weights of a body select its particles.  ``velocity``: u~ in every star;
    ``velocities``: one u~ per star (``(n_stars, 3)``; uniform in each star), instead."""
    centers = [np.asarray(c, dtype=float) for c in centers]
    if velocity is not None and velocities is not None:
        raise ValueError("stars_sampler: give velocity or velocities, not both")
    if velocities is not None:
        velocities = np.asarray(velocities, dtype=float)
        if velocities.shape != (len(centers), 3):
            raise ValueError(f"stars_sampler: velocities {velocities.shape}, expected "
                             f"({len(centers)}, 3)")
    elif velocity is not None:
        velocities = np.tile(np.asarray(velocity, dtype=float).reshape(3), (len(centers), 1))

    def sampler(points, weights=None):
        w = np.ones(len(centers)) if weights is None else np.asarray(weights, dtype=float)
        rs = np.zeros(len(points))
        u = np.zeros((len(points), 3))
        for q, (c, wi) in enumerate(zip(centers, w)):
            rho, _, A = TOV.profile(np.linalg.norm(points - c, axis=1))
            rs += wi * A**3 * rho
            if velocities is not None:
                u[wi * rho > 0] = velocities[q]
        return MatterSample(rs, np.full(len(points), TOV.k), u)

    return sampler


def binary_layout(centers, radii=None, symmetry="equatorial"):
    n = len(centers)
    radii = [TOV.radius] * n if radii is None else radii
    return Layout(bodies=tuple(Body(center=np.asarray(c, dtype=float), surface_radius=r,
                                    support_radius=r, weights=np.eye(n)[i])
                               for i, (c, r) in enumerate(zip(centers, radii))),
                  symmetry=symmetry)
