"""Evaluation of spectral fields and their gradients at arbitrary points (the particles).

For the points of one domain the field is ``f(x) = sum_{a,b} R_a(xi) C[a, b] Y_b(theta, phi)``
(a radial, b angular).  The angular sum is a GEMM, ``Z = Y_points @ C`` with
``Y_points (m, n_b)`` and ``C (n_b, k n_r)``, done once for Y, dY/dtheta and
(1/sin) dY/dphi stacked (3m rows); the radial sum ``sum_a R_a Z_a`` is a short numba
loop (n_r terms).  The gradient is assembled from the spherical components

    d_r f = sum R'_a Z^Y_a,  (1/r) d_theta f = sum (R_a/r) Z^theta_a,
    (1/(r sin theta)) d_phi f = sum (R_a/r) Z^phi_a,

with the regular forms of :meth:`~.domains.RadialDomain.over_r` and of the angular
derivatives, so points at the origin or on the axis are fine.  Points are processed in
chunks (bounded memory); under equatorial symmetry points with z < 0 are mirrored.
"""

from __future__ import annotations

import numba
import numpy as np

from cfframe.interfaces import FieldEvaluator

from .angular import SPHERICAL_DIRECTION

__all__ = ["SpectralEvaluator"]

#: points per block: the harmonics and the GEMM output of a block stay in cache.  A sweep
#: of 128/256/512/1024 points (5 and 20 fields, 17 x 13 x 12) found 256 fastest for both.
_CHUNK = 256


@numba.njit(cache=True, inline="always")
def _radial_sums(Z, m, p, R, dR, O, want_grad, v, fr, ft, fp):
    """Point p's radial sums of one parity block (both contraction kernels): the value
    ``v`` and the radial and angular derivative sums ``fr``, ``ft``, ``fp`` per field."""
    n = R.shape[1]
    k = v.shape[0]
    v[:] = 0.0
    fr[:] = 0.0
    ft[:] = 0.0
    fp[:] = 0.0
    for a in range(n):
        r = R[p, a]
        zy = Z[p, a * k:(a + 1) * k]
        if want_grad:
            d = dR[p, a]
            o = O[p, a]
            zt = Z[m + p, a * k:(a + 1) * k]
            zp = Z[2 * m + p, a * k:(a + 1) * k]
            for j in range(k):
                v[j] += r * zy[j]
                fr[j] += d * zy[j]
                ft[j] += o * zt[j]
                fp[j] += o * zp[j]
        else:
            for j in range(k):
                v[j] += r * zy[j]


@numba.njit(cache=True)
def _radial_contract(Z, m, R, dR, O, x, s, cph, sph, want_grad, idx, rows, val, grad):
    """Radial sums for one parity block: ``Z`` is (3m, n*k) (rows: Y, dY/dtheta,
    (1/sin) dY/dphi blocks of m points; columns radial a major, field j minor).

    val[rows[j], idx[p]] += sum_a R[p, a] Z[p, a, j]; the gradient from the spherical
    components d_r f (R'), (1/r) d_theta f and (1/(r sin)) d_phi f (R/r).
    """
    k = rows.shape[0]
    v = np.empty(k)
    fr = np.empty(k)
    ft = np.empty(k)
    fp = np.empty(k)
    for p in range(m):
        _radial_sums(Z, m, p, R, dR, O, want_grad, v, fr, ft, fp)
        q = idx[p]
        for j in range(k):
            val[rows[j], q] += v[j]
        if want_grad:
            er0, er1, er2 = s[p] * cph[p], s[p] * sph[p], x[p]
            et0, et1, et2 = x[p] * cph[p], x[p] * sph[p], -s[p]
            ep0, ep1 = -sph[p], cph[p]
            for j in range(k):
                g = grad[rows[j], q]
                g[0] += fr[j] * er0 + ft[j] * et0 + fp[j] * ep0
                g[1] += fr[j] * er1 + ft[j] * et1 + fp[j] * ep1
                g[2] += fr[j] * er2 + ft[j] * et2


@numba.njit(cache=True)
def _radial_contract_mapped(Z, m, R, dR, O, x, s, cph, sph, g_rho, kappa, want_grad, idx,
                            rows, val, grad):
    """As :func:`_radial_contract` in a mapped domain (surface-fitted nucleus, first
    shell): ``dR`` and ``O`` are d/drho and 1/rho of the reference coordinate rho, and the
    gradient is ``U_rho grad rho + (rho / r) [(1/rho) d_theta U e_theta
    + (1/(rho sin)) d_phi U e_phi]`` (``g_rho`` (m, 3), ``kappa = rho / r``)."""
    k = rows.shape[0]
    v = np.empty(k)
    fr = np.empty(k)
    ft = np.empty(k)
    fp = np.empty(k)
    for p in range(m):
        _radial_sums(Z, m, p, R, dR, O, want_grad, v, fr, ft, fp)
        q = idx[p]
        for j in range(k):
            val[rows[j], q] += v[j]
        if want_grad:
            g0, g1, g2 = g_rho[p, 0], g_rho[p, 1], g_rho[p, 2]
            kp = kappa[p]
            et0, et1, et2 = x[p] * cph[p], x[p] * sph[p], -s[p]
            ep0, ep1 = -sph[p], cph[p]
            for j in range(k):
                g = grad[rows[j], q]
                a_t = kp * ft[j]
                a_p = kp * fp[j]
                g[0] += fr[j] * g0 + a_t * et0 + a_p * ep0
                g[1] += fr[j] * g1 + a_t * et1 + a_p * ep1
                g[2] += fr[j] * g2 + a_t * et2


