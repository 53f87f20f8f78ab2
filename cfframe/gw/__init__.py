"""Gravitational waves from a run: strain, energy spectrum, inspiral and ringdown ends.

Everything here works on the time series a run records (``timeseries.h5``: ``t`` and
``quadrupole_dot``, see :mod:`cfframe.quadrupole`), in code units G = c = 1.

* Strain (Eqs. 54-55) for an observer on the z axis at distance d:
  ``d h_+ = Q^[2]_xx - Q^[2]_yy``, ``d h_x = 2 Q^[2]_xy``, with Q^[2] obtained, as in the
  paper, by differentiating the recorded dQ/dt numerically.  The stencil is the
  ``points``-point Lagrange (Fornberg) first-derivative stencil on the actual, non-uniform
  sample times: centred in the interior, shifted at the ends; order ``points - 1`` for any
  sample spacing (3 points: 2nd order, 5 points: 4th order), see :func:`time_derivative`.
* Energy spectrum (Eqs. 56-57, prefactors corrected in ERRATA.md):
  ``dE/df = (8 pi^2 / 5) f^2 sum_ij |Q~^[2]_ij(f)|^2`` for f > 0, with
  ``Q~(f) = int exp(2 pi i f t) Q^[2](t) dt``; Parseval makes ``int_0^inf dE/df df`` equal to
  ``int L dt`` with ``L = (1/5) Q^[3]_ij Q^[3]_ij`` (Eq. 96 corrected).  The transform is a
  zero-padded FFT of the signal resampled on a uniform grid (cubic spline).
* Ends of the signal (Sec. V B): a quasi-equilibrium inspiral precursor integrated
  backward in time from a matching time ``t_match`` (Eqs. 90-96: E(f), f(r), amplitude
  Eqs. 94-95 with (1 - kappa) matched to the calculated amplitude, energy loss Eq. 96), and
  an exponentially damped continuation of the last oscillation (ringdown).  The paper
  matches at t/M_ch = 250, which avoids the "energy pile-up" that matching at t = 0 causes.
* Radiated energy and angular momentum after the fact: Eqs. (96)-(97) (ERRATA) with Q^[2],
  Q^[3] from the recorded dQ/dt by the same stencils.
* Any direction and the l = 2 modes: ``h_+ - i h_x = sum_m h_2m -2Y_2m(inclination,
  azimuth)`` with h_ij^TT = (2/r) Q^[2]_ij^TT (the SXS / LALSuite convention,
  :mod:`~cfframe.gw.modes`); the dimensionless strain at a distance in Mpc and the one mass
  convention of seconds and Hz (:mod:`~cfframe.gw.physical`); ``gw.h5`` holds the strain
  as gwpy-readable series, the modes in the SXS layout and the assembled signal with its
  parts marked (:func:`write_gw`, :func:`read_gw`).

Relations of the inspiral (ERRATA: before Eq. 90 the binding energy is ``-M_t^2/(8 r)``):
``E_N(f) = 2^1.2 M_ch - (pi^(2/3)/2) M_ch^(5/3) f^(2/3)`` (Eq. 90, equal masses), the fit
Eq. (92) ``E = E_N - 0.4905 M_ch^2 f + 231 M_ch^3 f^2`` and the fit Eq. (93) of f(r).  Any
other :class:`InspiralRelations` is accepted.

One module per concept (imported here; every name below is also ``cfframe.gw.X``):
:mod:`~cfframe.gw.stencils` (finite differences), :mod:`~cfframe.gw.strain` (Eqs. 54-55),
:mod:`~cfframe.gw.spectrum` (Eqs. 56-57, 91), :mod:`~cfframe.gw.inspiral` (Eqs. 90-96),
:mod:`~cfframe.gw.matching` (the matching point), :mod:`~cfframe.gw.ends` (ringdown tail,
start taper), :mod:`~cfframe.gw.losses` (Eq. 97), :mod:`~cfframe.gw.sequence_energy` (a QE
sequence's E(f) fit, dE/df and break frequency, Eqs. 90-92), :mod:`~cfframe.gw.run_spectrum` (the
whole spectrum of a run), :mod:`~cfframe.gw.modes` (the l = 2 modes h_2m and the
polarizations from any direction), :mod:`~cfframe.gw.physical` (strain at a distance in
Mpc, the one mass convention of seconds and Hz), :mod:`~cfframe.gw.input` and
:mod:`~cfframe.gw.output` (the run's ``timeseries.h5`` read; ``gw.h5`` written by
:func:`write_gw` and read back by :func:`read_gw`), :mod:`~cfframe.gw.signals` (synthetic
signals), :mod:`~cfframe.gw.masses` (the 1.4 M_sun binary) and :mod:`~cfframe.gw.errors`.
"""

