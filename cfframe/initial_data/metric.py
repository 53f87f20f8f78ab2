"""The metric of a static spherical profile at arbitrary points (initial data's exact metric).

Its own module so that the builders (:mod:`cfframe.initial_data.builders`) and the dust
ball (:mod:`cfframe.initial_data.dust`) both import it without importing each other.
"""

from __future__ import annotations

import numpy as np

from ..interfaces import MetricAtPoints

__all__ = ["spherical_metric"]


def spherical_metric(profile, center=(0.0, 0.0, 0.0)):
    """``points -> MetricAtPoints`` from a spherical profile ``r -> {lapse, conformal_factor,
    d_lapse, d_conformal_factor}`` (no shift): the exact metric of a static star."""
    c = np.asarray(center, dtype=float)

    def metric(points):
        x = np.asarray(points, dtype=float).reshape(-1, 3) - c
        r = np.linalg.norm(x, axis=1)
        prof = profile(r)
        with np.errstate(invalid="ignore", divide="ignore"):
            nhat = np.where(r[:, None] > 0, x / r[:, None], 0.0)
        m = len(r)
        return MetricAtPoints(lapse=prof["lapse"], conformal_factor=prof["conformal_factor"],
                              shift=np.zeros((m, 3)), d_lapse=prof["d_lapse"][:, None] * nhat,
                              d_conformal_factor=prof["d_conformal_factor"][:, None] * nhat,
                              d_shift=np.zeros((m, 3, 3)))

    return metric
