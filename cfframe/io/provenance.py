"""How an output was made: scene text, components with versions and options, units."""

from __future__ import annotations

import json
import platform
from typing import Any

import numpy as np

__all__ = ["write_provenance", "read_provenance", "jsonable", "plain_attribute",
           "plain_attributes"]


def jsonable(obj: Any):
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, float) and obj != obj:
        return None
    return obj


def write_provenance(h5file, provenance: dict[str, Any]) -> None:
    """Write ``/Provenance`` (attributes) and ``/Units`` into an open HDF5 file."""
    g = h5file.require_group("Provenance")
    g.attrs["scene_toml"] = provenance.get("scene_toml", "")
    g.attrs["scene_resolved_toml"] = provenance.get("scene_resolved_toml", "")
    g.attrs["scene_source"] = provenance.get("scene_source", "")
    g.attrs["preset"] = provenance.get("preset") or ""
    g.attrs["overrides"] = json.dumps(list(provenance.get("overrides", ())))
    g.attrs["components"] = json.dumps(jsonable(provenance.get("components", {})))
    g.attrs["versions"] = json.dumps(jsonable(provenance.get("versions", {})))
    g.attrs["initial_data"] = json.dumps(jsonable(provenance.get("initial_data", {})))
    g.attrs["python"] = platform.python_version()
    u = h5file.require_group("Units")
    for k, v in provenance.get("units", {}).items():
        u.attrs[k] = v
        h5file.attrs[k] = v


def plain_attribute(value):
    """An HDF5 attribute as Python sees it: str for (numpy) bytes, the element of a
    one-element array (SWIFT writes header scalars so), a Python number for a numpy
    scalar; anything else (arrays) unchanged."""
    import numpy as np

    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.reshape(-1)[0]
    if isinstance(value, bytes | np.bytes_):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def plain_attributes(obj) -> dict[str, Any]:
    """Every attribute of an HDF5 object through :func:`plain_attribute`."""
    return {k: plain_attribute(v) for k, v in obj.attrs.items()}


def read_provenance(h5file) -> dict[str, Any]:
    g = h5file["Provenance"]
    out = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in g.attrs.items()}
    for k in ("components", "versions", "overrides", "initial_data"):
        if k in out:
            out[k] = json.loads(out[k])
    out["units"] = dict(h5file["Units"].attrs) if "Units" in h5file else {}
    return out
