"""Graded tetrahedral mesh of a ball (or half-ball / octant) for the ``fem`` field solver.

The mesh is built reproducibly (no random numbers, no external mesher) in two parts:

* **core ball** of radius ``R_in`` with uniform resolution: a cube ``[-1, 1]^3`` of
  ``2n`` cells per edge, each cell split into 6 Kuhn tetrahedra whose common diagonal
  points away from the centre (the subdivision is mirrored octant by octant), mapped to
  the ball by ``x = R_in s d(omega)`` with ``s = |xi|_inf`` and ``omega = xi / s`` on the
  cube surface.  ``d`` is the *equiangular* cubed-sphere direction
  ``d = eta / |eta|, eta_i = tan(pi omega_i / 4)``, so the angular spacing on every cube
  shell is ``pi / (4 k)`` for shell ``k``: tangential and radial sizes are both about
  ``R_in / n`` everywhere in the core.  Because the mirrored Kuhn tetrahedra never cross
  the planes ``|xi_i| = |xi_j|``, the map is smooth on every element (it is homogeneous of
  degree one at the centre), which gives curved P2 elements their full accuracy.
* **graded shell** from ``R_in`` to ``R_out``: the triangulated surface of the core is
  extruded radially in ``L`` geometric layers ``r_k = R_in (R_out/R_in)^(k/L)``, each prism
  split into three tetrahedra by the rule "the diagonal of a quadrilateral face starts at
  the vertex of smallest surface index" (conforming whatever the orientation).  The ratio
  ``r_{k+1}/r_k = 1 + a pi/(4n)`` is set by the radial aspect ``a`` of the shell elements,
  so the element size grows like ``r``: fine inside the star, coarse outside.

Under equatorial symmetry only ``z >= 0`` is meshed (``sector="half"``); under spherical
symmetry the octant ``x, y, z >= 0`` (``sector="octant"``).  The symmetry planes are mesh
planes; the physical boundary is the sphere ``|x| = R_out`` (its vertices lie on it).

Every vertex keeps its *logical* coordinates (``omega``, ``s``), so the P2 mesh places
its edge nodes on the smooth map (isoparametric elements that follow the spherical shells
and the outer sphere) rather than on straight chords.  Coordinates are relative to the
mesh centre; a translated mesh (a moving star) has the same matrices.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["BallMeshSpec", "BallMesh", "build_ball_mesh", "SECTORS", "SECTOR_FRACTION",
           "sector_for_symmetry", "skfem_mesh_of"]

#: Meshed part of the ball for each sector; the symmetry planes are ``x_i = 0`` for the
#: axes listed.
SECTORS = {"ball": (), "half": (2,), "octant": (0, 1, 2)}
#: Fraction of the full ball covered by each sector.
SECTOR_FRACTION = {"ball": 1.0, "half": 0.5, "octant": 0.125}


def sector_for_symmetry(symmetry: str) -> str:
    """The meshed sector for a layout symmetry: none -> ball, equatorial -> half,
    spherical -> octant."""
    try:
        return {"none": "ball", "equatorial": "half", "spherical": "octant"}[symmetry]
    except KeyError:
        raise ValueError(f"fem mesh: unknown symmetry {symmetry!r}; expected 'none', "
                         f"'equatorial' or 'spherical'") from None


@dataclass(frozen=True)
class BallMeshSpec:
    """Geometry and resolution of a graded ball mesh.

    inner_radius : R_in, radius of the uniformly resolved core ball
    outer_radius : R_out, radius of the outer boundary sphere (> R_in)
    cells : n, cells along the half-edge of the core cube (element size ~ R_in / n)
    radial_aspect : radial / tangential size of the shell elements (1 = isotropic)
    sector : "ball", "half" (z >= 0) or "octant" (x, y, z >= 0)
    """

    inner_radius: float
    outer_radius: float
    cells: int
    radial_aspect: float = 1.5
    sector: str = "ball"

    def __post_init__(self):
        if not (np.isfinite(self.inner_radius) and self.inner_radius > 0):
            raise ValueError(f"fem mesh: inner_radius = {self.inner_radius!r} must be > 0")
        if not (np.isfinite(self.outer_radius) and self.outer_radius > self.inner_radius):
            raise ValueError(f"fem mesh: outer_radius = {self.outer_radius!r} must exceed "
                             f"inner_radius = {self.inner_radius!r}")
        if int(self.cells) != self.cells or self.cells < 1:
            raise ValueError(f"fem mesh: cells = {self.cells!r} must be a positive integer")
        if not (self.radial_aspect > 0):
            raise ValueError(f"fem mesh: radial_aspect = {self.radial_aspect!r} must be > 0")
        if self.sector not in SECTORS:
            raise ValueError(f"fem mesh: sector = {self.sector!r}; expected one of "
                             f"{', '.join(SECTORS)}")

    @property
    def layers(self) -> int:
        """Number L of geometric layers of the shell."""
        q = 1.0 + self.radial_aspect * np.pi / (4.0 * self.cells)
        return max(1, int(np.ceil(np.log(self.outer_radius / self.inner_radius) / np.log(q)
                                  - 1e-9)))


def _direction(omega: np.ndarray) -> np.ndarray:
    """Equiangular cubed-sphere direction of points ``omega (3, m)`` of the cube surface."""
    eta = np.tan(0.25 * np.pi * omega)
    return eta / np.linalg.norm(eta, axis=0)


@dataclass(frozen=True)
class BallMesh:
    """A graded tetrahedral ball mesh (relative coordinates, centre at the origin).

    p : (3, Nv) vertex positions
    t : (4, Nt) tetrahedra (vertex indices)
    omega : (3, Nv) logical direction on the cube surface (0 at the centre)
    s : (Nv,) logical radius: ``|xi|_inf`` in the core (<= 1), ``1 + layer`` in the shell
    spec : the :class:`BallMeshSpec` it was built from
    """

    p: np.ndarray
    t: np.ndarray
    omega: np.ndarray
    s: np.ndarray
    spec: BallMeshSpec

    # -- the smooth map from logical to physical coordinates ------------------------------
    def radius_of(self, s: np.ndarray) -> np.ndarray:
        """Physical radius of logical radius ``s`` (linear in the core, geometric outside)."""
        sp = self.spec
        L = sp.layers
        q = sp.outer_radius / sp.inner_radius
        s = np.asarray(s, dtype=float)
        return np.where(s <= 1.0, sp.inner_radius * s,
                        sp.inner_radius * q ** ((np.maximum(s, 1.0) - 1.0) / L))

    def physical(self, omega: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The smooth map of logical coordinates ``omega (3, m)``, ``s (m,)`` to space.

        Shell (s >= 1): ``x = r(s) d(omega)``.  Core (s <= 1): the blend
        ``x = R_in s [(1 - s^2) omega / sqrt(3) + s^2 d(omega)]`` of the cube inscribed in
        the sphere (an affine map near the centre, so curved P2 elements stay regular there)
        and the equiangular sphere (reached at s = 1); every ray's radius grows with s.
        """
        omega = np.asarray(omega, dtype=float)
        s = np.asarray(s, dtype=float)
        out = np.zeros_like(omega)
        ok = s > 0
        d = _direction(omega[:, ok])
        sk = s[ok]
        core = sk <= 1.0
        b = np.where(core, sk * sk, 1.0)
        blend = (1.0 - b) * omega[:, ok] / np.sqrt(3.0) + b * d
        out[:, ok] = self.radius_of(sk) * np.where(core, blend, d)
        return out

    def edge_midpoints(self, edges: np.ndarray) -> np.ndarray:
        """Points of the smooth map half-way (in logical coordinates) along ``edges (2, E)``.

        Core edges are halved in the cube coordinates ``xi = s omega``; shell edges in
        (``omega``, ``s``) -- the two agree on the core surface ``s = 1``.
        """
        a, b = edges
        sa, sb = self.s[a], self.s[b]
        core = np.maximum(sa, sb) <= 1.0
        xi = 0.5 * (sa * self.omega[:, a] + sb * self.omega[:, b])
        s_core = np.max(np.abs(xi), axis=0)
        om_core = np.divide(xi, s_core, out=np.zeros_like(xi), where=s_core > 0)
        om_shell = 0.5 * (self.omega[:, a] + self.omega[:, b])
        omega = np.where(core, om_core, om_shell)
        s = np.where(core, s_core, 0.5 * (sa + sb))
        return self.physical(omega, s)

    # -- derived data ----------------------------------------------------------------------
    @property
    def nvertices(self) -> int:
        return self.p.shape[1]

    @property
    def nelements(self) -> int:
        return self.t.shape[1]

    @cached_property
    def outer_vertices(self) -> np.ndarray:
        """Indices of the vertices on the outer sphere."""
        return np.flatnonzero(self.s >= 1.0 + self.spec.layers - 1e-12)

    def skfem_mesh(self, degree: int = 1):
        """The scikit-fem mesh: ``MeshTet1`` (straight) or ``MeshTet2`` (curved, edge nodes
        on the smooth map)."""
        return skfem_mesh_of(self, degree)

    def describe(self) -> dict:
        sp = self.spec
        return {"inner_radius": sp.inner_radius, "outer_radius": sp.outer_radius,
                "cells": sp.cells, "layers": sp.layers, "radial_aspect": sp.radial_aspect,
                "sector": sp.sector, "vertices": self.nvertices, "tetrahedra": self.nelements}


