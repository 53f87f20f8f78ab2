"""Initial data of a uniform dust ball at rest (paper Sec. IV B, Eqs. 82-89): the rho_* target.

A ball of ADM mass M and initial areal radius R0 at the moment of time symmetry is the
maximal-expansion slice of a closed FRW dust interior (Eq. 82) matched to Schwarzschild:

* ``sin^2 chi_s = 2M / R0``, ``a(0) = a_m = 2M / sin^3 chi_s`` (Eqs. 83-84, M = 1 there);
* the conformal surface radius is the isotropic Schwarzschild one,
  ``r_s = (R0 - M + sqrt(R0 (R0 - 2M))) / 2 = (M/2)(1 + cos chi_s)/(1 - cos chi_s)``
  (Eq. 85 with the square root of ERRATA);
* ``A dr = a d chi`` and ``A r = a sin chi`` give ``r = r_s tan(chi/2) / tan(chi_s/2)``
  (Eqs. 86-87) and ``A = a sin chi / r = 4 (1 + cos chi)/(1 + cos chi_s)^3`` (Eq. 88, M = 1),
  i.e. ``A(r) = (1 + M/2r_s)^3 / (1 + M r^2 / 2 r_s^3)`` inside and ``(1 + M/2r)^2`` outside;
* at rest gamma_n = 1 and the density ``rho = 3M / (4 pi R0^3)`` is uniform, so
  ``rho_* = A^3 rho = (3M / 4 pi r_s^3) [(1 + M/2r_s) / (1 + M r^2 / 2 r_s^3)]^3``
  (Eq. 89 with the prefactor of ERRATA: ``r_s``, not ``r``);
* the baryon (rest) mass is rho times the proper volume,
  ``M_b = (3M/4)(2 chi_s - sin 2 chi_s) / sin^3 chi_s = M (1 + 3M/5R0 + ...)``.

The initial lapse of the maximal slicing has no closed form; it comes from the exact
solution (:class:`cfframe.exact.OppenheimerSnyder`, the t = 0 slice).  The shift vanishes
at t = 0 (time symmetry).

Public API: :class:`DustBall` (``rho_star``, ``target_density`` for the lattice builder,
``profile``, ``metric``).
"""

from __future__ import annotations

import math

import numpy as np

from ..interfaces import MetricAtPoints

__all__ = ["DustBall"]


