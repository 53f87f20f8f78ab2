"""Sequences of quasi-equilibrium binaries at decreasing separation: the isolated stars of
a requested compactness and mass ratio, and one configuration per separation.

* :func:`baryon_mass_for_compactness` — the baryon mass of the isolated OV star (stable
  branch) with areal compactness M/R_areal; :func:`baryon_mass_for_adm_mass` — the same
  for a given ADM mass; :func:`binary_baryon_masses` — both stars of a binary from the
  compactness of star 1 and the mass ratio q = M2/M1 of the isolated ADM masses.
* :func:`run_sequence` — one configuration per requested separation, each continued from
  the previous one (``solve_binary(start=previous)``), stopped cleanly at the first
  :class:`~.solver.QEError` (mass shedding, contact, no convergence).  Separations are
  either between the centres (the enthalpy maxima, the solver's own parameter) or
  between the barycentres (found by a secant iteration on the centre separation).
* :func:`sequence_chirp_mass` — M_ch of a sequence's isolated stars.

What a sequence gives as GW physics — the E(f) fit, dE/df, the break frequency, the first
law's energy — is :mod:`cfframe.gw.sequence_energy` (``cfframe qe-sequence`` calls it).

Units: G = c = 1 and the EOS's own units (k = 1 for a polytrope); the chirp mass is
``mu^(3/5) M_t^(2/5)`` of the isolated ADM masses (:func:`cfframe.units.chirp_mass`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ...interfaces import EquationOfState, FieldSolver
from ...units import chirp_mass
from .isolated import (  # noqa: F401  (re-exported: the sequence's public helpers)
    QEError,
    baryon_mass_for_adm_mass,
    baryon_mass_for_compactness,
    binary_baryon_masses,
    maximum_mass_star,
)
from .solver import solve_binary

__all__ = ["SEPARATION_KINDS", "QESequence", "baryon_mass_for_compactness",
           "baryon_mass_for_adm_mass", "binary_baryon_masses", "maximum_mass_star",
           "run_sequence", "sequence_chirp_mass"]

#: ``separation_kind`` of :func:`run_sequence`
SEPARATION_KINDS = ("centers", "barycenters")

# ----------------------------------------------------------------------------------------
# the sequence
# ----------------------------------------------------------------------------------------
class QESequence(list):
    """The rows of :func:`run_sequence` (a list of dicts), with the outcome.

    Every converged configuration is a row with ``status = "converged"``: its
    :meth:`~.solver.QEBinary.summary` plus ``index``, ``target_separation``,
    ``separation_kind``, ``solves`` (calls of :func:`solve_binary`: 1 for centres, the
    secant's for barycentres), ``iterations_total``, ``wall_time_total``.  If the sequence
    ended early, the last row has ``status = "stopped"``, the ``target_separation`` that
    failed, ``stop_reason`` (the :class:`QEError` message), ``last_chi`` (the smaller
    mass-shedding indicator of the last converged configuration, NaN if none) and
    ``last_separation``.
    """

    stop_reason: str | None = None
    last_chi: float = float("nan")

    @property
    def converged(self) -> list[dict[str, Any]]:
        return [r for r in self if r.get("status") == "converged"]

    @property
    def stopped(self) -> bool:
        return self.stop_reason is not None


def _solve(eos, mb, d, start, flow, field_solver, progress, k, solve_kwargs):
    cb = None if progress is None else (lambda it, res: progress(k, it, res))
    return solve_binary(eos, mb, d, flow=flow, field_solver=field_solver, start=start,
                        progress=cb, **solve_kwargs)


def run_sequence(eos: EquationOfState, baryon_masses, separations: Sequence[float], *,
                 flow: str = "irrotational", field_solver: FieldSolver | None = None,
                 separation_kind: str = "centers",
                 progress: Callable[[int, int, float], None] | None = None,
                 on_configuration: Callable[[dict[str, Any], Any], None] | None = None,
                 separation_rtol: float = 1e-6, max_separation_solves: int = 8,
                 **solve_kwargs) -> QESequence:
    """Quasi-equilibrium binaries at ``separations`` (code units), in the order given,
    each continued from the previous converged one.

    Parameters
    ----------
    eos, baryon_masses, flow, field_solver : as :func:`solve_binary` (``solve_kwargs``:
        its other keywords, e.g. ``tolerance``, ``max_iterations``)
    separation_kind : ``"centers"``: the coordinate distance between the stars' centres
        (enthalpy maxima), the solver's parameter; ``"barycenters"``: between the
        stars' centres of mass (rho_* weighted).  For barycentres the centre separation
        d_c is found so that ``|d_G - d| <= separation_rtol * d``: the first guess is
        ``d + (d_c - d_G)`` of the previous configuration (0 for the first), then one
        step of slope 1 and secant steps on (d_c, d_G), every solve continued from the
        latest; more than ``max_separation_solves`` solves is a stop like a QEError.
    progress : ``progress(index, iteration, residual)`` after every solver iteration
    on_configuration : ``on_configuration(row, qe)`` after every converged configuration

    Returns
    -------
    :class:`QESequence`: one row per converged configuration, and a last ``stopped`` row
    if a configuration failed (the sequence stops there; nothing is raised).
    """
    if separation_kind not in SEPARATION_KINDS:
        raise QEError(f"separation_kind = {separation_kind!r}: expected one of "
                      f"{', '.join(SEPARATION_KINDS)}")
    seps = [float(d) for d in separations]
    if not seps or not all(math.isfinite(d) and d > 0 for d in seps):
        raise QEError(f"separations = {list(separations)!r}: need finite positive distances")
    mb = tuple(float(m) for m in np.ravel(baryon_masses))
    rows = QESequence()
    prev = None
    offset = 0.0                           # d_centers - d_barycenters of the previous one
    for k, d in enumerate(seps):
        solves, its, wall = 0, 0, 0.0
        try:
            if separation_kind == "centers":
                qe = _solve(eos, mb, d, prev, flow, field_solver, progress, k, solve_kwargs)
                solves, its, wall = 1, qe.iterations, qe.wall_time
            else:
                trial: list[tuple[float, float]] = []     # (d_c, d_G)
                dc = d + offset
                start = prev
                while True:
                    if solves >= max_separation_solves:
                        raise QEError(f"barycentre separation {d:.9g}: not matched to "
                                      f"{separation_rtol:g} in {max_separation_solves} "
                                      f"solves (last d_G = {trial[-1][1]:.9g})")
                    qe = _solve(eos, mb, dc, start, flow, field_solver, progress, k,
                                solve_kwargs)
                    solves += 1
                    its += qe.iterations
                    wall += qe.wall_time
                    dg = qe.summary()["separation_barycenters"]
                    trial.append((dc, dg))
                    if abs(dg - d) <= separation_rtol * d:
                        break
                    if len(trial) == 1:
                        dc = dc + (d - dg)
                    else:
                        (c0, g0), (c1, g1) = trial[-2], trial[-1]
                        slope = (g1 - g0) / (c1 - c0) if c1 != c0 else 1.0
                        if not (math.isfinite(slope) and 0.5 < slope < 2.0):
                            slope = 1.0
                        dc = c1 + (d - g1) / slope
                    start = qe
        except QEError as exc:
            last = rows.converged[-1] if rows.converged else None
            rows.stop_reason = str(exc)
            rows.last_chi = float(min(last["star1_chi"], last["star2_chi"])) if last \
                else float("nan")
            rows.append({"status": "stopped", "index": k, "target_separation": d,
                         "separation_kind": separation_kind, "stop_reason": str(exc),
                         "last_chi": rows.last_chi,
                         "last_separation": last["target_separation"] if last
                         else float("nan"), "solves": solves})
            break
        row = {"status": "converged", "index": k, "target_separation": d,
               "separation_kind": separation_kind, **qe.summary(), "solves": solves,
               "iterations_total": its, "wall_time_total": wall}
        offset = row["separation"] - row["separation_barycenters"]
        rows.append(row)
        if on_configuration is not None:
            on_configuration(row, qe)
        prev = qe
    return rows


def sequence_chirp_mass(rows) -> float:
    """M_ch of the isolated ADM masses of a sequence's stars."""
    r = next(r for r in rows if r.get("status") == "converged")
    return chirp_mass(r["star1_isolated_adm_mass"], r["star2_isolated_adm_mass"])
