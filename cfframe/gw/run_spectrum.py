"""The whole spectrum of a run: inspiral precursor + calculated signal + ringdown.

:func:`gw_spectrum` assembles the three parts on a uniform grid (the run resampled by a
cubic spline), tapers the start and takes the energy spectrum of the whole and of its
parts, with the Parseval check against ``int L dt``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..quadrupole import quadrupole_luminosity
from .ends import planck_taper, ringdown_tail
from .errors import AttachmentError
from .inspiral import InspiralRelations, Precursor, inspiral_precursor
from .matching import match_point
from .spectrum import energy_spectrum
from .stencils import _check_times, time_derivative
from .strain import Strain, strain

__all__ = ["MIN_SPECTRUM_SAMPLES", "PART_INSPIRAL", "PART_CALCULATED", "PART_RINGDOWN",
           "PART_NAMES", "GWSpectrum", "gw_spectrum"]


#: Fewest samples of dQ/dt for which a spectrum is attempted.
MIN_SPECTRUM_SAMPLES = 16

#: the codes of ``GWSpectrum.signal_part``: which part of the assembled signal a sample is
PART_INSPIRAL, PART_CALCULATED, PART_RINGDOWN = 0, 1, 2
PART_NAMES = ("inspiral", "calculated", "ringdown")


@dataclass
class GWSpectrum:
    """Everything :func:`gw_spectrum` computed (written to ``gw.h5`` by :func:`write_gw`).

    strain : the calculated signal on the run's samples
    f, de_df : the spectrum of the assembled signal (Eq. 57 corrected)
    de_df_calculated, de_df_inspiral : the spectra of its two parts alone (Fig. 19 dotted)
    signal_t, signal_q2 : the assembled uniform series (precursor, run, ringdown; tapered)
    energy_parseval : int_0^fmax dE/df df;  energy_luminosity : int L dt of the same signal
    precursor : the attached inspiral (None without one)
    info : matching and tail parameters (t_match, f_match, kappa, f_ringdown, ...)
    signal_part : (n,) int8, per sample of the assembled series: PART_INSPIRAL (0, the
        attached precursor, t < t_match), PART_CALCULATED (1, the run, resampled) or
        PART_RINGDOWN (2, the damped tail after the last sample)
    calculated_t, calculated_q2 : the calculated signal alone (every sample of the run, not
        tapered, no ends) resampled by the same cubic spline onto the same uniform grid
        (the grid points in [t[0], t[-1]])
    """

    strain: Strain
    f: np.ndarray
    de_df: np.ndarray
    de_df_calculated: np.ndarray
    de_df_inspiral: np.ndarray | None
    signal_t: np.ndarray
    signal_q2: np.ndarray
    energy_parseval: float
    energy_luminosity: float
    precursor: Precursor | None
    info: dict[str, Any]
    signal_part: np.ndarray | None = None
    calculated_t: np.ndarray | None = None
    calculated_q2: np.ndarray | None = None


def gw_spectrum(t, quadrupole_dot, *, relations: InspiralRelations | None = None,
                match_time: float | None = None, f_start: float | None = None,
                ringdown_cycles: float = 3.0, ringdown_time: float | None = None,
                taper_cycles: float = 2.0, points: int = 5, sample_step: float | None = None,
                match_window_cycles: float = 1.0, max_samples: int = 1 << 24) -> GWSpectrum:
    """Strain and energy spectrum of a run, with the paper's treatment of the ends.

    Parameters
    ----------
    t, quadrupole_dot : the run's samples (n,), (n, 3, 3)
    relations : the quasi-equilibrium relations of the inspiral precursor; None: no
        precursor (the calculated signal alone, tapered at its start)
    match_time : where the precursor replaces the calculated signal (the paper: 250 M_ch);
        default the first sample
    f_start : the precursor's lowest frequency (default f_match / 3)
    ringdown_cycles, ringdown_time : damping time of the tail, in GW cycles of the final
        frequency (at most the run's duration) or (if given) in time units
    taper_cycles : Planck-taper width at the start of the assembled signal, in GW cycles
        of its first frequency (0: none)
    points : stencil width of the time derivatives (3 or 5)
    sample_step : step of the uniform grid (default the median step of the run)
    """
    from scipy.interpolate import CubicSpline

    t = _check_times(t)
    qd = np.asarray(quadrupole_dot, dtype=float)
    n = t.shape[0]
    if n < MIN_SPECTRUM_SAMPLES:
        raise ValueError(f"{n} samples of quadrupole_dot; a spectrum needs at least "
                         f"{MIN_SPECTRUM_SAMPLES}")
    if not np.all(np.isfinite(qd)):
        raise ValueError("quadrupole_dot contains non-finite values")
    st = strain(t, qd, points)
    q3 = time_derivative(t, st.quadrupole_ddot, points)
    dt = float(np.median(np.diff(t))) if sample_step is None else float(sample_step)
    if not dt > 0.0:
        raise ValueError(f"sample_step must be > 0, got {dt!r}")
    info: dict[str, Any] = {"stencil_points": points, "sample_step": dt}

    # --- the matching point and the precursor -----------------------------------------
    t_match = float(t[0]) if match_time is None else float(np.clip(match_time, t[0], t[-1]))
    info["match_time"] = t_match
    precursor = None
    if relations is not None:
        mp = match_point(t, st.h_plus, st.h_cross, t_match, match_window_cycles)
        fs = mp.frequency / 3.0 if f_start is None else float(f_start)
        precursor = inspiral_precursor(relations, t_match=t_match, f_match=mp.frequency,
                                       phase_match=mp.phase, amplitude_match=mp.amplitude,
                                       f_start=fs, sense=mp.sense)
        info.update(f_match=mp.frequency, phase_match=mp.phase, amplitude_match=mp.amplitude,
                    kappa=precursor.kappa, f_start=fs, precursor_start=precursor.t_start,
                    relations=relations.name)

    # --- the ringdown tail -------------------------------------------------------------
    try:
        end = match_point(t, st.h_plus, st.h_cross, float(t[-1]), match_window_cycles)
        f_end = end.frequency
    except AttachmentError:
        f_end = None
    if ringdown_time is not None:
        tau = float(ringdown_time)
    elif f_end:
        # at most the run's duration (a run without a clear final frequency)
        tau = min(float(ringdown_cycles) / f_end, float(t[-1] - t[0]))
    else:
        tau = 10.0 * dt
    info.update(f_ringdown=f_end if f_end else 0.0, ringdown_time=tau)

    # --- the uniform grid and the assembled signal ---------------------------------------
    t0 = precursor.t_start if precursor is not None else float(t[0])
    k0 = int(np.ceil((t0 - t_match) / dt - 1e-9))
    k1 = int(np.floor((t[-1] + 25.0 * tau - t_match) / dt))
    if k1 - k0 + 1 > max_samples:
        raise ValueError(f"the assembled signal needs {k1 - k0 + 1} samples of step {dt:.4g} "
                         f"(more than {max_samples}): raise f_start or sample_step")
    tu = t_match + dt * np.arange(k0, k1 + 1)
    q2u = np.zeros((tu.size, 3, 3))
    # without a precursor the calculated signal starts at the first sample, whatever the
    # matching time (before, samples in [t[0], t_match) were left at zero: a jump)
    t_calc = t_match if precursor is not None else float(t[0])
    part_pre = tu < t_calc
    part_run = (tu >= t_calc) & (tu <= t[-1])
    part_end = tu > t[-1]
    if precursor is not None and part_pre.any():
        q2u[part_pre] = precursor.q2_at(np.maximum(tu[part_pre], precursor.t_start))
    keep = t >= t_match
    if precursor is None:
        keep[:] = True
    sel = np.nonzero(keep)[0]
    if sel.size >= 4:
        spline = CubicSpline(t[sel], st.quadrupole_ddot[sel], axis=0)
        q2u[part_run] = spline(tu[part_run])
    else:  # t_match at the very end: keep only the precursor and the tail
        q2u[part_run] = st.quadrupole_ddot[-1]
    q2u[part_end] = ringdown_tail(tu[part_end] - t[-1], st.quadrupole_ddot[-1], q3[-1],
                                  f_end, tau)
    # start taper over taper_cycles GW cycles of the first frequency
    f_first = (precursor.f_start if precursor is not None else
               _first_frequency(t, st.h_plus, st.h_cross, match_window_cycles))
    width = taper_cycles / f_first if (f_first and taper_cycles > 0) else 0.0
    taper = planck_taper(tu - tu[0], width)
    q2u *= taper[:, None, None]
    info["taper_width"] = width

    part = np.full(tu.size, PART_CALCULATED, dtype=np.int8)
    part[part_pre] = PART_INSPIRAL
    part[part_end] = PART_RINGDOWN
    # the calculated signal alone, on the same grid: every sample of the run
    c0 = int(np.ceil((t[0] - t_match) / dt - 1e-9))
    c1 = int(np.floor((t[-1] - t_match) / dt + 1e-9))
    tc = t_match + dt * np.arange(c0, c1 + 1)
    tc = tc[(tc >= t[0]) & (tc <= t[-1])]
    qc = CubicSpline(t, st.quadrupole_ddot, axis=0)(tc)

    f, de_df, _ = energy_spectrum(dt, q2u)
    pre_only = q2u * part_pre[:, None, None]
    _, de_df_calc, _ = energy_spectrum(dt, q2u - pre_only)
    de_df_pre = energy_spectrum(dt, pre_only)[1] if precursor is not None else None
    df = f[1] - f[0]
    e_parseval = float(np.sum(de_df) * df - 0.5 * (de_df[0] + de_df[-1]) * df)
    lum = quadrupole_luminosity(time_derivative(tu, q2u, points))
    e_lum = float(np.sum(lum) * dt - 0.5 * (lum[0] + lum[-1]) * dt)
    info.update(energy_parseval=e_parseval, energy_luminosity=e_lum)
    return GWSpectrum(st, f, de_df, de_df_calc, de_df_pre, tu, q2u, e_parseval, e_lum,
                      precursor, info, part, tc, qc)


def _first_frequency(t, hp, hx, window_cycles) -> float | None:
    try:
        return match_point(t, hp, hx, float(t[0]), window_cycles).frequency
    except AttachmentError:
        return None
