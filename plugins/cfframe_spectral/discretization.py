"""The spectral discretization: nested domains around one centre, as the core's CF iteration
sees them (:class:`cfframe.interfaces.Discretization`).

Nodes are the tensor product of the radial nodes of every domain (nucleus, shells,
compactified external domain; none at r = 0 or r = infinity) and the angular grid
(:mod:`.angular`), ordered ``q = (i_radial_over_all_domains * n_ang + i_angle)``.  A
batch of fields ``(k, q)`` is viewed as ``(k, R, n_ang)``; every operation is

    angular analysis (matmul) -> radial matrices per l or per parity -> synthesis (matmul)

with the matrices of :class:`~.operators.SpectralOperators` scaled to the nucleus radius.

Field kinds.  ``vector=True`` says a batch is made of Cartesian vectors (rows 3j, 3j+1,
3j+2 = x, y, z).  Under equatorial symmetry their z components are odd in z (they use the
l + m odd harmonics); under spherical symmetry a vector is radial, ``V = v(r) n``, and
its radial function obeys the l = 1 radial operator.  Without symmetry the flag changes
nothing.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cfframe.errors import FieldSolveError
from cfframe.interfaces import Discretization

from .angular import SPHERICAL_DIRECTION
from .operators import operators_for

__all__ = ["SpectralDiscretization"]


class SpectralDiscretization(Discretization):
    """Nucleus of radius ``nucleus_radius`` centred on ``center``, shells out to
    ``shell_factors`` x that radius, compactified domain to infinity.

    Parameters
    ----------
    center : (3,) centre of the domain set (the body's centre of mass)
    nucleus_radius : radius of the nucleus (the star's surface, from the layout)
    n_r, n_theta, n_phi : points per domain (radial, latitudinal, longitudinal)
    shell_factors : outer radii of the shells in units of the nucleus radius, increasing
    symmetry : "none", "equatorial" or "spherical"
    nucleus_shape : "sphere" (default) or "ellipsoid": the nucleus boundary on the
        ellipsoid of semi-axes ``axes`` (absolute; inside the first shell's outer sphere)
        whose a axis is at ``angle`` from x in the x-y plane (:mod:`.mapped`); nodes,
        weights, Poisson solves, gradients and evaluation follow the mapping
    """

    has_far_field_dipole = True

    far_radius = np.inf

    def __init__(self, center, nucleus_radius: float, *, n_r: int = 17, n_theta: int = 13,
                 n_phi: int = 12, shell_factors=(2.0,), symmetry: str = "none",
                 nucleus_shape: str = "sphere", axes=None, angle: float = 0.0):
        if not np.isfinite(nucleus_radius) or nucleus_radius <= 0:
            raise ValueError(f"spectral: nucleus_radius = {nucleus_radius!r} must be finite "
                             f"and positive")
        self.center = np.asarray(center, dtype=float).reshape(3)
        self.scale = float(nucleus_radius)
        self.symmetry = symmetry
        self.ops = operators_for(int(n_r), int(n_theta), int(n_phi),
                                 tuple(float(f) for f in shell_factors), symmetry)
        ops, ang = self.ops, self.ops.angular
        self.R, self.n_ang = ops.R, ang.n_ang
        self.r_nodes = self.scale * ops.r_nodes
        #: the surface-fitted nucleus (:mod:`.mapped`), None for the spherical one
        self.mapped = None
        self.nucleus_shape = nucleus_shape
        if nucleus_shape == "ellipsoid":
            self.mapped = self._mapped_nucleus(axes, angle)
        elif nucleus_shape != "sphere":
            raise ValueError(f"spectral: nucleus_shape = {nucleus_shape!r}: 'sphere' or "
                             f"'ellipsoid'")
        if self.mapped is None:
            self._nodes = (self.center + self.r_nodes[:, None, None]
                           * ang.directions[None, :, :]).reshape(-1, 3)
            self._weights = (self.scale**3 * ops.radial_weights[:, None]
                             * ang.weights[None, :]).ravel()
        else:
            rr = np.repeat(ops.r_nodes[:, None], self.n_ang, axis=1)
            rr[:2 * ops.n_r] = self.mapped.r_mapped
            self._nodes = (self.center + self.scale * rr[:, :, None]
                           * ang.directions[None, :, :]).reshape(-1, 3)
            self._weights = (self.scale**3 * self.mapped.radial_weights(ops)
                             * ang.weights[None, :]).ravel()
        self._nodes.setflags(write=False)
        self._weights.setflags(write=False)
        #: point sets prepared for evaluation (the evaluator's cache, :mod:`.evaluator`)
        self._prepared_points: list = []
        # unit vectors at the angular nodes
        x, s, c, sn = ang.x, ang.s, np.cos(ang.phi), np.sin(ang.phi)
        self._e_r = np.stack([s * c, s * sn, x], -1)
        self._e_t = np.stack([x * c, x * sn, -s], -1)
        self._e_p = np.stack([-sn, c, np.zeros_like(c)], -1)

    # -- the contract --------------------------------------------------------------------
    @property
    def nodes(self) -> np.ndarray:
        return self._nodes

    @property
    def volume_weights(self) -> np.ndarray:
        return self._weights

    @property
    def radii(self) -> np.ndarray:
        """Domain boundaries: nucleus radius and the outer radii of the shells."""
        return self.scale * np.array([1.0, *self.ops.shell_factors])

    def inner_ball(self):
        """The nucleus and shells: their nodes integrate exactly over ``r <= radii[-1]``
        (the compactified domain, the last ``n_r`` radial nodes, covers the rest)."""
        mask = np.zeros((self.R, self.n_ang), dtype=bool)
        mask[: self.R - self.ops.n_r] = True
        return float(self.radii[-1]), mask.ravel()

    def describe(self) -> dict[str, Any]:
        ang = self.ops.angular
        return {"nodes": int(self._nodes.shape[0]), "symmetry": self.symmetry,
                "domains": self.ops.n_domains, "n_r": self.ops.n_r,
                "n_theta": ang.n_theta, "n_phi": ang.n_phi, "l_max": ang.L, "m_max": ang.M,
                "center": self.center.tolist(), "radii": self.radii.tolist(),
                "nucleus_radius": self.scale, "shell_factors": list(self.ops.shell_factors),
                **self._describe_shape()}

    def _mapped_nucleus(self, axes, angle):
        """The ellipsoidal nucleus: ``axes`` absolute semi-axes (a, b, c), ``angle`` the
        direction of a from x in the x-y plane (the binary frame angle plus the lag)."""
        from .mapped import EllipsoidSurface, MappedNucleus

        if self.symmetry == "spherical":
            raise ValueError("spectral: nucleus_shape = 'ellipsoid' needs an angular grid "
                             "(symmetry 'none' or 'equatorial', not 'spherical')")
        ax = np.asarray(axes, dtype=float).reshape(-1) if axes is not None else None
        if ax is None or ax.shape != (3,) or not np.all(np.isfinite(ax)) or np.any(ax <= 0):
            raise ValueError(f"spectral: nucleus_shape = 'ellipsoid' needs three finite "
                             f"positive semi-axes, got {axes!r}")
        if not np.isfinite(angle):
            raise ValueError(f"spectral: ellipsoid angle {angle!r} must be finite")
        self._axes, self._angle = ax, float(angle)
        return MappedNucleus(self.ops, EllipsoidSurface(ax / self.scale, angle))

    def _describe_shape(self):
        if self.mapped is None:
            return {}
        return {"nucleus_shape": "ellipsoid", "axes": self._axes.tolist(),
                "angle": self._angle}

    def solve_poisson(self, source, guess=None, *, vector: bool = False) -> np.ndarray:
        """``Lap u = source`` with u -> 0 at infinity, for a batch ``(k, q)`` (exact BC)."""
        src, squeeze = self._batch(source, "source")
        if not np.all(np.isfinite(src)):
            row = int(np.flatnonzero(~np.all(np.isfinite(src), axis=1))[0])
            raise FieldSolveError(f"spectral solve_poisson: source row {row} is not finite")
        if self.symmetry == "spherical" and vector:
            v = self._radial_of_vector(src)
            sol = self._vector_from_radial(self.scale**2 * (v @ self.ops.green[1].T))
        elif self.mapped is not None:
            sol = np.empty_like(src)
            for par, rows in self._parity_groups(src.shape[0], vector):
                sol[rows] = self.mapped.solve(self, src[rows], par) * self.scale**2
        else:
            sol = np.empty_like(src)
            for par, rows in self._parity_groups(src.shape[0], vector):
                C = self._analyse(src[rows], par)
                U = self._apply_green(C, par)
                sol[rows] = self._synthesise(U, par) * self.scale**2
        return sol[0] if squeeze else sol

    def gradient(self, values, *, vector: bool = False) -> np.ndarray:
        """Cartesian gradients ``(k, q, 3)`` at the nodes (spectrally exact)."""
        val, squeeze = self._batch(values, "values")
        k = val.shape[0]
        if self.symmetry == "spherical" and vector:
            out = self._vector_gradient_spherical(val)
        elif self.mapped is not None:
            out = np.empty((k, self.R, self.n_ang, 3))
            for par, rows in self._parity_groups(k, vector):
                out[rows] = self.mapped.gradient(self, val[rows], par) / self.scale
            out = out.reshape(k, -1, 3)
        else:
            out = np.empty((k, self.R, self.n_ang, 3))
            for par, rows in self._parity_groups(k, vector):
                C = self._analyse(val[rows], par)
                DC = self._radial_op(self.ops.d_dr, C, par)
                OC = self._radial_op(self.ops.over_r, C, par)
                syn = self.ops.synthesis[par]
                R, kg, nb = C.shape
                g = DC.reshape(R * kg, nb) @ syn["grad_r"]
                g += OC.reshape(R * kg, nb) @ syn["grad_o"]
                out[rows] = g.reshape(R, kg, 3, self.n_ang).transpose(1, 0, 3, 2) / self.scale
            out = out.reshape(k, -1, 3)
        return out[0] if squeeze else out

    def evaluator(self, values, *, vector: bool = False):
        from .evaluator import SpectralEvaluator

        val, _ = self._batch(values, "values")
        return SpectralEvaluator(self, val, vector=vector)

    def far_field(self, values, *, vector: bool = False) -> np.ndarray:
        """``lim r f`` of the monopole of each field, exact (compactified domain)."""
        val, squeeze = self._batch(values, "values")
        out = np.zeros(val.shape[0])
        n, ops = self.ops.n_r, self.ops
        ext = slice(self.R - n, self.R)
        if self.symmetry == "spherical" and vector:
            return out[0] if squeeze else out  # radial vectors have no monopole
        for par, rows in self._parity_groups(val.shape[0], vector):
            if par != 1:
                continue
            f00 = self._analyse(val[rows], par)[ext, :, 0].T  # column 0 is (l, m) = (0, 0)
            at_inf = f00 @ ops.at_infinity
            # relative to the whole batch (a vector's largest component): a monopole or
            # component that vanishes by symmetry (N^x, N^z of a rotating star) is
            # round-off, not a field that fails to decay
            scale_f = np.maximum(np.abs(f00).max(axis=1), np.abs(val).max())
            if np.any(np.abs(at_inf) > 1e-6 * np.maximum(scale_f, 1e-300)):
                i = int(np.flatnonzero(np.abs(at_inf) > 1e-6 * scale_f)[0])
                raise ValueError(f"spectral far_field: field row {i} does not vanish at "
                                 f"infinity (monopole {at_inf[i]!r} there)")
            out[rows] = (f00 @ ops.du_at_infinity) * self.scale / np.sqrt(4.0 * np.pi)
        return out[0] if squeeze else out

    def far_field_dipole(self, values, *, vector: bool = False) -> np.ndarray:
        """``lim r^2 (3/4pi) \\oint f n_j dOmega`` for each field, ``(k, 3)``, exact.

        The coefficient c_j of the dipole fall-off ``f ~ c_j n_j / r^2``; it gives the
        angular momentum of Eq. (43) from the shift (:mod:`cfframe.fields.surface`).
        """
        val, squeeze = self._batch(values, "values")
        k = val.shape[0]
        out = np.zeros((k, 3))
        n, ops = self.ops.n_r, self.ops
        ext = slice(self.R - n, self.R)
        if self.symmetry == "spherical":
            if vector:
                v = self._radial_of_vector(val)[:, ext]
                lim = 0.5 * (v @ ops.d2u_at_infinity) * self.scale**2
                for j in range(k // 3):
                    out[3 * j:3 * j + 3] = lim[j] * np.eye(3)
            return out[0] if squeeze else out
        norm = np.sqrt(3.0 / (4.0 * np.pi))
        for par, rows in self._parity_groups(k, vector):
            b = self.ops.angular.basis[par]
            C = self._analyse(val[rows], par)[ext].transpose(1, 0, 2)  # (kg, n, nb)
            for j, (l, m, kind) in enumerate(((1, 1, 0), (1, 1, 1), (1, 0, 0))):
                col = b.col[l, m, kind] if b.L >= 1 and b.M >= m else -1
                if col < 0:
                    continue
                out[rows, j] = norm * 0.5 * (C[:, :, col] @ ops.d2u_at_infinity) \
                    * self.scale**2
        return out[0] if squeeze else out

    # -- internals -----------------------------------------------------------------------
    def _batch(self, a, name):
        a = np.asarray(a, dtype=float)
        q = self._nodes.shape[0]
        if a.ndim == 1:
            a = a[None, :]
            squeeze = True
        else:
            squeeze = False
        if a.ndim != 2 or a.shape[1] != q:
            raise ValueError(f"spectral: {name} must have shape (k, {q}) or ({q},), got "
                             f"{np.shape(a)}")
        return a, squeeze

    def _parity_groups(self, k: int, vector: bool):
        """(parity, row indices) groups of a batch."""
        if vector and k % 3:
            raise ValueError(f"spectral: a vector batch needs a multiple of 3 rows, got {k}")
        if self.symmetry == "equatorial" and vector:
            rows = np.arange(k)
            odd = rows % 3 == 2
            return [(1, rows[~odd]), (-1, rows[odd])]
        return [(1, np.arange(k))]

    # Internal layout of coefficients: (R, k, nb) -- radial index first, so that radial
    # matrices act on a contiguous (R, k nb) block and angular ones on (R k, nb).
    def _analyse(self, vals, par):
        """Nodal values (k, q) -> angular coefficients at the radial nodes (R, k, nb)."""
        k = vals.shape[0]
        v = vals.reshape(k, self.R, self.n_ang).transpose(1, 0, 2).reshape(self.R * k, -1)
        return (v @ self.ops.angular.analysis[par]).reshape(self.R, k, -1)

    def _synthesise(self, coef, par, which="Y"):
        """(R, k, nb) -> nodal values (k, q) with the synthesis matrix ``which``."""
        R, k, nb = coef.shape
        mat = self.ops.synthesis[par][which]
        out = coef.reshape(R * k, nb) @ mat
        return out.reshape(R, k, mat.shape[1]).transpose(1, 0, 2).reshape(k, -1)

    def _apply_green(self, C, par):
        """Per-l radial Green's matrices on (R, k, nb) coefficients (one stacked matmul)."""
        b = self.ops.angular.basis[par]
        R, k, nb = C.shape
        pad = np.concatenate([C, np.zeros((R, k, 1))], axis=-1)
        nl, cmax = b.gather.shape
        g = pad[:, :, b.gather].transpose(2, 0, 1, 3).reshape(nl, R, k * cmax)
        sol = np.matmul(self.ops.green_for(par), g)
        out = np.empty((R, k, nb + 1))
        out[:, :, b.gather] = sol.reshape(nl, R, k, cmax).transpose(1, 2, 0, 3)
        return out[:, :, :nb]

    def _radial_op(self, mats, C, par):
        """Apply the per-parity radial matrices ``mats[p]`` to the l-parity-p columns."""
        R, k, nb = C.shape
        flat = C.reshape(R, k * nb)
        even = (mats[0] @ flat).reshape(R, k, nb)
        odd = (mats[1] @ flat).reshape(R, k, nb)
        ne = self.ops.angular.basis[par].n_even
        even[:, :, ne:] = odd[:, :, ne:]
        return even

    def _spherical_components(self, C, par):
        """(d_r f, (1/r) d_theta f, (1/(r sin theta)) d_phi f) at the nodes, (k, R, n_ang)."""
        inv = 1.0 / self.scale
        k = C.shape[1]
        DC = self._radial_op(self.ops.d_dr, C, par)
        OC = self._radial_op(self.ops.over_r, C, par)
        Fr = self._synthesise(DC, par).reshape(k, self.R, self.n_ang) * inv
        Ftp = self._synthesise(OC, par, "Ytp").reshape(k, self.R, 2, self.n_ang) * inv
        return Fr, Ftp[:, :, 0], Ftp[:, :, 1]

    # spherical symmetry: radial vectors V = v(r) n
    def _radial_of_vector(self, vals):
        k3 = vals.shape[0]
        if k3 % 3:
            raise ValueError(f"spectral: a vector batch needs a multiple of 3 rows, got {k3}")
        return np.einsum("jiq,i->jq", vals.reshape(k3 // 3, 3, -1), SPHERICAL_DIRECTION)

    def _vector_from_radial(self, v):
        return (v[:, None, :] * SPHERICAL_DIRECTION[None, :, None]).reshape(-1, v.shape[1])

    def _vector_gradient_spherical(self, vals):
        v = self._radial_of_vector(vals)  # (kv, R)
        dv = v @ self.ops.d_dr[1].T / self.scale
        vr = v @ self.ops.over_r[1].T / self.scale
        n = SPHERICAL_DIRECTION
        nn = np.outer(n, n)
        # d_i V^j = v' n_i n_j + (v/r)(delta_ij - n_i n_j); rows are components j
        g = dv[:, :, None, None] * nn + vr[:, :, None, None] * (np.eye(3) - nn)
        # g[kv, q, i, j] -> out[kv*3 + j, q, i]
        return g.transpose(0, 3, 1, 2).reshape(-1, v.shape[1], 3)
