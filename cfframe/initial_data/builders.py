"""Built-in initial-data builders for the ``[initial_data]`` table.

Each is registered under its ``kind`` in cfframe's ``pyproject.toml`` (entry-point group
``cfframe.initial_data``), exactly as a third-party builder would be; the signature is
``build(options, components: SceneComponents) -> InitialData``
(:mod:`cfframe.initial_data.registry`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SceneError
from ..options import option
from .metric import spherical_metric
from .registry import InitialData, SceneComponents, initial_data_builder

__all__ = ["build_from_snapshot", "build_tov", "build_dust_ball", "spherical_metric"]


@dataclass(frozen=True)
class SnapshotOptions:
    path: str = option(doc="a cfframe snapshot (snap_NNNN.h5) to start from")
    scale: float = option(1.0, "multiply every position by this factor (masses and entropy "
                          "labels kept)", min=0.0, min_inclusive=False)


@initial_data_builder(Options=SnapshotOptions)
def build_from_snapshot(options: SnapshotOptions, components: SceneComponents) -> InitialData:
    """Particles read from a cfframe snapshot, optionally stretched by ``scale``."""
    from ..io.snapshots import read_snapshot

    try:
        snap = read_snapshot(options.path)
    except OSError as exc:
        raise SceneError(f"[initial_data] path = {options.path!r}: cannot read snapshot "
                         f"({exc})") from None
    state = snap.state
    state.positions = state.positions * options.scale
    state.smoothing_length = state.smoothing_length * options.scale
    return InitialData(state=state, info={"snapshot": options.path, "scale": options.scale,
                                          "snapshot_time": snap.time})


def _check_finite(name, arr):
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(np.asarray(arr).reshape(len(arr), -1)).any(1))[0])
        raise SceneError(f"[initial_data] particle {i}: non-finite {name}")


@dataclass(frozen=True)
class TOVOptions:
    adm_mass: float = option(1.0, "ADM mass M0 of the star (with radius: fits the central "
                             "density and rescales k)", min=0.0, min_inclusive=False)
    radius: float = option(6.874, "conformal (isotropic) surface radius r_s", min=0.0,
                           min_inclusive=False)
    central_density: float = option(0.0, "central rest-mass density instead of adm_mass and "
                                    "radius (0: use adm_mass and radius)", min=0.0)
    particles: int = option(4000, "stored SPH particles (the z >= 0 half under symmetry)",
                            min=10)
    neighbours: float = option(50.0, "target neighbour number N_N (sets the lattice's "
                               "smoothing length; 64 is unstable on the HCP lattice, "
                               "see docs/sph.md)", min=8.0)
    tolerance: float = option(0.0025, "mass iteration: max |rho_SPH - rho_*| / rho_*c "
                              "(paper: 0.25%)", min=0.0, min_inclusive=False, max=0.5)
    stretch: float = option(1.0, "multiply every position (and smoothing length) by this "
                            "factor, masses and k kept (run OV2: 1.1)", min=0.0,
                            min_inclusive=False)
    center: tuple[float, ...] = option((0.0, 0.0, 0.0), "place the star's centre here "
                                       "(x, y, z)")
    velocity: tuple[float, ...] = option((0.0, 0.0, 0.0), "add this uniform specific "
                                         "momentum u~_i to every particle (a boosted star)")
    rotation: float = option(0.0, "add u~ = rotation z x (x - center) (a star set rigidly "
                             "rotating about the z axis through its centre)")

    def validate(self):
        from cfframe.errors import OptionError

        for key in ("center", "velocity"):
            value = getattr(self, key)
            if len(value) != 3 or not all(np.isfinite(value)):
                raise OptionError(f"{key} = {value!r}: expected three finite numbers")


def _tov_on_lattice(options, components: SceneComponents, kind: str):
    """The OV star of ``options`` (adm_mass and radius, or central_density) and its HCP
    lattice about the origin (``options.particles`` stored particles)."""
    from . import tov
    from .lattice import build_lattice

    try:
        if options.central_density > 0:
            star = tov.solve(components.eos, central_density=options.central_density)
        else:
            star = tov.solve(components.eos, adm_mass=options.adm_mass, radius=options.radius)
    except ValueError as exc:
        raise SceneError(f"[initial_data] {kind}: {exc}") from None

    def target(x):
        return star.profile(np.linalg.norm(x, axis=1))["rho_star"]

    lat = build_lattice(target, radius=star.radius, n_particles=options.particles,
                        hydro=components.hydro, symmetry=components.symmetry,
                        n_neighbours=options.neighbours,
                        entropy=star.eos.reference_entropy, tolerance=options.tolerance)
    return star, lat


def _star_info(star) -> dict:
    return {"adm_mass": star.adm_mass, "baryon_mass": star.baryon_mass,
            "radius": star.radius, "areal_radius": star.areal_radius,
            "central_density": star.central_density,
            "central_rho_star": float(star.profile(np.zeros(1))["rho_star"][0]),
            "k": star.eos.reference_entropy}


@initial_data_builder(Options=TOVOptions)
def build_tov(options: TOVOptions, components: SceneComponents) -> InitialData:
    """An Oppenheimer-Volkoff star on an HCP lattice (paper Secs. III A, IV A)."""
    star, lat = _tov_on_lattice(options, components, "tov")
    seos = star.eos
    state = lat.state
    metric = spherical_metric(star.profile)
    if options.stretch != 1.0:
        # not an equilibrium any more: the run solves the initial metric itself
        state.positions = state.positions * options.stretch
        state.smoothing_length = state.smoothing_length * options.stretch
        metric = None
    center = np.asarray(options.center, dtype=float)
    if np.any(center != 0) or np.any(np.asarray(options.velocity) != 0) or options.rotation:
        # moved, boosted or spun: the star at rest's metric does not apply
        spin = options.rotation * np.stack([-state.positions[:, 1], state.positions[:, 0],
                                            np.zeros(state.n)], axis=1)
        state.u_tilde = state.u_tilde + np.asarray(options.velocity, dtype=float) + spin
        state.positions = state.positions + center
        metric = None
    info = {**_star_info(star), "stretch": options.stretch,
            "center": list(options.center), "velocity": list(options.velocity),
            "rotation": options.rotation, **lat.info()}
    return InitialData(state=state, eos=seos, metric=metric, info=info)


@dataclass(frozen=True)
class TOVPairOptions:
    adm_mass: float = option(1.0, "ADM mass M0 of each star in isolation (with radius: fits "
                             "the central density and rescales k)", min=0.0,
                             min_inclusive=False)
    radius: float = option(6.874, "conformal (isotropic) surface radius r_s of each star in "
                           "isolation", min=0.0, min_inclusive=False)
    central_density: float = option(0.0, "central rest-mass density instead of adm_mass and "
                                    "radius (0: use adm_mass and radius)", min=0.0)
    particles: int = option(2000, "stored SPH particles per star (the z >= 0 half under "
                            "symmetry)", min=10)
    neighbours: float = option(50.0, "target neighbour number N_N", min=8.0)
    tolerance: float = option(0.0025, "mass iteration of the lattice: max |rho_SPH - rho_*| "
                              "/ rho_*c", min=0.0, min_inclusive=False, max=0.5)
    separation: float = option(24.0, "distance between the two centres, on the x axis "
                               "about the origin", min=0.0, min_inclusive=False)
    orbital_rotation: float = option(0.0, "add u~ = orbital_rotation z x x about the origin "
                                     "to every particle (a rigidly corotating pair; not an "
                                     "equilibrium)")


@initial_data_builder(Options=TOVPairOptions)
def build_tov_pair(options: TOVPairOptions, components: SceneComponents) -> InitialData:
    """Two identical OV stars, each the isolated star's lattice, centred at x = -+d/2.

    A superposition, not a binary equilibrium (the quasi-equilibrium data of paper Sec.
    III A are a separate builder): the run solves the initial metric of the pair, and the
    stars fall towards each other (or, with ``orbital_rotation``, move on a roughly
    circular path).  Star 1 (x < 0) has ids 0..n-1, star 2 n..2n-1."""
    from ..interfaces import ParticleState

    star, lat = _tov_on_lattice(options, components, "tov_pair")
    one = lat.state
    if options.separation <= 2.0 * star.radius:
        raise SceneError(f"[initial_data] tov_pair: separation = {options.separation!r} must "
                         f"exceed twice the stellar radius {2.0 * star.radius:.6g} (the "
                         f"lattices would overlap)")
    n = one.n
    half = np.array([0.5 * options.separation, 0.0, 0.0])
    x = np.concatenate([one.positions - half, one.positions + half])
    u = np.concatenate([one.u_tilde, one.u_tilde])
    if options.orbital_rotation:
        u = u + options.orbital_rotation * np.stack([-x[:, 1], x[:, 0], np.zeros(2 * n)], 1)
    state = ParticleState(np.concatenate([one.ids, one.ids + n]), x, u,
                          np.concatenate([one.masses, one.masses]),
                          np.concatenate([one.smoothing_length, one.smoothing_length]),
                          np.concatenate([one.entropy, one.entropy]))
    info = {**_star_info(star), "separation": options.separation,
            "orbital_rotation": options.orbital_rotation,
            "particles_per_star": n, **lat.info()}
    return InitialData(state=state, eos=star.eos, metric=None, info=info,
                       bodies=np.repeat([0, 1], n))


@dataclass(frozen=True)
class DustBallOptions:
    adm_mass: float = option(1.0, "ADM mass M of the cloud", min=0.0, min_inclusive=False)
    areal_radius: float = option(10.0, "initial areal (Schwarzschild) radius R0 of the surface "
                                 "(runs DC5, DC10, DC50: 5, 10, 50)", min=2.0,
                                 min_inclusive=False)
    particles: int = option(4000, "stored SPH particles (the z >= 0 half under symmetry)",
                            min=10)
    neighbours: float = option(50.0, "target neighbour number N_N (see docs/sph.md)",
                               min=8.0)
    tolerance: float = option(0.0025, "mass iteration: max |rho_SPH - rho_*| / rho_*c",
                              min=0.0, min_inclusive=False, max=0.5)
    mass_iteration: bool = option(False, "iterate the masses to the SPH density (as for the "
                                  "OV star); off: m_a = rho_*(x_a) / n_lattice, the paper's "
                                  "choice for the dust ball, which keeps the baryon mass of "
                                  "the sharp-edged ball (the iteration adds ~12% at its edge)")


@initial_data_builder(Options=DustBallOptions)
def build_dust_ball(options: DustBallOptions,
                    components: SceneComponents) -> InitialData:
    """A uniform dust ball at rest (paper Sec. IV B, Eqs. 82-89) on an HCP lattice."""
    from .dust import DustBall
    from .lattice import build_lattice

    if options.areal_radius <= 2 * options.adm_mass:
        raise SceneError(f"[initial_data] areal_radius = {options.areal_radius!r}: out of "
                         f"range, must exceed 2 adm_mass = {2 * options.adm_mass!r}")
    ball = DustBall(adm_mass=options.adm_mass, areal_radius=options.areal_radius)
    lat = build_lattice(ball.target_density, radius=ball.radius,
                        n_particles=options.particles, hydro=components.hydro,
                        symmetry=components.symmetry, n_neighbours=options.neighbours,
                        entropy=components.eos.reference_entropy,
                        tolerance=options.tolerance,
                        max_iterations=500 if options.mass_iteration else 0,
                        raise_on_failure=options.mass_iteration)
    info = {"adm_mass": ball.adm_mass, "areal_radius": ball.areal_radius,
            "radius": ball.radius, "baryon_mass": ball.baryon_mass,
            "density": ball.density, **lat.info()}

    def metric(points):
        # the exact t = 0 slice (maximal slicing: the lapse has no closed form)
        return ball.exact.metric_at_points(0.0, points)

    return InitialData(state=lat.state, metric=metric, info=info)
