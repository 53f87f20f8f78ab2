"""Surface-fitted nucleus: the nucleus boundary on the body's triaxial ellipsoid (paper Eq. 31).

Mapping (unit coordinates ``y = (x - centre) / scale``, ``n = y / |y|``, the ellipsoid
``y^T Q y = 1`` with ``Q = Rot diag(a^-2, b^-2, c^-2) Rot^T``, Rot the rotation by the total
in-plane angle psi about z, and ``R(n) = (n^T Q n)^(-1/2)`` its radius along n):

* nucleus, xi in [0, 1]:         r = xi R(n)                      (xi = sqrt(y^T Q y))
* first shell, xi in [-1, 1]:    r = R(n) (1 - xi)/2 + R_1 (1 + xi)/2   (R_1 = its outer sphere)
* further shells and the compactified domain: unchanged (spherical).

Regularity.  A function regular at the centre, ``f = sum_k P_k(y)`` (P_k homogeneous of
degree k), reads ``F(xi, n) = sum_k xi^k R(n)^k p_k(n)`` in the nucleus; ``R`` is even
under ``n -> -n``, so the coefficient of ``xi^k`` holds harmonics with ``l = k mod 2``
only: the l-component of F is a polynomial of parity ``l mod 2`` in xi -- exactly the span
of the parity-adapted basis ``T_{2k+p}``, p = l mod 2.  (It no longer vanishes like
``xi^l``: ``l >= 3`` odd components start with ``xi``, even ``l >= 2`` with ``xi^2``; so
``f_l(0) = 0`` for ``l >= 1`` still holds and the regularised ``f/xi`` of the nucleus
remains valid.)

Operator.  With rho the *reference* radial coordinate of a domain (rho = R_0 xi in the
nucleus, rho = a_0 xi + b_0 in the first shell, the spherical domain set with nucleus
radius R_0), the flat Laplacian in the mapped coordinates (rho, theta, phi) is exactly

    Lap u = |grad rho|^2 U_rr + (2/r)(grad rho . e_theta) d_theta U_r
            + (2/r)(grad rho . e_phi) (1/sin) d_phi U_r + (Lap rho) U_r + Lap_ang U / r^2,

(``U_r = dU/drho``; ``Lap theta = cot(theta)/r^2`` and the angular metric are those of
spherical coordinates, since the angles are not mapped), with ``grad xi`` and ``Lap xi``
in closed form from ``xi(y)`` above.  It is split as ``L_sph + L_geom``, L_sph the
spherical operator of the reference set (``U_rr + 2 U_r / rho + Lap_ang U / rho^2``).
The C1 matching at the two mapped interfaces is the continuity of ``dU/dr`` along the
ray (with U continuous the whole gradient is then continuous: the ray is transverse to
the star-shaped surface): ``U_xi / r_xi`` on both sides, split the same way into the
reference row and a remainder moved to that row's right-hand side.

Solve.  ``L_sph U = s - L_geom U`` (and the matching remainders) is a linear fixed
point ``U = G s + K U``, G the reference per-l Green's operator extended by the two
matching columns.  It is solved by GMRES on ``(I - K) U = G s`` (Krylov acceleration of
that fixed point; for a linear map Anderson acceleration is equivalent), started from
``G s``, to a relative residual of 1e-12, far below the CF iteration's 1e-9.  A plain
fixed point contracts, but slowly: the spectral radius of K is 0.94 for axes
1 : 0.8 : 0.6 (power iteration, 13 x 9 x 12), some 450 sweeps for 1e-12, against 20
GMRES iterations.
"""

from __future__ import annotations

import numpy as np

from cfframe.errors import FieldSolveError

from .basis import gauss_legendre
from .domains import build_domains
from .radial import _interface_rows, radial_operator_rows

__all__ = ["EllipsoidSurface", "MappedNucleus", "gmres"]

#: relative residual of the inner (geometry) iteration
INNER_TOLERANCE = 1e-12
#: Krylov vectors kept before a restart, and the total iteration cap
INNER_RESTART = 80
INNER_MAX = 400


