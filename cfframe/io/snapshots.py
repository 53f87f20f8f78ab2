"""Snapshots in the SWIFT HDF5 layout (GADGET-compatible), plus the CF fields at particles.

A snapshot opens with no arguments in ``yt.load`` (through cfframe's yt frontend,
:mod:`cfframe.io.yt_frontend`, a specialisation of yt's SWIFT frontend that yt picks by
itself), ``swiftsimio.load`` and ``pynbody.load`` (pynbody's ``SwiftSnap``), with cgs
units, the time in seconds and the star inside a non-periodic box:

* ``/Header``: SWIFT's attributes (``Code`` = ``SWIFT`` -- the format marker yt's SWIFT
  frontend requires; the program that wrote the file is in ``/Code``), ``Time``,
  ``Redshift``, ``Scale-factor``, ``Dimension`` and ``NumFilesPerSnapshot`` as
  one-element arrays, ``BoxSize`` (3,), ``NumPart_ThisFile``, ``NumPart_Total``,
  ``NumPart_Total_HighWord``, ``MassTable``, ``OutputType``, ``RunName``, the GADGET
  ``Flag_*`` and cgs unit names (``UnitLength_in_cm``, ``UnitMass_in_g``,
  ``UnitVelocity_in_cm_per_s``, ``UnitTime_in_s``), and cfframe's own: ``Step``,
  ``Symmetry``, ``SymmetryImages``, ``StoredParticles``, ``MirrorIDOffset``,
  ``SmoothingLengthFactor``, ``CfframeSnapshotFormat`` (2).  Every string attribute is a
  fixed-length byte string.
* ``Shift`` (3,): the readers take the domain as ``[0, BoxSize]``, so ``Coordinates`` are
  x^i + ``Shift`` with ``Shift`` = ``BoxSize`` / 2 (the origin of cfframe's coordinates at
  the box centre, as SWIFT's own ``Shift`` records a shift of the initial conditions).
  ``BoxSize`` is the smallest power of two (code units) at least 2.5 times the largest
  ``|x^i| + H`` of the particles: the same for every snapshot of a run unless the matter
  spreads or contracts by a factor 2.  Not periodic (``/Parameters``
  ``InitialConditions:periodic`` = 0).
* ``/Units`` and ``/InternalCodeUnits``: SWIFT's five ``Unit ... in cgs (U_.)``
  attributes (G = c = 1 with the run's mass unit: U_L / U_t = c); cfframe's unit
  attributes (``UnitSystem``, ``UnitMass_in_Msun``, ...) are root attributes of the file.
  ``/Cosmology`` (``Cosmological run`` = 0), ``/Policy``, ``/Parameters``, ``/HydroScheme``
  (the kernel and density conventions), ``/SubgridScheme`` and ``/Code`` as SWIFT writes
  them.
* Every ``/PartType0`` dataset carries SWIFT's unit metadata (``U_M``, ``U_L``, ``U_t``,
  ``U_I``, ``U_T`` exponents, conversion factors to cgs, ``Description``).

``/PartType0`` (gas), rows sorted by ``ParticleIDs`` (images after the stored particles):

======================  ==========  ===================================================
name                    shape       meaning
======================  ==========  ===================================================
ParticleIDs             (n,)        stable particle identifiers
Coordinates             (n, 3)      x^i + Shift
Velocities              (n, 3)      v^i = dx^i/dt (Eq. 40), in units of c
Masses                  (n,)        rest masses m_a
SmoothingLength         (n,)        H = 2 h_a: the radius of compact support of the
                                    cubic-spline (M4) kernel (GADGET's and yt's smoothing
                                    length; cfframe's h_a is half of it)
SmoothingLengths        (n,)        SWIFT's smoothing length H / 1.825742 (h = 2 sigma of
                                    the kernel, Dehnen & Aly 2012): what swiftsimio and
                                    pynbody smooth with
Densities               (n,)        rho_* = gamma_n A^3 rho (Eq. 8), the SPH density
                                    (Masses / Densities is the particle's coordinate
                                    volume)
RestFrameDensities      (n,)        rho, the rest-frame rest-mass density
Pressures               (n,)        P
Entropies               (n,)        EOS entropy label (k for a polytrope), code units
SpecificMomentum        (n, 3)      u~_i (Eq. 10), synchronised to ``Time``
LorentzFactor           (n,)        gamma_n = N u^0 (Eq. 6)
Lapse                   (n,)        N
ConformalFactor         (n,)        A
Shift                   (n, 3)      N^i (paper sign, Eq. 2), in units of c
======================  ==========  ===================================================

``Density``, ``Pressure`` and ``Entropy`` are ``Densities``, ``Pressures`` and ``Entropies``
under their GADGET names (HDF5 hard links: no extra space).

Under equatorial or spherical symmetry the run stores the z >= 0 particles, each standing
for itself and its mirror image z -> -z with half its mass.  ``images="full"`` (the
default) writes the mirrored full star: the stored particles, then their images (ids
offset by ``MirrorIDOffset``, z components of vectors flipped), every one with half the
stored mass; ``images="half"`` writes the stored particles alone, with half their mass
(the upper half of the star, as the readers see it).  ``Symmetry``, ``SymmetryImages``
and ``StoredParticles`` record which.

A run's snapshots also hold ``/Layout`` (in cfframe's coordinates, not shifted): the
bodies (centre, surface and support radius, ellipsoid axes, lag angle), the binary frame,
``merged`` and the neck ratio of the step's field solve (read it with
:func:`cfframe.layout.layout_from_tree`; the per-particle weights follow from the
positions with :func:`cfframe.layout.binary_weights`).

:func:`read_snapshot` undoes all of this: it returns the stored particles in cfframe's
coordinates and conventions (``Coordinates`` x^i, ``SmoothingLength`` h, ``Masses`` the
stored masses, ``Density`` rho_*, ``RestFrameDensity`` rho, ...), for these files and for
those of the earlier layout (``CfframeSnapshotFormat`` absent).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..interfaces import MetricAtPoints, ParticleState
from ..records import Symmetry
from ..units import MSUN_SI, Units
from ..version import __version__
from .atomic import atomic_h5
from .checkpoint import read_tree, write_tree
from .provenance import plain_attribute, read_provenance, write_provenance

__all__ = ["write_snapshot", "read_snapshot", "Snapshot", "snapshot_name", "box_size_for",
           "SNAPSHOT_FORMAT", "SMOOTHING_LENGTH_FACTOR", "SWIFT_KERNEL_GAMMA",
           "SNAPSHOT_IMAGES"]

#: the layout version written into ``/Header`` ``CfframeSnapshotFormat``
SNAPSHOT_FORMAT = 2
#: ``SmoothingLength`` = this factor times cfframe's h: the kernel's compact support
SMOOTHING_LENGTH_FACTOR = 2.0
#: H / h_SWIFT of the cubic spline, SWIFT's definition h = 2 sigma (Dehnen & Aly 2012)
SWIFT_KERNEL_GAMMA = 1.825742
#: what a snapshot holds under a mirror symmetry
SNAPSHOT_IMAGES = ("full", "half")
#: the box is the smallest power of two at least this many times the matter's extent
BOX_MARGIN = 2.5

# SWIFT's unit metadata: (M, L, t) exponents; I and T are always 0 here
_DIMENSIONLESS = (0, 0, 0)
_LENGTH = (0, 1, 0)
_VELOCITY = (0, 1, -1)
_MASS = (1, 0, 0)
_DENSITY = (1, -3, 0)
_PRESSURE = (1, -1, -2)

# (file name, GADGET hard link or None, unit exponents, description)
_FIELDS = {
    "ids": ("ParticleIDs", None, _DIMENSIONLESS, "Stable particle identifiers (mirror "
            "images: the stored particle's id plus Header/MirrorIDOffset)"),
    "positions": ("Coordinates", None, _LENGTH, "Positions x^i plus Header/Shift (cfframe's "
                  "origin at the centre of the box)"),
    "velocities": ("Velocities", None, _VELOCITY, "Coordinate velocities v^i = dx^i/dt "
                   "(paper Eq. 40)"),
    "masses": ("Masses", None, _MASS, "Rest masses m_a (under a mirror symmetry half the "
               "stored particle's mass)"),
    "smoothing_length": ("SmoothingLength", None, _LENGTH,
                         "Radius of compact support H = 2h of the cubic-spline (M4) kernel: "
                         "GADGET's and yt's smoothing length"),
    "swift_smoothing_length": ("SmoothingLengths", None, _LENGTH,
                               "SWIFT's smoothing length h = 2 sigma = H / 1.825742 of the "
                               "cubic-spline (M4) kernel, H = SmoothingLength its radius of "
                               "compact support"),
    "rho_star": ("Densities", "Density", _DENSITY,
                 "Coordinate rest-mass density rho_* = gamma_n A^3 rho (paper Eq. 8), the "
                 "SPH density: Masses / Densities is the coordinate volume. Rest-frame "
                 "density: RestFrameDensities"),
    "rho": ("RestFrameDensities", None, _DENSITY,
            "Rest-frame rest-mass density rho = rho_* / (gamma_n A^3)"),
    "pressure": ("Pressures", "Pressure", _PRESSURE, "Pressure P"),
    "entropy": ("Entropies", "Entropy", _DIMENSIONLESS,
                "EOS entropy label (polytropic k = P / rho^Gamma), G = c = 1 code units"),
    "u_tilde": ("SpecificMomentum", None, _VELOCITY,
                "Specific momentum u~_i = h u_i (paper Eq. 10) in units of c, synchronised "
                "to Time"),
    "lorentz_factor": ("LorentzFactor", None, _DIMENSIONLESS,
                       "Lorentz factor gamma_n = N u^0 (paper Eq. 6)"),
    "lapse": ("Lapse", None, _DIMENSIONLESS, "Lapse N"),
    "conformal_factor": ("ConformalFactor", None, _DIMENSIONLESS, "Conformal factor A"),
    "shift": ("Shift", None, _VELOCITY, "Shift vector N^i (paper sign, Eq. 2), in units "
              "of c"),
}
_VECTORS = ("positions", "velocities", "u_tilde", "shift")
#: read_snapshot's names for the datasets (cfframe's earlier GADGET-style names)
_READ_NAMES = {"ParticleIDs": "ParticleIDs", "Coordinates": "Coordinates",
               "Velocities": "Velocities", "Masses": "Masses",
               "SmoothingLength": "SmoothingLength", "Densities": "Density",
               "RestFrameDensities": "RestFrameDensity", "Pressures": "Pressure",
               "Entropies": "Entropy", "SpecificMomentum": "SpecificMomentum",
               "LorentzFactor": "LorentzFactor", "Lapse": "Lapse",
               "ConformalFactor": "ConformalFactor", "Shift": "Shift"}


def snapshot_name(index: int) -> str:
    return f"snap_{index:04d}.h5"


def _b(text: str) -> np.bytes_:
    """A fixed-length byte string (what SWIFT writes, and what yt and swiftsimio decode)."""
    return np.bytes_(str(text).encode("utf-8"))


def _a(value, dtype=float) -> np.ndarray:
    return np.array([value], dtype=dtype)


def box_size_for(positions: np.ndarray, support: np.ndarray) -> float:
    """``BoxSize`` for particles at ``positions`` with kernel supports ``support``: the
    smallest power of two at least :data:`BOX_MARGIN` times max |x^i| + H (1 if none)."""
    if len(positions) == 0:
        return 1.0
    extent = float(np.max(np.abs(positions).max(axis=1) + support))
    if not (np.isfinite(extent) and extent > 0):
        return 1.0
    return float(2.0 ** math.ceil(math.log2(BOX_MARGIN * extent)))


def _mirror_offset(ids: np.ndarray) -> int:
    """A power of ten above the stored ids' span: image ids are ``id + offset``."""
    span = int(ids.max()) - min(int(ids.min()), 0) if len(ids) else 0
    return 10 ** len(str(span + 1))