class SpectralEvaluator(FieldEvaluator):
    """Evaluates a batch of fields ``(k, q)`` of a :class:`SpectralDiscretization`.

    Coefficients are computed once here (angular analysis); :meth:`evaluate` then costs
    about three GEMMs of shape ``(m, n_b) x (n_b, k n_r)``.  Evaluators of the same
    discretization can be merged with :meth:`concat` (one pass over the points).
    """

    def __init__(self, disc, values: np.ndarray, *, vector: bool = False):
        self.disc = disc
        self.vector = bool(vector)
        self.k = values.shape[0]
        ops = disc.ops
        n, D = ops.n_r, ops.n_domains
        self._groups = []  # (parity, rows, coefficient matrices per domain)
        if disc.symmetry == "spherical":
            if self.vector:
                v = disc._radial_of_vector(values)  # (kv, R)
                self._radial = ("vector", v.reshape(v.shape[0], D, n))
            else:
                c = values.reshape(self.k, D, n)  # values on the single ray = f(r)
                self._radial = ("scalar", c)
            self._coef_radial = {}
            for kind, arr in (self._radial,):
                p = 1 if kind == "vector" else 0
                cs = []
                for d, dom in enumerate(ops.domains):
                    Vinv = np.linalg.inv(dom.values(dom.xi, p))
                    cs.append(arr[:, d, :] @ Vinv.T)  # (k', n) coefficients
                self._coef_radial = cs
            return
        for par, rows in disc._parity_groups(self.k, self.vector):
            C = disc._analyse(values[rows], par).transpose(1, 0, 2)  # (kg, R, nb)
            b = ops.angular.basis[par]
            per_dom = []
            for d, dom in enumerate(ops.domains):
                Cd = C[:, d * n:(d + 1) * n, :]
                mats = []
                for p, cols in ((0, slice(0, b.n_even)), (1, slice(b.n_even, b.nb))):
                    Vinv = np.linalg.inv(dom.values(dom.xi, p if dom.kind == "nucleus" else 0))
                    coef = np.einsum("ab,kbc->kac", Vinv, Cd[:, :, cols])  # (kg, n, nbp)
                    # GEMM layout (nb_p, n * kg): radial index major, field minor
                    mats.append(np.ascontiguousarray(
                        coef.transpose(2, 1, 0).reshape(coef.shape[2], -1)))
                per_dom.append(mats)
            self._groups.append((par, np.asarray(rows), per_dom))

    @classmethod
    def concat(cls, evaluators):
        """One evaluator for the rows of several evaluators of the same discretization."""
        evaluators = list(evaluators)
        disc = evaluators[0].disc
        if any(e.disc is not disc for e in evaluators) or disc.symmetry == "spherical":
            return None
        out = cls.__new__(cls)
        out.disc, out.vector, out.k = disc, None, sum(e.k for e in evaluators)
        out._groups = []
        off = 0
        for e in evaluators:
            for par, rows, per_dom in e._groups:
                out._groups.append((par, rows + off, per_dom))
            off += e.k
        return out

    # -----------------------------------------------------------------------------------
    def evaluate(self, points, gradient: bool = True):
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(pts)):
            raise ValueError("spectral evaluate: points must be finite")
        m = pts.shape[0]
        disc = self.disc
        rel = pts - disc.center
        mirror = None
        if disc.symmetry == "equatorial":
            mirror = rel[:, 2] < 0
            rel = rel.copy()
            rel[mirror, 2] *= -1.0
        r = np.sqrt(np.einsum("pi,pi->p", rel, rel))
        vals = np.zeros((self.k, m))
        grads = np.zeros((self.k, m, 3)) if gradient else np.zeros((1, 1, 3))
        dom_index = np.searchsorted(disc.radii, r, side="left")  # 0 nucleus ... external
        if getattr(disc, "mapped", None) is not None:  # the ellipsoid bounds the nucleus
            dom_index = disc.mapped.domain_of(rel / disc.scale, r / disc.scale, dom_index)
        if disc.symmetry == "spherical":
            val = np.zeros((m, self.k))
            grad = np.zeros((m, self.k, 3)) if gradient else None
            self._evaluate_spherical(rel, r, dom_index, val, grad)
            vals = val.T.copy()
            grads = grad.transpose(1, 0, 2).copy() if gradient else None
        else:
            prepared = _cached_points(disc, points, gradient)
            if prepared is None:
                prepared = _PreparedPoints(disc, rel, r, dom_index, gradient,
                                           keep=_keeps(disc, points))
                if prepared.keep:
                    _remember(disc, points, gradient, prepared)
            buffers = self._buffers(gradient, _CHUNK)
            for chunk in prepared.chunks(self._groups, buffers):
                self._contract_chunk(chunk, gradient, buffers, vals, grads)
            if not gradient:
                grads = None
        if mirror is not None and mirror.any():
            sv, _ = self._mirror_signs()
            vals[:, mirror] *= sv[:, None]
            if gradient:
                grads[:, mirror, :2] *= sv[:, None, None]
                grads[:, mirror, 2] *= -sv[:, None]
        return vals, grads

    def _buffers(self, gradient, chunk):
        """Reusable blocks (no allocation per chunk): harmonics and GEMM outputs."""
        nrow = 3 if gradient else 1
        out = {}
        n = self.disc.ops.n_r
        for g, (par, rows, _) in enumerate(self._groups):
            b = self.disc.ops.angular.basis[par]
            out[par, "Y"] = np.empty(nrow * chunk * b.nb)
            for p in (0, 1):
                out[g, p] = np.empty((nrow * chunk, n * rows.size))
        return out

    def _mirror_signs(self):
        sv = np.ones(self.k)
        for par, rows, _ in self._groups:
            sv[rows] = par
        return sv, sv

    def _contract_chunk(self, chunk, gradient, buffers, vals, grads):
        """Accumulate the fields at the points of one chunk (all in domain d) into
        vals/grads: the angular GEMM per parity and radial parity, then the radial sum."""
        d, sel, x, s, cph, sph, radial, Y = chunk
        ops = self.disc.ops
        dom = ops.domains[d]
        m = sel.size
        nrow = 3 if gradient else 1
        for g, (par, rows, per_dom) in enumerate(self._groups):
            b = ops.angular.basis[par]
            flat = Y[par].reshape(nrow * m, b.nb)
            for p, cols in ((0, slice(0, b.n_even)), (1, slice(b.n_even, b.nb))):
                mat = per_dom[d][p]
                if mat.shape[0] == 0:
                    continue
                R, dR, O = radial[p if dom.kind == "nucleus" else 0]
                Z = buffers[g, p][:nrow * m]
                np.matmul(flat[:, cols], mat, out=Z)  # strided operand, reused output
                if "map" in radial:
                    g_rho, kappa = radial["map"]
                    _radial_contract_mapped(Z, m, R, dR, O, x, s, cph, sph, g_rho, kappa,
                                            gradient, sel, rows, vals, grads)
                    continue
                _radial_contract(Z, m, R, dR, O, x, s, cph, sph, gradient, sel, rows,
                                 vals, grads)

    def _evaluate_spherical(self, rel, r, dom_index, val, grad):
        disc = self.disc
        ops = disc.ops
        kind, _ = self._radial
        p = 1 if kind == "vector" else 0
        with np.errstate(invalid="ignore", divide="ignore"):
            n_hat = np.where(r[:, None] > 0, rel / r[:, None], SPHERICAL_DIRECTION)
        for d, dom in enumerate(ops.domains):
            sel = np.flatnonzero(dom_index == d)
            if sel.size == 0:
                continue
            xi = np.clip(dom.mapping.xi_of_radius(r[sel] / disc.scale), -1.0, 1.0)
            c = self._coef_radial[d]  # (k', n)
            f = dom.values(xi, p) @ c.T  # (m, k')
            df = dom.d_dr(xi, p) @ c.T / disc.scale
            nh = n_hat[sel]
            if kind == "scalar":
                val[sel] = f
                if grad is not None:
                    grad[sel] = df[:, :, None] * nh[:, None, :]
            else:
                fr = dom.over_r(xi, p) @ c.T / disc.scale
                kv = c.shape[0]
                for j in range(kv):
                    val[sel, 3 * j:3 * j + 3] = f[:, j, None] * nh
                    if grad is not None:
                        nn = nh[:, :, None] * nh[:, None, :]  # [p, i, comp]
                        g = df[:, j, None, None] * nn + fr[:, j, None, None] * (np.eye(3) - nn)
                        grad[sel, 3 * j:3 * j + 3, :] = g.transpose(0, 2, 1)


