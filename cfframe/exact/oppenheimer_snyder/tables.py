"""The tables of the Oppenheimer-Snyder solution: quintic tensor splines in (t, x).

:class:`_Table` holds several fields tabulated on one grid of slice times and normalised
radial nodes and evaluates them at scattered points; :class:`.solution.OppenheimerSnyder`
builds one per region (tracer labels, interior, near and far exterior).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline, RectBivariateSpline


class _Table:
    """Quintic tensor splines of several fields on one (t, x) grid.

    ``eval(t, x)`` returns (n_fields, m).  When every t is the same (the usual case: many
    particles at one output time) the t-direction is contracted once and all fields are
    evaluated by one vector-valued 1-D B-spline in x (about 10x faster than per-field
    ``RectBivariateSpline.ev``); otherwise per-field scattered evaluation.
    """

    def __init__(self, t_nodes, x_nodes, table):
        self.splines = [RectBivariateSpline(t_nodes, x_nodes, table[:, i, :], kx=5, ky=5, s=0)
                        for i in range(table.shape[1])]
        tx, ty = self.splines[0].get_knots()
        self._nx = len(tx) - 6
        self._ny = len(ty) - 6
        self._ty = ty
        self._coef = np.stack([sp.get_coeffs().reshape(self._nx, self._ny)
                               for sp in self.splines])           # (n_fields, nx, ny)
        self._basis_t = BSpline(tx, np.eye(self._nx), 5, extrapolate=False)

    def __len__(self):
        return len(self.splines)

    def eval(self, t, x, fields=None):
        """Fields (all, or the indices ``fields``) at the points (t, x): (n_fields, m)."""
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        idx = list(range(len(self))) if fields is None else list(fields)
        if x.size == 0:
            return np.empty((len(idx), 0))
        if np.all(t == t.flat[0]):
            bt = self._basis_t(float(t.flat[0]))                   # (nx,)
            c1 = np.tensordot(self._coef[idx], bt, axes=([1], [0]))  # (n_fields, ny)
            return BSpline(self._ty, c1.T, 5, extrapolate=False)(x).T
        return np.array([self.splines[i].ev(t, x) for i in idx])