def _scene_name(provenance: dict[str, Any]) -> str:
    """The scene's ``[scene] name`` from the provenance (empty if it has none)."""
    import tomllib

    try:
        name = tomllib.loads(provenance.get("scene_resolved_toml") or "").get(
            "scene", {}).get("name", "")
    except (tomllib.TOMLDecodeError, AttributeError):
        name = ""
    return str(name) if isinstance(name, str) else ""


def _units_of(units, provenance) -> Units:
    if units is not None:
        return units
    mass = (provenance or {}).get("units", {}).get("UnitMass_in_Msun")
    return Units(float(mass)) if mass is not None else Units(1.0)


def _swift_unit_attrs(units: Units) -> dict[str, np.ndarray]:
    return {"Unit mass in cgs (U_M)": _a(units.mass_msun * MSUN_SI * 1e3),
            "Unit length in cgs (U_L)": _a(units.length_km * 1e5),
            "Unit time in cgs (U_t)": _a(units.time_s),
            "Unit current in cgs (U_I)": _a(1.0),
            "Unit temperature in cgs (U_T)": _a(1.0)}


def _gadget_unit_attrs(units: Units) -> dict[str, float]:
    length_cm = units.length_km * 1e5
    return {"UnitLength_in_cm": length_cm, "UnitMass_in_g": units.mass_msun * MSUN_SI * 1e3,
            "UnitVelocity_in_cm_per_s": length_cm / units.time_s,
            "UnitTime_in_s": units.time_s}


