"""The base class of every field solver that discretizes the CF equations.

:class:`CFFieldSolver` is what ``spectral``, ``multigrid`` and ``fem`` share: the layout
check against :attr:`~cfframe.interfaces.FieldSolver.max_bodies`, the core CF iteration
(:func:`.iteration.solve_cf`) over the solver's domain sets, the options of that
iteration, and the rebuilding of a checkpointed metric from its node values.  A plugin
implements :meth:`CFFieldSolver.domain_sets` and :meth:`CFFieldSolver.discretization_from_state`;
it may refine the warm start (:meth:`~CFFieldSolver.warm_start_for`) and the finished
metric (:meth:`~CFFieldSolver.finish_solve`), and never rewrites the iteration::

    class MySolver(CFFieldSolver):
        Options = MyOptions            # inherits CFIterationOptions
        max_bodies = 2                 # it solves binaries

        def domain_sets(self, layout, previous=None):
            return [DomainSet(MyDiscretization(body.center, ...), i)
                    for i, body in enumerate(layout.bodies)]

        def discretization_from_state(self, description, state):
            return MyDiscretization(**description_to_arguments(description))
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from ..errors import SceneError
from ..interfaces import Discretization, FieldSolver, Metric
from ..records import DomainSet, Layout, SolveRecord
from .iteration import primitive_expansion, solve_cf, solve_threads
from .metric import CFMetric, CFWarmStartPart
from .options import iteration_options_of

__all__ = ["CFFieldSolver", "check_layout"]


def check_layout(solver: FieldSolver, layout: Layout) -> None:
    """Refuse a layout with more bodies than ``solver`` declares it solves (one line)."""
    n = len(layout.bodies)
    if n > solver.max_bodies:
        name = solver.entry_point_name or type(solver).__name__
        raise SceneError(f"field_solver.name = {name!r}: solves at most {solver.max_bodies} "
                         f"bod{'y' if solver.max_bodies == 1 else 'ies'}, the layout has {n} "
                         f"(separate bodies are never solved as one)")


class CFFieldSolver(FieldSolver):
    """A field solver running the core's CF iteration over its list of domain sets."""

    @abc.abstractmethod
    def domain_sets(self, layout: Layout, previous: Metric | None = None) -> list[DomainSet]:
        """The domain sets for this layout: one per body for a method that expands each
        star on its own domains, one covering every body for a grid or mesh.

        ``previous`` is the last metric of this solver (a method may keep its grid or
        mesh while it still fits)."""

    @abc.abstractmethod
    def discretization_from_state(self, description: dict[str, Any],
                                  state: dict[str, Any]) -> Discretization | None:
        """The discretization a checkpointed solve ran on, from its ``describe()`` output
        (``state`` is the whole saved state of the set); None if it cannot be rebuilt."""

    def discretize(self, layout: Layout) -> Discretization:
        """The discretization of a layout solved on one domain set (tests, benchmarks and
        comparisons that look at one set); a layout of several sets raises ValueError."""
        sets = self.domain_sets(layout)
        if len(sets) != 1:
            raise ValueError(f"discretize: this layout has {len(sets)} domain sets; use "
                             f"domain_sets")
        return sets[0].discretization

    def cf_options(self):
        """Options of the core CF iteration (tolerance, acceleration, formulation).

        A solver's ``Options`` inherits :class:`cfframe.fields.options.CFIterationOptions`;
        the fields found there are used, defaults otherwise.
        """
        return iteration_options_of(self.options)

    def warm_start_for(self, sets: list[DomainSet], previous: Metric | None):
        """What the iteration starts from (default: ``previous`` itself)."""
        return previous

    def finish_solve(self, metric: CFMetric, sets: list[DomainSet]) -> CFMetric:
        """The finished metric, with anything the method adds (default: unchanged)."""
        return metric

    def solve(self, sampler, eos, layout, previous=None) -> Metric:
        check_layout(self, layout)
        sets = self.domain_sets(layout, previous)
        start = self.warm_start_for(sets, previous)
        metric = solve_cf(sets, sampler, eos, layout=layout, previous=start,
                          options=self.cf_options())
        return self.finish_solve(metric, sets)

    # -- checkpoints ---------------------------------------------------------------------
    def _rebuild(self, part: dict[str, Any]):
        disc = self.discretization_from_state(part["discretization"], part)
        if disc is None:
            return None, None
        if not np.array_equal(np.asarray(disc.nodes), np.asarray(part["nodes"])):
            name = self.entry_point_name or type(self).__name__
            raise ValueError(f"{name} metric_from_state: the rebuilt nodes differ from the "
                             f"saved ones (state from another version?)")
        return disc, np.asarray(part["values"], dtype=float)

    def metric_from_state(self, state: dict[str, Any]) -> CFMetric | None:
        """Rebuild a :class:`CFMetric` saved with ``to_state``: the same nodes and node
        values give the same expansions, so a resumed run continues bit-identically
        (built under the solve's BLAS thread limit, as in the solve)."""
        with solve_threads(self.cf_options()):
            return self._metric_from_state(state)

    def _metric_from_state(self, state: dict[str, Any]) -> CFMetric | None:
        record = SolveRecord(**state["record"]) if "record" in state else SolveRecord()
        formulation = state["formulation"]
        if "sets" not in state:
            disc, x = self._rebuild(state)
            if disc is None:
                return None
            expansion = primitive_expansion(disc, x, bool(np.any(x[2:])))
            return CFMetric(expansion, formulation, record, state.get("globals", {}),
                            nodes=disc.nodes, node_values=x, state=dict(state))
        sets = [state["sets"][k] for k in sorted(state["sets"], key=int)]
        discs, xs = [], []
        for part in sets:
            disc, x = self._rebuild(part)
            if disc is None:
                return None
            discs.append(disc)
            xs.append(x)
        moving = any(bool(np.any(x[2:])) for x in xs)
        exps = [primitive_expansion(d, x, moving) for d, x in zip(discs, xs)]
        parts = tuple(CFWarmStartPart(np.asarray(d.nodes), x, e)
                      for d, x, e in zip(discs, xs, exps))
        return CFMetric(exps, formulation, record, state.get("globals", {}),
                        nodes=np.concatenate([np.asarray(d.nodes) for d in discs]),
                        node_values=np.concatenate(xs, axis=1), state=dict(state),
                        parts=parts)