from __future__ import annotations

from .ends import planck_taper, ringdown_tail
from .errors import AttachmentError
from .input import GWInput, read_gw_input
from .inspiral import PAPER_FIT as PAPER_FIT  # a public attribute before the split, not in __all__
from .inspiral import (
    InspiralRelations,
    Precursor,
    inspiral_amplitude,
    inspiral_luminosity,
    inspiral_precursor,
    newtonian_relations,
    paper_relations,
)
from .losses import Radiated, radiated
from .masses import NS_MASS_MSUN, chirp_mass_msun_for_equal_stars, hz_per_inverse_chirp_mass
from .matching import MatchPoint, match_point
from .modes import (
    MODES_L2,
    mode_sum,
    polarization_basis,
    polarizations,
    quadrupole_modes,
    spin_weighted_harmonic,
)
from .output import BinaryMasses, GWData, Observer, mode_dataset_name, read_gw, write_gw
from .physical import MPC_M, gw_units, strain_per_code_length, total_mass_for
from .run_spectrum import (
    MIN_SPECTRUM_SAMPLES,
    PART_CALCULATED,
    PART_INSPIRAL,
    PART_NAMES,
    PART_RINGDOWN,
    GWSpectrum,
    gw_spectrum,
)
from .sequence_energy import (
    BREAK_FRACTION,
    EnergyFit,
    break_frequency,
    energy_fit,
    first_law_energy,
    first_law_slope,
    pn1_binding_energy,
    pn1_energy_slope,
    sequence_energy_slope,
)
from .signals import point_mass_inspiral, quasi_equilibrium_signal
from .spectrum import energy_spectrum, newtonian_energy_spectrum, spectrum_from_pairs
from .stencils import derivative_weights, time_derivative
from .strain import Strain, strain

__all__ = [
    "AttachmentError",
    "BREAK_FRACTION",
    "EnergyFit",
    "energy_fit",
    "break_frequency",
    "first_law_energy",
    "first_law_slope",
    "sequence_energy_slope",
    "pn1_binding_energy",
    "pn1_energy_slope",
    "derivative_weights",
    "time_derivative",
    "Strain",
    "strain",
    "energy_spectrum",
    "spectrum_from_pairs",
    "newtonian_energy_spectrum",
    "InspiralRelations",
    "newtonian_relations",
    "paper_relations",
    "inspiral_amplitude",
    "inspiral_luminosity",
    "Precursor",
    "inspiral_precursor",
    "MatchPoint",
    "match_point",
    "ringdown_tail",
    "planck_taper",
    "Radiated",
    "radiated",
    "GWSpectrum",
    "gw_spectrum",
    "GWInput",
    "read_gw_input",
    "write_gw",
    "read_gw",
    "GWData",
    "Observer",
    "BinaryMasses",
    "mode_dataset_name",
    "MODES_L2",
    "quadrupole_modes",
    "spin_weighted_harmonic",
    "polarization_basis",
    "polarizations",
    "mode_sum",
    "MPC_M",
    "gw_units",
    "strain_per_code_length",
    "total_mass_for",
    "PART_INSPIRAL",
    "PART_CALCULATED",
    "PART_RINGDOWN",
    "PART_NAMES",
    "MIN_SPECTRUM_SAMPLES",
    "NS_MASS_MSUN",
    "chirp_mass_msun_for_equal_stars",
    "hz_per_inverse_chirp_mass",
    "point_mass_inspiral",
    "quasi_equilibrium_signal",
]