def _dataset_unit_attrs(d: h5py.Dataset, exps, description: str, units: Units) -> None:
    m, l, t = exps
    cgs = ((units.mass_msun * MSUN_SI * 1e3) ** m * (units.length_km * 1e5) ** l
           * units.time_s ** t)
    expr = " ".join(f"U_{s}^{e}" if e != 1 else f"U_{s}" for s, e in
                    (("M", m), ("L", l), ("t", t)) if e)
    cgs_name = " ".join(f"{u}^{e}" if e != 1 else u for u, e in
                        (("g", m), ("cm", l), ("s", t)) if e)
    d.attrs["Description"] = _b(description)
    d.attrs["U_M exponent"] = _a(float(m))
    d.attrs["U_L exponent"] = _a(float(l))
    d.attrs["U_t exponent"] = _a(float(t))
    d.attrs["U_I exponent"] = _a(0.0)
    d.attrs["U_T exponent"] = _a(0.0)
    d.attrs["a-scale exponent"] = _a(0.0)
    d.attrs["h-scale exponent"] = _a(0.0)
    d.attrs["Conversion factor to CGS (not including cosmological corrections)"] = _a(cgs)
    d.attrs["Conversion factor to physical CGS (including cosmological corrections)"] = \
        _a(cgs)
    d.attrs["Expression for physical CGS units"] = _b(f"{expr} [ {cgs_name} ]" if expr
                                                      else "[ - ] ")
    d.attrs["Value stored as physical"] = _a(1, np.int32)
    d.attrs["Property can be converted to comoving"] = _a(0, np.int32)
    d.attrs["Is Compressed"] = _a(0, np.int32)
    d.attrs["Lossy compression filter"] = _b("None")


