"""cfframe.testing's conformance checks: every installed plugin of every seam passes them,
and deliberately broken stand-ins (subclasses of the built-ins with one thing wrong) fail
them with a message naming the plugin and the violated property.

Parametrised over ``registry.available(kind)``, so a newly installed plugin is checked
the day it is installed.  Field solvers run at the smallest rung of their resolution
ladder (a few seconds each).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from cfframe import registry
from cfframe.interfaces import BackReaction, BackReactionResult, Discretization, FieldSolver
from cfframe.records import DomainSet
from cfframe.testing import (
    check_backreaction,
    check_field_solver,
    check_hydro_scheme,
    check_options,
    check_plugin,
)

#: what a full solve of each built-in must give (others: the check's default)
SOLVER_EXPECT = {"flat": "flat"}
#: whether each built-in back-reaction radiates (others: generic checks only)
RADIATES = {"none": False, "slow_motion": True}


def _need(kind, name):
    if name not in registry.available(kind):
        pytest.skip(f"{kind} {name!r} is not installed")
    return registry.load(kind, name)


# ----------------------------------------------------------------------------------------
# every installed plugin passes
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", registry.available("eos"))
def test_installed_eos_pass(name):
    check_plugin("eos", name)


@pytest.mark.parametrize("name", registry.available("field_solver"))
def test_installed_field_solvers_pass(name):
    measured = check_plugin("field_solver", name, expect=SOLVER_EXPECT.get(name))
    print(name, measured)


@pytest.mark.parametrize("name", registry.available("hydro"))
def test_installed_hydro_schemes_pass(name):
    print(name, check_plugin("hydro", name))


@pytest.mark.parametrize("name", registry.available("backreaction"))
def test_installed_backreactions_pass(name):
    print(name, check_plugin("backreaction", name, radiates=RADIATES.get(name)))


def test_check_plugin_refuses_an_unknown_kind():
    with pytest.raises(ValueError, match="unknown component kind"):
        check_plugin("initial_data", "tov")


# ----------------------------------------------------------------------------------------
# options
# ----------------------------------------------------------------------------------------
@dataclass
class _MutableOptions:
    n: int = 3


class _MutableSolver(FieldSolver):
    Options = _MutableOptions

    def solve(self, sampler, eos, layout, previous=None):
        raise NotImplementedError


def test_mutable_options_are_rejected():
    with pytest.raises(AssertionError, match=r"_MutableSolver.*not a frozen dataclass"):
        check_options(_MutableSolver, "field_solver")
    with pytest.raises(AssertionError, match="not a frozen dataclass"):
        check_field_solver(_MutableSolver)


# ----------------------------------------------------------------------------------------
# field solvers that are wrong in one respect
# ----------------------------------------------------------------------------------------
class _Tampered(Discretization):
    """A discretization that forwards everything to ``inner`` except what it breaks."""

    def __init__(self, inner, sign=1.0, weight=1.0):
        self.inner, self.sign, self.weight = inner, sign, weight
        self.center, self.symmetry = inner.center, inner.symmetry
        self.far_radius = inner.far_radius

    @property
    def nodes(self):
        return self.inner.nodes

    @property
    def volume_weights(self):
        return self.weight * np.asarray(self.inner.volume_weights)

    def solve_poisson(self, source, guess=None):
        return self.sign * self.inner.solve_poisson(source, guess)

    def gradient(self, values):
        return self.inner.gradient(values)

    def evaluator(self, values):
        return self.inner.evaluator(values)

    def far_field(self, values):
        return self.inner.far_field(values)


def _tampered_solver(name, **how):
    base = _need("field_solver", name)

    class Tampered(base):
        def domain_sets(self, layout, previous=None):
            return [DomainSet(_Tampered(d.discretization, **how), d.body)
                    for d in super().domain_sets(layout, previous)]

    Tampered.__name__ = Tampered.__qualname__ = f"Tampered{base.__name__}"
    return Tampered


def test_wrong_sign_poisson_solver_is_rejected():
    cls = _tampered_solver("spectral", sign=-1.0)
    with pytest.raises(AssertionError, match=r"TamperedSpectralSolver.*solve_poisson of a "
                                             r"positive source is not negative"):
        check_field_solver(cls)


def test_wrong_volume_weights_are_rejected():
    # weights of half of space (a symmetry forgotten) integrate to half the Gaussian
    cls = _tampered_solver("multigrid", weight=0.5)
    with pytest.raises(AssertionError, match="volume_weights do not integrate a Gaussian"):
        check_field_solver(cls)


def test_solver_not_refusing_too_many_bodies_is_rejected():
    base = _need("field_solver", "spectral")

    class OneBodySpectral(base):
        max_bodies = 1  # declares one body, but its domain_sets happily take two

        def solve(self, sampler, eos, layout, previous=None):
            from cfframe.fields import solve_cf

            return solve_cf(self.domain_sets(layout), sampler, eos, layout=layout,
                            options=self.cf_options())

    with pytest.raises(AssertionError, match="a layout of 2 bodies is not refused"):
        check_field_solver(OneBodySpectral)


def test_lossy_checkpoint_is_rejected():
    base = _need("field_solver", "multigrid")

    class Lossy(base):
        def metric_from_state(self, state):
            state = dict(state)
            state["values"] = np.asarray(state["values"]) * (1 + 1e-12)
            return super().metric_from_state(state)

    with pytest.raises(AssertionError, match="metric_from_state.*not bit-identical"):
        check_field_solver(Lossy)


# ----------------------------------------------------------------------------------------
# hydro schemes that are wrong in one respect
# ----------------------------------------------------------------------------------------
def test_wrong_sign_pressure_force_is_rejected():
    base = _need("hydro", "sph")

    class PullingSPH(base):
        def acceleration(self, metric):
            return -super().acceleration(metric)

    with pytest.raises(AssertionError, match=r"PullingSPH.*3 P V"):
        check_hydro_scheme(PullingSPH)


def test_wrong_density_is_rejected():
    base = _need("hydro", "sph")

    class HeavySPH(base):
        def sample(self, points, weights=None):
            s = super().sample(points, weights)
            return type(s)(1.1 * s.rho_star, s.entropy, s.u_tilde)

    with pytest.raises(AssertionError, match="rho_\\* inside a uniform lattice"):
        check_hydro_scheme(HeavySPH)


def test_half_kick_is_rejected():
    base = _need("hydro", "sph")

    class HalfKickSPH(base):
        def kick(self, dt, acceleration):
            super().kick(0.5 * dt, acceleration)

    with pytest.raises(AssertionError, match=r"kick\(dt, a\) does not add dt a"):
        check_hydro_scheme(HalfKickSPH)


# ----------------------------------------------------------------------------------------
# back-reactions that are wrong in one respect
# ----------------------------------------------------------------------------------------
def test_energy_gaining_backreaction_is_rejected():
    base = _need("backreaction", "slow_motion")

    class Pumping(base):
        def acceleration(self, t, hydro, metric, metric_at):
            r = super().acceleration(t, hydro, metric, metric_at)
            return BackReactionResult(-r.acceleration, r.record)

    with pytest.raises(AssertionError, match=r"Pumping.*adds energy"):
        check_backreaction(Pumping, radiates=True)


def test_wrong_shape_backreaction_is_rejected():
    class Flat2D(BackReaction):
        def acceleration(self, t, hydro, metric, metric_at):
            return BackReactionResult(np.zeros((len(hydro.positions), 2)))

    with pytest.raises(AssertionError, match=r"Flat2D.*acceleration has the wrong shape"):
        check_backreaction(Flat2D)


def test_forgetful_restore_is_rejected():
    class Counting(BackReaction):
        """Has history (a call counter) but does not restore it."""

        def __init__(self, options=None):
            super().__init__(options)
            self.calls = 0

        def acceleration(self, t, hydro, metric, metric_at):
            self.calls += 1
            return BackReactionResult(np.full((len(hydro.positions), 3), 1e-9 * self.calls))

        def extra_state(self):
            return {"calls": np.array(self.calls)}

    with pytest.raises(AssertionError, match="does not continue bit-identically"):
        check_backreaction(Counting)
