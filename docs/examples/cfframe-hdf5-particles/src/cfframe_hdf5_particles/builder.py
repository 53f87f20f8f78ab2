"""Particles from another code's HDF5 file: ``[initial_data] kind = "hdf5_particles"``.

The file holds one group of per-particle datasets, e.g. a GADGET/SWIFT-style
``/PartType0`` with ``Coordinates`` (n, 3), ``Velocities`` (n, 3), ``Masses`` (n,),
``SmoothingLength`` (n,), ``ParticleIDs`` (n,) and an entropy label.  Every dataset name is
an option, so a file of any code can be read; a name set to ``""`` means "not in the file":

* ``u_tilde = ""``: particles at rest;
* ``smoothing_length = ""``: h from the scene's hydro scheme -- its smoothing length for
  ``neighbours`` at the mean number density, relaxed at fixed positions by the scheme's
  own rule (``components.hydro``, see ``cfframe.interfaces.HydroScheme``);
* ``entropy = ""``: the EOS's reference entropy (the cold star, k of a polytrope);
* ``ids = ""``: 0 .. n-1.

Units: cfframe uses G = c = 1; ``length_unit``, ``mass_unit`` and ``momentum_unit``
multiply the file's values (positions and h, masses, u~).  cfframe evolves the specific
momentum u~_i = h u_i (paper Eq. 10), not the velocity: for a slow, cold Newtonian flow
u~ ~ v, which is what reading ``Velocities`` into ``u_tilde`` assumes.

Under the scene's mirror symmetry (``[run] symmetry = "equatorial"`` or ``"spherical"``)
cfframe stores the z >= 0 half only, each particle standing for itself and its mirror image
with half its mass each: the file must then hold that half.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cfframe.errors import SceneError
from cfframe.initial_data.registry import InitialData, SceneComponents, initial_data_builder
from cfframe.interfaces import ParticleState
from cfframe.options import option

__all__ = ["HDF5ParticlesOptions", "build_hdf5_particles"]


@dataclass(frozen=True)
class HDF5ParticlesOptions:
    path: str = option(doc="the HDF5 file to read")
    group: str = option("PartType0", "group holding the particle datasets ('' or '/': the "
                        "file's root)")
    positions: str = option("Coordinates", "dataset of the positions (n, 3)")
    u_tilde: str = option("Velocities", "dataset of the specific momenta u~_i (n, 3); '': "
                          "at rest")
    masses: str = option("Masses", "dataset of the rest masses (n,)")
    smoothing_length: str = option("SmoothingLength", "dataset of the smoothing lengths "
                                   "(n,); '': from the hydro scheme for `neighbours`")
    entropy: str = option("Entropy", "dataset of the entropy labels (n,); '': the EOS's "
                          "reference entropy")
    ids: str = option("ParticleIDs", "dataset of the particle ids (n,); '': 0 .. n-1")
    neighbours: float = option(50.0, "neighbour number N_N for smoothing_length = ''",
                               min=1.0)
    length_unit: float = option(1.0, "multiplies positions and smoothing lengths", min=0.0,
                                min_inclusive=False)
    mass_unit: float = option(1.0, "multiplies masses", min=0.0, min_inclusive=False)
    momentum_unit: float = option(1.0, "multiplies u~", min=0.0, min_inclusive=False)


def _where(options) -> str:
    return f"[initial_data] hdf5_particles {options.path!r}"


def _read(h5group, key: str, name: str, options, shape_tail=()):
    if name not in h5group:
        have = ", ".join(sorted(h5group.keys())) or "(nothing)"
        raise SceneError(f"{_where(options)}: {key} = {name!r}: no such dataset in "
                         f"{h5group.name} (it has: {have})")
    arr = np.asarray(h5group[name][()])
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != tuple(shape_tail):
        want = "(n, " + ", ".join(map(str, shape_tail)) + ")" if shape_tail else "(n,)"
        raise SceneError(f"{_where(options)}: {key} = {name!r} has shape {arr.shape}; "
                         f"expected {want}")
    return arr


@initial_data_builder(Options=HDF5ParticlesOptions)
def build_hdf5_particles(options: HDF5ParticlesOptions,
                         components: SceneComponents) -> InitialData:
    """Particles (positions, u~, masses, h, entropy labels) read from an HDF5 file."""
    import h5py

    try:
        f = h5py.File(options.path, "r")
    except OSError as exc:
        raise SceneError(f"{_where(options)}: cannot open ({exc})") from None
    with f:
        if options.group not in ("", "/") and options.group not in f:
            raise SceneError(f"{_where(options)}: group = {options.group!r}: not in the file")
        grp = f[options.group] if options.group not in ("", "/") else f
        x = _read(grp, "positions", options.positions, options, (3,)).astype(float)
        n = len(x)
        m = _read(grp, "masses", options.masses, options).astype(float)
        u = (_read(grp, "u_tilde", options.u_tilde, options, (3,)).astype(float)
             if options.u_tilde else np.zeros((n, 3)))
        h = (_read(grp, "smoothing_length", options.smoothing_length, options).astype(float)
             if options.smoothing_length else None)
        s = (_read(grp, "entropy", options.entropy, options).astype(float)
             if options.entropy else np.full(n, float(components.eos.reference_entropy)))
        ids = (_read(grp, "ids", options.ids, options).astype(np.int64)
               if options.ids else np.arange(n, dtype=np.int64))
    for key, arr in (("masses", m), ("u_tilde", u), ("entropy", s), ("ids", ids)) + \
            ((("smoothing_length", h),) if h is not None else ()):
        if len(arr) != n:
            raise SceneError(f"{_where(options)}: {key} has {len(arr)} entries; positions "
                             f"has {n}")
    x = x * options.length_unit
    m = m * options.mass_unit
    u = u * options.momentum_unit
    mirror = components.symmetry in ("equatorial", "spherical")
    if mirror and np.any(x[:, 2] < 0):
        raise SceneError(f"{_where(options)}: {int(np.count_nonzero(x[:, 2] < 0))} particles "
                         f"have z < 0 but [run] symmetry = {components.symmetry!r} stores "
                         "the z >= 0 half only")
    if h is not None:
        h = h * options.length_unit
        h_from = "file"
    else:
        # the hydro scheme's own smoothing length for N_N (needs no particles yet)
        hydro = components.hydro
        if hydro is None:
            raise SceneError(f"{_where(options)}: smoothing_length = '': needs the scene's "
                             "hydro scheme")
        extent = np.ptp(x, axis=0)
        volume = float(np.prod(np.where(extent > 0, extent, 1.0)))
        h0 = hydro.smoothing_length_for_neighbours(n / volume, options.neighbours)
        h = hydro.relaxed_smoothing_length(x, np.full(n, h0), options.neighbours,
                                           components.symmetry)
        h_from = f"hydro scheme (N_N = {options.neighbours:g})"
    state = ParticleState(ids, x, u, m, h, s)
    return InitialData(state=state, info={"particles": n, "file": options.path,
                                          "stored_mass": float(m.sum()),
                                          "smoothing_length_from": h_from})
