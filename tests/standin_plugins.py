"""Stand-in components for the framework tests, registered through temporary entry points.

``StandInHydro`` is a minimal hydro scheme: particles in a harmonic potential
(a = -omega^2 x, flat space, h = 1, so u~ = v) with a crude density estimate.  It drives
the whole loop (discovery, validation, steps, hooks, snapshots, time series, checkpoint,
resume) without the SPH plugin.  ``FailingSolver`` is the flat metric until a given time,
then raises FieldSolveError; ``NaNHydro`` produces a non-finite acceleration at a given step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from cfframe_flat.solver import FlatMetric, FlatOptions, FlatSolver

from cfframe.errors import FieldSolveError
from cfframe.interfaces import HydroScheme, MatterSample, ParticleState
from cfframe.options import option


@dataclass(frozen=True)
class StandInOptions:
    omega: float = option(1.0, "angular frequency of the harmonic force", min=0.0)
    courant: float = option(0.05, "dt = courant / omega", min=0.0, min_inclusive=False)
    nan_at_step: int = option(-1, "make the acceleration NaN at this step (-1: never)")


class StandInHydro(HydroScheme):
    Options = StandInOptions

    def initialize(self, state, eos, symmetry="none"):
        self.eos = eos
        self._s = state.copy()
        self._steps = 0
        self._rho = np.zeros(state.n)

    def restore(self, state, extra, eos, symmetry="none"):
        self.initialize(state, eos, symmetry)
        self._steps = int(extra["steps"])

    def extra_state(self):
        return {"steps": np.array(self._steps)}

    def state(self):
        return self._s.copy()

    @property
    def positions(self):
        return self._s.positions

    def prepare(self, metric):
        # reorder by x (exercises the storage-order contract), then a crude density
        order = np.argsort(self._s.positions[:, 0], kind="stable")
        self._s = ParticleState(*(getattr(self._s, f)[order] for f in
                                  ("ids", "positions", "u_tilde", "masses",
                                   "smoothing_length", "entropy")))
        h = self._s.smoothing_length
        self._rho = self._s.masses / (4.0 / 3.0 * np.pi * (2 * h) ** 3)
        for name in ("_x0", "_u0"):
            if getattr(self, name, None) is not None:
                setattr(self, name, getattr(self, name)[order])
        return order

    def sample(self, points, weights=None):
        m = len(points)
        return MatterSample(np.zeros(m), np.zeros(m), np.zeros((m, 3)))

    def acceleration(self, metric):
        a = -self.options.omega ** 2 * self._s.positions
        if self._steps == self.options.nan_at_step:
            a = a.copy()
            a[3, 1] = np.nan
        return a

    def velocity(self, metric):
        return self._s.u_tilde.copy()

    def predict_momenta(self, dt, acceleration):
        if getattr(self, "_u0", None) is None:
            self._u0 = self._s.u_tilde
        self._s.u_tilde = self._u0 + dt * acceleration

    def predict_positions(self, dt, velocity):
        if getattr(self, "_x0", None) is None:
            self._x0 = self._s.positions
        self._s.positions = self._x0 + dt * velocity

    def kick(self, dt, acceleration):
        base = self._s.u_tilde if getattr(self, "_u0", None) is None else self._u0
        self._u0 = None
        self._s.u_tilde = base + dt * acceleration

    def drift(self, dt, velocity):
        base = self._s.positions if getattr(self, "_x0", None) is None else self._x0
        self._x0 = None
        self._s.positions = base + dt * velocity
        self._steps += 1

    def timestep(self, metric):
        return self.options.courant / max(self.options.omega, 1e-30)

    def particle_quantities(self):
        n = self._s.n
        return {"rho_star": self._rho, "rho": self._rho, "lorentz_factor": np.ones(n),
                "pressure": np.zeros(n), "enthalpy": np.ones(n)}


@dataclass(frozen=True)
class FailingOptions(FlatOptions):
    fail_after: float = option(1.0, "raise FieldSolveError from this time on")


class FailingSolver(FlatSolver):
    Options = FailingOptions

    def __init__(self, options=None):
        super().__init__(options)
        self._t = 0.0
        self.calls = 0

    def solve(self, sampler, eos, layout, previous=None):
        self.calls += 1
        # the stand-in knows time only through the number of solves (2 per step)
        if self.calls > 2 * self.options.fail_after:
            raise FieldSolveError("residual stalled (stand-in)", residual_history=[1e-2, 5e-3,
                                                                                   5e-3],
                                  iterations=3)
        return FlatMetric()


@dataclass(frozen=True)
class CloudOptions:
    particles: int = option(40, "number of particles", min=1)
    radius: float = option(1.0, "radius of the cloud", min=0.0, min_inclusive=False)
    seed: int = option(7, "random seed")


def build_cloud(options, components):
    """A random cloud of particles at rest (stand-in initial data)."""
    from cfframe.initial_data.registry import InitialData

    eos, symmetry = components.eos, components.symmetry
    rng = np.random.default_rng(options.seed)  # fixed seed: reproducible test data
    n = options.particles
    x = rng.uniform(-options.radius, options.radius, (n, 3))
    if symmetry in ("equatorial", "spherical"):
        x[:, 2] = np.abs(x[:, 2])
    u = rng.normal(0, 0.1, (n, 3))
    state = ParticleState(np.arange(n) + 1000, x, u, np.full(n, 1.0 / n), np.full(n, 0.3),
                          np.full(n, eos.reference_entropy))
    return InitialData(state=state, info={"particles": n})


def register_cloud():
    from cfframe.initial_data.registry import register

    try:
        register("cloud", Options=CloudOptions)(build_cloud)
    except ValueError:
        pass
