"""Radial domains of the spectral solver: nucleus, shells, compactified external domain.

Each domain owns a radial *mapping* ``r = R(xi, theta, phi)`` from its computational
coordinate xi to the radius measured from the domain set's centre, and the Chebyshev
basis in xi that goes with it (Bonazzola, Gourgoulhon & Marck 1998; Grandclement et al.
2001, J. Comput. Phys. 170, 231):

=============  =====================  =======================  ============================
domain         mapping                basis in xi              nodes (see :mod:`.basis`)
=============  =====================  =======================  ============================
nucleus        r = R_0 xi, [0, 1]     T_{2k+p}, p = l mod 2    half Gauss-Lobatto, no r = 0
shell d        r = a_d xi + b_d       T_k                      Gauss-Lobatto
external       u = 1/r = (1-xi)/2R_e  T_k in xi (i.e. in u)    Gauss-Radau, no u = 0
=============  =====================  =======================  ============================

The mapping is a seam: the spherical (affine) mappings here have ``is_spherical = True``,
so the Laplacian separates into per-l radial operators.  Surface-fitted nuclei (the
triaxial ellipsoids of the paper's Eqs. 30-38, ``nucleus_shape = "ellipsoid"``) are in
:mod:`.mapped`: r = xi R(theta, phi) in the nucleus and a linear blend from R(theta, phi)
to the first shell's outer sphere; the Poisson solver moves the non-spherical part of the
Laplacian (and of the C1 matching) to the source and iterates (GMRES).  These domains
keep their spherical reference objects here, which give the nodes in xi and the bases.
"""

from __future__ import annotations

import abc

import numpy as np

from .basis import (
    chebyshev_t_dt,
    chebyshev_vander,
    lobatto_nodes,
    nucleus_nodes,
    polynomial_division_by_x,
    radau_nodes,
)

__all__ = ["RadialMapping", "NucleusMapping", "ShellMapping", "CompactifiedMapping",
           "RadialDomain", "build_domains"]


class RadialMapping(abc.ABC):
    """``r = R(xi, theta, phi)`` for one domain; spherical mappings ignore the angles."""

    #: True if R does not depend on the angles (the Laplacian then separates per l).
    is_spherical: bool = True

    @abc.abstractmethod
    def radius(self, xi, theta=None, phi=None) -> np.ndarray:
        """Radius at computational coordinate ``xi`` (and angles, for surface-fitted maps)."""

    @abc.abstractmethod
    def xi_of_radius(self, r, theta=None, phi=None) -> np.ndarray:
        """Inverse of :meth:`radius`."""

    @abc.abstractmethod
    def bounds(self) -> tuple[float, float]:
        """Inner and outer radius (the outer one may be inf)."""


class NucleusMapping(RadialMapping):
    """r = R_0 xi, xi in [0, 1]."""

    def __init__(self, radius: float):
        self.r0 = float(radius)

    def radius(self, xi, theta=None, phi=None):
        return self.r0 * np.asarray(xi, dtype=float)

    def xi_of_radius(self, r, theta=None, phi=None):
        return np.asarray(r, dtype=float) / self.r0

    def bounds(self):
        return 0.0, self.r0


class ShellMapping(RadialMapping):
    """r = a xi + b, xi in [-1, 1], between r_in and r_out."""

    def __init__(self, r_in: float, r_out: float):
        self.r_in, self.r_out = float(r_in), float(r_out)
        self.a = 0.5 * (self.r_out - self.r_in)
        self.b = 0.5 * (self.r_out + self.r_in)

    def radius(self, xi, theta=None, phi=None):
        return self.a * np.asarray(xi, dtype=float) + self.b

    def xi_of_radius(self, r, theta=None, phi=None):
        return (np.asarray(r, dtype=float) - self.b) / self.a

    def bounds(self):
        return self.r_in, self.r_out


class CompactifiedMapping(RadialMapping):
    """u = 1/r = (1 - xi) / (2 R_e), xi in [-1, 1]: r = R_e at xi = -1, infinity at xi = 1."""

    def __init__(self, r_in: float):
        self.r_in = float(r_in)

    def u(self, xi):
        return (1.0 - np.asarray(xi, dtype=float)) / (2.0 * self.r_in)

    def radius(self, xi, theta=None, phi=None):
        return 1.0 / self.u(xi)

    def xi_of_radius(self, r, theta=None, phi=None):
        with np.errstate(divide="ignore"):
            return 1.0 - 2.0 * self.r_in / np.asarray(r, dtype=float)

    def bounds(self):
        return self.r_in, np.inf


