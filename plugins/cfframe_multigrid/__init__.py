"""Field solver ``multigrid``: Cartesian grids solved with pyamg (cross-check of ``spectral``).

Entry points: ``multigrid = cfframe_multigrid.solver:MultigridSolver`` (group
``cfframe.field_solvers``); ``multigrid_bench = cfframe_multigrid.bench`` (group
``cfframe``, ``cfframe bench multigrid``).

Modules: :mod:`.grid` (the vertex-centred cube), :mod:`.operators` (7- and 19-point
Laplacians, gradients), :mod:`.multipole` (solid harmonics, multipole boundary values),
:mod:`.amg` (cached pyamg hierarchies and solves), :mod:`.evaluator` (tricubic
interpolation at points), :mod:`.discretization` (the ``Discretization`` the core
iterates on), :mod:`.solver` (the ``FieldSolver``), :mod:`.direct` (DST-I reference
solve), :mod:`.bench` (``cfframe bench multigrid``).  Method and equations: ``README.md``
here and ``docs/multigrid.md``.
"""

from cfframe.registry import lazy_exports

__all__ = ["MultigridSolver", "MultigridOptions"]
__getattr__ = lazy_exports(__name__, {"MultigridSolver": ".solver", "MultigridOptions": ".solver"})
