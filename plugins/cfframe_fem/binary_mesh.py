"""One graded tetrahedral mesh around both stars of a binary, for the ``fem`` field solver.

A single star keeps its ball mesh (:mod:`.mesh`); two stars are meshed together, in
coordinates relative to the mesh centre, in two parts:

* **core box** ``[-b_x, b_x] x [-b_y, b_y] x [-b_z, b_z]`` (``[0, b_z]`` under equatorial
  symmetry) holding both fine balls -- ball k of centre ``c_k`` and radius ``r_k`` (the
  star's rounded support radius) -- on a tensor-product grid graded per axis: along axis d
  the spacing is ``sigma_d(x) = min_k [h_k + (g - 1) dist(x, I_kd)]``, ``h_k = r_k / cells``
  the fine size of star k, ``I_kd = [c_kd - r_k, c_kd + r_k]`` the projection of its ball,
  ``g`` the growth rate of the spacing away from it.  Nodes are equidistributed in
  ``int dx / sigma`` on each side of 0, so 0 is a node, the spacing is at most ``sigma``
  and a mirror-symmetric pair of stars gives a mirror-symmetric grid.  Each box cell is
  split into 6 Kuhn tetrahedra whose common diagonal points away from the centre
  (mirrored octant by octant, as in the ball core), so the core is invariant under every
  reflection ``x_d -> -x_d`` of a symmetric grid.  The half-widths ``b_d`` are the stars'
  extent, each at least half the largest (the box aspect stays <= 2, which keeps the
  shell's prisms from shearing).  The cells are boxes: the Kuhn tetrahedra are
  path simplices, never obtuse.
* **graded shell** from the box surface to the sphere ``|x| = R_out``: every surface
  vertex ``p`` is moved out along its ray in ``L`` layers ``x_k = p (R_out/|p|)^(k/L)``,
  the prisms split into three tetrahedra by the rule of the ball shell ("the diagonal
  of a quadrilateral face starts at the smaller vertex") with the vertices ordered by
  ``(|i_x|, |i_y|, |i_z|)`` of their grid indices -- an order that reflections keep, and
  strict among the vertices of one cell -- so the shell is as mirror-symmetric as the
  core.  ``L`` follows the ball's rule with the fine size: the layer ratio is
  ``1 + a h / R_enc`` (``a`` the radial aspect, ``R_enc`` the radius enclosing the
  fine balls), so the element size grows like r outside the stars.

P2 edge nodes: core edges are straight (the core map is affine per cell); shell edges take
the smooth map at their logical midpoint (the mean surface point and the mean layer), so
the elements follow the rays and the outer sphere, and the shell meets the box along
straight edges (conforming geometry).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .mesh import SECTORS, _check_orientation, skfem_mesh_of

__all__ = ["BinaryMeshSpec", "BinaryMesh", "build_binary_mesh", "GROWTH"]

#: growth of the core spacing per unit distance (in units of the spacing) away from a star
GROWTH = 1.25


@dataclass(frozen=True)
class BinaryMeshSpec:
    """Geometry and resolution of the mesh around two stars (relative coordinates).

    centers : fine-ball centres ``c_k`` relative to the mesh centre, one ``(x, y, z)`` per
        star
    radii : fine-ball radii ``r_k`` (element size ``r_k / cells`` inside ball k)
    cells : fine cells per ball radius, as ``cells`` of the ball mesh
    outer_radius : R_out, radius of the outer boundary sphere about the mesh centre
    radial_aspect : radial / tangential size of the shell elements
    sector : "ball" or "half" (z >= 0)
    growth : growth of the core spacing away from the stars (:data:`GROWTH`)
    """

    centers: tuple
    radii: tuple
    cells: int
    outer_radius: float
    radial_aspect: float = 1.5
    sector: str = "half"
    growth: float = GROWTH

    def __post_init__(self):
        c = np.asarray(self.centers, dtype=float)
        r = np.asarray(self.radii, dtype=float)
        if c.ndim != 2 or c.shape[1] != 3 or len(c) != len(r) or len(r) < 1:
            raise ValueError(f"fem binary mesh: centers {self.centers!r} and radii "
                             f"{self.radii!r} must give one (x, y, z) and one radius per star")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(r)) and np.all(r > 0)):
            raise ValueError(f"fem binary mesh: centers / radii must be finite, radii > 0 "
                             f"(got {self.centers!r}, {self.radii!r})")
        if int(self.cells) != self.cells or self.cells < 1:
            raise ValueError(f"fem binary mesh: cells = {self.cells!r} must be a positive "
                             f"integer")
        if not self.radial_aspect > 0:
            raise ValueError(f"fem binary mesh: radial_aspect = {self.radial_aspect!r} must "
                             f"be > 0")
        if self.sector not in ("ball", "half"):
            raise ValueError(f"fem binary mesh: sector = {self.sector!r}; two stars are "
                             f"meshed as a 'ball' or a 'half' ball (no octant symmetry)")
        if self.sector == "half" and np.any(np.abs(c[:, 2]) > 0):
            raise ValueError(f"fem binary mesh: under equatorial symmetry the stars lie in "
                             f"z = 0 (centres {self.centers!r})")
        if not self.growth >= 1.0:
            raise ValueError(f"fem binary mesh: growth = {self.growth!r} must be >= 1")
        extent = self.half_widths
        corner = float(np.linalg.norm(extent))
        if not (np.isfinite(self.outer_radius) and self.outer_radius > corner):
            raise ValueError(f"fem binary mesh: the outer sphere R_out = {self.outer_radius!r} "
                             f"does not hold the core box around the stars (corner at "
                             f"{corner:.6g}); raise outer_radius_factor")

    @property
    def enclosing_radius(self) -> float:
        """Radius about the mesh centre of the sphere holding every fine ball."""
        c = np.asarray(self.centers, dtype=float)
        return float(np.max(np.linalg.norm(c, axis=1) + np.asarray(self.radii, dtype=float)))

    @property
    def fine_sizes(self) -> np.ndarray:
        return np.asarray(self.radii, dtype=float) / self.cells

    @property
    def half_widths(self) -> np.ndarray:
        """Half-widths ``b_d`` of the core box: the stars' extent along each axis, each at
        least half the largest."""
        c = np.abs(np.asarray(self.centers, dtype=float))
        r = np.asarray(self.radii, dtype=float)
        b = np.max(c + r[:, None], axis=0)
        return np.maximum(b, 0.5 * b.max())

    @property
    def layers(self) -> int:
        """Number L of layers of the shell (ratio ``1 + a h / R_enc`` per layer)."""
        q = 1.0 + self.radial_aspect * float(self.fine_sizes.min()) / self.enclosing_radius
        return max(1, int(np.ceil(np.log(self.outer_radius / self.enclosing_radius)
                                  / np.log(q) - 1e-9)))

    def spacing(self, axis: int, x: np.ndarray) -> np.ndarray:
        """The wanted core spacing ``sigma_axis(x)`` (module docstring)."""
        x = np.asarray(x, dtype=float)
        c = np.asarray(self.centers, dtype=float)[:, axis]
        r = np.asarray(self.radii, dtype=float)
        h = r / self.cells
        dist = np.maximum(np.abs(x[None, :] - c[:, None]) - r[:, None], 0.0)
        return np.min(h[:, None] + (self.growth - 1.0) * dist, axis=0)

    def describe(self) -> dict:
        return {"mesh": "binary", "fine_centers": [list(map(float, c)) for c in self.centers],
                "fine_radii": [float(r) for r in self.radii], "growth": float(self.growth),
                "inner_radius": self.enclosing_radius, "outer_radius": float(self.outer_radius),
                "cells": int(self.cells), "layers": self.layers,
                "radial_aspect": float(self.radial_aspect), "sector": self.sector}

    @classmethod
    def from_description(cls, d: dict) -> BinaryMeshSpec:
        return cls(tuple(tuple(float(v) for v in c) for c in d["fine_centers"]),
                   tuple(float(r) for r in d["fine_radii"]), int(d["cells"]),
                   float(d["outer_radius"]), float(d["radial_aspect"]), str(d["sector"]),
                   float(d["growth"]))


def _side_nodes(spec: BinaryMeshSpec, axis: int, b: float, sign: float) -> np.ndarray:
    """Grid coordinates ``0 < |x_1| < ... < |x_m| = b`` on one side of 0, equidistributed in
    ``int dx / sigma`` (so the spacing is at most ``sigma``)."""
    t = np.linspace(0.0, b, 8193)
    f = 1.0 / spec.spacing(axis, sign * t)
    xi = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])
    m = max(1, int(math.ceil(xi[-1] - 1e-9)))
    x = np.interp(np.arange(1, m + 1) * (xi[-1] / m), xi, t)
    x[-1] = b
    return x


def _axis_tables(spec: BinaryMeshSpec):
    """Per axis: the coordinate table and the index range ``lo .. hi`` (0 at index 0)."""
    b = spec.half_widths
    planes = SECTORS[spec.sector]
    tables, lo, hi = [], [], []
    for d in range(3):
        pos = _side_nodes(spec, d, float(b[d]), 1.0)
        neg = np.zeros(0) if d in planes else -_side_nodes(spec, d, float(b[d]), -1.0)
        tables.append(np.concatenate([neg[::-1], [0.0], pos]))
        lo.append(-len(neg))
        hi.append(len(pos))
    return tables, np.array(lo), np.array(hi)


def _kuhn_box(lo, hi):
    """Integer vertices and the mirrored Kuhn tetrahedra of the index box ``lo .. hi``."""
    shape = tuple(int(hi[d] - lo[d] + 1) for d in range(3))
    grid = np.stack(np.meshgrid(*[np.arange(lo[d], hi[d] + 1) for d in range(3)],
                                indexing="ij"), axis=0).reshape(3, -1)

    def vid(ijk):
        return np.ravel_multi_index(tuple(ijk[d] - lo[d] for d in range(3)), shape)

    cells = np.stack(np.meshgrid(*[np.arange(lo[d], hi[d]) for d in range(3)],
                                 indexing="ij"), axis=0).reshape(3, -1)
    sign = np.where(cells >= 0, 1, -1)
    near = np.where(sign > 0, cells, cells + 1)  # the cell corner nearest the centre
    tets = []
    for perm in itertools.permutations(range(3)):
        v = near.copy()
        verts = [vid(v)]
        for d in perm:
            v = v.copy()
            v[d] += sign[d]
            verts.append(vid(v))
        tets.append(np.stack(verts))
    return grid, np.concatenate(tets, axis=1)


def _box_surface(grid, t, lo, hi, planes):
    """Faces of the core tetrahedra on the outer faces of the box (not the symmetry
    planes), ``(3, F)``."""
    faces = np.concatenate([t[[0, 1, 2]], t[[0, 1, 3]], t[[0, 2, 3]], t[[1, 2, 3]]], axis=1)
    g = grid[:, faces]
    on = np.zeros(faces.shape[1], dtype=bool)
    for d in range(3):
        on |= np.all(g[d] == hi[d], axis=0)
        if d not in planes:
            on |= np.all(g[d] == lo[d], axis=0)
    return faces[:, on]


@dataclass(frozen=True)
class BinaryMesh:
    """The mesh around two stars (relative coordinates, centre at the origin).

    p : (3, Nv) vertex positions;  t : (4, Nt) tetrahedra
    base : (3, Nv) the vertex's point on the box (itself in the core)
    layer : (Nv,) shell layer (0 in the core, L on the outer sphere)
    spec : the :class:`BinaryMeshSpec`
    """

    p: np.ndarray
    t: np.ndarray
    base: np.ndarray
    layer: np.ndarray
    spec: BinaryMeshSpec

    def physical(self, base: np.ndarray, layer: np.ndarray) -> np.ndarray:
        """The shell map ``x = p (R_out / |p|)^(k / L)`` (the identity at k = 0)."""
        base = np.asarray(base, dtype=float)
        layer = np.asarray(layer, dtype=float)
        rho = np.linalg.norm(base, axis=0)
        scale = np.where(layer > 0, (self.spec.outer_radius / np.where(rho > 0, rho, 1.0))
                         ** (layer / self.spec.layers), 1.0)
        return base * scale

    def edge_midpoints(self, edges: np.ndarray) -> np.ndarray:
        """Points of the smooth map half-way (in logical coordinates) along ``edges (2, E)``."""
        a, b = edges
        mid = self.physical(0.5 * (self.base[:, a] + self.base[:, b]),
                            0.5 * (self.layer[a] + self.layer[b]))
        core = (self.layer[a] == 0) & (self.layer[b] == 0)
        mid[:, core] = 0.5 * (self.p[:, a[core]] + self.p[:, b[core]])
        return mid

    @property
    def nvertices(self) -> int:
        return self.p.shape[1]

    @property
    def nelements(self) -> int:
        return self.t.shape[1]

    @cached_property
    def outer_vertices(self) -> np.ndarray:
        return np.flatnonzero(self.layer == self.spec.layers)

    def skfem_mesh(self, degree: int = 1):
        """The scikit-fem mesh (``MeshTet1``, or ``MeshTet2`` with curved shell edges)."""
        return skfem_mesh_of(self, degree)

    def describe(self) -> dict:
        d = self.spec.describe()
        d.update({"vertices": self.nvertices, "tetrahedra": self.nelements})
        return d


def build_binary_mesh(spec: BinaryMeshSpec) -> BinaryMesh:
    """Build the mesh described by ``spec`` (deterministic)."""
    planes = SECTORS[spec.sector]
    tables, lo, hi = _axis_tables(spec)
    grid, t_core = _kuhn_box(lo, hi)
    p_core = np.stack([tables[d][grid[d] - lo[d]] for d in range(3)])

    tri = _box_surface(grid, t_core, lo, hi, planes)
    surf = np.unique(tri)
    # a reflection-invariant order, strict among the vertices of one cell
    rank = np.empty(len(surf), dtype=np.int64)
    a = np.abs(grid[:, surf])
    rank[np.lexsort((surf, a[2], a[1], a[0]))] = np.arange(len(surf))
    local = np.full(grid.shape[1], -1, dtype=np.int64)
    local[surf] = rank
    order = np.argsort(local[tri], axis=0)
    tri = np.take_along_axis(tri, order, axis=0)  # each triangle's vertices by rank
    pos = np.full(grid.shape[1], -1, dtype=np.int64)
    pos[surf] = np.arange(len(surf))
    ns, L, nv0 = len(surf), spec.layers, grid.shape[1]

    def layer_id(k, v):  # global id of core-surface vertex v on layer k
        return v if k == 0 else nv0 + (k - 1) * ns + pos[v]

    ta, tb, tc = tri
    shell = []
    for k in range(L):
        A, B, C = layer_id(k, ta), layer_id(k, tb), layer_id(k, tc)
        A1, B1, C1 = layer_id(k + 1, ta), layer_id(k + 1, tb), layer_id(k + 1, tc)
        shell += [np.stack([A, B, C, C1]), np.stack([A, B, B1, C1]),
                  np.stack([A, A1, B1, C1])]
    t = np.concatenate([t_core] + shell, axis=1).astype(np.int64)

    base = np.concatenate([p_core, np.tile(p_core[:, surf], L)], axis=1)
    layer = np.concatenate([np.zeros(nv0), np.repeat(np.arange(1, L + 1, dtype=float), ns)])
    mesh = BinaryMesh(p=np.zeros_like(base), t=t, base=base, layer=layer, spec=spec)
    p = mesh.physical(base, layer)
    out = mesh.outer_vertices
    p[:, out] *= spec.outer_radius / np.linalg.norm(p[:, out], axis=0)
    object.__setattr__(mesh, "p", p)
    # a non-folded reference embedding: every shell layer a copy of the box scaled by 1 + k
    _check_orientation(base * (1.0 + layer), p, t)
    return mesh
