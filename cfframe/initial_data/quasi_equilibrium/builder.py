"""The ``[initial_data] kind = "irrotational_binary"`` builder: a quasi-equilibrium binary
solved by cfframe itself (:mod:`.solver`), or read from a file, laid out as SPH particles
(:mod:`.particles`).  Registered in cfframe's ``pyproject.toml`` like any third-party
builder."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import SceneError
from ...options import option
from ...units import chirp_mass
from ..registry import InitialData, SceneComponents, initial_data_builder

__all__ = ["IrrotationalBinaryOptions", "build_irrotational_binary"]


@dataclass(frozen=True)
class IrrotationalBinaryOptions:
    compactness: float = option(0.14, "areal compactness M/R of star 1 in isolation (the "
                                "paper's sequence: 0.14)", min=0.0, min_inclusive=False,
                                max=0.5)
    mass_ratio: float = option(1.0, "q = M2/M1 of the isolated ADM masses", min=0.0,
                               min_inclusive=False, max=1.0)
    separation: float = option(22.97, "coordinate distance between the stars' centres "
                               "(their enthalpy maxima, as Taniguchi & Gourgoulhon define "
                               "it) in units of the chirp mass M_ch of the isolated stars "
                               "(QC1/RR1: 19.91, QC2: 20.42, QC3/RR2: 22.97)", min=0.0,
                               min_inclusive=False)
    flow: str = option("irrotational", "fluid flow: 'irrotational' (h u = dPsi) or "
                       "'corotating' (synchronised)", choices=("irrotational", "corotating"))
    resolution: str = option("17x13x12", "spectral points per domain (r x theta x phi) of "
                             "the quasi-equilibrium solve (paper: 17x13x12)")
    qe_tolerance: float = option(1e-7, "quasi-equilibrium convergence: relative change of "
                                 "the enthalpy between iterations", min=0.0,
                                 min_inclusive=False, max=1e-2)
    approach_from: float = option(1.15, "if the solve from scratch fails (a close "
                                  "binary's first iterations overshoot), continue from "
                                  "this factor times the separation in 3 steps", min=1.0)
    qe_file: str = option("", "read the quasi-equilibrium binary from this file (written by "
                          "cfframe qe-sequence or save_binary) instead of solving")
    particles: int = option(2000, "stored SPH particles per star (the z >= 0 half under "
                            "symmetry)", min=10)
    neighbours: float = option(50.0, "target neighbour number N_N", min=8.0)
    tolerance: float = option(0.0025, "mass iteration: max |rho_SPH - rho_*| / rho_*c "
                              "(paper: 0.25%)", min=0.0, min_inclusive=False, max=0.5)
    relaxed_smoothing: bool = option(True, "fit the masses with every particle's h relaxed "
                                     "to N_N by the hydro scheme's own rule, the h the "
                                     "evolution keeps (false: the paper's one constant h, "
                                     "which the first steps then change)")

    def validate(self):
        from cfframe.errors import OptionError

        try:
            parts = [int(v) for v in self.resolution.split("x")]
        except ValueError:
            parts = []
        if len(parts) != 3 or min(parts) < 2:
            raise OptionError(f"resolution = {self.resolution!r}: expected 'n_r x n_theta x "
                              f"n_phi', e.g. '17x13x12'")


def _solve(options, eos, symmetry):
    from ... import registry
    from .sequence import binary_baryon_masses
    from .solver import QEError, solve_binary, tov_for_baryon_mass

    n_r, n_t, n_p = (int(v) for v in options.resolution.split("x"))
    fs = registry.create("field_solver", "spectral", {
        "n_r": n_r, "n_theta": n_t, "n_phi": n_p, "symmetry": "equatorial"})
    mb = binary_baryon_masses(eos, options.compactness, options.mass_ratio)
    m1, m2 = (tov_for_baryon_mass(eos, m).adm_mass for m in mb)
    mch = chirp_mass(m1, m2)
    d = options.separation * mch
    kw = {"flow": options.flow, "field_solver": fs, "tolerance": options.qe_tolerance}
    try:
        return solve_binary(eos, mb, d, **kw), mch
    except QEError as first:
        if options.approach_from <= 1.0:
            raise
        start = None
        try:
            for f in np.linspace(options.approach_from, 1.0, 4):
                start = solve_binary(eos, mb, d * f, start=start, **kw)
        except QEError as exc:
            raise QEError(f"{first}; continuing from {options.approach_from:g} x the "
                          f"separation also failed: {exc}") from None
        return start, mch


@initial_data_builder(Options=IrrotationalBinaryOptions)
def build_irrotational_binary(options: IrrotationalBinaryOptions,
                              components: SceneComponents) -> InitialData:
    """A quasi-equilibrium binary (irrotational or corotating, paper Sec. III A) as SPH
    particles: star 1 (x < 0) and star 2, each particle labelled with its star."""
    from .io import load_binary
    from .particles import binary_particles
    from .solver import QEError

    if components.symmetry not in ("equatorial", "none"):
        raise SceneError(f"[initial_data] irrotational_binary: run.symmetry = "
                         f"{components.symmetry!r}: a binary needs 'equatorial' or 'none'")
    try:
        if options.qe_file:
            qe = load_binary(options.qe_file, eos=components.eos)
            mch = chirp_mass(*(s.isolated.adm_mass for s in qe.stars))
        else:
            qe, mch = _solve(options, components.eos, components.symmetry)
    except (QEError, ValueError) as exc:
        raise SceneError(f"[initial_data] irrotational_binary: {exc}") from None
    if components.hydro is None:
        raise SceneError("[initial_data] irrotational_binary: needs the scene's hydro scheme")
    lat, labels = binary_particles(qe, hydro=components.hydro, symmetry=components.symmetry,
                                   particles_per_star=options.particles,
                                   neighbours=options.neighbours, tolerance=options.tolerance,
                                   relaxed_smoothing=options.relaxed_smoothing)
    summ = qe.summary()
    info = {f"qe_{k}": v for k, v in summ.items() if isinstance(v, (int, float, str))}
    info.update({"chirp_mass": mch, "separation_over_chirp_mass": summ["separation"] / mch,
                 "orbital_period_over_chirp_mass": summ["orbital_period"] / mch,
                 "qe_file": options.qe_file, **lat.info()})
    if not math.isfinite(info["orbital_period_over_chirp_mass"]):
        raise SceneError("[initial_data] irrotational_binary: no orbital motion")
    return InitialData(state=lat.state, metric=qe.metric_at, info=info,
                       bodies=np.asarray(labels, dtype=int))
