"""yt frontend for cfframe snapshots (entry point group ``yt.frontends``).

A cfframe snapshot is a SWIFT file (:mod:`cfframe.io.snapshots`), and yt's SWIFT frontend
opens it -- except that it converts SWIFT's one-element header and unit arrays with
``float()`` and ``int()``, which NumPy 2.4 refuses for arrays, and that it takes
``SmoothingLengths`` (SWIFT's h) for the radius of the kernel's support.  This subclass,
which yt picks for cfframe snapshots (``/Header`` attribute ``CfframeSnapshotFormat``) as
the more specialised of the two, reads the header with those arrays as scalars, smooths
with the support radius ``SmoothingLength`` (H = 2h, cubic spline) and knows the units of
cfframe's fields (``RestFrameDensities`` is the field ``rest_frame_density`` in g/cm^3,
``Pressures`` ``pressure``, ...).

Nothing of cfframe beyond this module is imported when yt loads it (yt loads every
registered frontend on each ``yt.load``).
"""

from __future__ import annotations

import numpy as np
from yt.frontends.swift.data_structures import SwiftDataset
from yt.frontends.swift.fields import SwiftFieldInfo
from yt.frontends.swift.io import IOHandlerSwift
from yt.utilities.on_demand_imports import _h5py as h5py

__all__ = ["CfframeSnapshotDataset", "CfframeFieldInfo", "IOHandlerCfframe"]

_MARKER = "CfframeSnapshotFormat"

#: cfframe's per-particle datasets yt does not know, with their units and yt aliases
_CFFRAME_FIELDS = (
    ("RestFrameDensities", ("code_mass / code_length**3", ["rest_frame_density"], None)),
    ("Pressures", ("code_mass / (code_length * code_time**2)", ["pressure"], None)),
    ("SpecificMomentum", ("code_velocity", [], None)),
    ("LorentzFactor", ("", ["lorentz_factor"], None)),
    ("Lapse", ("", ["lapse"], None)),
    ("ConformalFactor", ("", ["conformal_factor"], None)),
    ("Shift", ("code_velocity", [], None)),
    ("SmoothingLengths", ("code_length", [], None)),  # SWIFT's h; yt smooths with H
)
_GAS_ALIASES = ("rest_frame_density", "pressure", "lorentz_factor", "lapse",
                "conformal_factor")
_HIDDEN = {"Density", "Pressure", "Entropy"}  # GADGET-name links of Densities, ...


class CfframeFieldInfo(SwiftFieldInfo):
    def __init__(self, ds, field_list, slice_info=None):
        super().__init__(ds, field_list, slice_info)
        mine = {name for name, _ in _CFFRAME_FIELDS}
        self.known_particle_fields = tuple(
            f for f in self.known_particle_fields if f[0] not in mine) + _CFFRAME_FIELDS

    def setup_gas_particle_fields(self, ptype):
        super().setup_gas_particle_fields(ptype)
        # cfframe's SPH fields as ("gas", name), smoothed like ("gas", "density")
        for name in _GAS_ALIASES:
            if (ptype, name) in self:
                self.alias(("gas", name), (ptype, name))


class IOHandlerCfframe(IOHandlerSwift):
    _dataset_type = "cfframe_swift"

    def _get_smoothing_length(self, sub_file, pdtype=None, pshape=None):
        """The kernel's radius of compact support H (``SmoothingLength``), yt's
        smoothing length."""
        si, ei = sub_file.start, sub_file.end
        with h5py.File(sub_file.filename, mode="r") as f:
            g = f[self.ds._sph_ptypes[0]]
            name = "SmoothingLength" if "SmoothingLength" in g else "SmoothingLengths"
            return g[name][si:ei, ...].astype("float64", copy=False)

    def _identify_fields(self, data_file):
        fields, extra = super()._identify_fields(data_file)
        return [f for f in fields if f[1] not in _HIDDEN], extra


def _scalar(value):
    if isinstance(value, np.ndarray) and value.shape == (1,):
        return value[0]
    return value


class CfframeSnapshotDataset(SwiftDataset):
    _field_info_class = CfframeFieldInfo
    _suffix = ".h5"
    #: cfframe's density is the plain kernel sum rho_*(x) = sum_b m_b W(x - x_b, h_b);
    #: without yt's (Shepard) normalisation a slice of ("gas", "density") is that sum
    _use_sph_normalization = False

    def __init__(self, filename, dataset_type="cfframe_swift", storage_filename=None,
                 units_override=None, unit_system="cgs", default_species_fields=None):
        super().__init__(filename, dataset_type=dataset_type,
                         storage_filename=storage_filename, units_override=units_override,
                         unit_system=unit_system, default_species_fields=default_species_fields)

    def _get_info_attributes(self, dataset):
        """SWIFT's one-element attribute arrays as scalars (BoxSize, Shift stay arrays)."""
        with h5py.File(self.filename, mode="r") as handle:
            return {k: _scalar(v) for k, v in handle[dataset].attrs.items()}

    @classmethod
    def _is_valid(cls, filename: str, *args, **kwargs) -> bool:
        if cls._missing_load_requirements():
            return False
        try:
            with h5py.File(filename, mode="r") as handle:
                return _MARKER in handle["Header"].attrs
        except Exception:  # not HDF5, no Header, a directory, ...
            return False
