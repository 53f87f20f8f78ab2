"""The ends of the assembled signal: the damped ringdown tail and the start taper.

After the last sample, an exponentially damped continuation of the last oscillation
(value and slope continuous); at the start, a Planck taper (Sec. V B).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ringdown_tail", "planck_taper"]


def ringdown_tail(s, q2_end, q3_end, frequency: float | None, damping_time: float) -> np.ndarray:
    """Exponentially damped continuation of Q^[2] after the last sample.

    For each component, with s = t - t_end, omega_e = 2 pi f_e and tau the damping time::

        Q2(s) = exp(-s/tau) [Q2_e cos(omega_e s) + (Q3_e + Q2_e/tau)/omega_e sin(omega_e s)]

    which matches the value Q2_e and the slope Q3_e at s = 0 (so Q^[3] has no jump).
    With no frequency (None or 0) the continuation is ``exp(-s/tau) (Q2_e + s (Q3_e +
    Q2_e/tau))``, also matching value and slope.
    """
    s = np.asarray(s, dtype=float)[:, None, None]
    q2e = np.asarray(q2_end, dtype=float)[None]
    q3e = np.asarray(q3_end, dtype=float)[None]
    tau = float(damping_time)
    if not tau > 0.0:
        raise ValueError(f"ringdown damping time must be > 0, got {damping_time!r}")
    decay = np.exp(-s / tau)
    if frequency:
        w = 2.0 * np.pi * float(frequency)
        return decay * (q2e * np.cos(w * s) + (q3e + q2e / tau) / w * np.sin(w * s))
    return decay * (q2e + s * (q3e + q2e / tau))


def planck_taper(s, width: float) -> np.ndarray:
    """Smooth (C-infinity) rise from 0 at s <= 0 to 1 at s >= width (Planck taper)."""
    s = np.asarray(s, dtype=float)
    out = np.ones_like(s)
    if not width > 0.0:
        return out
    out[s <= 0.0] = 0.0
    mid = (s > 0.0) & (s < width)
    x = s[mid] / width
    with np.errstate(over="ignore"):
        out[mid] = 1.0 / (1.0 + np.exp(1.0 / x - 1.0 / (1.0 - x)))
    return out
