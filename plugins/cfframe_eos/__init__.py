"""Equations of state ``polytrope`` (P = k rho^Gamma, adiabatic) and ``dust`` (P = 0).

Entry points (group ``cfframe.eos``): ``polytrope = cfframe_eos.polytrope:Polytrope``,
``dust = cfframe_eos.dust:Dust``.

Modules: :mod:`.polytrope` (P = k rho^Gamma with adiabatic evolution), :mod:`.dust`
(P = 0).  Method and equations: ``README.md`` here.
"""

from cfframe.registry import lazy_exports

__all__ = ["Polytrope", "Dust"]
__getattr__ = lazy_exports(__name__, {"Polytrope": ".polytrope", "Dust": ".dust"})
