"""A smooth partition of unity between domain sets, for the sources outside the matter.

Where there is matter, a domain set of a binary takes the share (rho_*)_body /
(rho_*)_total of every source (DESIGN, Decisions for binaries); in vacuum the non-compact
source terms (|grad nu|^2, K_ij K^ij, ...) are split by :func:`vacuum_partition`.  With
d_i the distance from the sphere of radius R_i about the centre c_i of set i (zero inside
it; R_i is the body's surface radius, zero for a set that carries no particular body),

    w_i(x) = 1 / sum_j (d_i^2 / d_j^2)^2,

which is 1 on and inside sphere i, 0 on and inside the others, and sums to one at every
point.  So the shares are continuous at a star's surface, where the matter share of the
star is 1 and of the other 0 -- a share that jumped there would put a discontinuity into
the other set's source in the middle of its domains -- and w_i departs from 1 like
(r - R_i)^4 outside the sphere (three continuous derivatives across it, smooth beyond).
Where spheres overlap (stars in contact) the points inside several of them are shared
equally among those sets.
"""

from __future__ import annotations

import numpy as np

__all__ = ["vacuum_partition"]


def vacuum_partition(points, centers, radii=None) -> np.ndarray:
    """Weights ``(n_sets, m)`` of the sets about ``centers (n_sets, 3)`` with sphere radii
    ``radii (n_sets,)`` (default 0) at ``points (m, 3)``: non-negative, summing to one."""
    x = np.asarray(points, dtype=float).reshape(-1, 3)
    c = np.asarray(centers, dtype=float).reshape(-1, 3)
    R = np.zeros(len(c)) if radii is None else np.asarray(radii, dtype=float).reshape(-1)
    d = np.sqrt(((x[None, :, :] - c[:, None, :]) ** 2).sum(-1)) - R[:, None]
    d2 = np.maximum(d, 0.0) ** 2  # (n_sets, m)
    inside = d2 == 0.0
    n_inside = inside.sum(0)
    safe = np.where(inside, 1.0, d2)
    inv = 1.0 / safe**2  # d_j^-4 away from the spheres
    out = inv / inv.sum(0)
    return np.where(n_inside > 0, inside / np.maximum(n_inside, 1), out)
