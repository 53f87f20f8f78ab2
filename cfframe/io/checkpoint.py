"""Checkpoints: every piece of state that shapes the future, written atomically.

Layout: ``/run`` attributes (time, step, previous dt, output counters), ``/particles``
(the :class:`~cfframe.interfaces.ParticleState` in storage order), ``/hydro``,
``/backreaction``, ``/analysis``, ``/metric`` (the solver's warm-start state),
``/metric_at_particles`` (the previous metric at the particles, used for the pressure of
the next step), ``/timeseries`` (all rows so far) and ``/Provenance``.  Nested dicts of
arrays and scalars are stored as groups, datasets and attributes, so they round-trip
exactly (bit for bit).
"""

from __future__ import annotations

import json
from typing import Any

import h5py
import numpy as np

from .atomic import atomic_h5
from .provenance import jsonable, read_provenance, write_provenance

__all__ = ["write_checkpoint", "read_checkpoint", "write_tree", "read_tree"]


def write_tree(group: h5py.Group, tree: dict[str, Any]) -> None:
    """Store a nested dict: arrays as datasets, dicts as groups, scalars/strings as attrs."""
    for key, value in tree.items():
        if value is None:
            group.attrs[f"none:{key}"] = 1
        elif isinstance(value, dict):
            write_tree(group.create_group(key), value)
        elif isinstance(value, np.ndarray):
            group.create_dataset(key, data=value)
        elif isinstance(value, (list, tuple)) and value and all(
                isinstance(v, np.ndarray) for v in value):
            sub = group.create_group(key)
            sub.attrs["list_len"] = len(value)
            for i, v in enumerate(value):
                sub.create_dataset(str(i), data=v)
        elif isinstance(value, str):
            group.attrs[key] = str(value)  # a plain str: h5py takes no str subclass (enums)
        elif isinstance(value, (bool, int, float, np.integer, np.floating, np.bool_)):
            group.attrs[key] = value
        else:
            group.attrs[f"json:{key}"] = json.dumps(jsonable(value))


def read_tree(group: h5py.Group) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in group.attrs.items():
        if key.startswith("none:"):
            out[key[5:]] = None
        elif key.startswith("json:"):
            out[key[5:]] = json.loads(value)
        elif key == "list_len":
            continue
        else:
            out[key] = value.decode() if isinstance(value, bytes) else (
                value.item() if isinstance(value, np.generic) else value)
    for key, item in group.items():
        if isinstance(item, h5py.Group):
            if "list_len" in item.attrs:
                out[key] = [item[str(i)][()] for i in range(int(item.attrs["list_len"]))]
            else:
                out[key] = read_tree(item)
        else:
            out[key] = item[()]
    return out


def write_checkpoint(path, tree: dict[str, Any], provenance: dict[str, Any]) -> None:
    with atomic_h5(path) as f:
        write_tree(f, tree)
        write_provenance(f, provenance)


def read_checkpoint(path) -> tuple[dict[str, Any], dict[str, Any]]:
    with h5py.File(path, "r") as f:
        prov = read_provenance(f)
        tree = read_tree(f)
    tree.pop("Provenance", None)
    tree.pop("Units", None)
    return tree, prov
