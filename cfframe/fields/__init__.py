"""The core's nonlinear CF iteration, written once for every field solver.

Entry point :func:`solve_cf` (:mod:`.iteration`), over a list of domain sets; the result
is a :class:`CFMetric` (:mod:`.metric`).  Solvers subclass :class:`CFFieldSolver`
(:mod:`.solver`).  The vector Poisson decomposition of the shift equation is
:func:`solve_vector_poisson` (:mod:`.vector_poisson`); surface integrals at infinity are
in :mod:`.surface`; the vacuum partition of a binary's sources in :mod:`.partition`.
Options: :class:`CFIterationOptions` (:mod:`.options`).
"""

from .iteration import CFProblem, solve_cf, volume_moment
from .metric import (
    CFMetric,
    CFWarmStart,
    CFWarmStartPart,
    metric_from_primitives,
    primitives_from_metric,
)
from .options import CFIterationOptions, iteration_options_of
from .partition import vacuum_partition
from .solver import CFFieldSolver, check_layout
from .vector_poisson import apply_vector_operator, solve_vector_poisson

__all__ = ["solve_cf", "CFMetric", "CFWarmStart", "CFWarmStartPart", "CFProblem",
           "CFFieldSolver", "check_layout", "CFIterationOptions", "iteration_options_of",
           "solve_vector_poisson", "apply_vector_operator", "metric_from_primitives",
           "primitives_from_metric", "volume_moment", "vacuum_partition"]