# ---------------------------------------------------------------------------------------
# Points prepared once: the geometry, radial bases and harmonics of a fixed point set
# ---------------------------------------------------------------------------------------
#: point sets up to this size are kept, with their harmonics, when they are read-only
#: arrays (a domain set's nodes, read at every CF iteration by the other set of a binary;
#: the harmonics were three quarters of that solve): 3 x 50 000 x n_b doubles at most.
_PREPARE_MAX = 50_000
#: prepared point sets kept per discretization (a binary reads two node sets)
_CACHE_SIZE = 4


def _keeps(disc, points) -> bool:
    """Only a read-only array of moderate size is kept: its values cannot change under
    the cache (the nodes of a discretization are read-only)."""
    return (isinstance(points, np.ndarray) and not points.flags.writeable
            and points.shape[0] <= _PREPARE_MAX)


def _cached_points(disc, points, gradient):
    for ref, grad, prepared in disc._prepared_points:
        if ref is points and grad == gradient:
            return prepared
    return None


def _remember(disc, points, gradient, prepared):
    cache = disc._prepared_points
    cache.append((points, gradient, prepared))
    del cache[:-_CACHE_SIZE]


class _PreparedPoints:
    """The per-chunk geometry of a point set in a discretization: domain, mapped radius,
    radial bases, angles and -- filled on first use per parity -- the harmonics.

    Chunks are those of the unprepared evaluation (points sorted by domain, blocks of
    ``_CHUNK``), so a kept point set gives bit-identical values.  With ``keep`` False the
    harmonics of a chunk are written into the evaluator's reusable buffer and dropped.
    """

    def __init__(self, disc, rel, r, dom_index, gradient, keep):
        self.disc = disc
        self.gradient = gradient
        self.keep = keep
        self._rel, self._r = rel, r
        order = np.argsort(dom_index, kind="stable")
        bounds = np.searchsorted(dom_index[order], np.arange(disc.ops.n_domains + 1))
        self._blocks = []  # (domain, point indices) per chunk
        for d in range(disc.ops.n_domains):
            idx = order[bounds[d]:bounds[d + 1]]
            for c0 in range(0, idx.size, _CHUNK):
                self._blocks.append((d, np.ascontiguousarray(idx[c0:c0 + _CHUNK])))
        # kept: geometry and harmonics of every chunk (filled on first use); else streamed
        self._geometry: list = [None] * len(self._blocks) if keep else []
        self._harmonics: dict[int, list] = {}

    def _chunk_geometry(self, d, sel, rel, r):
        disc = self.disc
        dom = disc.ops.domains[d]
        xi = np.clip(dom.mapping.xi_of_radius(r / disc.scale), -1.0, 1.0)
        rho = np.hypot(rel[:, 0], rel[:, 1])
        with np.errstate(invalid="ignore", divide="ignore"):
            x = np.where(r > 0, rel[:, 2] / r, 1.0)
            s = np.where(r > 0, rho / r, 0.0)
        phi = np.arctan2(rel[:, 1], rel[:, 0])
        mapped = getattr(disc, "mapped", None)
        if mapped is not None and d < 2:
            xi, g_rho, kappa = mapped.point_geometry(rel / disc.scale, r / disc.scale, d)
            radial = mapped.ref[d].point_bases(xi, disc.scale, self.gradient)
            radial["map"] = (np.ascontiguousarray(g_rho), np.ascontiguousarray(kappa))
            return d, sel, x, s, phi, np.cos(phi), np.sin(phi), radial
        radial = dom.point_bases(xi, disc.scale, self.gradient)
        return d, sel, x, s, phi, np.cos(phi), np.sin(phi), radial

    def chunks(self, groups, buffers):
        """``(d, sel, x, s, cos phi, sin phi, radial, {parity: harmonics})`` per chunk."""
        nrow = 3 if self.gradient else 1
        parities = sorted({par for par, _, _ in groups})
        for c, (d, sel) in enumerate(self._blocks):
            if self.keep:
                if self._geometry[c] is None:
                    self._geometry[c] = self._chunk_geometry(d, sel, self._rel[sel],
                                                             self._r[sel])
                geometry = self._geometry[c]
            else:
                geometry = self._chunk_geometry(d, sel, self._rel[sel], self._r[sel])
            _, _, x, s, phi, cph, sph, radial = geometry
            m = sel.size
            Y = {}
            for par in parities:
                b = self.disc.ops.angular.basis[par]
                if self.keep:
                    kept = self._harmonics.setdefault(par, [None] * len(self._geometry))
                    if kept[c] is None:
                        kept[c] = b.fill_stacked(x, s, phi, self.gradient,
                                                 np.empty((nrow, m, b.nb)))
                    Y[par] = kept[c]
                else:
                    Yall = buffers[par, "Y"][:nrow * m * b.nb].reshape(nrow, m, b.nb)
                    Y[par] = b.fill_stacked(x, s, phi, self.gradient, Yall)
            yield d, sel, x, s, cph, sph, radial, Y
