"""The ``flat`` field solver: the Minkowski metric, whatever the matter.

N = A = 1 and N^i = 0 everywhere, with zero derivatives.  It needs no discretization and
no iteration; it is the metric of the flat-space hydro tests (sound waves, shock tubes)
and of framework tests.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from cfframe.fields.options import CFIterationOptions
from cfframe.interfaces import FieldSolver, Metric, MetricAtPoints, SolveRecord

__all__ = ["FlatSolver", "FlatMetric"]


class FlatMetric(Metric):
    """Minkowski space."""

    def __init__(self, record: SolveRecord | None = None):
        self.record = record or SolveRecord(iterations=0, converged=True, formulation="flat")
        self.globals = {"adm_mass_surface": 0.0, "adm_mass_rho2": 0.0,
                        "angular_momentum_surface": np.zeros(3), "rho2_moment": np.zeros((3, 3))}

    def at(self, points) -> MetricAtPoints:
        return MetricAtPoints.flat(len(np.asarray(points).reshape(-1, 3)))

    def to_state(self):
        return {"flat": 1}


@dataclass(frozen=True)
class FlatOptions(CFIterationOptions):
    """The CF-iteration keys are accepted (so any scene can swap to ``flat``) and unused."""


class FlatSolver(FieldSolver):
    """Returns the flat metric; never fails."""

    Options = FlatOptions
    max_bodies = 2  # N = A = 1 whatever the matter

    def metric_from_state(self, state):
        return FlatMetric()

    def solve(self, sampler, eos, layout, previous=None) -> Metric:
        t0 = time.perf_counter()
        return FlatMetric(SolveRecord(iterations=0, residual_history=[0.0], converged=True,
                                      wall_time=time.perf_counter() - t0, formulation="flat"))