class RadialDomain:
    """One domain: its mapping, ``n`` nodes in xi, and the radial basis at any xi.

    ``kind`` is "nucleus", "shell" or "external".  Basis functions are indexed k = 0..n-1:
    T_{2k+p}(xi) in the nucleus (parity p given per call), T_k(xi) elsewhere.
    """

    def __init__(self, kind: str, mapping: RadialMapping, n: int):
        if kind not in ("nucleus", "shell", "external"):
            raise ValueError(f"RadialDomain: unknown kind {kind!r}")
        self.kind, self.mapping, self.n = kind, mapping, int(n)
        self.xi = {"nucleus": nucleus_nodes, "shell": lobatto_nodes,
                   "external": radau_nodes}[kind](self.n)
        self.r = self.mapping.radius(self.xi)
        if kind == "nucleus":
            self._div = {p: polynomial_division_by_x(self.n, p) for p in (0, 1)}

    # -- basis in xi -------------------------------------------------------------------
    def vander(self, xi, parity: int = 0, deriv: int = 0) -> np.ndarray:
        """``d^deriv phi_k / dxi^deriv`` at xi, shape ``(len(xi), n)``."""
        xi = np.asarray(xi, dtype=float)
        if self.kind == "nucleus":
            return chebyshev_vander(xi, 2 * self.n, deriv)[..., parity::2]
        return chebyshev_vander(xi, self.n, deriv)

    def values(self, xi, parity: int = 0):
        """Basis values phi_k(xi)."""
        return self.vander(xi, parity, 0)

    def d_dr(self, xi, parity: int = 0):
        """d phi_k / dr at xi (finite for every xi < 1 in the external domain)."""
        dxi = self.vander(xi, parity, 1)
        xi = np.asarray(xi, dtype=float)
        if self.kind == "nucleus":
            return dxi / self.mapping.r0
        if self.kind == "shell":
            return dxi / self.mapping.a
        # external: d/dr = -u^2 d/du, du/dxi = -1/(2 R_e)  =>  d/dr = 2 R_e u^2 d/dxi
        u = self.mapping.u(xi)
        return (2.0 * self.mapping.r_in * u * u)[..., None] * dxi

    def over_r(self, xi, parity: int = 0):
        """phi_k(xi) / r, regular at r = 0 in the nucleus.

        In the nucleus the even functions lose their value at 0 first (that value is a
        truncation error for l >= 2, and l = 0 has no angular derivative), the odd ones are
        divided exactly: both in coefficient space (:func:`polynomial_division_by_x`).
        """
        xi = np.asarray(xi, dtype=float)
        if self.kind == "nucleus":
            M = self._div[parity]
            other = chebyshev_vander(xi, 2 * self.n)[..., 1 - parity::2]
            return other @ M.T / self.mapping.r0
        r = self.mapping.radius(xi)
        return self.values(xi, parity) / r[..., None]

    def point_bases(self, xi, scale: float = 1.0, gradient: bool = True):
        """``{parity: (R, dR/dr, R/r)}`` at points, for a domain set scaled by ``scale``.

        One compiled recurrence for T and T' serves every parity (the nucleus uses the
        even and odd columns of T_0..T_{2n-1}); the same as :meth:`values`,
        :meth:`d_dr`, :meth:`over_r`.
        """
        xi = np.asarray(xi, dtype=float)
        if self.kind == "nucleus":
            T, dT = chebyshev_t_dt(xi, 2 * self.n)
            out = {}
            for p in (0, 1):
                R = np.ascontiguousarray(T[:, p::2])
                if not gradient:
                    out[p] = (R, R, R)
                    continue
                dR = dT[:, p::2] / (self.mapping.r0 * scale)
                O = T[:, 1 - p::2] @ (self._div[p].T / (self.mapping.r0 * scale))
                out[p] = (R, np.ascontiguousarray(dR), O)
            return out
        T, dT = chebyshev_t_dt(xi, self.n)
        if not gradient:
            return {0: (T, T, T)}
        if self.kind == "shell":
            dR = dT / (self.mapping.a * scale)
        else:
            u = self.mapping.u(xi)
            dR = dT * (2.0 * self.mapping.r_in * u * u / scale)[:, None]
        r = self.mapping.radius(xi) * scale
        return {0: (T, dR, T / r[:, None])}

    def contains(self, r) -> np.ndarray:
        lo, hi = self.mapping.bounds()
        r = np.asarray(r, dtype=float)
        return (r >= lo) & (r <= hi)


def build_domains(nucleus_radius: float, shell_radii, n_r: int) -> list[RadialDomain]:
    """Nucleus of radius ``nucleus_radius``, shells out to ``shell_radii`` (absolute radii,
    increasing), and the compactified domain beyond the last one."""
    radii = [float(nucleus_radius)] + [float(r) for r in shell_radii]
    if any(b <= a for a, b in zip(radii, radii[1:])) or radii[0] <= 0:
        raise ValueError(f"spectral domains: radii must be positive and increasing, got {radii}")
    domains = [RadialDomain("nucleus", NucleusMapping(radii[0]), n_r)]
    for a, b in zip(radii, radii[1:]):
        domains.append(RadialDomain("shell", ShellMapping(a, b), n_r))
    domains.append(RadialDomain("external", CompactifiedMapping(radii[-1]), n_r))
    return domains
