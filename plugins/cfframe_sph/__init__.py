"""Hydro scheme ``sph``: CF smoothed particle hydrodynamics compiled with numba.

Entry points: ``sph = cfframe_sph.scheme:SPH`` (group ``cfframe.hydro``);
``sph_bench = cfframe_sph.bench`` (group ``cfframe``, ``cfframe bench sph``).

Modules: :mod:`.kernel` (the W4 kernel, the project's only SPH kernel),
:mod:`.neighbours` (multi-level cell lists), :mod:`.sums` (compiled density and sampling
sums), :mod:`.forces` (compiled pressure and viscosity pass), :mod:`.density`
(density/sampling of unsorted particle sets), :mod:`.smoothing` (h relaxation),
:mod:`.checks` (bad-input errors), :mod:`.scheme` (the :class:`SPH` hydro scheme),
:mod:`.bench` (``cfframe bench`` hooks).  Method and equations: ``README.md`` here and
``docs/sph.md``.
"""

from cfframe.registry import lazy_exports

__all__ = ["SPH", "SPHOptions"]
__getattr__ = lazy_exports(__name__, {"SPH": ".scheme", "SPHOptions": ".scheme"})
