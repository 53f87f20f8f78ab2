"""Field solver ``fem``: finite elements with scikit-fem (cross-check of ``spectral``).

Entry points: ``fem = cfframe_fem.solver:FEMSolver`` (group ``cfframe.field_solvers``);
``fem_bench = cfframe_fem.bench`` (group ``cfframe``, ``cfframe bench fem``).

Modules: :mod:`.mesh` (graded tetrahedral ball, half-ball, octant), :mod:`.spaces` (P1/P2
matrices, AMG-CG solves, nodal gradients), :mod:`.boundary` (Robin and multipole DtN
conditions), :mod:`.locate` (point location, shape functions), :mod:`.evaluator` (fields
at points, exterior continuation), :mod:`.discretization` (the ``Discretization`` the
core iterates on), :mod:`.solver` (the ``FieldSolver``), :mod:`.bench`
(``cfframe bench fem``).  Method and equations: ``README.md`` here and ``docs/fem.md``.
"""

from cfframe.registry import lazy_exports

__all__ = ["FEMSolver", "FEMOptions"]
__getattr__ = lazy_exports(__name__, {"FEMSolver": ".solver", "FEMOptions": ".solver"})
