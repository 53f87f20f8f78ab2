"""The GW energy spectrum (Eqs. 56-57, prefactors corrected in ERRATA.md).

``dE/df = (8 pi^2 / 5) f^2 sum_ij |Q~^[2]_ij(f)|^2`` for f > 0, with
``Q~(f) = int exp(2 pi i f t) Q^[2](t) dt``; Parseval makes ``int_0^inf dE/df df`` equal to
``int L dt`` with ``L = (1/5) Q^[3]_ij Q^[3]_ij`` (Eq. 96 corrected).  The transform is a
zero-padded FFT of a signal on a uniform grid.  Also the paper's component form of
Eq. (57) and the Newtonian point-mass law, Eq. (91).
"""

from __future__ import annotations

import numpy as np

__all__ = ["energy_spectrum", "spectrum_from_pairs", "newtonian_energy_spectrum"]


def energy_spectrum(dt: float, q2_uniform, pad_factor: int = 2) -> tuple[np.ndarray, np.ndarray,
                                                                        np.ndarray]:
    """One-sided GW energy spectrum of Q^[2] sampled on a uniform grid of step ``dt``.

    ``Q~_ij(f) = dt sum_n Q^[2]_ij(t_n) exp(2 pi i f t_n)`` (Eq. 56 by the rectangle rule,
    exact for a band-limited signal that starts and ends at zero), on the FFT frequencies
    of the zero-padded series (length the power of two >= ``pad_factor`` n), and
    ``dE/df = (8 pi^2/5) f^2 sum_ij |Q~_ij|^2`` (Eq. 57 corrected).

    Returns
    -------
    f (k,), dE/df (k,), Q~ (k, 3, 3) (its phase is relative to the first sample)
    """
    q2 = np.asarray(q2_uniform, dtype=float)
    if q2.ndim != 3 or q2.shape[1:] != (3, 3):
        raise ValueError(f"energy_spectrum: expected (n, 3, 3), got {q2.shape}")
    n = q2.shape[0]
    nfft = 1 << int(np.ceil(np.log2(max(2, pad_factor * n))))
    # exp(+2 pi i f t) is the complex conjugate of numpy's convention: same modulus
    qt = np.conj(np.fft.rfft(q2, n=nfft, axis=0)) * dt
    f = np.fft.rfftfreq(nfft, d=dt)
    de_df = (8.0 * np.pi ** 2 / 5.0) * f ** 2 * np.sum(np.abs(qt) ** 2, axis=(1, 2))
    return f, de_df, qt


def spectrum_from_pairs(f, qt) -> np.ndarray:
    """Eq. (57) in the paper's component form with the corrected prefactors (ERRATA):

    ``pi f^2 [ (8 pi/15) sum_pairs |Q~_ii - Q~_jj|^2 + (16 pi/5) sum_{i<j} |Q~_ij|^2 ]``,
    equal to :func:`energy_spectrum`'s ``(8 pi^2/5) f^2 sum_ij |Q~_ij|^2`` for a trace-free
    tensor (used in the tests).
    """
    qt = np.asarray(qt)
    pairs = (np.abs(qt[:, 0, 0] - qt[:, 1, 1]) ** 2 + np.abs(qt[:, 0, 0] - qt[:, 2, 2]) ** 2
             + np.abs(qt[:, 1, 1] - qt[:, 2, 2]) ** 2)
    off = np.abs(qt[:, 0, 1]) ** 2 + np.abs(qt[:, 0, 2]) ** 2 + np.abs(qt[:, 1, 2]) ** 2
    return np.pi * np.asarray(f) ** 2 * (8.0 * np.pi / 15.0 * pairs + 16.0 * np.pi / 5.0 * off)


def newtonian_energy_spectrum(f, chirp_mass: float = 1.0) -> np.ndarray:
    """Eq. (91): dE/df = (pi^(2/3)/3) M_ch^(5/3) f^(-1/3) (point masses, energy radiated)."""
    return np.pi ** (2.0 / 3.0) / 3.0 * chirp_mass ** (5.0 / 3.0) * np.asarray(f, float) ** (-1 / 3)
