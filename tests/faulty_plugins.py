"""Faulty stand-in plugins for the failure-mode tests (issue 20): each returns a NaN or an
infinity at one seam from a given point on, or is broken in a way a third-party
distribution can be broken (abstract methods left out, not a component, a hook module
with a misspelled hook).  Registered through temporary entry points by the ``faulty``
fixture of ``tests/test_cli_habits.py``, beside the stand-in hydro of
``standin_plugins``."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
from cfframe_backreaction.none import NoBackReaction
from cfframe_eos.polytrope import Polytrope, PolytropeOptions
from cfframe_flat.solver import FlatMetric, FlatOptions, FlatSolver
from standin_plugins import StandInHydro, StandInOptions

from cfframe.hookspecs import hookimpl
from cfframe.interfaces import (
    BackReactionResult,
    EquationOfState,
    MatterSample,
    MetricAtPoints,
    SolveRecord,
)
from cfframe.options import option

QUANTITIES = ("pressure", "eps", "enthalpy", "cs2")


# ---------------------------------------------------------------- an EOS
@dataclass(frozen=True)
class NaNEOSOptions(PolytropeOptions):
    nan_quantity: str = option("cs2", "which EOS output turns NaN", choices=QUANTITIES)
    nan_after_calls: int = option(0, "evaluate() calls that are still finite", min=0)


class NaNEOS(Polytrope):
    """A polytrope whose ``nan_quantity`` is NaN from the ``nan_after_calls``-th call of
    ``evaluate`` on (at every point with rho > 0)."""

    Options = NaNEOSOptions

    def __init__(self, options=None):
        super().__init__(options)
        self.calls = 0

    def evaluate(self, rho, s):
        st = super().evaluate(rho, s)
        self.calls += 1
        if self.calls > self.options.nan_after_calls:
            v = np.array(getattr(st, self.options.nan_quantity), dtype=float, copy=True)
            v[np.broadcast_to(np.asarray(rho) > 0, v.shape)] = np.nan
            st = dataclasses.replace(st, **{self.options.nan_quantity: v})
        return st

    def scaled(self, length_factor):
        base = super().scaled(length_factor)
        return NaNEOS(dataclasses.replace(self.options, k=base.options.k))


# ---------------------------------------------------------------- a field solver
@dataclass(frozen=True)
class NaNSolverOptions(FlatOptions):
    nan_after_solves: int = option(-1, "solves that are still finite (-1: always finite)")
    nan_field: str = option("lapse", "the metric field that turns NaN",
                            choices=("lapse", "conformal_factor", "shift", "d_lapse"))
    sample: bool = option(False, "sample the matter at 8 points each solve (checks the "
                                 "hydro's sample seam)")


class _NaNMetric(FlatMetric):
    def __init__(self, field, record=None):
        super().__init__(record)
        self.field = field

    def at(self, points):
        m = super().at(points)
        v = np.array(getattr(m, self.field), copy=True)
        v.reshape(len(v), -1)[len(v) // 2] = np.inf if self.field == "shift" else np.nan
        setattr(m, self.field, v)
        return m


class NaNSolver(FlatSolver):
    """The flat metric, whose ``nan_field`` is NaN (inf for the shift) at one particle
    after ``nan_after_solves`` solves."""

    Options = NaNSolverOptions

    def __init__(self, options=None):
        super().__init__(options)
        self.solves = 0

    def solve(self, sampler, eos, layout, previous=None):
        self.solves += 1
        if self.options.sample:
            sampler(np.linspace(-0.5, 0.5, 24).reshape(8, 3))
        record = SolveRecord(iterations=1, residual_history=[0.0], converged=True,
                             wall_time=0.0, formulation="flat")
        if 0 <= self.options.nan_after_solves < self.solves:
            return _NaNMetric(self.options.nan_field, record)
        return FlatMetric(record)


# ---------------------------------------------------------------- a hydro scheme
@dataclass(frozen=True)
class FaultyHydroOptions(StandInOptions):
    fault: str = option("none", "what goes wrong", choices=(
        "none", "sample", "timestep_nan", "timestep_zero", "velocity", "rho_star", "crash",
        "value_error", "memory"))
    fault_at_step: int = option(3, "the step it goes wrong at", min=0)


class FaultyHydro(StandInHydro):
    """The stand-in hydro with one fault from ``fault_at_step`` on: a NaN matter sample,
    a NaN or zero time step, an infinite velocity, a NaN rho_*, a plain bug (an exception
    of its own: ``crash``), a ValueError, or running out of memory."""

    Options = FaultyHydroOptions

    def _faulty(self, what):
        return self.options.fault == what and self._steps >= self.options.fault_at_step

    def sample(self, points, weights=None):
        smp = super().sample(points, weights)
        if self._faulty("sample"):
            rho = np.full(len(points), 1e-3)
            rho[1] = np.nan
            return MatterSample(rho, np.ones(len(points)), np.zeros((len(points), 3)))
        return smp

    def timestep(self, metric):
        if self._faulty("timestep_nan"):
            return float("nan")
        if self._faulty("timestep_zero"):
            return 0.0
        return super().timestep(metric)

    def velocity(self, metric):
        v = super().velocity(metric)
        if self._faulty("velocity"):
            v[5, 0] = np.inf
        return v

    def particle_quantities(self):
        q = super().particle_quantities()
        if self._faulty("rho_star"):
            q = dict(q)
            q["rho_star"] = q["rho_star"].copy()
            q["rho_star"][7] = np.nan
        return q

    def acceleration(self, metric):
        if self._faulty("crash"):
            raise RuntimeError("faulty hydro: an internal bug (stand-in)")
        if self._faulty("value_error"):
            raise ValueError("faulty hydro: cannot take these values (stand-in)")
        if self._faulty("memory"):
            raise MemoryError("Unable to allocate 7.29 TiB (stand-in)")
        return super().acceleration(metric)


# ---------------------------------------------------------------- a back-reaction
@dataclass(frozen=True)
class NaNBackReactionOptions:
    nan_after_time: float = option(0.3, "from this time on the force is NaN", min=0.0)


class NaNBackReaction(NoBackReaction):
    Options = NaNBackReactionOptions

    def acceleration(self, t, hydro, metric, metric_at):
        a = np.zeros((len(hydro.positions), 3))
        if t >= self.options.nan_after_time:
            a[2, 2] = np.nan
        return BackReactionResult(a, {})


# ---------------------------------------------------------------- broken distributions
class AbstractEOS(EquationOfState):
    """An EOS that forgot ``evaluate`` and ``reference_entropy``."""


class NotAComponent:
    """A class that is not a cfframe component at all."""


class MisspelledHooks:
    """A hook plugin whose hook name is misspelled (no spec knows it)."""

    @hookimpl
    def cfframe_step_ends(self, run, step):  # sic
        pass


misspelled_hooks = MisspelledHooks()


class SlowHook:
    """A hook plugin that makes each step take a while (for the signal tests)."""

    @hookimpl
    def cfframe_step_end(self, run, step):
        time.sleep(0.002)


slow_hook = SlowHook()

# so that the module itself does not look like a hook plugin to a careless loader
__all__ = ["NaNEOS", "NaNSolver", "FaultyHydro", "NaNBackReaction", "AbstractEOS",
           "NotAComponent", "misspelled_hooks", "slow_hook", "MetricAtPoints"]


# ---------------------------------------------------------------- registration
FAULTY_EPS = {
    "cfframe.eos": {"nan_polytrope": "faulty_plugins:NaNEOS"},
    "cfframe.field_solvers": {"nan_flat": "faulty_plugins:NaNSolver"},
    "cfframe.hydro": {"faulty": "faulty_plugins:FaultyHydro"},
    "cfframe.backreaction": {"nan_force": "faulty_plugins:NaNBackReaction"},
}
#: three broken third-party distributions: one whose module does not exist, one whose
#: classes are not usable components, one with a misspelled hook and a missing hook module
BROKEN_DISTS = {
    "cfframe-broken-import": {"cfframe.eos": {"missing": "no_such_module_cfframe:EOS"}},
    "cfframe-broken-classes": {"cfframe.eos": {"abstract": "faulty_plugins:AbstractEOS"},
                               "cfframe.hydro": {"notacomponent":
                                                 "faulty_plugins:NotAComponent"}},
    "cfframe-broken-hooks": {"cfframe": {"misspelled": "faulty_plugins:misspelled_hooks",
                                         "gone": "no_such_hook_module_cfframe"}},
}


def install(site, monkeypatch, env, dists):
    """Write ``dists`` ({name: entry points}) as distributions into ``site`` (prepended to
    sys.path and to ``env["PYTHONPATH"]``); the registry's caches are reset."""
    import os

    from conftest import make_distribution

    from cfframe import registry

    for name, eps in dists.items():
        make_distribution(site, name, eps)
    monkeypatch.syspath_prepend(str(site))
    registry.reset_caches()
    env = dict(env)
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")])
    return env
