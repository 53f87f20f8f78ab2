"""The hydro scheme ``sph``: CF smoothed particle hydrodynamics (paper Sec. II A, III A).

Particles carry fixed rest masses m_a, positions x_a, specific momenta u~_a (Eq. 10),
smoothing lengths h_a and an entropy label s_a (k of a polytrope).  The core's time step
(:mod:`cfframe.evolve`) drives :class:`SPH` as::

    prepare(metric_guess)  cell sort (returns the permutation); rho_* by summation (Eq. 8);
                           gamma_n, rho, P, h, c_s from Eq. (12) with the guess's A
    predict_momenta(dt, a) provisional u~ = u~_committed + dt a (the force time's u~)
    sample(points, f)      rho_*, s, u~ at the field solver's nodes (sums.sample_sum)
    acceleration(metric)   gamma_n, rho, P, h, c_s re-solved with this metric's A and the
                           current u~, then Eq. (39): [-N A^3]_sb [grad P / rho_*]_SPH
                           + gravity_sb - [d_i N^j]_sb u~_j (cf.momentum_factors /
                           momentum_rhs) - u~ / t_relax (optional drag, run OV3)
    kick(dt, a)            u~_committed += dt a (and s += dt ds/dt with viscosity)
    predict_positions(dt, v) provisional x = x_committed + dt v (mirror-reflected)
    velocity(metric)       Eq. (40): v^i = N^i + u~_i / (A^2 h u^0) with gamma_n re-solved
                           for the current u~ (cf.coordinate_velocity)
    drift(dt, v)           x_committed += dt v; h relaxed toward N_N neighbours

so committed positions live at whole steps and u~ at half steps; the provisional states
put the force at (x^n, u~^n) and the drift velocity at (x^{n+1/2}, u~^{n+1/2}), which makes
the step second order (:mod:`cfframe.stepping`).  With equatorial or spherical symmetry
only z >= 0 is stored and every particle stands for two images of half its mass (paper
Sec. III A).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from cfframe.errors import ParticleError
from cfframe.interfaces import (
    EquationOfState,
    HydroScheme,
    MatterSample,
    MetricAtPoints,
    ParticleQuantities,
    ParticleState,
)
from cfframe.options import option
from cfframe.physics import cf

from .checks import check_finite, check_particles, check_smoothing_bounds
from .density import SortedParticles, density
from .forces import pressure_force
from .kernel import smoothing_length_for_neighbours as _h_for_neighbours
from .neighbours import CellGrid, build_grid
from .smoothing import relax_smoothing_length
from .sums import density_sum, sample_sum

__all__ = ["SPH", "SPHOptions"]

log = logging.getLogger("cfframe.sph")

_SYMMETRIES = ("none", "equatorial", "spherical")


@dataclass(frozen=True)
class SPHOptions:
    n_neighbours: float = option(50.0, "target neighbour number N_N of the h relaxation "
                                 "(particle images inside 2h, self included)", min=1.0)
    neighbour_count: str = option("smoothed", "what N_a the relaxation compares with N_N: "
                                  "the smoothed number (32 pi/3) h^3 sum W, or the integer "
                                  "count", choices=("smoothed", "integer"))
    adapt_smoothing: bool = option(True, "relax h toward N_N after every step")
    courant: float = option(0.3, "CFL factor: dt <= courant h / v_signal", min=0.0,
                            min_inclusive=False, max=1.0)
    acceleration_courant: float = option(0.3, "dt <= acceleration_courant sqrt(h / |dv/dt|)",
                                         min=0.0, min_inclusive=False, max=1.0)
    t_relax: float = option(0.0, "relaxation drag -u~/t_relax added to Eq. (39) "
                            "(run OV3); 0 = off", min=0.0)
    viscosity: bool = option(False, "artificial viscosity (the paper is adiabatic: off)")
    viscosity_alpha: float = option(1.0, "viscosity coefficient alpha", min=0.0)
    viscosity_beta: float = option(3.0, "signal-velocity coefficient beta of the viscosity",
                                   min=0.0)
    periodic_box: tuple[float, ...] = option((), "periodic box for flat-space tests: "
                                             "(Lx, Ly, Lz) from the origin, or (x0, y0, z0, "
                                             "x1, y1, z1); empty = no box")
    h_min_factor: float = option(1e-3, "error if h falls below this times the initial "
                                 "median h", min=0.0, min_inclusive=False, max=1.0)
    h_max_factor: float = option(1e3, "error if h grows above this times the initial "
                                 "median h", min=1.0)

    def validate(self):
        from cfframe.errors import OptionError

        if len(self.periodic_box) not in (0, 3, 6):
            raise OptionError(f"periodic_box = {self.periodic_box!r}: expected 0, 3 or 6 "
                              "numbers")
        lower, size = _box_of(self.periodic_box) if self.periodic_box else (None, None)
        if size is not None and np.any(size <= 0):
            raise OptionError(f"periodic_box = {self.periodic_box!r}: sizes must be positive")


def _box_of(spec):
    spec = np.asarray(spec, dtype=float)
    if len(spec) == 3:
        return np.zeros(3), spec
    return spec[:3], spec[3:] - spec[:3]


class SPH(HydroScheme):
    """CF smoothed particle hydrodynamics with a multi-level cell list (numba)."""

    Options = SPHOptions

    # ---------------------------------------------------------------- set-up
    def initialize(self, state: ParticleState, eos: EquationOfState, symmetry: str = "none"):
        """Take the particles (kept in the given order until the first :meth:`prepare`)."""
        self._setup(state, eos, symmetry)
        self.h_reference = float(np.median(self._h))

    def restore(self, state: ParticleState, extra: dict[str, np.ndarray], eos: EquationOfState,
                symmetry: str = "none"):
        """Resume: the particle data plus ``extra_state`` (bit-identical continuation)."""
        self._setup(state, eos, symmetry)
        self.h_reference = float(np.asarray(extra["h_reference"]))
        self.steps = int(np.asarray(extra.get("steps", 0)))

    def extra_state(self) -> dict[str, np.ndarray]:
        """The reference h of the collapse/explosion bounds and the step counter.

        Everything else that shapes the future (u~ at the half step, h, s) is in
        :meth:`state`; the neighbour data are recomputed by :meth:`prepare`.  Only between
        steps (no prediction open).
        """
        if self._u0 is not None or self._x0 is not None:
            raise RuntimeError("sph.extra_state() inside a step (a prediction is open)")
        return {"h_reference": np.array(self.h_reference), "steps": np.array(self.steps)}

    def _setup(self, state, eos, symmetry):
        if symmetry not in _SYMMETRIES:
            raise ParticleError(f"sph: unknown symmetry {symmetry!r}; expected one of "
                                f"{', '.join(_SYMMETRIES)}")
        self.eos = eos
        self.symmetry = symmetry
        self.mirror = symmetry in ("equatorial", "spherical")
        o = self.options
        self.periodic = bool(o.periodic_box)
        if self.periodic and self.mirror:
            raise ParticleError("sph: a periodic box and a mirror symmetry cannot be combined")
        self.box = _box_of(o.periodic_box) if self.periodic else None
        check_particles(state.ids, state.positions, state.u_tilde, state.masses,
                        state.smoothing_length, state.entropy, mirror=self.mirror)
        self._ids = state.ids.copy()
        self._x = state.positions.copy()
        self._u = state.u_tilde.copy()
        self._m = state.masses.copy()
        self._h = state.smoothing_length.copy()
        self._s = state.entropy.copy()
        if self.periodic:
            self._wrap()
        self.steps = 0
        self.grid: CellGrid | None = None
        self._prepared = False       # quantities of a prepare() exist
        self._step_open = False      # prepare() ran since the last drift (grid is current)
        self._forces_done = False
        n = len(self._ids)
        self._acc = np.zeros((n, 3))
        self._sdot = np.zeros(n)
        # provisional states (predict_momenta / predict_positions): the committed arrays
        # while a prediction is open, else None; _flip marks particles whose predicted
        # position was mirror-reflected (their provisional u~_z and v_z are the image's)
        self._u0: np.ndarray | None = None
        self._x0: np.ndarray | None = None
        self._flip: np.ndarray | None = None

    def _wrap(self):
        lower, size = self.box
        self._x = lower + np.mod(self._x - lower, size)

    # ---------------------------------------------------------------- data access
    def state(self) -> ParticleState:
        return ParticleState(self._ids.copy(), self._x.copy(), self._u.copy(), self._m.copy(),
                             self._h.copy(), self._s.copy())

    @property
    def positions(self) -> np.ndarray:
        v = self._x.view()
        v.flags.writeable = False
        return v

    @property
    def ids(self) -> np.ndarray:
        return self._ids

    def particle_quantities(self) -> ParticleQuantities:
        """rho_star, pressure, lorentz_factor, enthalpy, rho (+ neighbour numbers), storage order.

        These are the values of the last :meth:`prepare` (density at its positions,
        gamma_n and the thermodynamics with the metric it was given); empty before the
        first prepare.
        """
        if not self._prepared:
            return ParticleQuantities()
        return ParticleQuantities(
            rho_star=self._rho_star.copy(), pressure=self._pressure.copy(),
            lorentz_factor=self._gamma.copy(), enthalpy=self._enthalpy.copy(),
            rho=self._rho.copy(),
            extra={"n_neighbours": self._count.astype(float),
                   "n_neighbours_smoothed": self._smooth.copy()})

    # ---------------------------------------------------------------- initial-data services
    # (HydroScheme's optional methods for the HCP lattice; they need no particles)
    def smoothing_length_for_neighbours(self, number_density: float,
                                        n_neighbours: float) -> float:
        """h with ``n_neighbours`` particles of a uniform ``number_density`` inside 2 h."""
        return float(_h_for_neighbours(number_density, n_neighbours))

    def relaxed_smoothing_length(self, positions: np.ndarray, smoothing_length: np.ndarray,
                                 n_neighbours: float, symmetry: str = "none",
                                 iterations: int = 60, tol: float = 1e-10) -> np.ndarray:
        """h relaxed to N_N neighbours at fixed positions, by the rule :meth:`drift` uses
        (:func:`~cfframe_sph.smoothing.relax_smoothing_length` on the smoothed or integer
        neighbour number, per ``neighbour_count``), until max |dh/h| < ``tol``."""
        mirror = self._mirror_of(symmetry)
        col = 2 if self.options.neighbour_count == "smoothed" else 1
        h = smoothing_length
        for _ in range(iterations):
            n_s = density(positions, h, 1.0, mirror=mirror)[col]
            new = relax_smoothing_length(h, n_s, n_neighbours)
            done = np.max(np.abs(new / h - 1.0)) < tol
            h = new
            if done:
                break
        return h

    def density_estimator(self, positions: np.ndarray, smoothing_length: np.ndarray,
                          symmetry: str = "none"):
        """``masses -> rho_*`` (Eq. 8, the sum :meth:`prepare` does) at fixed particles:
        one cell sort here, one density sum per call.  Open space (``periodic_box`` is not
        applied)."""
        sp = SortedParticles(positions, smoothing_length, 0.0, mirror=self._mirror_of(symmetry))

        def estimate(masses: np.ndarray) -> np.ndarray:
            return sp.density(masses)[0]

        return estimate

    @staticmethod
    def _mirror_of(symmetry: str) -> bool:
        if symmetry not in _SYMMETRIES:
            raise ParticleError(f"sph: unknown symmetry {symmetry!r}; expected one of "
                                f"{', '.join(_SYMMETRIES)}")
        return symmetry in ("equatorial", "spherical")

    def diagnostics(self) -> dict[str, float]:
        """rho_* max and neighbour statistics of the last :meth:`prepare`."""
        if not self._prepared:
            return {}
        return {"rho_star_max": float(self._rho_star.max()),
                "h_min": float(self._h.min()), "h_max": float(self._h.max()),
                "n_neighbours_mean": float(self._count.mean()),
                "n_neighbours_min": float(self._count.min()),
                "n_neighbours_smoothed_mean": float(self._smooth.mean()),
                "isolated_particles": float(np.count_nonzero(self._isolated)),
                "cell_levels": float(self.grid.n_levels)}

    # ---------------------------------------------------------------- step part 1
    def _sort(self) -> np.ndarray:
        box = self.box if self.periodic else None
        try:
            self.grid = build_grid(self._x, self._h, self._ids, periodic_box=box)
        except ValueError as exc:  # box too small for 2h, or h spanning too many levels
            i = int(np.argmax(self._h))
            raise ParticleError(f"sph: {exc} (largest h: particle id {int(self._ids[i])})",
                                quantity="smoothing_length", index=int(self._ids[i])) from None
        order = self.grid.order
        for name in ("_ids", "_x", "_u", "_m", "_h", "_s", "_acc", "_sdot"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))
        for name in ("_u0", "_x0", "_flip"):
            if getattr(self, name) is not None:
                setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))
        return order

    def prepare(self, metric: MetricAtPoints) -> np.ndarray:
        """Cell sort, rho_* (Eq. 8), then gamma_n, rho, P, h, c_s with the given metric's A.

        ``metric`` is near the particles in the storage order before the call (a guess:
        :meth:`acceleration` re-solves the thermodynamics with its own metric); the
        particles are re-sorted by (cell level, cell, id) here, a total order, so the result
        does not depend on the order they were stored in.  Returns that permutation
        (new storage = old[order]).
        """
        check_finite("position", self._x, self._ids, "prepare")
        check_finite("u_tilde", self._u, self._ids, "prepare")
        order = self._sort()
        metric = metric.take(order)
        rho_star, count, smooth = density_sum(self._x, self._h, self._m, *self.grid.arrays(),
                                              self.mirror)
        self._rho_star, self._count, self._smooth = rho_star, count, smooth
        # a particle sees itself (and, near the plane, its own mirror image) only
        self_images = 1 + (self.mirror & (self._x[:, 2] < 2.0 * self._h)).astype(np.int64)
        self._isolated = count <= self_images
        if np.any(self._isolated):
            k = int(np.count_nonzero(self._isolated))
            first = int(self._ids[np.flatnonzero(self._isolated)[0]])
            log.warning("sph: %d isolated particle(s) (no neighbour inside 2h; first id %d): "
                        "rho_* from the self term, h grows by the relaxation", k, first)
        self._thermodynamics(metric)
        self._prepared = True
        self._step_open = True
        self._forces_done = False
        return order

    def _thermodynamics(self, metric: MetricAtPoints) -> None:
        """gamma_n (Eq. 12), rho, P, h, c_s, v and the sound speed with this metric's A."""
        sol = cf.lorentz_factor(self._rho_star, self._s, self._u, metric.conformal_factor,
                                self.eos)
        self._gamma = sol.gamma_n
        self._rho = sol.rho
        self._pressure = np.ascontiguousarray(sol.state.pressure)
        self._enthalpy = sol.state.enthalpy
        self._eps = sol.state.eps
        self._cs2 = sol.state.cs2
        self._velocity = np.ascontiguousarray(
            cf.coordinate_velocity(metric, self._u, self._gamma, self._enthalpy))
        self._sound = np.ascontiguousarray(
            metric.lapse / metric.conformal_factor * np.sqrt(np.clip(self._cs2, 0.0, 1.0)))

    def sample(self, points: np.ndarray, weights: np.ndarray | None = None) -> MatterSample:
        """rho_*, mass-weighted s and density-weighted u~ at ``points`` (field sources).

        ``weights`` (n,) in storage order scale each particle's contribution (a binary's
        star split, Eqs. 62-64).  Where no kernel reaches a point: rho_* = 0, s = the EOS'
        reference entropy, u~ = 0.
        """
        self._need_prepared("sample")
        pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
        check_finite("sample point", pts, np.arange(len(pts)), "sample")
        n = len(self._ids)
        if weights is None:
            w = np.ones(n)
        else:
            w = np.ascontiguousarray(weights, dtype=float).ravel()
            if len(w) != n:
                raise ValueError(f"sph.sample: weights has {len(w)} entries, expected {n}")
        rho, s, u = sample_sum(pts, self._x, self._h, self._m, self._s, self._u, w,
                               *self.grid.arrays(), self.mirror,
                               float(self.eos.reference_entropy))
        return MatterSample(rho_star=rho, entropy=s, u_tilde=u)

    # ---------------------------------------------------------------- forces
    def acceleration(self, metric: MetricAtPoints) -> np.ndarray:
        """d u~_i / dt of Eq. (39) at the particles (+ relaxation drag), storage order."""
        self._need_prepared("acceleration")
        self._thermodynamics(metric)
        o = self.options
        grad_p, heat, vsig = pressure_force(
            self._x, self._h, self._m, self._rho_star, self._pressure, self._velocity,
            self._u, self._sound, *self.grid.arrays(), self.mirror, o.viscosity,
            o.viscosity_alpha, o.viscosity_beta)
        factors = cf.momentum_factors(metric, self._gamma, self._enthalpy)
        acc = cf.momentum_rhs(factors, grad_p, self._u)
        if o.t_relax > 0:
            acc = acc - self._u / o.t_relax
        if o.viscosity:
            self._sdot = self._entropy_rate(heat, -factors.pressure_factor)
        self._acc = acc
        self._vsig = vsig
        self._forces_done = True
        check_finite("acceleration", acc, self._ids, "Eq. (39)")
        return acc.copy()

    def _entropy_rate(self, heating, metric_factor):
        """ds/dt from the viscous heating q (docs/sph.md): ds/dt = gamma N A^3 q / (d eps/d s)_rho.

        ``(d eps / d s)`` at fixed rho is a central difference of the EOS; where it
        vanishes (dust) no entropy can absorb the heat and ds/dt = 0 (logged).
        """
        s = self._s
        ds = 1e-6 * np.maximum(np.abs(s), 1e-12)
        e_hi = self.eos.evaluate(self._rho, s + ds).eps
        e_lo = self.eos.evaluate(self._rho, np.maximum(s - ds, 0.0)).eps
        de_ds = (e_hi - e_lo) / (s + ds - np.maximum(s - ds, 0.0))
        ok = de_ds > 0
        if not np.all(ok | (heating == 0)):
            log.warning("sph: viscous heating at %d particle(s) with d eps/ds = 0 is dropped",
                        int(np.count_nonzero(~ok & (heating != 0))))
        rate = np.zeros_like(s)
        rate[ok] = self._gamma[ok] * metric_factor[ok] * heating[ok] / de_ds[ok]
        return rate

    # ---------------------------------------------------------------- time integration
    def predict_momenta(self, dt: float, acceleration: np.ndarray) -> None:
        """Provisional u~ = u~_committed + dt a (replaces an earlier prediction)."""
        if self._x0 is not None:
            raise RuntimeError("sph.predict_momenta() while positions are predicted")
        a = np.asarray(acceleration, dtype=float).reshape(self._u.shape)
        check_finite("acceleration", a, self._ids, "predict_momenta")
        if self._u0 is None:
            self._u0 = self._u
        self._u = self._u0 + dt * a
        check_finite("u_tilde", self._u, self._ids, "predict_momenta")

    def predict_positions(self, dt: float, velocity: np.ndarray) -> None:
        """Provisional x = x_committed + dt v, mirror-reflected (the particle's image then
        stands in for it, with u~_z reversed); :meth:`drift` commits from x_committed."""
        if self._u0 is not None:
            raise RuntimeError("sph.predict_positions() while momenta are predicted "
                               "(kick first)")
        v = np.asarray(velocity, dtype=float).reshape(self._x.shape)
        check_finite("velocity", v, self._ids, "predict_positions")
        if self._x0 is None:
            self._x0 = self._x
        else:  # a new prediction from the committed state
            self._unflip()
        self._x = self._x0 + dt * v
        check_finite("position", self._x, self._ids, "predict_positions")
        if self.mirror:
            below = self._x[:, 2] < 0
            self._x[below, 2] = -self._x[below, 2]
            self._u = self._u.copy()
            self._u[below, 2] = -self._u[below, 2]
            self._flip = below
        if self.periodic:
            self._wrap()

    def _unflip(self):
        if self._flip is not None:
            self._u = self._u.copy()
            self._u[self._flip, 2] = -self._u[self._flip, 2]
            self._flip = None

    def kick(self, dt: float, acceleration: np.ndarray) -> None:
        """u~_committed += dt a (and the entropy label by its viscous rate, if viscosity is
        on); a predicted u~ is dropped."""
        if self._x0 is not None:
            raise RuntimeError("sph.kick() while positions are predicted (drift first)")
        a = np.asarray(acceleration, dtype=float).reshape(self._u.shape)
        check_finite("acceleration", a, self._ids, "kick")
        base = self._u if self._u0 is None else self._u0
        self._u0 = None
        self._u = base + dt * a
        if self.options.viscosity:
            self._s = self._s + dt * self._sdot
        check_finite("u_tilde", self._u, self._ids, "kick")

    def velocity(self, metric: MetricAtPoints) -> np.ndarray:
        """v^i of Eq. (40) with gamma_n and h re-solved (Eq. 12) for the current u~."""
        self._need_prepared("velocity")
        sol = cf.lorentz_factor(self._rho_star, self._s, self._u, metric.conformal_factor,
                                self.eos)
        v = cf.coordinate_velocity(metric, self._u, sol.gamma_n, sol.state.enthalpy)
        check_finite("velocity", v, self._ids, "Eq. (40)")
        return v

    def drift(self, dt: float, velocity: np.ndarray) -> np.ndarray | None:
        """x_committed += dt v, mirror/periodic wrap, then relax h toward N_N (from the last
        prepare).  After :meth:`predict_positions`, ``velocity`` is the one at the predicted
        state (image frame for reflected particles) and the drift starts from the committed
        positions.  Returns the mask of particles replaced by their mirror image (None
        without a mirror)."""
        if self._u0 is not None:
            raise RuntimeError("sph.drift() while momenta are predicted (kick first)")
        v = np.asarray(velocity, dtype=float).reshape(self._x.shape)
        check_finite("velocity", v, self._ids, "drift")
        base = self._x
        if self._x0 is not None:
            base = self._x0
            if self._flip is not None and np.any(self._flip):
                v = v.copy()
                v[self._flip, 2] = -v[self._flip, 2]
            self._unflip()
            self._x0 = None
        self._x = base + dt * v
        check_finite("position", self._x, self._ids, "drift")
        below = None
        if self.mirror:
            below = self._x[:, 2] < 0
            if np.any(below):
                # the particle and its image swap roles: reflect both z and u~_z
                self._x[below, 2] = -self._x[below, 2]
                self._u[below, 2] = -self._u[below, 2]
        if self.periodic:
            self._wrap()
        o = self.options
        if o.adapt_smoothing and self._step_open:
            n_a = self._smooth if o.neighbour_count == "smoothed" else self._count
            self._h = relax_smoothing_length(self._h, n_a, o.n_neighbours)
            check_smoothing_bounds(self._h, self._ids, o.h_min_factor * self.h_reference,
                                   o.h_max_factor * self.h_reference)
        self.steps += 1
        self._step_open = False
        return below

    def timestep(self, metric: MetricAtPoints) -> float:
        """CFL: min over particles of ``courant h / v_sig`` and ``acceleration_courant
        sqrt(h / |dv/dt|)``.

        v_sig is the largest pair signal velocity of the force pass
        (``c_a + c_b - 3 min(v_ab . e_ab, 0)``, c = N c_s / A the coordinate sound speed);
        before a force pass it is ``2 c_a + |v_a|``.  ``|dv/dt| = N |d u~/dt| / (A^2 h
        gamma_n)`` (Eq. 40 at fixed metric).  Returns ``inf`` when nothing limits the step.
        """
        self._need_prepared("timestep")
        o = self.options
        if self._forces_done:
            vsig = self._vsig
        else:
            vsig = 2.0 * self._sound + np.linalg.norm(self._velocity, axis=1)
        with np.errstate(divide="ignore"):
            dt_cfl = np.where(vsig > 0, o.courant * self._h / vsig, np.inf)
            a = np.linalg.norm(self._acc, axis=1) * metric.lapse / (
                metric.conformal_factor**2 * self._enthalpy * self._gamma)
            dt_acc = np.where(a > 0, o.acceleration_courant * np.sqrt(self._h / a), np.inf)
        return float(min(dt_cfl.min(), dt_acc.min()))

    def _need_prepared(self, what):
        if not self._step_open:
            raise RuntimeError(f"sph.{what}() needs prepare() first in this step")
