"""One star of a quasi-equilibrium binary: its surface-fitted quadrature and its velocity
potential.

:class:`StarGrid` is a quadrature fitted to the star's surface: rays from the centre along
Gauss-Legendre directions in ``mu = cos theta`` (``[0, 1]`` under equatorial symmetry, each
point standing for its mirror image) times uniform ``phi``, and on each ray Gauss-Legendre
points in ``r in [0, R(n)]``, where ``R(n)`` is the surface along that ray (``h = 1``,
found by :meth:`StarGrid.fit_surface`).  The density vanishes at ``R(n)`` and is smooth
inside, so integrals of the matter converge spectrally in the number of radial points
(no kink inside the domain of integration, which a grid not fitted to the surface has).

:class:`PotentialBasis` solves the irrotational continuity equation
``d_i [zeta d_i Psi + rho_* B^i] = 0`` (:mod:`cfframe.physics.helical`) by Galerkin's method
on products of Legendre polynomials ``P_a(X) P_b(Y) P_c(Z)``, ``X = (x - x_c)/L``,
``a + b + c <= degree`` (``c`` even under equatorial symmetry), without the constant
(which fixes Psi's additive constant: Psi has no constant part).  Its weak form

    integral zeta dPsi . dphi dV = - integral rho_* B . dphi dV    for every basis phi

has no surface term because zeta and rho_* vanish at the surface: the boundary condition
(no flux through the surface in the rotating frame) is the natural one of the weak form,
and the matrix is symmetric positive definite.  It is linear in B, so one factorisation
serves every right-hand side (the shift's part and the parts proportional to Omega).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from numpy.polynomial import legendre as L

__all__ = ["StarGrid", "PotentialBasis", "default_star_grid"]


def default_star_grid(psi_degree: int) -> tuple[int, int, int]:
    """(n_r, n_mu, n_phi) of the star quadrature for Psi of total degree ``psi_degree``:
    16 x 10 x (4 degree + 4), 16 x 10 x 36 at degree 8.

    The azimuth is the direction that needs it: products of two basis functions carry
    Fourier modes up to m = 2 x degree, which the uniform phi rule integrates exactly only
    with n_phi > 2 x degree, and zeta = N A rho / h adds the star's tidal shape on top,
    sharpest at the inner edge near the cusp.  Measured at 17x13x12
    (docs/quasi-equilibrium.md): at 20.42 M_ch, 16 x 10 x 24, 16 x 10 x 36 and
    16 x 14 x 36 agree in Omega to 6e-5 (the old 16 x 10 x 16 gave chi = 1.39 instead of
    0.58, and 16 x 14 x 16 does not converge); at 19.91 M_ch, next to the cusp,
    16 x 10 x 36 agrees with 16 x 14 x 36 (Omega to 6e-5, a2/a1 0.866) where 16 x 10 x 24
    does not (a2/a1 0.829, 182 iterations)."""
    deg = int(psi_degree)
    return (16, 10, max(16, 4 * deg + 4))


class StarGrid:
    """Surface-fitted quadrature of one star about ``center`` (module docstring).

    ``radii`` (n_mu, n_phi): the surface radius along every ray (initially a sphere);
    ``mirror``: equatorial symmetry (mu in [0, 1], weights doubled).
    """

    def __init__(self, center, radius: float, *, n_r: int = 16, n_mu: int = 10,
                 n_phi: int = 16, mirror: bool = True):
        self.center = np.asarray(center, dtype=float).reshape(3)
        self.mirror = bool(mirror)
        self.n_r, self.n_mu, self.n_phi = int(n_r), int(n_mu), int(n_phi)
        t, wt = L.leggauss(self.n_r)
        self._t, self._wt = 0.5 * (t + 1.0), 0.5 * wt          # on [0, 1]
        mu, wmu = L.leggauss(self.n_mu if not self.mirror else 2 * self.n_mu)
        if self.mirror:
            keep = mu > 0
            mu, wmu = mu[keep], 2.0 * wmu[keep]               # each stands for its mirror
        self._mu, self._wmu = mu, wmu
        self._phi = 2.0 * np.pi * np.arange(self.n_phi) / self.n_phi
        st = np.sqrt(1.0 - mu**2)
        self.directions = np.stack([
            st[:, None] * np.cos(self._phi)[None, :],
            st[:, None] * np.sin(self._phi)[None, :],
            np.broadcast_to(mu[:, None], (len(mu), self.n_phi))], axis=-1)  # (n_mu, n_phi, 3)
        self.radii = np.full((len(mu), self.n_phi), float(radius))

    # -- quadrature ------------------------------------------------------------------
    @property
    def n_points(self) -> int:
        return self.radii.size * self.n_r

    def points(self) -> np.ndarray:
        """Quadrature points (n_mu * n_phi * n_r, 3), ray-major."""
        r = self.radii[..., None] * self._t                      # (n_mu, n_phi, n_r)
        p = self.center + r[..., None] * self.directions[:, :, None, :]
        return p.reshape(-1, 3)

    def weights(self) -> np.ndarray:
        """Volume weights of :meth:`points` (their sum is the star's volume, the mirror
        half included)."""
        dphi = 2.0 * np.pi / self.n_phi
        w = (self._wmu[:, None, None] * dphi * self.radii[..., None] ** 3
             * (self._wt * self._t**2)[None, None, :])
        return w.reshape(-1)

    @property
    def max_radius(self) -> float:
        return float(self.radii.max())

    def radius_at(self, points) -> np.ndarray:
        """The surface radius R(n) in the direction of each of ``points`` (m, 3) seen from
        the centre: linear in mu between the rays (constant beyond the outermost), periodic
        linear in phi."""
        d = np.asarray(points, dtype=float).reshape(-1, 3) - self.center
        r = np.linalg.norm(d, axis=1)
        mu = np.where(r > 0, d[:, 2] / np.where(r > 0, r, 1.0), 1.0)
        if self.mirror:
            mu = np.abs(mu)
        phi = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2.0 * np.pi)
        order = np.argsort(self._mu)
        mus, R = self._mu[order], self.radii[order]
        fp = phi / (2.0 * np.pi / self.n_phi)
        j0 = np.floor(fp).astype(int) % self.n_phi
        j1 = (j0 + 1) % self.n_phi
        tphi = fp - np.floor(fp)
        i1 = np.clip(np.searchsorted(mus, mu), 1, len(mus) - 1)
        i0 = i1 - 1
        tmu = np.clip((mu - mus[i0]) / (mus[i1] - mus[i0]), 0.0, 1.0) if len(mus) > 1 \
            else np.zeros_like(mu)
        if len(mus) == 1:
            i0 = i1 = np.zeros_like(i0)
        Ra = R[i0, j0] * (1 - tphi) + R[i0, j1] * tphi
        Rb = R[i1, j0] * (1 - tphi) + R[i1, j1] * tphi
        return Ra * (1 - tmu) + Rb * tmu

    def radius_along(self, direction) -> float:
        """The surface radius on the ray closest to ``direction`` (3,)."""
        d = np.asarray(direction, dtype=float)
        d = d / np.linalg.norm(d)
        dots = self.directions @ d
        i, j = np.unravel_index(int(np.argmax(dots)), dots.shape)
        return float(self.radii[i, j])

    # -- surface -----------------------------------------------------------------------
    def fit_surface(self, enthalpy, limit, *, r_guess=None, tol: float = 1e-13,
                    max_iter: int = 80) -> np.ndarray:
        """The surface ``h(center + R n) = 1`` on every ray (the first crossing outward).

        ``enthalpy(points (m, 3)) -> h (m,)`` (NaN counts as below 1); ``limit(directions)
        -> (rays,)`` the farthest the star may reach on each ray (e.g. the plane between
        the stars).  Brackets the crossing on a coarse radial scan, then refines by the
        Illinois regula falsi (vectorised over rays).  Raises ``ValueError`` if the
        enthalpy is still above 1 at the limit on some ray (the star fills its region:
        mass shedding or contact).
        """
        dirs = self.directions.reshape(-1, 3)
        lim = np.asarray(limit(dirs), dtype=float).reshape(-1)
        guess = self.radii.reshape(-1) if r_guess is None else np.asarray(r_guess).reshape(-1)

        def f(r):
            h = np.asarray(enthalpy(self.center + r[:, None] * dirs), dtype=float)
            return np.where(np.isfinite(h), h - 1.0, -1.0)

        # coarse scan on [0, lim] concentrated around the guess
        top = np.minimum(1.5 * guess, lim)
        scan = np.concatenate([top[:, None] * np.linspace(0.3, 1.0, 15)[None, :],
                               lim[:, None]], axis=1)           # (rays, 16)
        pts = self.center + scan[:, :, None] * dirs[:, None, :]
        h = np.asarray(enthalpy(pts.reshape(-1, 3)), dtype=float).reshape(scan.shape)
        vals = np.where(np.isfinite(h), h - 1.0, -1.0)
        below = vals <= 0
        if not np.all(below.any(axis=1)):
            k = int(np.flatnonzero(~below.any(axis=1))[0])
            raise ValueError(f"star surface: the enthalpy exceeds 1 up to the edge of the "
                             f"star's region on ray {k} (direction {dirs[k].round(3).tolist()},"
                             f" r = {lim[k]:.6g}): the star fills its region (mass shedding "
                             f"or contact)")
        if np.any(vals[:, 0] <= 0):
            k = int(np.flatnonzero(vals[:, 0] <= 0)[0])
            raise ValueError(f"star surface: the enthalpy is below 1 at r = {scan[k, 0]:.4g} "
                             f"on ray {k}: the star is not connected about its centre")
        first = np.argmax(vals <= 0, axis=1)                    # first index below
        rows = np.arange(len(dirs))
        a, b = scan[rows, first - 1], scan[rows, first]
        fa, fb = vals[rows, first - 1], vals[rows, first]
        for _ in range(max_iter):
            with np.errstate(divide="ignore", invalid="ignore"):
                c = b - fb * (b - a) / (fb - fa)
            c = np.where(np.isfinite(c), c, 0.5 * (a + b))
            fc = f(c)
            swap = fc * fb < 0           # root between c and b: the old b is the new a
            a, fa = np.where(swap, b, a), np.where(swap, fb, 0.5 * fa)   # Illinois halving
            b, fb = c, fc
            if np.max(np.abs(b - a)) <= tol * max(float(np.max(b)), 1.0) or \
                    np.max(np.abs(fb)) < 1e-15:
                break
        self.radii = b.reshape(self.radii.shape)
        return self.radii


class PotentialBasis:
    """Legendre-product basis for Psi about ``center`` with length scale ``scale``
    (module docstring); ``mirror``: only even powers of z."""

    def __init__(self, center, scale: float, degree: int = 8, *, mirror: bool = True):
        if degree < 1:
            raise ValueError(f"potential basis: degree = {degree!r} must be >= 1")
        self.center = np.asarray(center, dtype=float).reshape(3)
        self.scale = float(scale)
        self.degree = int(degree)
        self.mirror = bool(mirror)
        self.terms = np.array([(a, b, c) for n in range(1, degree + 1)
                               for c in range(0, n + 1) for b in range(0, n - c + 1)
                               for a in [n - b - c]
                               if not (mirror and c % 2)], dtype=int)
        d = self.degree
        eye = np.eye(d + 1)
        self._d1 = L.legder(eye, 1) if d >= 1 else np.zeros((0, d + 1))
        self._d2 = L.legder(eye, 2) if d >= 2 else np.zeros((0, d + 1))

    @property
    def size(self) -> int:
        return len(self.terms)

    def _tables(self, t):
        """P_n, P_n', P_n'' (m, d+1) at t, derivatives in the scaled coordinate."""
        d = self.degree
        V = L.legvander(t, d)
        D1 = L.legvander(t, max(d - 1, 0)) @ self._d1 if d >= 1 else np.zeros_like(V)
        D2 = L.legvander(t, max(d - 2, 0)) @ self._d2 if d >= 2 else np.zeros_like(V)
        return V, D1, D2

    def design(self, points, hessian: bool = False):
        """Basis values (m, K), gradients (m, K, 3) and, if asked, Hessians (m, K, 3, 3)."""
        X = (np.asarray(points, dtype=float).reshape(-1, 3) - self.center) / self.scale
        tabs = [self._tables(X[:, k]) for k in range(3)]
        a, b, c = self.terms.T
        P = [tabs[k][0][:, idx] for k, idx in enumerate((a, b, c))]
        D = [tabs[k][1][:, idx] for k, idx in enumerate((a, b, c))]
        val = P[0] * P[1] * P[2]
        s = 1.0 / self.scale
        grad = np.stack([D[0] * P[1] * P[2], P[0] * D[1] * P[2], P[0] * P[1] * D[2]],
                        axis=-1) * s
        if not hessian:
            return val, grad, None
        S = [tabs[k][2][:, idx] for k, idx in enumerate((a, b, c))]
        H = np.empty(val.shape + (3, 3))
        H[..., 0, 0] = S[0] * P[1] * P[2]
        H[..., 1, 1] = P[0] * S[1] * P[2]
        H[..., 2, 2] = P[0] * P[1] * S[2]
        H[..., 0, 1] = H[..., 1, 0] = D[0] * D[1] * P[2]
        H[..., 0, 2] = H[..., 2, 0] = D[0] * P[1] * D[2]
        H[..., 1, 2] = H[..., 2, 1] = P[0] * D[1] * D[2]
        return val, grad, H * s * s

    def solve(self, points, weights, zeta, fluxes):
        """Coefficients (K, r) of the Galerkin solutions for ``r`` flux fields.

        ``fluxes`` (r, m, 3): ``rho_* B`` for each right-hand side; ``zeta`` (m,).
        """
        _, grad, _ = self.design(points)
        wz = np.asarray(weights) * np.asarray(zeta)
        K = np.einsum("q,qki,qli->kl", wz, grad, grad, optimize=True)
        F = np.asarray(fluxes, dtype=float)
        rhs = -np.einsum("q,rqi,qki->kr", np.asarray(weights), F, grad, optimize=True)
        # Jacobi scaling keeps the Legendre products' conditioning in check
        d = np.sqrt(np.abs(np.diag(K)))
        d = np.where(d > 0, d, 1.0)
        Ks = K / np.outer(d, d)
        try:
            sol = sla.solve(Ks, rhs / d[:, None], assume_a="pos")
        except (sla.LinAlgError, ValueError):
            sol = sla.lstsq(Ks, rhs / d[:, None])[0]
        return sol / d[:, None]

    def gradient(self, coefficients, points, hessian: bool = False):
        """d_i Psi (m, 3) (and d_k d_i Psi (m, 3, 3)) of ``coefficients`` (K,) at points."""
        _, grad, H = self.design(points, hessian)
        g = np.einsum("qki,k->qi", grad, coefficients)
        if not hessian:
            return g, None
        return g, np.einsum("qkij,k->qij", H, coefficients)

    def value(self, coefficients, points):
        val, _, _ = self.design(points)
        return val @ coefficients