def skfem_mesh_of(mesh, degree: int = 1):
    """The scikit-fem mesh of a ball or binary mesh (``p``, ``t``, ``edge_midpoints``):
    ``MeshTet1`` (straight) or ``MeshTet2`` (edge nodes on the mesh's smooth map)."""
    from skfem import MeshTet1, MeshTet2

    m1 = MeshTet1(mesh.p, mesh.t)
    if degree == 1:
        return m1
    if degree != 2:
        raise ValueError(f"fem mesh: degree = {degree!r}; expected 1 or 2")
    m2 = MeshTet2.from_mesh(m1)
    nv = mesh.nvertices
    doflocs = np.array(m2.doflocs, copy=True)
    # MeshTet2 numbers the edge nodes after the vertices, in the order of m1.edges
    mid = 0.5 * (mesh.p[:, m1.edges[0]] + mesh.p[:, m1.edges[1]])
    if doflocs.shape[1] != nv + m1.edges.shape[1] or \
            not np.allclose(doflocs[:, nv:], mid, rtol=0, atol=1e-12 * mesh.spec.outer_radius):
        raise RuntimeError("fem mesh: unexpected node numbering of skfem.MeshTet2")
    doflocs[:, nv:] = mesh.edge_midpoints(m1.edges)
    return MeshTet2(doflocs, m1.t)


