"""Oppenheimer-Snyder dust collapse in maximal slicing and isotropic coordinates (PST 1985).

The exact solution the dust-collapse runs (paper Sec. IV B, Figs. 5-6; reference [66],
Petrich, Shapiro & Teukolsky, Phys. Rev. D 31, 2459 (1985)) are compared with.  Written from
the geometry below, not from PST's equations; G = c = 1 and internally M = 1 (every public
quantity is rescaled by the ADM mass).

Spacetime
---------
Interior: closed FRW dust, ``ds^2 = a(eta)^2 (-d eta^2 + d chi^2 + sin^2 chi dOmega^2)`` with
``a = (a_m / 2)(1 + cos eta)``, proper time ``tau = (a_m / 2)(eta + sin eta)`` (Eq. 82 in
conformal time), surface at ``chi_s``: ``sin^2 chi_s = 2M / R0``, ``a_m = R0 / sin chi_s``
(Eqs. 83-84; R0 the initial areal radius), uniform rest density ``rho = 3 / (8 pi a^2)`` at
``eta = 0``.  Exterior: Schwarzschild, the surface being the radial geodesic from rest at R0.

Maximal slices
--------------
A slice is ``eta = H(chi)`` inside.  With ``p = H' / sqrt(1 - H'^2)`` the mean curvature of
the slice in ``a^2 g_static`` vanishes iff

    (sin^2 chi p)' / sin^2 chi = 3 tan(H / 2) sqrt(1 + p^2),   H' = p / sqrt(1 + p^2),

regular at the centre (``H(0) = eta_c``, the slice label).  In spherical symmetry the
Eulerian rate ``U = n.grad R`` of the areal radius R and ``Gamma = dR/dl`` (l proper radial
length) give the Misner-Sharp mass ``m = (R / 2)(1 + U^2 - Gamma^2)``; with K = 0 the
momentum constraint makes ``C = U R^2`` constant in vacuum, so the exterior is the
Schwarzschild maximal slice (Estabrook et al. 1973) ``Gamma^2 = 1 - 2M/R + C^2/R^4``, and
matching R and U (i.e. ``K^theta_theta = -U/R``) at the surface fixes C.  Extrinsic
curvature (MTW sign, ``K_ij = -(1/2N)(d_t gamma_ij - L_beta gamma_ij)``, as ERRATA Eq. 13):
``K^r_r = 2U/R = -2 K^theta_theta``.

Time, lapse, shift, isotropic radius
------------------------------------
* t is the Killing (Schwarzschild) time at the slice's spatial infinity, i.e. maximal-slicing
  coordinate time with N -> 1 at infinity; evaluated through ingoing Eddington-Finkelstein
  ``v`` (regular across R = 2M): ``dv/dR = 1/(Gamma (Gamma - U))`` along the slice, and
  ``v`` of the surface geodesic in closed form.
* The lapse inside is the normal separation of neighbouring slices: ``N = lambda a J w``
  with the Jacobi field ``J = dH/d eta_c`` (the linearised slice equation), ``w =
  sqrt(1 + p^2)`` and ``lambda = d eta_c / dt``; outside ``N = Gamma (1 + k I2(R))``,
  ``I2 = int_R^inf dR / (R^2 Gamma^3)`` (Estabrook et al.; ``k = dC/dt``).  N and dN/dl are
  continuous at the surface: two linear conditions fixing ``lambda`` and ``k``.  Hence
  ``dt/d eta_c = 1/lambda`` is known independently of t(eta_c): a check of the time
  coordinate (tests).
* Isotropic radius: ``d ln r / dl = 1 / R``, ``r / R -> 1`` at infinity, ``A = R / r``
  (spatial metric ``A^2 f_ij``).
* Shift (paper sign, ``N^i = -beta^i``): conformal flatness gives
  ``r d_r(N^r / r) = -(3/2) N K^r_r``, so ``N^r / r = int_r^inf 3 N U / R dr' / r'``.

Numerics
--------
Per slice three ODE integrations (Dormand-Prince 5(4), adaptive, rtol 1e-12, compiled with
numba; cubic Hermite dense output): the interior in chi (series start at 1e-3 chi_s), the
exterior near the body in ``X = ln(r / r_s)`` with the smooth second-order form
``dGamma/dX = M/R - 2 C^2 / R^4`` (no square root: regular on the long throat of the late
slices, which approach the limiting surface R = 3M/2), and the far exterior in ``s = R_b/R``
down to infinity.  Slices are computed at equally spaced t (Newton in eta_c with
``dt/d eta_c = 1/lambda``), mirrored to t < 0 (time symmetry), and every field is tabulated on
fixed normalised radial nodes (interior ``r / r_s``, near exterior ``ln(r/r_s)/ln(r_b/r_s)``,
far exterior ``r_b / r``) and interpolated by quintic tensor splines.  ``fields_direct``
bypasses the tables (one slice at the exact t): the reference for the interpolation error.

Balls with R0 < 4.19 M reach dR/dl = 0 at the surface before the limiting slice (the slices
then pass through a minimal surface outside the dust): not followed, see ``family_end``.

Public API: :class:`OppenheimerSnyder`; :func:`einstein_residuals` (the 3+1 equations
checked by finite differences on any provider of its ``matter(t, r)`` output).

Modules (each imports only those above it; the package face re-exports the names in use):

* :mod:`.ode`: the compiled ODE engine (right-hand sides, Dormand-Prince 5(4), dense output);
* :mod:`.slices`: the maximal slices (compiled: one slice's scalars and tables), the
  Schwarzschild limiting-slice constants;
* :mod:`.tables`: the quintic tensor-spline tables in (t, x);
* :mod:`.solution`: the facade :class:`OppenheimerSnyder`;
* :mod:`.residuals`: :func:`einstein_residuals`, independent of the others.
"""

from .ode import (  # noqa: F401 -- the DP5(4) tableau, used by the tests as osm._A21 etc.
    _A21,
    _A31,
    _A32,
    _A41,
    _A42,
    _A43,
    _A51,
    _A52,
    _A53,
    _A54,
    _A61,
    _A62,
    _A63,
    _A64,
    _A65,
    _B1,
    _B3,
    _B4,
    _B5,
    _B6,
    _C2,
    _C3,
    _C4,
    _C5,
    _E1,
    _E3,
    _E4,
    _E5,
    _E6,
    _E7,
)
from .residuals import einstein_residuals
from .slices import (  # noqa: F401 -- slots of a slice record, used by the tests as osm._S_C etc.
    _S_C,
    _S_K,
    _S_LAM,
    SCHWARZSCHILD_LAPSE_EFOLD,
    SCHWARZSCHILD_LIMIT_C,
    SCHWARZSCHILD_LIMIT_RADIUS,
)
from .solution import OppenheimerSnyder

__all__ = ["OppenheimerSnyder", "einstein_residuals", "SCHWARZSCHILD_LIMIT_RADIUS",
           "SCHWARZSCHILD_LIMIT_C", "SCHWARZSCHILD_LAPSE_EFOLD"]
