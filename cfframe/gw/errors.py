"""The error of the GW analysis: an inspiral precursor that cannot be attached.

Raised by :func:`cfframe.gw.matching.match_point` (no rotating signal at the matching
time) and :func:`cfframe.gw.inspiral.inspiral_precursor` (the E(f) relation does not hold
there); :func:`cfframe.gw.run_spectrum.gw_spectrum` and ``cfframe gw`` fall back to the
calculated signal alone.
"""

from __future__ import annotations

__all__ = ["AttachmentError"]


class AttachmentError(ValueError):
    """The inspiral precursor cannot be attached (no rotating signal at the matching time,
    or the E(f) relation does not hold there)."""
