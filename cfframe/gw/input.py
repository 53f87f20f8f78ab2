"""The GW analysis' input: the quadrupole entries of a run's ``timeseries.h5``.

:func:`read_gw_input` reads ``t``, ``quadrupole_dot`` (n, 3, 3) (and ``quadrupole``,
``omega`` if present) and the unit system into a :class:`GWInput`, with one-line errors
naming the file and the missing or malformed dataset.  (``cfframe.gw`` also exports
them under their former names ``TimeSeries`` and ``read_timeseries``, which are not
:mod:`cfframe.io.timeseries`'s.)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..units import Units

__all__ = ["GWInput", "read_gw_input"]


@dataclass
class GWInput:
    """The quadrupole entries of a run's ``timeseries.h5`` (datasets at the root).

    What the GW analysis reads of a run (typed, checked, with the unit system); not
    :class:`cfframe.io.TimeSeries`, the run loop's in-memory series, nor the plain
    dict of every dataset that :func:`cfframe.io.read_timeseries` returns.
    """

    path: Path
    t: np.ndarray
    quadrupole_dot: np.ndarray
    quadrupole: np.ndarray | None
    omega: np.ndarray | None
    units: Units
    attrs: dict[str, Any]
    #: the run's ``/Provenance`` initial-data record (kind, options, info), {} if absent
    initial_data: dict[str, Any] = field(default_factory=dict)


def read_gw_input(path) -> GWInput:
    """Read ``t``, ``quadrupole_dot`` (and ``quadrupole``, ``omega`` if present) and the
    unit attributes (``UnitMass_in_Msun``, :meth:`cfframe.units.Units.as_attrs`).

    Raises ``FileNotFoundError`` or ``ValueError`` with one line naming the file and the
    missing or malformed dataset.
    """
    import h5py

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with h5py.File(path, "r") as h5:
        for name in ("t", "quadrupole_dot"):
            if name not in h5:
                raise ValueError(f"{path}: no dataset {name!r}")
        t = np.asarray(h5["t"][...], dtype=float).reshape(-1)
        qd = np.asarray(h5["quadrupole_dot"][...], dtype=float)
        if qd.ndim != 3 or qd.shape[1:] != (3, 3) or qd.shape[0] != t.shape[0]:
            raise ValueError(f"{path}: quadrupole_dot has shape {qd.shape}, expected "
                             f"({t.shape[0]}, 3, 3)")
        q = np.asarray(h5["quadrupole"][...], dtype=float) if "quadrupole" in h5 else None
        om = np.asarray(h5["omega"][...], dtype=float) if "omega" in h5 else None
        attrs = {k: (v.item() if hasattr(v, "item") and np.ndim(v) == 0 else v)
                 for k, v in h5.attrs.items()}
        initial_data: dict[str, Any] = {}
        prov = h5.get("Provenance")
        if prov is not None and "initial_data" in prov.attrs:
            try:
                raw = prov.attrs["initial_data"]
                initial_data = json.loads(raw.decode() if isinstance(raw, bytes) else raw) or {}
            except (TypeError, ValueError):
                initial_data = {}
    if "UnitMass_in_Msun" not in attrs:
        raise ValueError(f"{path}: no root attribute 'UnitMass_in_Msun' (the unit system)")
    return GWInput(path, t, qd, q, om, Units(float(attrs["UnitMass_in_Msun"])), attrs,
                   initial_data if isinstance(initial_data, dict) else {})
