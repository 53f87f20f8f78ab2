"""Snapshots in the GADGET/SWIFT HDF5 particle layout, plus the CF fields at particles.

``/Header`` attributes as GADGET-2/SWIFT write them (``Time``, ``NumPart_ThisFile``,
``NumPart_Total``, ``NumPart_Total_HighWord``, ``MassTable``, ``BoxSize``, ``NumFilesPerSnapshot``,
``Redshift``, ``Flag_*``, ``Dimension``) so that common SPH tools open the file; particles are
gas (``/PartType0``) sorted by ``ParticleIDs``.  Datasets:

=====================  =========  =====================================================
name                   shape      meaning
=====================  =========  =====================================================
ParticleIDs            (n,)       stable particle identifiers
Coordinates            (n, 3)     x^i
Velocities             (n, 3)     v^i = dx^i/dt (Eq. 40)
Masses                 (n,)       rest masses m_a
SmoothingLength        (n,)       h_a (kernel support 2 h_a)
Density                (n,)       rho_* (Eq. 8)
SpecificMomentum       (n, 3)     u~_i (Eq. 10), synchronised to ``Time``
Entropy                (n,)       EOS entropy label (k for a polytrope)
Pressure               (n,)       P
LorentzFactor          (n,)       gamma_n = N u^0 (Eq. 6)
Lapse                  (n,)       N
ConformalFactor        (n,)       A
Shift                  (n, 3)     N^i (paper sign, Eq. 2)
=====================  =========  =====================================================

Under equatorial symmetry only the z >= 0 particles are stored (``/Header`` attribute
``Symmetry``); each stands for itself and its mirror image, each with half its mass.

A run's snapshots also hold ``/Layout``: the bodies (centre, surface and support radius,
ellipsoid axes, lag angle), the binary frame, ``merged`` and the neck ratio of the step's
field solve (read it with :func:`cfframe.layout.layout_from_tree`; the per-particle
weights follow from the positions with :func:`cfframe.layout.binary_weights`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..interfaces import MetricAtPoints, ParticleState
from .atomic import atomic_h5
from .checkpoint import read_tree, write_tree
from .provenance import read_provenance, write_provenance

__all__ = ["write_snapshot", "read_snapshot", "Snapshot", "snapshot_name"]


def snapshot_name(index: int) -> str:
    return f"snap_{index:04d}.h5"


def write_snapshot(path, *, time: float, step: int, state: ParticleState,
                   velocities: np.ndarray | None = None,
                   quantities: dict[str, np.ndarray] | None = None,
                   metric: MetricAtPoints | None = None, symmetry: str = "none",
                   provenance: dict[str, Any] | None = None,
                   layout: dict[str, Any] | None = None) -> Path:
    """Write one snapshot atomically; every per-particle array is in ``state``'s order.

    ``layout`` (a tree of arrays and scalars, :func:`cfframe.layout.layout_geometry`) is
    stored in the group ``/Layout``: the bodies, frame and neck ratio the step's field
    solve ran on."""
    quantities = quantities or {}
    order = np.argsort(state.ids, kind="stable")
    n = state.n

    def put(g, name, arr, unit=""):
        if arr is None:
            return
        arr = np.asarray(arr)
        if len(arr) != n:
            raise ValueError(f"snapshot dataset {name} has {len(arr)} rows for {n} particles")
        d = g.create_dataset(name, data=arr[order])
        if unit:
            d.attrs["description"] = unit

    with atomic_h5(path) as f:
        h = f.create_group("Header")
        npart = np.array([n, 0, 0, 0, 0, 0], dtype=np.uint64)
        h.attrs["Time"] = float(time)
        h.attrs["Step"] = int(step)
        h.attrs["NumPart_ThisFile"] = npart
        h.attrs["NumPart_Total"] = npart
        h.attrs["NumPart_Total_HighWord"] = np.zeros(6, dtype=np.uint64)
        h.attrs["MassTable"] = np.zeros(6)
        extent = float(2 * np.abs(state.positions).max()) if n else 0.0
        h.attrs["BoxSize"] = extent
        h.attrs["Redshift"] = 0.0
        h.attrs["NumFilesPerSnapshot"] = 1
        h.attrs["Dimension"] = 3
        for flag in ("Flag_Sfr", "Flag_Cooling", "Flag_Feedback", "Flag_StellarAge",
                     "Flag_Metals", "Flag_Entropy_ICs"):
            h.attrs[flag] = 0
        h.attrs["Symmetry"] = str(symmetry)  # a plain str (h5py takes no str subclass)
        h.attrs["Code"] = "cfframe"
        g = f.create_group("PartType0")
        put(g, "ParticleIDs", state.ids, "stable particle identifier")
        put(g, "Coordinates", state.positions, "x^i")
        put(g, "Velocities", velocities, "v^i = dx^i/dt (Eq. 40)")
        put(g, "Masses", state.masses, "rest mass m_a")
        put(g, "SmoothingLength", state.smoothing_length, "h_a, kernel support 2 h_a")
        put(g, "Density", quantities.get("rho_star"), "rho_* (Eq. 8)")
        put(g, "SpecificMomentum", state.u_tilde, "u~_i = h u_i (Eq. 10)")
        put(g, "Entropy", state.entropy, "EOS entropy label (k for a polytrope)")
        put(g, "Pressure", quantities.get("pressure"), "P")
        put(g, "LorentzFactor", quantities.get("lorentz_factor"), "gamma_n = N u^0")
        if metric is not None:
            put(g, "Lapse", metric.lapse, "N")
            put(g, "ConformalFactor", metric.conformal_factor, "A")
            put(g, "Shift", metric.shift, "N^i (paper sign)")
        if layout is not None:
            write_tree(f.create_group("Layout"), layout)
        write_provenance(f, provenance or {})
    return Path(path)


@dataclass
class Snapshot:
    time: float
    step: int
    state: ParticleState
    data: dict[str, np.ndarray] = field(default_factory=dict)
    header: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    layout: dict[str, Any] | None = None  # the /Layout tree (layout_from_tree reads it)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]


def read_snapshot(path) -> Snapshot:
    """Read a snapshot written by :func:`write_snapshot` (particles sorted by id)."""
    with h5py.File(path, "r") as f:
        header = dict(f["Header"].attrs)
        g = f["PartType0"]
        data = {k: g[k][()] for k in g}
        prov = read_provenance(f) if "Provenance" in f else {}
        layout = read_tree(f["Layout"]) if "Layout" in f else None
    n = len(data["ParticleIDs"])
    state = ParticleState(ids=data["ParticleIDs"], positions=data["Coordinates"],
                          u_tilde=data.get("SpecificMomentum", np.zeros((n, 3))),
                          masses=data["Masses"], smoothing_length=data["SmoothingLength"],
                          entropy=data.get("Entropy", np.zeros(n)))
    return Snapshot(time=float(header["Time"]), step=int(header.get("Step", 0)), state=state,
                    data=data, header=header, provenance=prov, layout=layout)
