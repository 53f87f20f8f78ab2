"""Field solver ``multigrid``: the CF equations on a uniform Cartesian grid, solved with pyamg.

:class:`MultigridSolver` covers the matter of the layout (one star, or both stars of a
binary) with one cube of ``cells`` cells per side (a half grid z >= 0 under equatorial
or spherical symmetry), boundary values from the multipole expansion of each source
(:mod:`.multipole`), and runs the core's CF iteration (:class:`cfframe.fields.CFFieldSolver`)
on it -- by default in the (psi, N psi) formulation, whose sources are compact, so
that the multipole boundary values are exact up to the neglected multipoles; in the
paper's (nu, beta) variables the beta source (Eq. 15) is not compact and the finite box
costs an O(M^2/L^2) error (measured in ``docs/multigrid.md``).

Grid placement, every solve:

* centre: the body's centre (two bodies: the centre of the smallest box around the
  spheres of their support radii), snapped to the lattice of spacing h, so a drifting
  star moves the grid by whole cells and most steps re-use the same nodes;
* half-width: ``box_factor`` x the radius R enclosing the matter (support radii) about
  the centre, or ``half_width`` if set; the previous half-width is kept while it lies in
  ``[1, 1 + rebox_tolerance]`` x the wanted one, so the grid does not breathe with the
  noise of R.

The AMG hierarchies depend only on the cell count, stencil and parity, so they are built
once per run (:mod:`.amg`).  Warm starts: the primitive fields of the previous metric,
moved to the new nodes, start the CF iteration; the linear solves start from the last
solution of the same kind (:mod:`.discretization`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cfframe.errors import OptionError
from cfframe.fields import CFFieldSolver, CFMetric, CFWarmStart
from cfframe.fields.options import CFIterationOptions
from cfframe.interfaces import DomainSet, Layout, Metric
from cfframe.options import option

from .amg import AMGSettings
from .discretization import GridDiscretization
from .evaluator import GridEvaluator
from .grid import CartesianGrid

__all__ = ["MultigridSolver", "MultigridOptions"]

#: z-parities of the five primitive rows (f1, f2, N^x, N^y, N^z) on a half grid
PRIMITIVE_PARITIES = np.array([1, 1, 1, 1, -1])


@dataclass(frozen=True)
class MultigridOptions(CFIterationOptions):
    formulation: str = option("psi", "variables of the scalar equations: (psi, N psi) with "
                              "psi = A^(1/2) (compact sources: the grid default), or the "
                              "paper's (nu, beta) = (ln N, ln AN)", choices=("nu_beta", "psi"))
    cells: int = option(64, "cells per side of the full cube (even); a half grid has "
                        "cells/2 in z", min=8, max=1024)
    box_factor: float = option(2.0, "box half-width / radius enclosing the matter (support "
                               "radii about the grid centre)", min=1.05, max=1000.0)
    half_width: float = option(0.0, "fixed box half-width (0: from box_factor)", min=0.0)
    rebox_tolerance: float = option(0.25, "keep the previous half-width while it is within "
                                    "[1, 1 + this] x the wanted one", min=0.0, max=4.0)
    order: int = option(2, "Laplacian and gradient order: 2 (7-point) or 4 (19-point "
                        "Mehrstellen, 5-point gradients)", choices=(2, 4))
    multipole_lmax: int = option(4, "highest multipole l of the outer boundary values",
                                 min=0, max=8)
    amg: str = option("ruge_stuben", "pyamg hierarchy (Ruge-Stuben: fewer cycles on these "
                      "Laplacians, measured in docs/multigrid.md)",
                      choices=("smoothed_aggregation", "ruge_stuben"))
    accel: str = option("cg", "Krylov acceleration of the cycles: 'cg' (robust: 11 cycles "
                        "to 1e-8 at 128^3 against 25 plain ones) or 'none' (plain V-cycles)",
                        choices=("cg", "none"))
    cycle: str = option("V", "multigrid cycle", choices=("V", "W"))
    linear_tolerance: float = option(1e-10, "relative residual of each linear solve",
                                     min=0.0, min_inclusive=False, max=1e-2)
    max_cycles: int = option(100, "cycles (CG iterations) allowed per linear solve", min=1)
    fixed_cycles: int = option(0, "if > 0: exactly this many warm-started cycles per linear "
                               "solve, the CF iteration converging the rest; 0: solve to "
                               "linear_tolerance", min=0, max=100)
    center_snap: bool = option(True, "snap the grid centre to the lattice of spacing h")
    symmetry: str = option("layout", "grid symmetry: 'layout' takes the layout's "
                           "('equatorial'/'spherical': half grid z >= 0)",
                           choices=("layout", "none", "equatorial", "spherical"))

    def validate(self):
        if self.cells % 2:
            raise OptionError(f"cells = {self.cells}: must be even")


class _RelocatedStart(Metric):
    """A previous metric whose warm start was moved to the nodes of a new grid."""

    def __init__(self, previous: CFMetric, start: CFWarmStart):
        self._previous = previous
        self._start = start
        self.record = previous.record
        self.globals = previous.globals

    def at(self, points):
        return self._previous.at(points)

    def warm_start(self):
        return self._start


def grid_from_description(d: dict[str, Any]) -> CartesianGrid:
    """The :class:`CartesianGrid` of a discretization's ``describe()`` dictionary."""
    return CartesianGrid(tuple(float(c) for c in d["center"]), float(d["half_width"]),
                         int(d["cells"]), str(d["symmetry"]))