def _core(n: int, sector: str):
    """Vertices (integer cube coordinates) and Kuhn tetrahedra of the core cube."""
    planes = SECTORS[sector]
    lo = [0 if d in planes else -n for d in range(3)]
    shape = tuple(n - lo[d] + 1 for d in range(3))
    grid = np.stack(np.meshgrid(*[np.arange(lo[d], n + 1) for d in range(3)], indexing="ij"),
                    axis=0).reshape(3, -1)

    def vid(ijk):  # vertex id of integer coordinates (3, m)
        return np.ravel_multi_index(tuple(ijk[d] - lo[d] for d in range(3)), shape)

    cells = np.stack(np.meshgrid(*[np.arange(lo[d], n) for d in range(3)], indexing="ij"),
                     axis=0).reshape(3, -1)
    sign = np.where(cells >= 0, 1, -1)          # octant of the cell centre (c + 1/2)
    near = np.where(sign > 0, cells, cells + 1)  # corner nearest the centre of the ball
    tets = []
    for perm in itertools.permutations(range(3)):
        v = near.copy()
        verts = [vid(v)]
        for d in perm:
            v = v.copy()
            v[d] += sign[d]
            verts.append(vid(v))
        tets.append(np.stack(verts))
    t = np.concatenate(tets, axis=1)
    return grid, t