def write_snapshot(path, *, time: float, step: int, state: ParticleState,
                   velocities: np.ndarray | None = None,
                   quantities: dict[str, np.ndarray] | None = None,
                   metric: MetricAtPoints | None = None, symmetry: str = "none",
                   provenance: dict[str, Any] | None = None,
                   layout: dict[str, Any] | None = None, images: str = "full",
                   units: Units | None = None) -> Path:
    """Write one snapshot atomically; every per-particle array is in ``state``'s order.

    ``images`` (``"full"`` or ``"half"``) chooses, under a mirror symmetry, between the
    mirrored full star and the stored z >= 0 half (module docstring); ``units`` defaults to
    the mass unit of ``provenance["units"]`` (1 solar mass if none).  ``layout`` (a tree
    of arrays and scalars, :func:`cfframe.layout.layout_geometry`) is stored in the group
    ``/Layout``: the bodies, frame and neck ratio the step's field solve ran on."""
    if images not in SNAPSHOT_IMAGES:
        raise ValueError(f"write_snapshot: images = {images!r}: allowed values are "
                         f"{', '.join(map(repr, SNAPSHOT_IMAGES))}")
    sym = Symmetry.of(symmetry)
    units = _units_of(units, provenance)
    q = dict(quantities or {})
    n = state.n
    order = np.argsort(state.ids, kind="stable")

    cols: dict[str, np.ndarray] = {
        "ids": state.ids, "positions": state.positions, "velocities": velocities,
        "masses": state.masses, "smoothing_length": state.smoothing_length,
        "rho_star": q.get("rho_star"), "rho": q.get("rho"), "pressure": q.get("pressure"),
        "entropy": state.entropy, "u_tilde": state.u_tilde,
        "lorentz_factor": q.get("lorentz_factor")}
    if metric is not None:
        cols.update(lapse=metric.lapse, conformal_factor=metric.conformal_factor,
                    shift=metric.shift)
    if (cols["rho"] is None and cols["rho_star"] is not None
            and cols["lorentz_factor"] is not None and metric is not None):
        cols["rho"] = (np.asarray(cols["rho_star"]) / np.asarray(cols["lorentz_factor"])
                       / np.asarray(metric.conformal_factor) ** 3)
    rows: dict[str, np.ndarray] = {}
    for key, arr in cols.items():
        if arr is None:
            continue
        arr = np.asarray(arr)
        if len(arr) != n:
            raise ValueError(f"snapshot dataset {_FIELDS[key][0]} has {len(arr)} rows for "
                             f"{n} particles")
        rows[key] = arr[order]

    mirror_images = sym.mirror and images == "full"
    offset = _mirror_offset(rows["ids"]) if mirror_images else 0
    if sym.mirror:
        rows["masses"] = 0.5 * rows["masses"]
    if mirror_images:
        parity = np.array(sym.vector_parity, dtype=float)
        for key in list(rows):
            if key == "ids":
                image = rows[key] + offset
            elif key in _VECTORS:
                image = rows[key] * parity
            else:
                image = rows[key]
            rows[key] = np.concatenate([rows[key], image])
    support = SMOOTHING_LENGTH_FACTOR * rows["smoothing_length"]
    rows["smoothing_length"] = support
    rows["swift_smoothing_length"] = support / SWIFT_KERNEL_GAMMA
    n_rows = len(rows["ids"])
    box = box_size_for(rows["positions"], support)
    shift = np.full(3, 0.5 * box)
    rows["positions"] = rows["positions"] + shift

    prov = dict(provenance or {})
    cf_units = dict(prov.pop("units", None) or units.as_attrs())
    run_name = _scene_name(prov)
    with atomic_h5(path) as f:
        h = f.create_group("Header")
        npart = np.array([n_rows, 0, 0, 0, 0, 0], dtype=np.uint64)
        h.attrs["BoxSize"] = np.full(3, box)
        h.attrs["Code"] = _b("SWIFT")
        h.attrs["Dimension"] = _a(3, np.int32)
        for flag in ("Flag_Sfr", "Flag_Cooling", "Flag_Feedback", "Flag_StellarAge",
                     "Flag_Metals", "Flag_Entropy_ICs"):
            h.attrs[flag] = 0
        h.attrs["MassTable"] = np.zeros(6)
        h.attrs["NumFilesPerSnapshot"] = _a(1, np.int32)
        h.attrs["NumPart_ThisFile"] = npart
        h.attrs["NumPart_Total"] = npart
        h.attrs["NumPart_Total_HighWord"] = np.zeros(6, dtype=np.uint64)
        h.attrs["OutputType"] = _b("FullVolume")
        h.attrs["Redshift"] = _a(0.0)
        h.attrs["RunName"] = _b(run_name or "cfframe")
        h.attrs["Scale-factor"] = _a(1.0)
        h.attrs["SelectOutput"] = _b("Default")
        h.attrs["Shift"] = shift
        h.attrs["Time"] = _a(float(time))
        for k, v in _gadget_unit_attrs(units).items():
            h.attrs[k] = v
        h.attrs["Step"] = int(step)
        h.attrs["Symmetry"] = _b(sym.value)
        h.attrs["SymmetryImages"] = _b(images if sym.mirror else "none")
        h.attrs["StoredParticles"] = int(n)
        h.attrs["MirrorIDOffset"] = int(offset)
        h.attrs["SmoothingLengthFactor"] = float(SMOOTHING_LENGTH_FACTOR)
        h.attrs["CfframeSnapshotFormat"] = int(SNAPSHOT_FORMAT)

        for name in ("Units", "InternalCodeUnits"):
            g = f.create_group(name)
            for k, v in _swift_unit_attrs(units).items():
                g.attrs[k] = v
        f.create_group("Cosmology").attrs["Cosmological run"] = _a(0, np.int32)
        pol = f.create_group("Policy")
        for k, v in (("cosmological integration", 0), ("hydro", 1), ("self gravity", 0),
                     ("external potential", 0), ("steps", 0)):
            pol.attrs[k] = v
        par = f.create_group("Parameters")
        par.attrs["InitialConditions:periodic"] = _b("0")
        par.attrs["InitialConditions:shift"] = _b(", ".join(f"{s:.17g}" for s in shift))
        par.attrs["InternalUnitSystem:UnitMass_in_cgs"] = _b(
            f"{units.mass_msun * MSUN_SI * 1e3:.17g}")
        par.attrs["InternalUnitSystem:UnitLength_in_cgs"] = _b(f"{units.length_km * 1e5:.17g}")
        par.attrs["InternalUnitSystem:UnitVelocity_in_cgs"] = _b(
            f"{units.length_km * 1e5 / units.time_s:.17g}")
        par.attrs["InternalUnitSystem:UnitCurrent_in_cgs"] = _b("1")
        par.attrs["InternalUnitSystem:UnitTemp_in_cgs"] = _b("1")
        for k, v in _gadget_unit_attrs(units).items():  # GADGET-4 keeps them here
            par.attrs[k] = v
        hs = f.create_group("HydroScheme")
        hs.attrs["Scheme"] = _b("cfframe: relativistic SPH in conformally flat gravity")
        hs.attrs["Kernel function"] = _b("Cubic spline (M4)")
        hs.attrs["Kernel gamma"] = _a(SWIFT_KERNEL_GAMMA)
        hs.attrs["Smoothing length convention"] = _b(
            "SmoothingLength = H = 2h, the kernel's radius of compact support (GADGET, yt); "
            "SmoothingLengths = H / Kernel gamma, SWIFT's h (swiftsimio, pynbody)")
        hs.attrs["Density convention"] = _b(
            "Densities = rho_* = gamma_n A^3 rho (coordinate rest-mass density, the SPH "
            "density); RestFrameDensities = rho")
        hs.attrs["Dimension"] = _a(3, np.int32)
        gamma = (prov.get("components", {}).get("eos", {}).get("options", {}) or {}).get(
            "gamma")
        if isinstance(gamma, (int, float)):
            hs.attrs["Adiabatic index"] = _a(float(gamma))
        f.create_group("SubgridScheme")
        code = f.create_group("Code")
        code.attrs["Code"] = _b("cfframe")
        code.attrs["Code Version"] = _b(__version__)
        for k in ("Git Branch", "Git Revision", "Git Date"):
            code.attrs[k] = _b("unknown")
        code.attrs["Layout"] = _b("SWIFT snapshot layout written by cfframe (not by SWIFT)")

        g = f.create_group("PartType0")
        for key, (name, link, exps, desc) in _FIELDS.items():
            if key not in rows:
                continue
            d = g.create_dataset(name, data=rows[key])
            _dataset_unit_attrs(d, exps, desc, units)
            if link is not None:
                g[link] = d  # a hard link: the GADGET name of the same dataset
        if layout is not None:
            write_tree(f.create_group("Layout"), layout)
        write_provenance(f, prov)
        for k, v in cf_units.items():  # cfframe's units: root attributes (/Units is SWIFT's)
            f.attrs[k] = v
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


