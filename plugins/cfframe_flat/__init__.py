"""Field solver ``flat``: Minkowski space (N = A = 1, no shift), for flat-space hydro tests.

Entry point: ``flat = cfframe_flat.solver:FlatSolver`` (group ``cfframe.field_solvers``).

Modules: :mod:`.solver` (the ``FieldSolver`` and its metric).  Method: ``README.md`` here.
"""

from cfframe.registry import lazy_exports

__all__ = ["FlatSolver"]
__getattr__ = lazy_exports(__name__, {"FlatSolver": ".solver"})