def _surface_triangles(grid: np.ndarray, t: np.ndarray, n: int) -> np.ndarray:
    """Faces of the core tetrahedra that lie on the cube surface, ``(3, F)``."""
    faces = np.concatenate([t[[0, 1, 2]], t[[0, 1, 3]], t[[0, 2, 3]], t[[1, 2, 3]]], axis=1)
    g = grid[:, faces]  # (3 coords, 3 verts, F)
    on = np.zeros(faces.shape[1], dtype=bool)
    for d in range(3):
        for side in (-n, n):
            on |= np.all(g[d] == side, axis=0)
    return faces[:, on]


def build_ball_mesh(spec: BallMeshSpec) -> BallMesh:
    """Build the graded mesh described by ``spec`` (deterministic)."""
    n = int(spec.cells)
    grid, t_core = _core(n, spec.sector)
    s_core = np.max(np.abs(grid), axis=0) / n
    omega_core = np.divide(grid / n, s_core, out=np.zeros(grid.shape), where=s_core > 0)

    tri = _surface_triangles(grid, t_core, n)
    surf = np.unique(tri)                         # core vertex ids on the cube surface
    local = np.full(grid.shape[1], -1, dtype=np.int64)
    local[surf] = np.arange(len(surf))
    tri_local = np.sort(local[tri], axis=0)       # a < b < c by surface index
    ns, L, nv0 = len(surf), spec.layers, grid.shape[1]

    def layer_id(k, j):  # global id of surface vertex j on layer k (k = 0: the core surface)
        return np.where(k == 0, surf[j], nv0 + (k - 1) * ns + j)

    shell = []
    a, b, c = tri_local
    for k in range(L):
        A, B, C = layer_id(k, a), layer_id(k, b), layer_id(k, c)
        A1, B1, C1 = layer_id(k + 1, a), layer_id(k + 1, b), layer_id(k + 1, c)
        shell += [np.stack([A, B, C, C1]), np.stack([A, B, B1, C1]),
                  np.stack([A, A1, B1, C1])]
    t = np.concatenate([t_core] + shell, axis=1).astype(np.int64)

    omega = np.concatenate([omega_core, np.tile(omega_core[:, surf], L)], axis=1)
    s = np.concatenate([s_core, np.repeat(1.0 + np.arange(1, L + 1), ns)])
    mesh = BallMesh(p=np.zeros((3, len(s))), t=t, omega=omega, s=s, spec=spec)
    p = mesh.physical(omega, s)
    # the outer vertices exactly on the sphere, the symmetry planes exactly at 0
    p[:, mesh.outer_vertices] *= spec.outer_radius / np.linalg.norm(
        p[:, mesh.outer_vertices], axis=0)
    for d in SECTORS[spec.sector]:
        p[d, np.abs(omega[d]) < 1e-15] = 0.0
    object.__setattr__(mesh, "p", p)
    _check_orientation(s * omega, p, t)
    return mesh


def _signed_volumes(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    e1, e2, e3 = (p[:, t[i]] - p[:, t[0]] for i in (1, 2, 3))
    return np.einsum("ij,ij->j", e1, np.cross(e2, e3, axis=0)) / 6.0


def _check_orientation(logical: np.ndarray, p: np.ndarray, t: np.ndarray) -> None:
    """Every tetrahedron keeps its orientation from logical (s omega) to physical space
    with a non-negligible volume: the map does not fold."""
    v_log = _signed_volumes(logical, t)
    v = _signed_volumes(p, t)
    scale = np.max(np.linalg.norm(p, axis=0)) ** 3
    bad = (np.sign(v) != np.sign(v_log)) | (np.abs(v) <= 1e-14 * scale)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise RuntimeError(f"fem mesh: tetrahedron {i} is folded or degenerate "
                           f"(volume {v[i]:.3e}, logical {v_log[i]:.3e})")
