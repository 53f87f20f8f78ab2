"""Back-reaction plugins ``none`` and ``slow_motion`` (Eqs. 45-53).

Entry points (group ``cfframe.backreaction``):
``none = cfframe_backreaction.none:NoBackReaction``,
``slow_motion = cfframe_backreaction.slow_motion:SlowMotion``.

Modules: :mod:`.none` (no radiation reaction), :mod:`.slow_motion` (the Burke-Thorne
slow-motion force with a choice of omega estimator).  Method and equations: ``README.md``
here and ``docs/gw.md``.
"""

from cfframe.registry import lazy_exports

__all__ = ["NoBackReaction", "SlowMotion"]
__getattr__ = lazy_exports(__name__, {"NoBackReaction": ".none", "SlowMotion": ".slow_motion"})
