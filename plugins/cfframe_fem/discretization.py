"""The finite-element discretization as the core's CF iteration sees it
(:class:`cfframe.interfaces.Discretization`).

Nodes are the Lagrange nodes (P1: vertices; P2: vertices and edge nodes) of the graded
ball mesh (:mod:`.mesh`) translated to the body's centre, or of the mesh around both
stars of a binary (:mod:`.binary_mesh`) translated to its centre.  A batch of fields ``(k, q)``
is solved / differentiated / evaluated row by row with each row's parity: scalars are
even under the sector's reflections; with ``vector=True`` the rows are Cartesian vector
components (3j, 3j+1, 3j+2 = x, y, z), the component along a symmetry axis being odd
(equatorial: N^z; spherical symmetry meshes an octant and N^x, N^y, N^z are odd in
x, y, z respectively).

``solve_poisson`` imposes the outer condition of the operators (Robin or DtN,
:mod:`.boundary`): ``u -> 0`` at infinity through the exterior multipole continuation;
the exact fall-off holds for every multipole up to ``l_max`` when the source vanishes
outside ``R_out`` (the psi formulation of a static star: compact sources).  Iterative
solves are warm-started from the previous solve of the same kind on this discretization
(one discretization lives for one CF solve, so a run and its resume take the same path).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cfframe.errors import FieldSolveError
from cfframe.interfaces import Discretization

from .evaluator import FEMEvaluator
from .mesh import SECTORS, sector_for_symmetry
from .spaces import FEMOperators

__all__ = ["FEMDiscretization"]


class FEMDiscretization(Discretization):
    """Finite elements on a ball (or binary) mesh centred on ``center``.

    Parameters
    ----------
    ops : the assembled :class:`~.spaces.FEMOperators` (shared by translated copies)
    center : (3,) position of the mesh centre (the body's centre of mass; for a binary the
        centre of the sphere holding both stars)
    symmetry : "none", "equatorial" or "spherical" (must match the mesh sector)
    gradient_at_points : "recovered" or "element" (see :mod:`.evaluator`)
    gradient_recovery : nodal gradients by L2 "projection", element "averaging", or "auto"
        (projection for P1, where it is an order more accurate; averaging for P2, as
        accurate there and a single sparse product instead of mass-matrix solves)
    """

    has_far_field_dipole = True

    def __init__(self, ops: FEMOperators, center, symmetry: str = "none", *,
                 gradient_at_points: str = "recovered", gradient_recovery: str = "auto"):
        if sector_for_symmetry(symmetry) != ops.sector:
            raise ValueError(f"fem: symmetry {symmetry!r} needs a "
                             f"{sector_for_symmetry(symmetry)!r} mesh, got {ops.sector!r}")
        if gradient_at_points not in ("recovered", "element"):
            raise ValueError(f"fem: gradient_at_points = {gradient_at_points!r}; expected "
                             f"'recovered' or 'element'")
        self.ops = ops
        self.center = np.asarray(center, dtype=float).reshape(3).copy()
        self.symmetry = symmetry
        self.far_radius = ops.R
        self.gradient_at_points = gradient_at_points
        if gradient_recovery == "auto":
            gradient_recovery = "projection" if ops.degree == 1 else "averaging"
        if gradient_recovery not in ("projection", "averaging"):
            raise ValueError(f"fem: gradient_recovery = {gradient_recovery!r}; expected "
                             f"'auto', 'projection' or 'averaging'")
        self.gradient_recovery = gradient_recovery
        self._nodes = ops.nodes + self.center
        self._nodes.setflags(write=False)
        self._weights = np.array(ops.volume_weights)
        self._weights.setflags(write=False)
        self._warm: dict[tuple, np.ndarray] = {}
        self.poisson_iterations: list[int] = []

    # -- the contract --------------------------------------------------------------------
    @property
    def nodes(self) -> np.ndarray:
        return self._nodes

    @property
    def volume_weights(self) -> np.ndarray:
        return self._weights

    def describe(self) -> dict[str, Any]:
        d = self.ops.describe()
        its = self.poisson_iterations
        d.update({"nodes": int(self.ops.N), "symmetry": self.symmetry,
                  "center": self.center.tolist(), "gradient_at_points": self.gradient_at_points,
                  "gradient_recovery": self.gradient_recovery,
                  "poisson_solves": len(its), "poisson_cg_iterations_total": int(sum(its)),
                  "poisson_cg_iterations_max": int(max(its, default=0))})
        return d

    def signatures(self, k: int, vector: bool = False) -> list[tuple]:
        """Parity signature of each of ``k`` rows (scalars, or vector components)."""
        if vector:
            if k % 3:
                raise ValueError(f"fem: a vector batch needs a multiple of 3 rows, got {k}")
            return [self.ops.component_signature(r % 3) for r in range(k)]
        return [self.ops.scalar_signature()] * k

    def solve_poisson(self, source, guess=None, *, vector: bool = False) -> np.ndarray:
        """``Lap u = source`` for a batch ``(k, q)``; u -> 0 at infinity (module docstring)."""
        src, squeeze = self._batch(source, "source")
        if not np.all(np.isfinite(src)):
            row = int(np.flatnonzero(~np.all(np.isfinite(src), axis=1))[0])
            raise FieldSolveError(f"fem solve_poisson: source row {row} is not finite")
        sigs = self.signatures(src.shape[0], vector)
        src = self._impose_parity(src, sigs)
        key = ("poisson", src.shape[0], vector)
        x0 = guess if guess is not None else self._warm.get(key)
        if x0 is not None:
            x0 = np.asarray(x0, dtype=float).reshape(src.shape)
        before = {s: len(self.ops.system(s).iterations) for s in set(sigs)}
        sol = self.ops.solve_poisson(src, sigs, x0)
        for s, n0 in before.items():
            self.poisson_iterations.extend(self.ops.system(s).iterations[n0:])
        self._warm[key] = sol
        return sol[0] if squeeze else sol

    def seed_poisson_guess(self, guess) -> None:
        """Initial guess of the next scalar Poisson solve of this batch size (warm start
        from a previous metric; see :meth:`FEMSolver.solve`)."""
        g, _ = self._batch(guess, "guess")
        self._warm[("poisson", g.shape[0], False)] = np.array(g)

    def gradient(self, values, *, vector: bool = False) -> np.ndarray:
        """Continuous nodal gradients ``(k, q, 3)`` (``gradient_recovery``, parity imposed)."""
        val, squeeze = self._batch(values, "values")
        sigs = self.signatures(val.shape[0], vector)
        g = self._nodal_gradient(val, sigs, ("gradient", val.shape[0], vector))
        return g[0] if squeeze else g

    def _nodal_gradient(self, val, sigs, key=None):
        if self.gradient_recovery == "averaging":
            return self.ops.average_gradient(val, sigs)
        g = self.ops.recover_gradient(val, sigs, None if key is None else self._warm.get(key))
        if key is not None:
            self._warm[key] = g
        return g

    def evaluator(self, values, *, vector: bool = False) -> FEMEvaluator:
        val, _ = self._batch(values, "values")
        sigs = self.signatures(val.shape[0], vector)
        grads = None
        if self.gradient_at_points == "recovered":
            grads = self._nodal_gradient(val, sigs)
        return FEMEvaluator(self.ops, self.center, val, sigs, grads)

    def far_field(self, values, *, vector: bool = False) -> np.ndarray:
        """``lim r f`` of the monopole: ``R`` times the mean of f on the outer sphere (the
        exterior continuation is ``u_00 R / r``, exact under both outer conditions)."""
        val, squeeze = self._batch(values, "values")
        sigs = self.signatures(val.shape[0], vector)
        R = self.ops.R
        out = R * self.ops.sphere_integral(val, sigs, 0) / (4.0 * np.pi * R * R)
        return out[0] if squeeze else out

    def far_field_dipole(self, values, *, vector: bool = False) -> np.ndarray:
        """``r^2 (3/4pi) \\oint f n_j dOmega`` on the outer sphere, ``(k, 3)``.

        Under the DtN condition the l = 1 part of a field decays exactly like ``r^-2``
        outside ``R_out``, so this is the limit at infinity for a compact source.
        """
        val, squeeze = self._batch(values, "values")
        sigs = self.signatures(val.shape[0], vector)
        out = np.stack([self.ops.sphere_integral(val, sigs, 1 + j) for j in range(3)], axis=1)
        out *= 3.0 / (4.0 * np.pi)
        return out[0] if squeeze else out

    # -- internals -----------------------------------------------------------------------
    def _batch(self, a, name):
        a = np.asarray(a, dtype=float)
        q = self._nodes.shape[0]
        squeeze = a.ndim == 1
        if squeeze:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != q:
            raise ValueError(f"fem: {name} must have shape (k, {q}) or ({q},), got "
                             f"{np.shape(a)}")
        return a, squeeze

    def _impose_parity(self, src, sigs):
        """Odd rows vanish on their planes (the sampled matter is mirror-symmetric)."""
        if not SECTORS[self.ops.sector]:
            return src
        out = None
        for j, sig in enumerate(sigs):
            fixed = self.ops.fixed_nodes(sig)
            if fixed.size:
                if out is None:
                    out = np.array(src, copy=True)
                out[j, fixed] = 0.0
        return src if out is None else out
