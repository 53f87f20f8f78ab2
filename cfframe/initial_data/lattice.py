"""SPH particles on a hexagonal close-packed lattice with masses fitted to a target rho_*(x).

Paper Sec. III A: particles are laid on an HCP lattice with constant spacing and smoothing
length (optionally only z >= 0, each particle standing for itself and its mirror image with
half its mass each); each particle's mass starts proportional to the target density at its
site and is then iterated,

    m_a <- m_a * rho_target(x_a) / (rho_*)_a        ((rho_*)_a the SPH sum, Eq. 8)

until ``max_a |(rho_*)_a - rho_target(x_a)| < tolerance * rho_c`` with rho_c the central
(largest) target value: 0.25 % in the paper.  The density sum is the hydro scheme's own,
asked through the hydro seam (:meth:`~cfframe.interfaces.HydroScheme.density_estimator`,
``smoothing_length_for_neighbours``, ``relaxed_smoothing_length``; for ``sph`` the one
kernel of the project), with its mirror images under symmetry, so the particles are in
equilibrium with the scheme that evolves them.  A builder passes the scene's scheme
(``components.hydro``); the core imports no plugin.

The lattice: nearest-neighbour distance ``a``; A layers at ``z = 2 j c``, B layers at
``z = (2 j + 1) c`` with ``c = a sqrt(2/3)``; inside a layer rows ``y = k a sqrt(3)/2`` with
``x = (i + k/2) a``; B layers are shifted by ``(a/2, a sqrt(3)/6)``.  An A layer lies on
the plane z = 0 and a site on the centre, so the lattice is mirror symmetric in z (the
mirror of a B layer at +c is a B layer at -c: the stacking stays ABAB).  The number density
is ``sqrt(2) / a^3``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..interfaces import HydroScheme, ParticleState
from ..records import Symmetry

__all__ = ["LatticeResult", "hcp_points", "hcp_periodic", "hcp_number_density",
           "build_lattice", "spacing_for_count"]

_C = math.sqrt(2.0 / 3.0)      # layer spacing / a
_PRUNE_EVERY = 10              # mass iterations between checks for collapsed sites
_R = math.sqrt(3.0) / 2.0      # row spacing / a


def hcp_number_density(spacing: float) -> float:
    """Particles per unit volume of an HCP lattice with nearest-neighbour distance ``spacing``."""
    return math.sqrt(2.0) / spacing**3


def _hcp_index_box(spacing, lower, upper, center):
    lo = (np.asarray(lower, float) - center) / spacing
    hi = (np.asarray(upper, float) - center) / spacing
    jz = np.arange(math.floor(lo[2] / _C) - 1, math.ceil(hi[2] / _C) + 2)
    ky = np.arange(math.floor(lo[1] / _R) - 2, math.ceil(hi[1] / _R) + 3)
    ix = np.arange(math.floor(lo[0]) - 2, math.ceil(hi[0]) + 3)
    return ix, ky, jz


def hcp_points(spacing: float, lower, upper, *, center=(0.0, 0.0, 0.0)) -> np.ndarray:
    """HCP lattice sites inside the box ``[lower, upper]`` (a site on ``center``).

    Sites are ordered by layer, row, column (z, y, x) so the result is deterministic.
    """
    center = np.asarray(center, dtype=float).reshape(3)
    ix, ky, jz = _hcp_index_box(spacing, lower, upper, center)
    J, K, I = np.meshgrid(jz, ky, ix, indexing="ij")
    b = (J % 2).astype(float)  # B layers
    x = (I + 0.5 * (K % 2) + 0.5 * b) * spacing
    y = (K * _R + b * math.sqrt(3.0) / 6.0) * spacing
    z = J * _C * spacing
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1) + center
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    eps = 1e-12 * spacing
    inside = np.all((pts >= lower - eps) & (pts <= upper + eps), axis=1)
    return np.ascontiguousarray(pts[inside])


def hcp_periodic(spacing: float, nx: int, ny: int, nz: int) -> tuple[np.ndarray, np.ndarray]:
    """An HCP lattice filling a periodic box exactly: ``nx`` columns, ``ny`` rows (even),
    ``nz`` layers (even).

    Returns the sites (in ``[0, L)``) and the box size ``L = (nx a, ny a sqrt(3)/2,
    nz a sqrt(2/3))``.
    """
    if ny % 2 or nz % 2:
        raise ValueError(f"hcp_periodic: rows ny={ny} and layers nz={nz} must be even")
    size = np.array([nx * spacing, ny * _R * spacing, nz * _C * spacing])
    J, K, I = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    b = (J % 2).astype(float)
    x = (I + 0.5 * (K % 2) + 0.5 * b) * spacing
    y = (K * _R + b * math.sqrt(3.0) / 6.0) * spacing
    z = J * _C * spacing
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    pts = np.mod(pts, size)
    return np.ascontiguousarray(pts), size


@dataclass
class LatticeResult:
    """Particles of :func:`build_lattice` and how the mass iteration went.

    state : ParticleState, ids 0..n-1
    max_deviation : max |rho_SPH - rho_target| / rho_c reached
    iterations : mass iterations done (0 if the first sum was already within tolerance)
    converged : max_deviation < tolerance
    spacing, smoothing_length : the lattice's constants (the median h if adapted)
    central_density : rho_c, the normalisation of the deviation
    rho_star : (n,) the final SPH density at the particles
    removed : sites dropped because their fitted mass collapsed (see module docstring)
    history : max deviation after each iteration (first entry: the starting masses)
    wall_time : seconds
    """

    state: ParticleState
    max_deviation: float
    iterations: int
    converged: bool
    spacing: float
    smoothing_length: float
    central_density: float
    rho_star: np.ndarray
    removed: int = 0
    history: list[float] = field(default_factory=list)
    wall_time: float = 0.0

    def info(self) -> dict[str, Any]:
        return {"particles": self.state.n, "lattice_spacing": self.spacing,
                "smoothing_length": self.smoothing_length,
                "mass_iterations": self.iterations, "sites_removed": self.removed,
                "max_density_deviation": self.max_deviation,
                "lattice_wall_time": self.wall_time}


def _region(radius, center, bounds, symmetry):
    center = np.asarray(center, dtype=float).reshape(3)
    if bounds is not None:
        lower, upper = (np.asarray(b, dtype=float).reshape(3) for b in bounds)
    elif radius is not None:
        lower, upper = center - radius, center + radius
    else:
        raise ValueError("build_lattice: give a radius or bounds for the lattice region")
    if Symmetry.of(symmetry).mirror:
        lower = lower.copy()
        lower[2] = max(lower[2], 0.0)
    return center, lower, upper


def _sites(spacing, target, center, lower, upper, radius, bounds, floor):
    pts = hcp_points(spacing, lower, upper, center=center)
    if bounds is None and radius is not None:
        pts = pts[np.sum((pts - center) ** 2, axis=1) <= radius**2 * (1 + 1e-12)]
    if len(pts) == 0:
        return pts, np.zeros(0)
    rho_t = np.asarray(target(pts), dtype=float).reshape(len(pts))
    keep = rho_t > floor
    return np.ascontiguousarray(pts[keep]), rho_t[keep]


def spacing_for_count(n_particles: int, target, *, radius=None, center=(0.0, 0.0, 0.0),
                      bounds=None, symmetry: str = "none", density_floor: float = 0.0) -> float:
    """The lattice spacing giving about ``n_particles`` sites where the target is positive."""
    center, lower, upper = _region(radius, center, bounds, symmetry)
    extent = np.prod(upper - lower)
    a = (math.sqrt(2.0) * extent / n_particles) ** (1.0 / 3.0)
    for _ in range(8):
        n = len(_sites(a, target, center, lower, upper, radius, bounds, density_floor)[0])
        if n == 0:
            a *= 0.5
            continue
        new = a * (n / n_particles) ** (1.0 / 3.0)
        if abs(new / a - 1.0) < 1e-3:
            return new
        a = new
    return a


def build_lattice(target_density: Callable[[np.ndarray], np.ndarray], *,
                  hydro: HydroScheme, radius: float | None = None,
                  center=(0.0, 0.0, 0.0), bounds=None,
                  n_particles: int | None = None, spacing: float | None = None,
                  symmetry: str = "none", n_neighbours: float = 64.0,
                  smoothing_length: float | None = None, u_tilde=None, entropy=0.0,
                  tolerance: float = 0.0025, max_iterations: int = 500,
                  central_density: float | None = None, density_floor: float = 0.0,
                  prune_fraction: float = 0.02, adapt_smoothing: bool = False,
                  raise_on_failure: bool = True) -> LatticeResult:
    """HCP particles whose SPH density matches ``target_density`` (paper Sec. III A).

    Parameters
    ----------
    target_density : callable ``positions (m, 3) -> rho_* (m,)`` (any function: a TOV
        star, a dust cloud, a binary)
    hydro : the hydro scheme that will evolve the particles (a builder's
        ``components.hydro``); its density estimate and smoothing-length rule are used.
        A scheme without them raises :class:`~cfframe.errors.SceneError` naming itself.
    radius, center : lattice region, a ball; or ``bounds = (lower (3,), upper (3,))``, a
        box.  Sites are kept where the target exceeds ``density_floor``.
    n_particles : approximate number of stored particles (z >= 0 half under symmetry); or
    spacing : the nearest-neighbour distance a
    symmetry : "none", or "equatorial"/"spherical" (sites with z >= 0 only; each particle
        stands for itself and its mirror image, half its mass each)
    n_neighbours : sets the constant smoothing length, ``(4 pi/3)(2h)^3 sqrt(2)/a^3 = N_N``,
        unless ``smoothing_length`` is given
    adapt_smoothing : False (paper: one constant h), or relax every particle's h to the
        neighbour number N_N first, with the hydro scheme's own relaxation
        (``hydro.relaxed_smoothing_length``), so the fitted masses are in equilibrium with
        the h the evolution keeps (h depends on the positions only, not on the masses)
    u_tilde : specific momenta: None (at rest), a callable ``positions -> (m, 3)`` or a
        constant 3-vector
    entropy : entropy label for every particle: a number or a callable of positions
    tolerance : stop when max |rho_SPH - rho_target| < tolerance * rho_c (0.25 %)
    central_density : rho_c (default: the largest target value over the sites)
    raise_on_failure : raise RuntimeError if the tolerance is not reached in
        ``max_iterations`` (else return with ``converged = False``)

    Returns
    -------
    LatticeResult
    """
    t0 = time.perf_counter()
    if hydro is None:
        from ..errors import SceneError

        raise SceneError("build_lattice: no hydro scheme given (hydro=...: the scheme whose "
                         "density estimate the masses are fitted to)")
    mirror = Symmetry.of(symmetry).mirror
    center, lower, upper = _region(radius, center, bounds, symmetry)
    if spacing is None:
        if n_particles is None:
            raise ValueError("build_lattice: give n_particles or spacing")
        spacing = spacing_for_count(n_particles, target_density, radius=radius,
                                    center=center, bounds=bounds, symmetry=symmetry,
                                    density_floor=density_floor)
    pts, rho_t = _sites(spacing, target_density, center, lower, upper, radius, bounds,
                        density_floor)
    n = len(pts)
    if n == 0:
        raise ValueError("build_lattice: the target density is not positive at any site")
    n_lat = hcp_number_density(spacing)
    h = smoothing_length if smoothing_length is not None else \
        hydro.smoothing_length_for_neighbours(n_lat, n_neighbours)
    rho_c = float(central_density) if central_density is not None else float(rho_t.max())
    # each site of the full lattice holds rho/n_lat of mass; under the mirror a particle
    # above the plane puts half its mass there, one on the plane both halves
    weight = np.where(mirror & (pts[:, 2] > 1e-9 * spacing), 2.0, 1.0) if mirror else 1.0
    guess = rho_t / n_lat * weight
    masses = guess.copy()
    h = np.full(n, float(h))
    if adapt_smoothing:
        h = hydro.relaxed_smoothing_length(pts, h, n_neighbours, symmetry)
    history = []
    iterations = 0
    removed = 0
    while True:
        estimate = hydro.density_estimator(pts, h, symmetry)
        rho = estimate(masses)
        dev = float(np.max(np.abs(rho - rho_t))) / rho_c
        history.append(dev)
        stalled = False
        while dev >= tolerance and iterations < max_iterations:
            masses = masses * (rho_t / rho)
            iterations += 1
            rho = estimate(masses)
            dev = float(np.max(np.abs(rho - rho_t))) / rho_c
            history.append(dev)
            if iterations % _PRUNE_EVERY == 0 and np.any(masses < prune_fraction * guess):
                stalled = True
                break
        if not stalled:
            break
        # sites whose mass collapsed: the SPH density there is supplied by deeper
        # neighbours alone (a site just inside a sharp surface); drop them, refit the rest
        keep = masses >= prune_fraction * guess
        removed += int(np.count_nonzero(~keep))
        pts, rho_t, guess, masses, h = (pts[keep], rho_t[keep], guess[keep], masses[keep],
                                        h[keep])
        if adapt_smoothing:
            h = hydro.relaxed_smoothing_length(pts, h, n_neighbours, symmetry)
    n = len(pts)
    converged = dev < tolerance
    if not converged and raise_on_failure:
        raise RuntimeError(f"build_lattice: mass iteration reached max |rho_SPH - rho_target| "
                           f"= {dev:.3e} rho_c after {iterations} iterations (tolerance "
                           f"{tolerance:.3e})")
    if u_tilde is None:
        u = np.zeros((n, 3))
    elif callable(u_tilde):
        u = np.asarray(u_tilde(pts), dtype=float).reshape(n, 3)
    else:
        u = np.broadcast_to(np.asarray(u_tilde, dtype=float), (n, 3)).copy()
    if callable(entropy):
        s = np.asarray(entropy(pts), dtype=float).reshape(n)
    else:
        s = np.full(n, float(entropy))
    state = ParticleState(np.arange(n, dtype=np.int64), pts, u, masses, h, s)
    return LatticeResult(state=state, max_deviation=dev, iterations=iterations,
                         converged=converged, spacing=float(spacing),
                         smoothing_length=float(np.median(h)),
                         central_density=rho_c, rho_star=rho, removed=removed,
                         history=history, wall_time=time.perf_counter() - t0)