class DustBall:
    """A uniform dust ball at rest, ADM mass ``adm_mass``, initial areal radius ``areal_radius``.

    Parameters
    ----------
    adm_mass : float
        M (> 0).
    areal_radius : float
        Areal (Schwarzschild) radius R0 of the surface, > 2M.
    center : (3,) array_like
        Position of the centre for the functions of Cartesian positions.
    """

    def __init__(self, adm_mass: float = 1.0, areal_radius: float = 10.0,
                 center=(0.0, 0.0, 0.0)):
        if not (adm_mass > 0 and math.isfinite(adm_mass)):
            raise ValueError(f"DustBall: adm_mass = {adm_mass} must be > 0")
        if not (areal_radius > 2 * adm_mass and math.isfinite(areal_radius)):
            raise ValueError(f"DustBall: areal_radius = {areal_radius} must exceed 2 adm_mass")
        self.adm_mass = float(adm_mass)
        self.areal_radius = float(areal_radius)
        self.center = np.asarray(center, dtype=float).reshape(3)
        M, R0 = self.adm_mass, self.areal_radius
        #: comoving surface coordinate chi_s (Eq. 84)
        self.chi_surface = math.asin(math.sqrt(2.0 * M / R0))
        #: FRW scale factor at t = 0 (Eq. 83)
        self.scale_factor = 2.0 * M / math.sin(self.chi_surface) ** 3
        #: conformal (isotropic) surface radius r_s (Eq. 85)
        self.radius = 0.5 * (R0 - M + math.sqrt(R0 * (R0 - 2.0 * M)))
        #: the uniform rest-mass density rho
        self.density = 3.0 * M / (4.0 * math.pi * R0 ** 3)
        x = self.chi_surface
        #: rest (baryon) mass of the ball
        self.baryon_mass = 0.75 * M * (2.0 * x - math.sin(2.0 * x)) / math.sin(x) ** 3
        self._exact = None

    # -------------------------------------------------------------- closed forms
    def _radii(self, r):
        r = np.asarray(r, dtype=float)
        if np.any(~np.isfinite(r)) or np.any(r < 0):
            raise ValueError("DustBall: radii must be finite and >= 0")
        return r

    def comoving_coordinate(self, r):
        """chi(r) inside the ball (Eq. 87 inverted): 2 arctan(r tan(chi_s/2) / r_s)."""
        r = self._radii(r)
        return 2.0 * np.arctan(np.minimum(r, self.radius) / self.radius
                               * math.tan(0.5 * self.chi_surface))

    def conformal_factor(self, r):
        """A(r): Eq. (88) inside, isotropic Schwarzschild (1 + M/2r)^2 outside."""
        r = self._radii(r)
        M, rs = self.adm_mass, self.radius
        inside = (1.0 + M / (2 * rs)) ** 3 / (1.0 + M * r ** 2 / (2 * rs ** 3))
        with np.errstate(divide="ignore"):
            outside = (1.0 + M / (2.0 * r)) ** 2
        return np.where(r <= rs, inside, outside)

    def d_conformal_factor(self, r):
        """dA/dr of :meth:`conformal_factor` (continuous at r_s)."""
        r = self._radii(r)
        M, rs = self.adm_mass, self.radius
        c = (1.0 + M / (2 * rs)) ** 3
        inside = -c * (M * r / rs ** 3) / (1.0 + M * r ** 2 / (2 * rs ** 3)) ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            outside = -(M / r ** 2) * (1.0 + M / (2.0 * r))
        return np.where(r <= rs, inside, outside)

    def rho_star(self, r):
        """Initial rest-mass density rho_* = A^3 rho (Eq. 89 with the ERRATA prefactor)."""
        r = self._radii(r)
        M, rs = self.adm_mass, self.radius
        val = (3.0 * M / (4.0 * math.pi * rs ** 3)
               * ((1.0 + M / (2 * rs)) / (1.0 + M * r ** 2 / (2 * rs ** 3))) ** 3)
        return np.where(r <= rs, val, 0.0)

    def target_density(self, positions):
        """``positions (m, 3) -> rho_* (m,)``: the target for the lattice builder."""
        x = np.asarray(positions, dtype=float).reshape(-1, 3) - self.center
        return self.rho_star(np.linalg.norm(x, axis=1))

    def enclosed_baryon_mass(self, r):
        """Rest mass inside conformal radius r: (3 a / 8)(2 chi - sin 2 chi)."""
        chi = self.comoving_coordinate(r)
        return 0.375 * self.scale_factor * (2.0 * chi - np.sin(2.0 * chi))

    def enclosed_mass(self, r):
        """Misner-Sharp (gravitational) mass inside r: (a / 2) sin^3 chi (M outside)."""
        chi = self.comoving_coordinate(r)
        return 0.5 * self.scale_factor * np.sin(chi) ** 3

    # -------------------------------------------------------------- with the exact lapse
    @property
    def exact(self):
        """The exact collapse (:class:`cfframe.exact.OppenheimerSnyder`) of this ball."""
        if self._exact is None:
            from ..exact import OppenheimerSnyder

            self._exact = OppenheimerSnyder(self.adm_mass, self.areal_radius)
        return self._exact

    def profile(self, r) -> dict[str, np.ndarray]:
        """The ball and its t = 0 metric at conformal radii r (any shape, r >= 0).

        Keys (those of :meth:`cfframe.initial_data.tov.TOVStar.profile` where they exist):
        ``rho``, ``rho_star``, ``lapse`` (maximal slicing, from the exact solution),
        ``conformal_factor``, ``d_lapse``, ``d_conformal_factor``, ``areal_radius``,
        ``mass`` (Misner-Sharp, enclosed), ``baryon_mass`` (enclosed), ``radius``.
        """
        r = self._radii(r)
        ex = self.exact.fields_direct(0.0, r, with_matter=False)
        inside = r <= self.radius
        return {"rho": np.where(inside, self.density, 0.0), "rho_star": self.rho_star(r),
                "lapse": ex["lapse"], "d_lapse": ex["d_lapse_dr"],
                "conformal_factor": self.conformal_factor(r),
                "d_conformal_factor": self.d_conformal_factor(r),
                "areal_radius": self.conformal_factor(r) * r,
                "mass": self.enclosed_mass(r), "baryon_mass": self.enclosed_baryon_mass(r),
                "radius": r.copy()}

    def metric(self, points) -> MetricAtPoints:
        """The exact t = 0 metric at Cartesian points (m, 3) (no shift at t = 0)."""
        from .metric import spherical_metric

        return spherical_metric(self.profile, self.center)(points)
