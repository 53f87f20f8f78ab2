"""Matching to the calculated signal: its GW frequency, phase and amplitude at one time.

Where the inspiral precursor is attached (Sec. V B; the paper matches at t/M_ch = 250,
which avoids the "energy pile-up" that matching at t = 0 causes) and what frequency the
ringdown tail continues.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import AttachmentError
from .stencils import _check_times

__all__ = ["MatchPoint", "match_point"]


@dataclass(frozen=True)
class MatchPoint:
    """The calculated signal's GW frequency, phase and amplitude at one time.

    ``h_plus + i h_cross = 2 A exp(i theta)``; ``frequency = |d theta/dt| / (2 pi)``;
    ``sense`` = sign of d theta/dt; ``amplitude`` = A (that of Q^[2]_xx, Eqs. 94-95).
    """

    t: float
    frequency: float
    phase: float
    amplitude: float
    sense: float
    phase_rate: float


def match_point(t, h_plus, h_cross, t_match: float, window_cycles: float = 1.0) -> MatchPoint:
    """Frequency, phase and amplitude of the calculated strain at ``t_match``.

    Local least-squares fits over ``window_cycles`` GW cycles centred on ``t_match``
    (one-sided at the ends of the series): a cubic to the unwrapped phase of
    ``h_+ + i h_x`` (value and slope at t_match) and a quadratic to its modulus.  The
    window is found from a first frequency estimate and holds at least 8 samples.
    """
    t = _check_times(t)
    hp = np.asarray(h_plus, dtype=float)
    hx = np.asarray(h_cross, dtype=float)
    if not (t[0] <= t_match <= t[-1]):
        raise ValueError(f"match time {t_match!r} outside the series [{t[0]!r}, {t[-1]!r}]")
    theta = np.unwrap(np.arctan2(hx, hp))
    amp = 0.5 * np.hypot(hp, hx)

    def fit_window(half):
        sel = np.nonzero(np.abs(t - t_match) <= half)[0]
        if sel.size < 8:
            order = np.argsort(np.abs(t - t_match), kind="stable")[:8]
            sel = np.sort(order)
        return sel

    # first estimate from the 8 nearest samples
    sel = fit_window(0.0)
    rate0 = np.polyfit(t[sel] - t_match, theta[sel], 1)[0]
    if not (np.isfinite(rate0) and rate0 != 0.0):
        raise AttachmentError(f"no rotating quadrupole signal at t = {t_match!r} (phase rate "
                              f"{rate0!r})")
    half = 0.5 * window_cycles * 2.0 * np.pi / abs(rate0)
    sel = fit_window(half)
    s = t[sel] - t_match
    deg = min(3, sel.size - 1)
    cph = np.polyfit(s, theta[sel], deg)
    phase = float(np.polyval(cph, 0.0))
    rate = float(np.polyval(np.polyder(cph), 0.0))
    camp = np.polyfit(s, amp[sel], min(2, sel.size - 1))
    amplitude = float(np.polyval(camp, 0.0))
    if not (np.isfinite(rate) and rate != 0.0 and amplitude > 0.0):
        raise AttachmentError(f"no rotating quadrupole signal at t = {t_match!r} (phase rate "
                              f"{rate!r}, amplitude {amplitude!r})")
    return MatchPoint(float(t_match), abs(rate) / (2.0 * np.pi), phase, amplitude,
                      1.0 if rate > 0 else -1.0, rate)