class EllipsoidSurface:
    """The nucleus boundary ``y^T Q y = 1`` in unit coordinates (axes already divided by the
    domain set's scale), its a axis at ``angle`` from x in the x-y plane."""

    def __init__(self, axes, angle: float):
        self.axes = np.asarray(axes, dtype=float).reshape(3)
        self.angle = float(angle)
        c, s = np.cos(self.angle), np.sin(self.angle)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # columns: body axes
        self.Q = rot @ np.diag(self.axes ** -2.0) @ rot.T
        self.trQ = float(np.trace(self.Q))

    def W(self, y):
        """sqrt(y^T Q y): the nucleus coordinate xi; 1 on the surface."""
        return np.sqrt(np.einsum("...i,ij,...j->...", y, self.Q, y))

    def radius(self, n):
        """R(n) for unit vectors n (..., 3)."""
        return 1.0 / self.W(n)


def _gram_schmidt(V, w, j):
    """Orthogonalise w against V[:j+1] twice (classical GS, re-orthogonalised)."""
    h = V[:j + 1] @ w
    w = w - h @ V[:j + 1]
    h2 = V[:j + 1] @ w
    w = w - h2 @ V[:j + 1]
    return w, h + h2


def gmres(apply, b, x0, tol=INNER_TOLERANCE, restart=INNER_RESTART, maxiter=INNER_MAX):
    """Restarted GMRES for ``apply(x) = b`` from ``x0``; returns (x, iterations, relres)."""
    bnorm = float(np.linalg.norm(b))
    if bnorm == 0.0:
        return np.zeros_like(b), 0, 0.0
    x = x0.copy()
    total = 0
    while True:
        r = b - apply(x)
        beta = float(np.linalg.norm(r))
        if beta <= tol * bnorm:
            return x, total, beta / bnorm
        if total >= maxiter:
            return x, total, beta / bnorm
        m = min(restart, maxiter - total)
        V = np.zeros((m + 1, b.size))
        H = np.zeros((m + 1, m))
        V[0] = r / beta
        g = np.zeros(m + 1)
        g[0] = beta
        cs, sn = np.zeros(m), np.zeros(m)
        k = 0
        for j in range(m):
            w = apply(V[j])
            w, h = _gram_schmidt(V, w, j)
            H[:j + 1, j] = h
            H[j + 1, j] = np.linalg.norm(w)
            if H[j + 1, j] > 0:
                V[j + 1] = w / H[j + 1, j]
            for i in range(j):  # Givens rotations so far
                t = cs[i] * H[i, j] + sn[i] * H[i + 1, j]
                H[i + 1, j] = -sn[i] * H[i, j] + cs[i] * H[i + 1, j]
                H[i, j] = t
            den = np.hypot(H[j, j], H[j + 1, j])
            cs[j], sn[j] = H[j, j] / den, H[j + 1, j] / den
            H[j, j], H[j + 1, j] = den, 0.0
            g[j + 1] = -sn[j] * g[j]
            g[j] = cs[j] * g[j]
            k = j + 1
            total += 1
            if abs(g[j + 1]) <= tol * bnorm:
                break
        y = np.linalg.solve(np.triu(H[:k, :k]), g[:k])
        x = x + y @ V[:k]