class MultigridSolver(CFFieldSolver):
    """Uniform Cartesian grid + multipole boundary values + pyamg (cross-check solver); one
    grid covers every body of the layout."""

    Options = MultigridOptions
    max_bodies = 2

    def __init__(self, options=None):
        super().__init__(options)
        self._disc: GridDiscretization | None = None

    @classmethod
    def resolution_ladder(cls) -> dict[str, dict[str, Any]]:
        """Cells per side, coarse to fine (``cfframe compare``)."""
        return {f"{n}^3": {"cells": n} for n in (24, 32, 48, 64, 96)}

    # ----------------------------------------------------------------- grid placement
    def _symmetry(self, layout: Layout) -> str:
        return layout.symmetry if self.options.symmetry == "layout" else self.options.symmetry

    def amg_settings(self) -> AMGSettings:
        o = self.options
        return AMGSettings(method=o.amg, accel=o.accel, cycle=o.cycle,
                           tolerance=o.linear_tolerance, max_cycles=o.max_cycles,
                           fixed_cycles=o.fixed_cycles)

    def place_grid(self, layout: Layout, previous_half_width: float | None = None):
        """The grid for ``layout`` and the matter radius about its centre."""
        o = self.options
        symmetry = self._symmetry(layout)
        bodies = layout.bodies
        if not bodies:
            raise ValueError("multigrid: the layout has no body")
        centers = np.array([np.asarray(b.center, dtype=float) for b in bodies])
        radii = np.array([float(b.support_radius) for b in bodies])
        if not (np.all(np.isfinite(centers)) and np.all(np.isfinite(radii))
                and np.all(radii > 0)):
            raise ValueError(f"multigrid: body centres {centers.tolist()} / support radii "
                             f"{radii.tolist()} must be finite (radii positive)")
        c0 = 0.5 * ((centers - radii[:, None]).min(0) + (centers + radii[:, None]).max(0))
        if symmetry in ("equatorial", "spherical"):
            c0[2] = 0.0
        R = float((np.linalg.norm(centers - c0, axis=1) + radii).max())
        if o.half_width > 0:
            L = o.half_width
        else:
            want = o.box_factor * R
            if previous_half_width is not None and \
                    want <= previous_half_width <= want * (1.0 + o.rebox_tolerance):
                L = previous_half_width
            else:
                L = want * (1.0 + 0.5 * o.rebox_tolerance)
        h = 2.0 * L / o.cells
        c = h * np.round(c0 / h) if o.center_snap else c0
        R_c = float((np.linalg.norm(centers - c, axis=1) + radii).max())
        if R_c >= L:
            raise ValueError(f"multigrid: the matter (radius {R_c:.6g} about the grid centre) "
                             f"does not fit in the box of half-width {L:.6g}; raise "
                             f"box_factor or half_width")
        return CartesianGrid(tuple(c), L, o.cells, symmetry), R_c

    def discretize(self, layout: Layout, previous_half_width: float | None = None
                   ) -> GridDiscretization:
        grid, R = self.place_grid(layout, previous_half_width)
        old = self._disc
        if old is not None and old.grid == grid:
            return old
        o = self.options
        disc = GridDiscretization(grid, order=o.order, lmax=o.multipole_lmax,
                                  amg=self.amg_settings(), matter_radius=R)
        if old is not None:
            disc.inherit(old)
        self._disc = disc
        return disc

    # ----------------------------------------------------------------- solving
    def domain_sets(self, layout: Layout, previous=None) -> list[DomainSet]:
        """One grid covering every body (no split of the sources)."""
        prev_grid = self._grid_of(previous)
        if prev_grid is not None and prev_grid.cells == self.options.cells:
            disc = self.discretize(layout, prev_grid.half_width)
        else:
            disc = self.discretize(layout)
        return [DomainSet(disc, 0 if len(layout.bodies) == 1 else None)]

    def warm_start_for(self, sets, previous):
        """The previous metric, its warm start moved to the new grid's nodes if it moved."""
        return self._relocate(previous, self._grid_of(previous), sets[0].discretization)

    def finish_solve(self, metric, sets):
        """Linear-cycle counts in the record; the linear solves' memory in the state."""
        disc = sets[0].discretization
        cycles = [c for c, _ in disc.solve_log]
        metric.record.details["linear_cycles"] = {"solves": len(cycles),
                                                  "total": int(np.sum(cycles)),
                                                  "max": int(np.max(cycles)) if cycles else 0}
        disc.solve_log.clear()
        return self._with_memory(metric, disc)

    @staticmethod
    def _with_memory(metric: CFMetric, disc: GridDiscretization) -> CFMetric:
        """The metric with the linear solves' warm-start memory in its checkpoint state:
        it shapes the next solves (with ``fixed_cycles`` their results), so a resumed run
        needs it to continue bit-identically."""
        ws = metric.warm_start()
        state = dict(metric.to_state() or {})
        for (k, vector), vals in disc.memory.items():
            state[f"memory_{k}_{'vector' if vector else 'scalar'}"] = np.array(vals)
        return CFMetric(metric.expansions, metric.formulation, metric.record, metric.globals,
                        nodes=ws.nodes, node_values=ws.values, state=state)

    @staticmethod
    def _grid_of(metric) -> CartesianGrid | None:
        if not isinstance(metric, CFMetric):
            return None
        state = metric.to_state() or {}
        d = state.get("discretization")
        if not isinstance(d, dict) or d.get("method") != "multigrid":
            return None
        return grid_from_description(d)

    @staticmethod
    def _relocate(previous, prev_grid: CartesianGrid | None, disc: GridDiscretization):
        """The previous metric, its warm start moved to ``disc``'s nodes if the grid moved."""
        if prev_grid is None or prev_grid == disc.grid:
            return previous
        ws = previous.warm_start()
        if ws is None:
            return previous
        pts = prev_grid.clamp(disc.nodes)
        ev = GridEvaluator(prev_grid, ws.values,
                           parities=PRIMITIVE_PARITIES if prev_grid.half else None)
        vals, _ = ev.evaluate(pts, gradient=False)
        return _RelocatedStart(previous, CFWarmStart(ws.formulation, np.asarray(disc.nodes),
                                                     vals, previous))

    def discretization_from_state(self, description, state):
        """The grid of a saved solve, with its linear solves' memory restored (the next
        solve on this grid continues from it)."""
        d = description
        grid = grid_from_description(d)
        o = self.options
        mr = float(d.get("matter_radius", -1.0))
        disc = GridDiscretization(grid, order=int(d.get("order", o.order)),
                                  lmax=int(d.get("lmax", o.multipole_lmax)),
                                  amg=self.amg_settings(), matter_radius=mr if mr > 0 else None)
        for key, vals in state.items():
            if key.startswith("memory_"):
                _, k, kind = key.split("_")
                disc.memory[(int(k), kind == "vector")] = np.asarray(vals, dtype=float)
        self._disc = disc
        return disc