def _stored_data(raw: dict[str, np.ndarray], header: dict[str, Any]) -> dict[str, np.ndarray]:
    """The datasets of a format-2 file in cfframe's conventions: the stored particles, x^i,
    h, the stored masses, the earlier dataset names."""
    sym = Symmetry.of(header.get("Symmetry", "none"))
    images = header.get("SymmetryImages", "none")
    n_rows = len(raw["ParticleIDs"])
    n = int(header.get("StoredParticles", n_rows))
    rows = slice(0, n) if images == "full" else slice(0, n_rows)
    links = {link for (_, link, _, _) in _FIELDS.values() if link}
    data = {}
    for name, arr in raw.items():
        if name in links or name == "SmoothingLengths":
            continue
        data[_READ_NAMES.get(name, name)] = arr[rows]
    data["Coordinates"] = data["Coordinates"] - np.asarray(header["Shift"], dtype=float)
    data["SmoothingLength"] = data["SmoothingLength"] / float(
        header.get("SmoothingLengthFactor", SMOOTHING_LENGTH_FACTOR))
    if sym.mirror and images in SNAPSHOT_IMAGES:
        data["Masses"] = 2.0 * data["Masses"]
    return data


def read_snapshot(path) -> Snapshot:
    """Read a snapshot written by :func:`write_snapshot` (particles sorted by id).

    Returns the stored particles (the z >= 0 half under a mirror symmetry, with their
    stored masses) in cfframe's coordinates and conventions, whichever layout the file has:
    ``data`` keys ``ParticleIDs``, ``Coordinates`` (x^i, not shifted), ``Velocities``,
    ``Masses``, ``SmoothingLength`` (h, kernel support 2h), ``Density`` (rho_*),
    ``RestFrameDensity`` (rho; new files), ``Pressure``, ``Entropy``, ``SpecificMomentum``,
    ``LorentzFactor``, ``Lapse``, ``ConformalFactor``, ``Shift`` (N^i); ``header`` with
    byte strings decoded and one-element arrays as scalars; ``provenance["units"]``
    cfframe's unit attributes."""
    with h5py.File(path, "r") as f:
        header = {k: plain_attribute(v) for k, v in f["Header"].attrs.items()}
        g = f["PartType0"]
        raw = {k: g[k][()] for k in g}
        prov = read_provenance(f) if "Provenance" in f else {}
        root = {k: plain_attribute(v) for k, v in f.attrs.items()}
        layout = read_tree(f["Layout"]) if "Layout" in f else None
    if "CfframeSnapshotFormat" in header:
        data = _stored_data(raw, header)
        if "UnitSystem" in root:
            prov["units"] = {k: root[k] for k in Units().as_attrs() if k in root}
    else:
        data = raw
    n = len(data["ParticleIDs"])
    state = ParticleState(ids=data["ParticleIDs"], positions=data["Coordinates"],
                          u_tilde=data.get("SpecificMomentum", np.zeros((n, 3))),
                          masses=data["Masses"], smoothing_length=data["SmoothingLength"],
                          entropy=data.get("Entropy", np.zeros(n)))
    return Snapshot(time=float(header["Time"]), step=int(header.get("Step", 0)), state=state,
                    data=data, header=header, provenance=prov, layout=layout)