class MappedNucleus:
    """Geometry and operators of a domain set whose nucleus is fitted to an ellipsoid.

    ``ops`` are the unit-scale spherical operators of the set (angular grid, node xi);
    ``surface`` the ellipsoid in unit coordinates, inside the first shell's outer sphere.
    """

    def __init__(self, ops, surface: EllipsoidSurface):
        self.ops = ops
        self.surface = surface
        self.n = n = ops.n_r
        self.R1 = ops.shell_factors[0]
        ang = ops.angular
        self.dirs = ang.directions  # (n_ang, 3)
        Rn = surface.radius(self.dirs)  # (n_ang,)
        if not np.all(Rn < self.R1):
            raise ValueError(f"spectral: the ellipsoidal nucleus (axes {surface.axes.tolist()} "
                             f"x scale) must lie inside the first shell's outer sphere "
                             f"({self.R1} x scale)")
        self.Rn = Rn
        # reference spherical set: nucleus radius R_0 = midpoint of R over the nodes
        self.R0 = R0 = 0.5 * (float(Rn.min()) + float(Rn.max()))
        if np.allclose(surface.axes, 1.0, rtol=0.0, atol=0.0):
            self.R0 = R0 = 1.0  # the identity map: the reference is the unit sphere itself
        self.ref = build_domains(R0, ops.shell_factors, n)
        self.n_ang = ang.n_ang
        # radii of the mapped nodes (first two domains), (2n, n_ang)
        xi_n, xi_s = ops.domains[0].xi, ops.domains[1].xi
        r = np.empty((2 * n, self.n_ang))
        r[:n] = xi_n[:, None] * Rn[None, :]
        r[n:] = 0.5 * Rn[None, :] * (1.0 - xi_s[:, None]) + 0.5 * self.R1 * (1.0 + xi_s[:, None])
        self.r_mapped = r
        self._operators()
        self._geometry()
        self._jump_factors()
        #: GMRES iterations of every row of the last solve, and over the lifetime
        self.last_iterations: list[int] = []
        self.total_iterations = 0
        self.solves = 0

    # -- coordinates ---------------------------------------------------------------------
    def xi_and_gradient(self, y, domain: int):
        """xi, grad xi (unit coordinates) and Lap xi at points ``y`` (m, 3) of the nucleus
        (domain 0) or of the first shell (domain 1); closed forms of the mapping."""
        S = self.surface
        Qy = y @ S.Q
        W = np.sqrt(np.einsum("pi,pi->p", y, Qy))
        QQ = np.einsum("pi,pi->p", Qy, Qy)
        if domain == 0:
            with np.errstate(invalid="ignore", divide="ignore"):
                g = Qy / W[:, None]
                lap = S.trQ / W - QQ / W**3
            return W, g, lap
        r = np.sqrt(np.einsum("pi,pi->p", y, y))
        n = y / r[:, None]
        R = r / W
        Ro = self.R1
        d = Ro - R
        xi = (2.0 * r - Ro - R) / d
        gR = n / W[:, None] - (r / W**3)[:, None] * Qy
        nQy = np.einsum("pi,pi->p", n, Qy)
        lapR = 2.0 / (r * W) - 2.0 * nQy / W**3 + r * (-S.trQ / W**3 + 3.0 * QQ / W**5)
        Xr, XR = 2.0 / d, (2.0 * r - 2.0 * Ro) / d**2
        XrR, XRR = 2.0 / d**2, 2.0 * (2.0 * r - 2.0 * Ro) / d**3
        g = Xr[:, None] * n + XR[:, None] * gR
        nR = np.einsum("pi,pi->p", n, gR)
        lap = Xr * 2.0 / r + XR * lapR + 2.0 * XrR * nR + XRR * np.einsum("pi,pi->p", gR, gR)
        return xi, g, lap

    def domain_of(self, y, r, dom_index):
        """Domain of points (unit coordinates): the ellipsoid decides nucleus / first shell."""
        inside = self.surface.W(y) <= 1.0
        out = np.asarray(dom_index).copy()
        out[inside] = 0
        out[(~inside) & (out == 0)] = 1
        return out

    def rho_slope(self, domain: int) -> float:
        """d rho / d xi of the reference coordinate in domain 0 or 1."""
        return self.R0 if domain == 0 else self.ref[1].mapping.a

    def rho_of_xi(self, xi, domain: int):
        return self.ref[domain].mapping.radius(xi)

    # -- matrices ------------------------------------------------------------------------
    def _operators(self):
        """Nodal d/drho, d2/drho2 and regularised 1/rho of the reference set, per parity."""
        n, ops = self.n, self.ops
        R = ops.R
        self.D1, self.D2, self.O = {}, {}, {}
        for p in (0, 1):
            D1, D2, O = (np.zeros((R, R)) for _ in range(3))
            for i, dom in enumerate(self.ref):
                sl = slice(i * n, (i + 1) * n)
                pp = p if dom.kind == "nucleus" else 0
                Vinv = np.linalg.inv(dom.values(dom.xi, pp))
                D1[sl, sl] = dom.d_dr(dom.xi, pp) @ Vinv
                O[sl, sl] = dom.over_r(dom.xi, pp) @ Vinv
                if i < 2:
                    D2[sl, sl] = dom.vander(dom.xi, pp, 2) @ Vinv / self.rho_slope(i) ** 2
            self.D1[p], self.D2[p], self.O[p] = D1, D2, O
        # reference Green's operators with the two mapped matching rows as extra inputs
        ang = ops.angular
        l_max = max(ang.L, 1)
        H = [self._green_with_jumps(l) for l in range(l_max + 1)]
        self.H = np.stack(H)  # (L + 1, R, R + 2)
        self.H_for = {par: np.ascontiguousarray(self.H[ang.basis[par].l_values])
                      for par in (1, -1)}

    def _green_with_jumps(self, l: int) -> np.ndarray:
        """``[G_l | g1 | g2]``: source values at the nodes and the right-hand sides of the
        derivative-matching rows at r = R(n) and at the first shell's outer sphere ->
        solution values at the nodes (rows and order as :func:`.radial.radial_green_matrix`)."""
        doms = self.ref
        sizes = [d.n for d in doms]
        offs = np.concatenate([[0], np.cumsum(sizes)])
        total = int(offs[-1])
        p = l % 2
        A = np.zeros((total, total))
        P = np.zeros((total, total + 2))
        row = 0
        for d, dom in enumerate(doms):
            rows, pick = radial_operator_rows(dom, l)
            k = rows.shape[0]
            A[row:row + k, offs[d]:offs[d + 1]] = rows
            P[row:row + k, offs[d]:offs[d + 1]] = pick
            row += k
            if d + 1 < len(doms):
                v_out, d_out = _interface_rows(dom, "out", p)
                v_in, d_in = _interface_rows(doms[d + 1], "in", p)
                A[row, offs[d]:offs[d + 1]] = v_out
                A[row, offs[d + 1]:offs[d + 2]] = -v_in
                A[row + 1, offs[d]:offs[d + 1]] = d_out
                A[row + 1, offs[d + 1]:offs[d + 2]] = -d_in
                if d < 2:
                    P[row + 1, total + d] = 1.0
                row += 2
        A[row, offs[-2]:offs[-1]] = doms[-1].values(np.array([1.0]))[0]
        V = np.zeros((total, total))
        for d, dom in enumerate(doms):
            V[offs[d]:offs[d + 1], offs[d]:offs[d + 1]] = dom.values(dom.xi, p)
        return V @ np.linalg.solve(A, P)

    def _geometry(self):
        """Coefficients of L_geom at the nodes of the first two domains, (2n, n_ang) each."""
        n, na = self.n, self.n_ang
        ang = self.ops.angular
        e_t = np.stack([ang.x * np.cos(ang.phi), ang.x * np.sin(ang.phi), -ang.s], -1)
        e_p = np.stack([-np.sin(ang.phi), np.cos(ang.phi), np.zeros(na)], -1)
        c_rr, c_rt, c_rp, c_r, c_a = (np.zeros((2 * n, na)) for _ in range(5))
        grad_rho = np.zeros((2 * n, na, 3))
        kappa = np.zeros((2 * n, na))
        for d in (0, 1):
            sl = slice(d * n, (d + 1) * n)
            r = self.r_mapped[sl]
            y = (r[:, :, None] * self.dirs[None]).reshape(-1, 3)
            xi, g, lap = self.xi_and_gradient(y, d)
            k = self.rho_slope(d)
            g = (k * g).reshape(n, na, 3)
            lap = (k * lap).reshape(n, na)
            rho = self.rho_of_xi(self.ops.domains[d].xi, d)[:, None]
            c_rr[sl] = np.einsum("rai,rai->ra", g, g) - 1.0
            c_rt[sl] = 2.0 / r * np.einsum("rai,ai->ra", g, e_t)
            c_rp[sl] = 2.0 / r * np.einsum("rai,ai->ra", g, e_p)
            c_r[sl] = lap - 2.0 / rho
            c_a[sl] = 1.0 / r**2 - 1.0 / rho**2
            grad_rho[sl] = g
            kappa[sl] = rho / r
        self.c = (c_rr, c_rt, c_rp, c_r, c_a)
        #: grad rho and rho / r at the mapped nodes (the gradient's chain rule)
        self.grad_rho, self.kappa = grad_rho, kappa

    def _jump_factors(self):
        """Remainders of the derivative matching: (1 - R_0/R) on the nucleus side and
        (1 - a_0/r_xi) on the shell's (r_xi = (R_1 - R)/2 along every ray)."""
        a0 = self.ref[1].mapping.a
        self.j_nuc = 1.0 - self.R0 / self.Rn
        self.j_shell = 1.0 - a0 / (0.5 * (self.R1 - self.Rn))

    # -- volume weights ------------------------------------------------------------------
    def radial_weights(self, ops) -> np.ndarray:
        """(R, n_ang) weights: sum w f = integral of f over the unit set (r^2 r_xi dxi)."""
        n = self.n
        w = np.repeat(ops.radial_weights[:, None], self.n_ang, axis=1)
        w[:n] *= self.Rn[None, :] ** 3  # r = xi R: r^2 dr = R^3 xi^2 dxi
        shell = ops.domains[1]
        xg, wg = gauss_legendre(4 * n + 8)
        Vinv = np.linalg.inv(shell.values(shell.xi))
        T = shell.values(xg)
        m = [(T * (wg * xg**j)[:, None]).sum(0) @ Vinv for j in range(3)]
        A = 0.5 * (self.R1 + self.Rn)
        B = 0.5 * (self.R1 - self.Rn)  # r = A + B xi, r_xi = B
        w[n:2 * n] = B * (A**2 * m[0][:, None] + 2 * A * B * m[1][:, None]
                          + B**2 * m[2][:, None])
        return w

    # -- solve ---------------------------------------------------------------------------
    def _apply_H(self, disc, C, J, par):
        """Reference Green's operator on source coefficients C (R, k, nb) and matching
        right-hand sides J (2, k, nb)."""
        b = self.ops.angular.basis[par]
        full = np.concatenate([C, J], axis=0)
        Rt, k, nb = full.shape
        pad = np.concatenate([full, np.zeros((Rt, k, 1))], axis=-1)
        nl, cmax = b.gather.shape
        g = pad[:, :, b.gather].transpose(2, 0, 1, 3).reshape(nl, Rt, k * cmax)
        sol = np.matmul(self.H_for[par], g)
        R = self.ops.R
        out = np.empty((R, k, nb + 1))
        out[:, :, b.gather] = sol.reshape(nl, R, k, cmax).transpose(1, 2, 0, 3)
        return out[:, :, :nb]

    def _geometric_part(self, disc, U, par):
        """(-L_geom U at every node (R, k, n_ang) -- zero outside the first two domains --,
        the matching remainders (2, k, n_ang)) for nodal values U (R, k, n_ang)."""
        n, na = self.n, self.n_ang
        ang = self.ops.angular
        R, k, _ = U.shape
        m = 2 * n
        Uin = U[:m]
        C = (Uin.reshape(m * k, na) @ ang.analysis[par]).reshape(m, k, -1)
        nb = C.shape[2]
        D1 = {p: self.D1[p][:m, :m] for p in (0, 1)}
        D2 = {p: self.D2[p][:m, :m] for p in (0, 1)}
        C1 = _radial_op(D1, C, ang.basis[par].n_even)
        C2 = _radial_op(D2, C, ang.basis[par].n_even)
        ll = ang.basis[par].l * (ang.basis[par].l + 1.0)
        syn = self.ops.synthesis[par]
        Ur = (C1.reshape(m * k, nb) @ syn["Y"]).reshape(m, k, na)
        Urr = (C2.reshape(m * k, nb) @ syn["Y"]).reshape(m, k, na)
        Uang = ((-ll * C).reshape(m * k, nb) @ syn["Y"]).reshape(m, k, na)
        Utp = (C1.reshape(m * k, nb) @ syn["Ytp"]).reshape(m, k, 2, na)
        c_rr, c_rt, c_rp, c_r, c_a = (c[:, None, :] for c in self.c)
        Lg = c_rr * Urr + c_rt * Utp[:, :, 0] + c_rp * Utp[:, :, 1] + c_r * Ur + c_a * Uang
        out = np.zeros((R, k, na))
        out[:m] = -Lg
        J = np.empty((2, k, na))
        J[0] = Ur[n - 1] * self.j_nuc - Ur[n] * self.j_shell
        J[1] = Ur[2 * n - 1] * self.j_shell
        return out, J

    def solve(self, disc, src, par):
        """Mapped Poisson solve of the rows ``src`` (k, q) of one parity group (unit scale:
        the caller multiplies by scale^2); GMRES per row."""
        ang = self.ops.angular
        R, na = self.ops.R, self.n_ang
        A = ang.analysis[par]
        syn = self.ops.synthesis[par]["Y"]
        k = src.shape[0]
        S = src.reshape(k, R, na).transpose(1, 0, 2)  # (R, k, na)

        def T(Uflat, with_source):
            U = Uflat.reshape(R, -1, na)
            kk = U.shape[1]
            Lg, J = self._geometric_part(disc, U, par)
            rhs = (S if with_source else 0.0) + Lg
            C = (rhs.reshape(R * kk, na) @ A).reshape(R, kk, -1)
            Jc = (J.reshape(2 * kk, na) @ A).reshape(2, kk, -1)
            V = self._apply_H(disc, C, Jc, par)
            return (V.reshape(R * kk, -1) @ syn).reshape(R, kk, na)

        # G s (reference solve), then (I - K) U = G s row by row
        C = (S.reshape(R * k, na) @ A).reshape(R, k, -1)
        Jc = np.zeros((2, k, C.shape[2]))
        Gs = self._apply_H(disc, C, Jc, par)
        Gs = (Gs.reshape(R * k, -1) @ syn).reshape(R, k, na)
        out = np.empty((k, R * na))
        its = []
        for j in range(k):
            b = Gs[:, j, :].ravel()

            def apply(x):
                return x - T(x, False).ravel()

            x, it, res = gmres(apply, b, b)
            if not res <= INNER_TOLERANCE or not np.all(np.isfinite(x)):
                raise FieldSolveError(f"spectral (ellipsoidal nucleus): the geometry "
                                      f"iteration stalled at relative residual {res:.2e} "
                                      f"after {it} iterations")
            its.append(it)
            out[j] = x.reshape(R, na).ravel()
        self.last_iterations = its
        self.total_iterations += sum(its)
        self.solves += k
        return out

    # -- gradient at the nodes -----------------------------------------------------------
    def gradient(self, disc, val, par):
        """Cartesian gradient (k, R, n_ang, 3) in unit coordinates of the rows ``val``."""
        ang = self.ops.angular
        R, na, n = self.ops.R, self.n_ang, self.n
        k = val.shape[0]
        C = (val.reshape(k, R, na).transpose(1, 0, 2).reshape(R * k, na)
             @ ang.analysis[par]).reshape(R, k, -1)
        nb = C.shape[2]
        ne = ang.basis[par].n_even
        DC = _radial_op(self.D1, C, ne)
        OC = _radial_op(self.O, C, ne)
        syn = self.ops.synthesis[par]
        Ur = (DC.reshape(R * k, nb) @ syn["Y"]).reshape(R, k, na)
        Utp = (OC.reshape(R * k, nb) @ syn["Ytp"]).reshape(R, k, 2, na)
        e_r, e_t, e_p = disc._e_r, disc._e_t, disc._e_p
        g_rho = np.broadcast_to(e_r[None], (R, na, 3)).copy()
        kap = np.ones((R, na))
        g_rho[:2 * n] = self.grad_rho
        kap[:2 * n] = self.kappa
        g = (Ur[..., None] * g_rho[:, None]
             + kap[:, None, :, None] * (Utp[:, :, 0, :, None] * e_t[None, None]
                                        + Utp[:, :, 1, :, None] * e_p[None, None]))
        return g.transpose(1, 0, 2, 3)

    # -- points --------------------------------------------------------------------------
    def point_geometry(self, y, r, domain: int):
        """At points of domain 0 or 1 (unit coordinates): xi, grad rho (m, 3) and rho/r."""
        xi, g, _ = self.xi_and_gradient(y, domain)
        k = self.rho_slope(domain)
        if domain == 0:
            at0 = r == 0.0
            if at0.any():  # the limit along the z ray (the map is not C1 at the centre)
                ez = np.array([[0.0, 0.0, 1.0]])
                g[at0] = (ez @ self.surface.Q) / self.surface.W(ez)
                xi = np.where(at0, 0.0, xi)
            with np.errstate(invalid="ignore", divide="ignore"):
                kappa = np.where(r > 0, xi * k / r, k * self.surface.W(np.array([0.0, 0.0, 1.0])))
            xi = np.clip(xi, 0.0, 1.0)
        else:
            kappa = self.rho_of_xi(np.clip(xi, -1.0, 1.0), 1) / r
            xi = np.clip(xi, -1.0, 1.0)
        return xi, k * g, kappa


def _radial_op(mats, C, n_even):
    """Per-parity radial matrices on (m, k, nb) coefficients (even-l columns first)."""
    m, k, nb = C.shape
    flat = C.reshape(m, k * nb)
    even = (mats[0] @ flat).reshape(m, k, nb)
    odd = (mats[1] @ flat).reshape(m, k, nb)
    even[:, :, n_even:] = odd[:, :, n_even:]
    return even
