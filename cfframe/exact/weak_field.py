"""Closed-form Newtonian potentials (G = 1) for the weak-field checks of the field solvers.

In weak field the CF lapse obeys ``Lap nu = 4 pi rho (1 + O(Phi))`` (Eq. 14 with E ~ rho,
S ~ 3P ~ rho O(Phi)), so ``nu = ln N`` tends to the Newtonian potential ``Phi`` of the
rest-mass density as ``M / R -> 0``, with a relative error O(M / R).  The references here
are those potentials, written from the formulas below (tests verify each against direct
quadrature of the Poisson integral ``Phi(x) = -int rho(x') / |x - x'| d^3x'``).

n = 1 polytrope
---------------
``rho = rho_c sin(pi r / R) / (pi r / R)`` for ``r < R``, zero outside; the mass
``M = 4 pi int rho r^2 dr = 4 rho_c R^3 / pi`` fixes ``rho_c = pi M / (4 R^3)``.  The
potential is ``-(M / R) [1 + sin(pi r / R) / (pi r / R)]`` inside and ``-M / r`` outside
(continuous with its derivative at ``r = R``; ``Lap Phi = 4 pi rho``).

Homogeneous ellipsoid
---------------------
Semi-axes ``a_1 >= a_2 >= a_3`` (a, b, c), density rho, in body coordinates ``x_i``
(Chandrasekhar, *Ellipsoidal Figures of Equilibrium*, ch. 3):

    Phi = -pi rho (I - sum_i A_i x_i^2)                        inside,
    Phi = -pi rho (I(lam) - sum_i A_i(lam) x_i^2)              outside,

with the index symbols

    I(lam)   = a_1 a_2 a_3 int_lam^inf du / Delta(u),
    A_i(lam) = a_1 a_2 a_3 int_lam^inf du / ((a_i^2 + u) Delta(u)),
    Delta(u) = sqrt((a_1^2 + u)(a_2^2 + u)(a_3^2 + u)),

``I = I(0)``, ``A_i = A_i(0)`` (so ``sum A_i = 2``), and ``lam`` the largest root of
``sum x_i^2 / (a_i^2 + lam) = 1`` (the confocal ellipsoid through the point).  The
integrals are Carlson's symmetric forms: with ``s_i = a_i^2 + lam``,
``int_lam^inf du / Delta = 2 R_F(s_1, s_2, s_3)`` and
``int_lam^inf du / ((a_i^2 + u) Delta) = (2/3) R_D(s_j, s_k, s_i)``
(:func:`scipy.special.elliprf`, :func:`scipy.special.elliprd`).

The body frame: the ellipsoid's ``a`` axis points along ``(cos angle, sin angle, 0)`` and
its ``c`` axis along z (a rotation by ``angle`` about z, the tidal-lag angle of Eq. 30),
centred at ``center``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.special import elliprd, elliprf

__all__ = ["polytrope_n1_density", "polytrope_n1_potential", "HomogeneousEllipsoid",
           "ellipsoid_index_symbols", "confocal_lambda"]


# ----------------------------------------------------------------------------------------
# n = 1 polytrope
# ----------------------------------------------------------------------------------------
def _check_mass_radius(mass, radius):
    if not (np.isfinite(mass) and np.isfinite(radius) and radius > 0):
        raise ValueError(f"polytrope n=1: mass {mass!r} must be finite and radius {radius!r} "
                         f"finite positive")


def polytrope_n1_density(r, mass, radius):
    """Density of the n = 1 polytrope of ``mass`` and ``radius`` at radii ``r`` (array):
    ``rho_c sin(pi r/R) / (pi r/R)`` inside, 0 at and beyond ``R``;
    ``rho_c = pi M / (4 R^3)``."""
    _check_mass_radius(mass, radius)
    r = np.abs(np.asarray(r, dtype=float))
    rho_c = np.pi * mass / (4.0 * radius**3)
    # np.sinc(x) = sin(pi x) / (pi x), regular at the centre
    return np.where(r < radius, rho_c * np.sinc(r / radius), 0.0)


def polytrope_n1_potential(r, mass, radius):
    """Newtonian potential (G = 1, zero at infinity) of the n = 1 polytrope at radii ``r``:
    ``-(M/R) [1 + sin(pi r/R) / (pi r/R)]`` inside, ``-M / r`` outside."""
    _check_mass_radius(mass, radius)
    r = np.abs(np.asarray(r, dtype=float))
    inside = -(mass / radius) * (1.0 + np.sinc(r / radius))
    with np.errstate(divide="ignore"):
        outside = -mass / np.where(r > 0, r, 1.0)
    return np.where(r < radius, inside, outside)


# ----------------------------------------------------------------------------------------
# homogeneous ellipsoid
# ----------------------------------------------------------------------------------------
def _axes(axes) -> np.ndarray:
    a = np.asarray(axes, dtype=float).reshape(3)
    if not (np.all(np.isfinite(a)) and np.all(a > 0)):
        raise ValueError(f"ellipsoid semi-axes {a.tolist()} must be finite positive")
    if not (a[0] >= a[1] >= a[2]):
        raise ValueError(f"ellipsoid semi-axes {a.tolist()}: need a >= b >= c")
    return a


def ellipsoid_index_symbols(axes, lam=0.0):
    """Chandrasekhar's index symbols ``I(lam)`` and ``A_i(lam)`` (module docstring).

    ``lam`` may be an array (broadcast); returns ``(I, A)`` with ``A`` of shape
    ``(3,) + shape(lam)``.
    """
    a = _axes(axes)
    lam = np.asarray(lam, dtype=float)
    s = [a[i] ** 2 + lam for i in range(3)]
    abc = a[0] * a[1] * a[2]
    I = 2.0 * abc * elliprf(s[0], s[1], s[2])
    A = np.stack([(2.0 / 3.0) * abc * elliprd(s[(i + 1) % 3], s[(i + 2) % 3], s[i])
                  for i in range(3)])
    return I, A


def confocal_lambda(axes, body_points) -> np.ndarray:
    """The largest root ``lam`` of ``sum x_i^2 / (a_i^2 + lam) = 1`` at each point (body
    coordinates, ``(m, 3)``); 0 for points inside or on the ellipsoid.

    ``f(lam) = sum x_i^2/(a_i^2 + lam) - 1`` is convex and decreasing for ``lam > -c^2``;
    Newton's method started left of the root stays left of it and converges monotonically.
    ``lam_0 = max(0, r^2 - a^2)`` is such a start (each ``a_i^2 + lam_0 <= r^2``).
    """
    a = _axes(axes)
    x2 = np.asarray(body_points, dtype=float).reshape(-1, 3) ** 2
    a2 = a**2
    outside = (x2 / a2).sum(1) > 1.0
    lam = np.maximum(0.0, x2.sum(1) - a2[0])
    lam[~outside] = 0.0
    xo = x2[outside]
    lo = lam[outside]
    for _ in range(200):
        d = a2 + lo[:, None]
        f = (xo / d).sum(1) - 1.0
        fp = -(xo / d**2).sum(1)
        step = -f / fp
        lo = lo + step
        if np.all(np.abs(step) <= 1e-15 * np.maximum(lo, a2[2])):
            break
    else:  # pragma: no cover - Newton from the left converges in a few steps
        raise RuntimeError("confocal_lambda: Newton did not converge")
    lam[outside] = lo
    return lam


@dataclass(frozen=True)
class HomogeneousEllipsoid:
    """A homogeneous ellipsoid: semi-axes ``axes = (a, b, c)``, ``a >= b >= c``, of uniform
    ``density``, its ``a`` axis at ``angle`` from x in the xy plane, centred at ``center``.
    """

    axes: tuple[float, float, float]
    density: float
    angle: float = 0.0
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        object.__setattr__(self, "axes", tuple(float(v) for v in _axes(self.axes)))
        c = np.asarray(self.center, dtype=float).reshape(3)
        if not (np.isfinite(self.density) and np.all(np.isfinite(c))
                and np.isfinite(self.angle)):
            raise ValueError("HomogeneousEllipsoid: density, angle and centre must be finite")
        object.__setattr__(self, "center", c)

    @property
    def mass(self) -> float:
        a, b, c = self.axes
        return 4.0 * np.pi * self.density * a * b * c / 3.0

    @property
    def rotation(self) -> np.ndarray:
        """Columns: the body axes (a, b, c directions) in the lab frame."""
        ca, sa = np.cos(self.angle), np.sin(self.angle)
        return np.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])

    def body_coordinates(self, points) -> np.ndarray:
        """Lab ``points (m, 3)`` -> coordinates along the body axes."""
        p = np.asarray(points, dtype=float).reshape(-1, 3) - self.center
        return p @ self.rotation

    def inside(self, points) -> np.ndarray:
        x = self.body_coordinates(points)
        return ((x / np.asarray(self.axes)) ** 2).sum(1) < 1.0

    def density_at(self, points) -> np.ndarray:
        return np.where(self.inside(points), float(self.density), 0.0)

    def potential(self, points) -> np.ndarray:
        """Newtonian potential (G = 1, zero at infinity) at lab ``points (m, 3)``."""
        x = self.body_coordinates(points)
        lam = confocal_lambda(self.axes, x)
        I, A = ellipsoid_index_symbols(self.axes, lam)
        return -np.pi * self.density * (I - (A.T * x**2).sum(1))
