"""Field solver ``spectral``: multidomain Chebyshev x spherical-harmonic solver (LORENE-like).

Entry points: ``spectral = cfframe_spectral.solver:SpectralSolver`` (group
``cfframe.field_solvers``); ``spectral_bench = cfframe_spectral.bench`` (group
``cfframe``, ``cfframe bench spectral``).

Modules: :mod:`.basis` (Chebyshev nodes and recurrences), :mod:`.domains` (radial
mappings: nucleus, shells, compactified), :mod:`.angular` (Gauss-Legendre x Fourier grid,
real harmonics), :mod:`.radial` (per-l collocation operators), :mod:`.operators` (the
precomputed matrices), :mod:`.mapped` (the surface-fitted nucleus),
:mod:`.discretization` (the ``Discretization`` the core iterates on), :mod:`.evaluator`
(fields at points), :mod:`.solver` (the ``FieldSolver``),
:mod:`.bench` (``cfframe bench spectral``).  Method and equations: ``README.md`` here and
``docs/spectral.md``.
"""

from cfframe.registry import lazy_exports

__all__ = ["SpectralSolver", "SpectralOptions", "SpectralDiscretization"]
__getattr__ = lazy_exports(__name__, {
    "SpectralSolver": ".solver",
    "SpectralOptions": ".solver",
    "SpectralDiscretization": ".discretization",
})
