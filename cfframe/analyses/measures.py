"""What the built-in analyses measure with: relative errors, oscillation periods."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["fit_oscillation_period", "relative_errors"]


def relative_errors(value, exact) -> dict[str, float]:
    """Max and rms of |value - exact| / |exact|."""
    rel = np.abs(np.asarray(value) - np.asarray(exact)) / np.abs(np.asarray(exact))
    return {"max": float(rel.max()), "rms": float(np.sqrt(np.mean(rel**2)))}


def fit_oscillation_period(t, y, *, skip: float = 0.0) -> dict[str, float]:
    """Period of a (possibly damped, drifting) oscillation y(t), by least squares.

    Model ``y = a + b t + A exp(-t/tau) sin(2 pi t / T + phi)``, started from the period of
    the strongest peak of the detrended series' periodogram.  Returns ``period``, its
    standard error ``period_error`` (from the fit covariance), ``amplitude``, ``damping_time``
    and ``cycles`` (how many periods the series covers).
    """
    from scipy.optimize import curve_fit
    from scipy.signal import lombscargle

    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = t >= skip
    t, y = t[keep], y[keep]
    if len(t) < 8:
        raise ValueError("fit_oscillation_period: too few samples")
    span = t[-1] - t[0]
    yd = y - np.polyval(np.polyfit(t, y, 1), t)
    periods = np.linspace(span / 20, span, 2000)
    power = lombscargle(t, yd, 2 * np.pi / periods, precenter=True)
    t0 = periods[np.argmax(power)]
    amp0 = np.sqrt(2) * yd.std()

    def model(tt, a, b, amp, inv_tau, period, phi):
        return a + b * tt + amp * np.exp(-inv_tau * tt) * np.sin(2 * np.pi * tt / period + phi)

    best = None
    for phi0 in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        try:
            p, cov = curve_fit(model, t, y, p0=[y.mean(), 0.0, amp0, 0.0, t0, phi0],
                               maxfev=20000)
        except RuntimeError:
            continue
        res = np.sum((model(t, *p) - y) ** 2)
        if best is None or res < best[0]:
            best = (res, p, cov)
    if best is None:
        raise ValueError("fit_oscillation_period: the fit did not converge")
    _, p, cov = best
    period = abs(p[4])
    return {"period": float(period), "period_error": float(np.sqrt(abs(cov[4, 4]))),
            "amplitude": float(abs(p[2])),
            "damping_time": float(1 / p[3]) if p[3] != 0 else math.inf,
            "cycles": float(span / period)}
