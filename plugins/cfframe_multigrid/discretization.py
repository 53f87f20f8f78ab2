"""The multigrid discretization: a Cartesian grid as the core's CF iteration sees it
(:class:`cfframe.interfaces.Discretization`).

``solve_poisson`` solves ``Lap u = source`` on the grid with Dirichlet values on the
outer faces from the multipole expansion of the same source (:mod:`.multipole`, l <= 4
by default) -- the best a finite box can do for ``u -> 0`` at infinity; the error this
leaves is measured in ``docs/multigrid.md``.  The linear systems (:mod:`.operators`) are
solved by pyamg with cached hierarchies (:mod:`.amg`), warm-started from ``guess``.

Warm starts.  The core iteration calls ``solve_poisson`` without a guess; the
discretization then starts from the last solution it returned for a batch of the same
kind (row count and ``vector`` flag: the scalar pair, the shift's W, its chi are three
kinds), so every CF iteration and every time step on the same grid is warm-started.
With ``fixed_cycles`` the result depends on that start (the CF iteration converges the
rest); a batch kind solved for the first time on a grid is solved to the tolerance.

Field kinds: ``vector=True`` says a batch is made of Cartesian vectors (rows 3j, 3j+1,
3j+2 = x, y, z).  On a half grid (mirror plane z = 0) their z components are odd in z
(u = 0 on the plane), everything else even.  Without a mirror the flag changes nothing.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from cfframe.errors import FieldSolveError
from cfframe.interfaces import Discretization

from . import amg as amg_mod
from .evaluator import GridEvaluator
from .grid import CartesianGrid, parities_of_batch
from .multipole import MultipoleBoundary, harmonic_lm, solid_harmonics
from .operators import (
    apply_laplacian,
    extend_mirror,
    fourth_order_rhs,
    gradient,
    mirror_scaling,
    system_matrix,
    unknown_slices,
)

__all__ = ["GridDiscretization"]

_FIT_NODES = 20000  # at most this many nodes in the far-field shell fit


class GridDiscretization(Discretization):
    """A uniform grid with multipole boundary values and AMG solves.

    Parameters
    ----------
    grid : :class:`~.grid.CartesianGrid`
    order : 2 (7-point Laplacian, centred gradients) or 4 (19-point Mehrstellen, 5-point
        gradients)
    lmax : highest multipole order of the boundary values
    amg : :class:`~.amg.AMGSettings`
    matter_radius : radius about the grid centre enclosing the matter (sets the inner
        radius of the far-field fit shell); None: half the box
    """

    has_far_field_dipole = True

    def __init__(self, grid: CartesianGrid, *, order: int = 2, lmax: int = 4,
                 amg: amg_mod.AMGSettings | None = None, matter_radius: float | None = None,
                 warm_start: bool = True):
        if order not in (2, 4):
            raise ValueError(f"multigrid: order = {order!r}: allowed values are 2, 4")
        self.grid = grid
        self.order = int(order)
        self.lmax = int(lmax)
        self.amg = amg or amg_mod.AMGSettings()
        self.symmetry = grid.symmetry
        self.matter_radius = matter_radius
        #: radius of the finite-radius surface integrals (J, Eq. 43), inside the cube
        self.far_radius = 0.9 * grid.inscribed_radius
        self._boundary = MultipoleBoundary(grid, self.lmax)
        self._fit: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        #: cycles and relative residuals of every linear solve since construction
        self.solve_log: list[tuple[int, float]] = []
        self.warm_start = bool(warm_start)
        #: last solution per batch kind (rows, vector) -- the implicit warm start
        self.memory: dict[tuple[int, bool], np.ndarray] = {}

    @property
    def center(self) -> np.ndarray:
        """Centre of the grid (origin of the multipole expansion and of x in Eq. 18's
        vector decomposition)."""
        return np.asarray(self.grid.center)

    def inherit(self, other: GridDiscretization) -> None:
        """Take the warm-start memory of a discretization on another grid, interpolated
        to these nodes (points outside the old cube read its nearest face)."""
        if not other.memory:
            return
        og = other.grid
        pts = og.clamp(self.nodes)
        for (k, vector), vals in other.memory.items():
            v, _ = GridEvaluator(og, vals, vector=vector).evaluate(pts, gradient=False)
            self.memory[(k, vector)] = v

    # -- the contract --------------------------------------------------------------------
    @property
    def nodes(self) -> np.ndarray:
        return self.grid.nodes

    @property
    def volume_weights(self) -> np.ndarray:
        return self.grid.volume_weights

    def describe(self) -> dict[str, Any]:
        return {"nodes": self.grid.size, "symmetry": self.symmetry, "method": "multigrid",
                **self.grid.describe(), "order": self.order, "lmax": self.lmax,
                "amg": self.amg.method, "accel": self.amg.accel,
                "fixed_cycles": self.amg.fixed_cycles,
                "matter_radius": -1.0 if self.matter_radius is None else self.matter_radius}

    def solve_poisson(self, source, guess=None, *, vector: bool = False) -> np.ndarray:
        """``Lap u = source`` for a batch ``(k, q)``; multipole Dirichlet values (l <= lmax)."""
        src, squeeze = self._batch(source, "source")
        if not np.all(np.isfinite(src)):
            row = int(np.flatnonzero(~np.all(np.isfinite(src), axis=1))[0])
            raise FieldSolveError(f"multigrid solve_poisson: source row {row} is not finite")
        ges = None
        if guess is not None:
            ges, _ = self._batch(guess, "guess")
            if ges.shape != src.shape:
                raise ValueError(f"multigrid solve_poisson: guess has shape {ges.shape}, "
                                 f"source {src.shape}")
        k = src.shape[0]
        kind = (k, bool(vector))
        explicit = ges is not None
        if not explicit and self.warm_start:
            ges = self.memory.get(kind)
        par = parities_of_batch(k, vector, self.grid.half)
        out = np.empty_like(src)
        for p in (1, -1):
            rows = np.flatnonzero(par == p)
            if rows.size:
                out[rows] = self._solve_group(src[rows], None if ges is None else ges[rows],
                                              p)
        if self.warm_start and not explicit:
            self.memory[kind] = out.copy()
        return out[0] if squeeze else out

    @property
    def boundary_index(self) -> np.ndarray:
        """Node indices of the outer faces, where the Dirichlet values are imposed."""
        return self._boundary.index

    def solve_dirichlet(self, source, boundary_values, guess=None, *,
                        vector: bool = False) -> np.ndarray:
        """``Lap u = source`` with given values ``(k, n_boundary)`` on :attr:`boundary_index`
        (instead of the multipole ones): isolates the boundary error in tests and docs."""
        src, squeeze = self._batch(source, "source")
        bv = np.atleast_2d(np.asarray(boundary_values, dtype=float))
        if bv.shape != (src.shape[0], self._boundary.index.size):
            raise ValueError(f"multigrid solve_dirichlet: boundary_values must have shape "
                             f"({src.shape[0]}, {self._boundary.index.size}), got {bv.shape}")
        ges = None if guess is None else self._batch(guess, "guess")[0]
        par = parities_of_batch(src.shape[0], vector, self.grid.half)
        out = np.empty_like(src)
        for p in (1, -1):
            rows = np.flatnonzero(par == p)
            if rows.size:
                out[rows] = self._solve_group(src[rows], None if ges is None else ges[rows],
                                              p, boundary=bv[rows])
        return out[0] if squeeze else out

    def gradient(self, values, *, vector: bool = False) -> np.ndarray:
        """Gradients ``(k, q, 3)`` by finite differences of the discretization's order."""
        val, squeeze = self._batch(values, "values")
        par = parities_of_batch(val.shape[0], vector, self.grid.half)
        out = gradient(val, self.grid, par, self.order)
        return out[0] if squeeze else out

    def evaluator(self, values, *, vector: bool = False) -> GridEvaluator:
        """Tricubic interpolation of fields ``(k, q)`` (:mod:`.evaluator`)."""
        val, _ = self._batch(values, "values")
        return GridEvaluator(self.grid, val, vector=vector)

    def far_field(self, values, *, vector: bool = False) -> np.ndarray:
        """``lim r f`` of the monopole of each field, from a fit on a shell of nodes.

        The fit basis outside the matter is, for every ``l <= lmax``, the harmonic
        ``R_lm / r^(2l+1)`` (``r^-(l+1) Y_lm``) and its next power ``r^-(l+2) Y_lm``: the
        non-compact sources (the ``|grad nu|^2`` of beta, the ``K grad nu`` term of the
        shift, Eq. 18) add such ``M/r``-relative tails, which a harmonic-only fit would
        fold into the limit (a 26% error in the J of a rotating star).  The shell runs
        from ``max(1.05 matter_radius, L/2)`` to L.
        """
        val, squeeze = self._batch(values, "values")
        coef = self._fit_coefficients(val, vector)
        out = coef[:, 0]
        return out[0] if squeeze else out

    def far_field_dipole(self, values, *, vector: bool = False) -> np.ndarray:
        """``c_j`` of the dipole fall-off ``f ~ c_j x_j / r^3`` of each field ``(k, 3)``."""
        val, squeeze = self._batch(values, "values")
        coef = self._fit_coefficients(val, vector)
        out = coef[:, 2:5]
        return out[0] if squeeze else out

    # -- internals -----------------------------------------------------------------------
    def _batch(self, a, name):
        a = np.asarray(a, dtype=float)
        q = self.grid.size
        squeeze = a.ndim == 1
        if squeeze:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != q:
            raise ValueError(f"multigrid: {name} must have shape (k, {q}) or ({q},), got "
                             f"{np.shape(a)}")
        return a, squeeze

    def _solve_group(self, src: np.ndarray, guess: np.ndarray | None, parity: int,
                     boundary: np.ndarray | None = None):
        g = self.grid
        k = src.shape[0]
        pars = np.full(k, parity)
        h2 = g.spacing**2
        # Dirichlet values on the outer faces (and u = 0 on the mirror for odd fields)
        full = np.zeros((k, *g.shape))
        flat = full.reshape(k, -1)
        flat[:, self._boundary.index] = self._boundary.values(src, pars) if boundary is None \
            else boundary
        rhs_src = g.reshape(src)
        if self.order == 4:
            rhs_src = fourth_order_rhs(rhs_src, g, pars)
        ext = extend_mirror(full, pars, 1) if g.half else full
        bc = apply_laplacian(ext, self.order)  # h^2 L g at nodes with all neighbours
        sl = unknown_slices(g, parity)
        if g.half and parity < 0:
            bc = bc[..., 1:]
        b = bc - h2 * rhs_src[(slice(None), *sl)]  # A u = h^2 L g - h^2 f
        b = b.reshape(k, -1)
        d = mirror_scaling(g, parity)
        if d is not None:
            b = b * d
        A, key = system_matrix(g, parity, self.order)
        ml = amg_mod.hierarchy(A, key, self.amg.method)
        settings = self.amg
        if guess is None and settings.fixed_cycles:
            settings = dataclasses.replace(settings, fixed_cycles=0)  # cold: to tolerance
        for a in range(k):
            x0 = None if guess is None else \
                np.ascontiguousarray(g.reshape(guess[a:a + 1])[(0, *sl)]).ravel()
            x, cycles, rel = amg_mod.amg_solve(ml, b[a], x0, settings, name=f"row {a}")
            self.solve_log.append((cycles, rel))
            full[(a, *sl)] = x.reshape(full[(a, *sl)].shape)
        return full.reshape(k, -1)

    def _fit_matrix(self, parity: int):
        if parity in self._fit:
            return self._fit[parity]
        g = self.grid
        L = g.inscribed_radius
        r_in = 0.5 * L if self.matter_radius is None else max(0.5 * L, 1.05 * self.matter_radius)
        if r_in > 0.85 * L:
            r_in = 0.85 * L
        rel = g.relative_nodes
        r = np.sqrt(np.einsum("pi,pi->p", rel, rel))
        idx = np.flatnonzero((r >= r_in) & (r <= L))
        if idx.size > _FIT_NODES:
            idx = idx[:: -(-idx.size // _FIT_NODES)]
        rr, xr = r[idx], rel[idx]
        ls, ms = harmonic_lm(self.lmax)
        R = solid_harmonics(xr, self.lmax)
        s = np.where((ls + ms) % 2 == 0, 1, -1)
        zero = np.zeros_like(rr)
        # monopole c/r + d/r^2 (columns 0, 1)
        even_ok = (not g.half) or parity > 0
        cols = [1.0 / rr, 1.0 / rr**2] if even_ok else [zero, zero]
        # dipole c_j x_j / r^3 (columns 2, 3, 4), then its r^-3 partner x_j / r^4
        dip_ok = [(not g.half) or ((parity < 0) == (j == 2)) for j in range(3)]
        cols += [xr[:, j] / rr**3 if dip_ok[j] else zero for j in range(3)]
        cols += [xr[:, j] / rr**4 if dip_ok[j] else zero for j in range(3)]
        # l >= 2: R_lm / r^(2l+1) and R_lm / r^(2l+2)
        for c in range(R.shape[1]):
            if ls[c] < 2 or (g.half and s[c] != parity):
                continue
            cols.append(R[:, c] / rr ** (2 * ls[c] + 1))
            cols.append(R[:, c] / rr ** (2 * ls[c] + 2))
        B = np.stack(cols, axis=1)
        live = np.any(B != 0.0, axis=0)
        pinv = np.zeros((B.shape[1], B.shape[0]))
        pinv[live] = np.linalg.pinv(B[:, live])
        self._fit[parity] = (idx, pinv)
        return self._fit[parity]

    def _fit_coefficients(self, val: np.ndarray, vector: bool) -> np.ndarray:
        par = parities_of_batch(val.shape[0], vector, self.grid.half)
        out = np.zeros((val.shape[0], 5))
        for p in (1, -1):
            rows = np.flatnonzero(par == p)
            if rows.size == 0:
                continue
            idx, pinv = self._fit_matrix(p)
            out[rows] = (val[rows][:, idx] @ pinv.T)[:, :5]
        return out
