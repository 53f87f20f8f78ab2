"""Field solver ``fem``: the CF equations with finite elements (scikit-fem), a cross-check
of ``spectral``.

:class:`FEMSolver` meshes a ball around the body of the layout (:mod:`.mesh`: uniform
core of radius ``R_in`` enclosing the matter, geometric shell to ``R_out``; half-ball
under equatorial symmetry, octant under spherical symmetry), assembles P1 or P2 matrices
once (:mod:`.spaces`), and hands the discretization (:mod:`.discretization`) to the core's
nonlinear CF iteration :func:`cfframe.fields.solve_cf`, whose sources, acceleration,
convergence test and :class:`~cfframe.fields.CFMetric` it reuses unchanged.  The
``(psi, N psi)`` formulation is the default here: its sources are compact for a static
star, which the outer condition (Robin ``d_n u + u/R = 0`` or the exact multipole DtN
map, :mod:`.boundary`) then treats exactly.

Binaries (``max_bodies = 2``): one mesh around both stars (:mod:`.binary_mesh`), graded
to the single star's element size inside each star's ball and centred on the centre of
the smallest sphere holding both (:meth:`FEMSolver.binary_mesh_spec`); it is one domain
set carrying all the matter (body None: the sources are not split).

Mesh reuse.  The radii are rounded up on the geometric grid ``(1 + remesh_step)^j``, so
the mesh -- and everything assembled on it, AMG hierarchies included -- is reused while
the star's radius stays in one grid cell, translated with the body's centre; the previous
metric's mesh is kept while it still fits (hysteresis, :meth:`FEMSolver.mesh_spec`).  The
choice depends only on the layout and the previous metric, which a checkpoint restores,
so a resumed run picks the same meshes.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from cfframe.fields import CFFieldSolver, CFWarmStart, primitives_from_metric
from cfframe.fields.options import CFIterationOptions
from cfframe.interfaces import DomainSet, Layout
from cfframe.options import option

from .binary_mesh import BinaryMeshSpec, build_binary_mesh
from .discretization import FEMDiscretization
from .mesh import BallMeshSpec, build_ball_mesh, sector_for_symmetry
from .spaces import FEMOperators

__all__ = ["FEMSolver", "FEMOptions"]


@dataclass(frozen=True)
class FEMOptions(CFIterationOptions):
    formulation: str = option("psi", "variables of the scalar equations: (psi, N psi) with "
                              "psi = A^(1/2) (compact sources: the default here), or the "
                              "paper's (nu, beta) = (ln N, ln AN)", choices=("nu_beta", "psi"))
    degree: int = option(2, "Lagrange degree: 1 (P1) or 2 (P2 on curved elements)",
                         choices=(1, 2))
    cells: int = option(6, "cells along the radius of the uniformly resolved core ball "
                        "(element size ~ R_in / cells)", min=2, max=64)
    radius_from: str = option("support", "body radius the mesh is built on: 'support' "
                              "(kernel support of every particle) or 'surface' (density cut)",
                              choices=("support", "surface"))
    inner_radius_factor: float = option(1.0, "core radius R_in = factor x body radius "
                                        "(before rounding up)", min=0.5, max=10.0)
    outer_radius_factor: float = option(3.0, "outer radius R_out = factor x R_in",
                                        min=1.2, max=1000.0)
    radial_aspect: float = option(1.5, "radial / tangential size of the shell elements",
                                  min=0.25, max=8.0)
    boundary: str = option("dtn", "outer condition: 'robin' (d_n u + u/R = 0) or 'dtn' "
                           "(exact multipole Dirichlet-to-Neumann map up to l_max)",
                           choices=("dtn", "robin"))
    l_max: int = option(6, "highest multipole of the DtN condition and of the exterior "
                        "continuation", min=0, max=24)
    remesh_step: float = option(0.1, "radii rounded up to the grid (1 + step)^j: the mesh is "
                                "kept while the radius stays in one cell (0: exact radii)",
                                min=0.0, max=1.0)
    linear_tolerance: float = option(1e-12, "relative residual of the AMG-CG Poisson solves",
                                     min=0.0, min_inclusive=False, max=1e-4)
    linear_max_iterations: int = option(1000, "CG iterations before a linear solve fails",
                                        min=1)
    gradient_at_points: str = option("recovered", "gradients at particles: 'recovered' "
                                     "(continuous L2-projected) or 'element' (piecewise)",
                                     choices=("recovered", "element"))
    gradient_recovery: str = option("auto", "nodal gradients: L2 'projection' (mass-matrix "
                                    "solves), element 'averaging' (one sparse product), or "
                                    "'auto' (projection for P1, averaging for P2)",
                                    choices=("auto", "projection", "averaging"))
    symmetry: str = option("layout", "mesh symmetry: 'layout' takes the layout's "
                           "(none: ball, equatorial: half-ball, spherical: octant)",
                           choices=("layout", "none", "equatorial", "spherical"))


def _round_up(radius: float, step: float) -> float:
    """``radius`` rounded up on the grid ``(1 + step)^j`` (unchanged for step = 0)."""
    if step <= 0:
        return float(radius)
    g = math.log1p(step)
    j = math.ceil(math.log(radius) / g - 1e-9)
    return float(math.exp(j * g))


class FEMSolver(CFFieldSolver):
    """Finite-element field solver on a graded ball mesh (module docstring); a binary is
    solved on one mesh around both stars (:meth:`binary_mesh_spec`)."""

    Options = FEMOptions
    max_bodies = 2
    _CACHE = 2

    def __init__(self, options=None):
        super().__init__(options)
        self._operators: OrderedDict[tuple, FEMOperators] = OrderedDict()
        self._start = None  # the start of the solve under way (warm_start_for -> finish)

    # -- meshes and operators ----------------------------------------------------------------
    @classmethod
    def resolution_ladder(cls) -> dict[str, dict[str, Any]]:
        """P1 and P2 at increasing core cells, coarse to fine (``cfframe compare``); the
        default (P2, 6 cells) is the fourth rung."""
        rungs = [(1, 6), (1, 10), (2, 4), (2, 6), (2, 8), (2, 10)]
        return {f"P{d} n={n}": {"degree": d, "cells": n} for d, n in rungs}

    def _symmetry(self, layout: Layout) -> str:
        return layout.symmetry if self.options.symmetry == "layout" else self.options.symmetry

    def mesh_spec(self, layout: Layout, previous=None):
        """The mesh for this layout (radii rounded up, module docstring).

        ``previous`` (the mesh of the previous metric) is kept while it still fits: its
        core holds the body (``R_in >= factor x radius``) and is at most one grid step
        larger than needed.  This hysteresis stops a radius that fluctuates about a grid
        value from switching meshes every step; it depends only on the previous metric,
        which a checkpoint restores, so a resumed run makes the same choices.
        """
        if len(layout.bodies) == 2:
            return self.binary_mesh_spec(layout, previous)[0]
        if len(layout.bodies) != 1:
            raise ValueError(f"fem: a layout of {len(layout.bodies)} bodies; one or two")
        if not isinstance(previous, BallMeshSpec):
            previous = None
        o = self.options
        body = layout.bodies[0]
        radius = body.support_radius if o.radius_from == "support" else body.surface_radius
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"fem: body {o.radius_from} radius {radius!r} cannot size a mesh")
        needed = o.inner_radius_factor * radius
        r_in = _round_up(needed, o.remesh_step)
        sector = sector_for_symmetry(self._symmetry(layout))
        if previous is not None and previous.cells == o.cells and previous.sector == sector \
                and previous.radial_aspect == o.radial_aspect \
                and needed <= previous.inner_radius <= r_in * (1.0 + o.remesh_step) * (1 + 1e-12) \
                and previous.outer_radius == o.outer_radius_factor * previous.inner_radius:
            r_in = previous.inner_radius
        r_out = o.outer_radius_factor * r_in
        if not body.support_radius <= r_out:
            raise ValueError(f"fem: the matter (support radius {body.support_radius:.6g}) "
                             f"reaches beyond the outer sphere R_out = {r_out:.6g}; raise "
                             f"outer_radius_factor")
        return BallMeshSpec(r_in, r_out, o.cells, o.radial_aspect, sector)

    def _body_radius(self, body) -> float:
        o = self.options
        radius = body.support_radius if o.radius_from == "support" else body.surface_radius
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"fem: body {o.radius_from} radius {radius!r} cannot size a mesh")
        return float(radius)

    def binary_mesh_spec(self, layout: Layout, previous=None):
        """The mesh around both stars of a two-body layout and its centre: ``(spec, c0)``.

        * centre ``c0``: the centre of the smallest sphere holding both stars' balls of
          radius ``inner_radius_factor x radius`` (the point half-way between the far
          ends of the two balls along the line of centres; the midpoint of the centres
          for equal radii -- not the centre of mass, which would put the lighter star
          farther out and need a larger sphere); ``z = 0`` under equatorial symmetry;
        * fine balls: about each star's centre, radius ``inner_radius_factor x radius``
          rounded up on the grid ``(1 + remesh_step)^j`` as the single star's ``R_in``;
          element size ``r_k / cells`` inside (:mod:`.binary_mesh`);
        * ``R_out = outer_radius_factor x R_enc``, ``R_enc`` the radius about ``c0`` of
          the sphere holding both fine balls (the single star's ``R_in``): the same
          option measured from the mesh centre, so both stars fit whatever their
          separation.

        ``previous`` (the mesh of the previous metric) is kept while each star's needed
        ball, about its centre relative to the new ``c0``, still lies in that star's
        fine ball and the fine ball is at most one grid step larger than needed (the
        single star's hysteresis; the mesh is translated with ``c0``).  An orbiting
        binary therefore changes mesh every few degrees of orbit -- the box grading is
        aligned with the axes -- which costs an assembly each time; the choice depends
        only on the layout and the previous metric, so a resumed run makes it the same.
        """
        o = self.options
        sector = sector_for_symmetry(self._symmetry(layout))
        if sector == "octant":
            raise ValueError("fem: a two-body layout cannot be solved under spherical "
                             "symmetry (set symmetry = 'equatorial' or 'none')")
        centers = np.array([np.asarray(b.center, dtype=float).reshape(3)
                            for b in layout.bodies])
        if not np.all(np.isfinite(centers)):
            raise ValueError(f"fem: body centres {centers.tolist()} must be finite")
        needed = np.array([o.inner_radius_factor * self._body_radius(b)
                           for b in layout.bodies])
        axis = centers[1] - centers[0]
        dist = float(np.linalg.norm(axis))
        u = axis / dist if dist > 0 else np.zeros(3)
        c0 = 0.5 * ((centers[0] - needed[0] * u) + (centers[1] + needed[1] * u))
        if dist + needed[0] <= needed[1] or dist + needed[1] <= needed[0]:
            c0 = centers[int(np.argmax(needed))].copy()  # one ball holds the other
        if sector == "half":
            c0[2] = 0.0
            centers[:, 2] = 0.0
        rel = centers - c0
        radii = [_round_up(r, o.remesh_step) for r in needed]
        if isinstance(previous, BinaryMeshSpec) and previous.cells == o.cells \
                and previous.sector == sector and previous.radial_aspect == o.radial_aspect \
                and len(previous.radii) == 2:
            pc = np.asarray(previous.centers, dtype=float)
            fits = all(np.linalg.norm(rel[k] - pc[k]) + needed[k] <= previous.radii[k]
                       <= radii[k] * (1.0 + o.remesh_step) * (1 + 1e-12) for k in range(2))
            if fits and previous.outer_radius == o.outer_radius_factor \
                    * previous.enclosing_radius:
                spec = previous
                self._check_support(layout, rel, spec.outer_radius)
                return spec, c0
        fine = tuple(tuple(float(v) for v in c) for c in rel)
        r_enc = float(np.max(np.linalg.norm(rel, axis=1) + np.asarray(radii)))
        r_out = o.outer_radius_factor * r_enc
        self._check_support(layout, rel, r_out)
        spec = BinaryMeshSpec(fine, tuple(radii), o.cells, r_out, o.radial_aspect, sector)
        return spec, c0

    @staticmethod
    def _check_support(layout, rel, r_out):
        for k, body in enumerate(layout.bodies):
            reach = float(np.linalg.norm(rel[k])) + float(body.support_radius)
            if not reach <= r_out:
                raise ValueError(f"fem: the matter of body {k} (support radius "
                                 f"{body.support_radius:.6g}) reaches {reach:.6g} from the "
                                 f"mesh centre, beyond the outer sphere R_out = {r_out:.6g}; "
                                 f"raise outer_radius_factor")

    def operators(self, spec) -> FEMOperators:
        """Assembled operators of ``spec`` (cached: built once per mesh)."""
        o = self.options
        key = (spec, o.degree, o.boundary, o.l_max, o.linear_tolerance,
               o.linear_max_iterations)
        ops = self._operators.get(key)
        if ops is None:
            mesh = build_binary_mesh(spec) if isinstance(spec, BinaryMeshSpec) \
                else build_ball_mesh(spec)
            ops = FEMOperators(mesh, o.degree, o.boundary, o.l_max,
                               linear_tolerance=o.linear_tolerance,
                               linear_max_iterations=o.linear_max_iterations)
            self._operators[key] = ops
            while len(self._operators) > self._CACHE:
                self._operators.popitem(last=False)
        else:
            self._operators.move_to_end(key)
        return ops

    def discretize(self, layout: Layout, previous=None) -> FEMDiscretization:
        """The discretization for ``layout`` (``previous``: the previous metric, whose mesh
        is kept while it fits, see :meth:`mesh_spec`); a binary's mesh is centred on the
        point of :meth:`binary_mesh_spec`."""
        if len(layout.bodies) == 2:
            spec, center = self.binary_mesh_spec(layout, _previous_spec(previous))
        else:
            spec = self.mesh_spec(layout, _previous_spec(previous))
            center = layout.bodies[0].center
        return FEMDiscretization(self.operators(spec), center,
                                 self._symmetry(layout),
                                 gradient_at_points=self.options.gradient_at_points,
                                 gradient_recovery=self.options.gradient_recovery)

    def domain_sets(self, layout: Layout, previous=None) -> list[DomainSet]:
        """One mesh covering every body: the ball about a single star (its set carries body
        0), or the mesh around both stars of a binary (one set carrying all the matter,
        body None: no split of the sources)."""
        return [DomainSet(self.discretize(layout, previous),
                          0 if len(layout.bodies) == 1 else None)]

    def warm_start_for(self, sets, previous):
        """The start of the core's CF iteration on the new mesh.

        When only the centre moved (same mesh), the previous node values are taken as they
        are on the translated nodes: the mesh follows the body's centre of mass, so in
        mesh coordinates the fields change only as the matter changes about its centre --
        a rigid drift costs nothing -- and no interpolation error enters the start (the
        core's generic warm start evaluates the old fields at the new points, an error of
        the size of the discretisation).  The scalar Poisson solves of the first iteration
        are warm-started from the previous metric's primitive fields at the nodes -- the
        unknowns of those solves -- so their CG iterations start close (deterministic: only
        ``previous`` is used, which a checkpoint restores exactly).

        The angular momentum of the solve's globals is the core's surface integral on the
        outer sphere (exact at a finite radius, where Eq. 43 with N = A = 1 is not).

        A binary takes the same path: its mesh is kept (translated with the mesh centre)
        while it fits, and then the node values are carried along as they are.
        """
        disc = sets[0].discretization
        form = self.options.formulation
        translated = _translated_warm_start(disc, previous, form)
        start = previous if translated is None else _WarmStartOnly(translated)
        seed = _previous_primitives(disc, start, form)
        if seed is not None:
            disc.seed_poisson_guess(seed[:2])
        self._start = start
        return start

    def finish_solve(self, metric, sets):
        """The record says when the start was the previous node values carried along."""
        if isinstance(self._start, _WarmStartOnly):
            metric.record.details["start"] = "warm (node values carried with the mesh)"
        self._start = None
        return metric

    # -- checkpoints ---------------------------------------------------------------------------
    def discretization_from_state(self, description, state):
        """The mesh of a saved solve (None if it was made with other degree, boundary or
        l_max options)."""
        d = description
        o = self.options
        if int(d["degree"]) != o.degree or d["boundary"] != o.boundary \
                or int(d["l_max"]) != o.l_max:
            return None
        spec = spec_from_description(d)
        return FEMDiscretization(self.operators(spec), np.asarray(d["center"], dtype=float),
                                 str(d["symmetry"]),
                                 gradient_at_points=str(d["gradient_at_points"]),
                                 gradient_recovery=str(d["gradient_recovery"]))


def _previous_primitives(disc, previous, formulation: str):
    """Primitive fields ``(5, q)`` of ``previous`` at the nodes of ``disc`` (or None)."""
    if previous is None:
        return None
    ws = previous.warm_start()
    nodes = disc.nodes
    if isinstance(ws, CFWarmStart) and ws.formulation == formulation and \
            ws.nodes.shape == nodes.shape and np.array_equal(ws.nodes, nodes):
        return np.asarray(ws.values)
    try:
        m = previous.at(nodes)
    except ValueError:
        return None
    return primitives_from_metric(formulation, m.lapse, m.conformal_factor, m.shift)


class _WarmStartOnly:
    """A stand-in for the previous metric that offers only a prepared warm start."""

    def __init__(self, ws: CFWarmStart):
        self._ws = ws

    def warm_start(self):
        return self._ws

    def at(self, points):
        return self._ws.metric.at(points)


_SPEC_KEYS = ("inner_radius", "outer_radius", "cells", "radial_aspect", "sector", "degree",
              "boundary", "l_max", "mesh", "fine_centers", "fine_radii", "growth")


def spec_from_description(d) -> BallMeshSpec | BinaryMeshSpec:
    """The mesh spec of a discretization's ``describe()`` (ball, or binary if
    ``d["mesh"] == "binary"``)."""
    if d.get("mesh") == "binary":
        return BinaryMeshSpec.from_description(d)
    return BallMeshSpec(float(d["inner_radius"]), float(d["outer_radius"]), int(d["cells"]),
                        float(d["radial_aspect"]), str(d["sector"]))


def _translated_warm_start(disc, previous, formulation: str):
    """The previous node values carried along with the mesh (same mesh, new centre), or
    None when the mesh changed (the core then evaluates the previous metric at the new
    nodes)."""
    if previous is None:
        return None
    ws = previous.warm_start()
    if not isinstance(ws, CFWarmStart) or ws.formulation != formulation:
        return None
    state = ws.metric.to_state()
    if not state:
        return None
    old, new = state.get("discretization", {}), disc.describe()
    if any(old.get(k) != new.get(k) for k in _SPEC_KEYS) or ws.nodes.shape != disc.nodes.shape:
        return None
    delta = disc.center - np.asarray(old["center"], dtype=float)
    if not np.any(delta):
        return None  # same nodes: the core takes the values as they are
    if not np.allclose(ws.nodes + delta, disc.nodes, rtol=0, atol=1e-9 * disc.far_radius):
        return None
    return CFWarmStart(formulation, disc.nodes, np.array(ws.values, dtype=float), ws.metric)


def _previous_spec(previous) -> BallMeshSpec | BinaryMeshSpec | None:
    """The mesh of a previous fem metric (from its state), or None."""
    if previous is None:
        return None
    ws = previous.warm_start()
    if not isinstance(ws, CFWarmStart):
        return None
    d = (ws.metric.to_state() or {}).get("discretization")
    if not d or "sector" not in d or "cells" not in d:
        return None
    try:
        return spec_from_description(d)
    except (KeyError, ValueError, TypeError):
        return None
