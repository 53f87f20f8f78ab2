"""Checkpoints: every piece of state that shapes the future, written atomically.

Layout: ``/run`` attributes (time, step, previous dt, output counters), ``/particles``
(the :class:`~cfframe.interfaces.ParticleState` in storage order), ``/hydro``,
``/backreaction``, ``/analysis``, ``/metric`` (the solver's warm-start state),
``/metric_at_particles`` (the previous metric at the particles, used for the pressure of
the next step), ``/timeseries`` (all rows so far) and ``/Provenance``.  Nested dicts of
arrays and scalars are stored as groups, datasets and attributes, so they round-trip
exactly (bit for bit).

The root attribute ``sha256`` is a digest of every dataset (path, dtype, shape, bytes) and
every attribute (name, value) in the file; :func:`read_checkpoint` recomputes it and
refuses a file whose contents do not match, as it refuses a truncated, empty or non-HDF5
file or one without the groups a resume needs (:class:`~cfframe.errors.CheckpointError`,
exit code 2, one line).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..errors import CheckpointError
from .atomic import atomic_h5
from .provenance import jsonable, read_provenance, write_provenance

__all__ = ["write_checkpoint", "read_checkpoint", "write_tree", "read_tree", "file_digest",
           "REQUIRED_GROUPS"]

#: the groups without which a checkpoint cannot be resumed
REQUIRED_GROUPS = ("run", "particles", "metric_at_particles", "Provenance")
_DIGEST_ATTR = "sha256"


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


def _hash_attrs(h, name: str, attrs) -> None:
    for key in sorted(attrs.keys()):
        if name == "/" and key == _DIGEST_ATTR:
            continue
        value = np.asarray(attrs[key])
        h.update(f"@{name}:{key}:{value.dtype.str}:{value.shape}".encode())
        h.update(value.tobytes() if value.dtype.kind != "O" else
                 "\x00".join(map(str, value.ravel().tolist())).encode())


def file_digest(f: h5py.File) -> str:
    """SHA-256 of every dataset and attribute of an open HDF5 file, in sorted path order
    (the file's own ``sha256`` attribute excluded)."""
    h = hashlib.sha256()
    names: list[str] = []
    f.visit(names.append)
    _hash_attrs(h, "/", f.attrs)
    for name in sorted(names):
        obj = f[name]
        _hash_attrs(h, name, obj.attrs)
        if isinstance(obj, h5py.Dataset):
            data = np.asarray(obj[()])
            h.update(f"#{name}:{data.dtype.str}:{data.shape}".encode())
            h.update(data.tobytes() if data.dtype.kind != "O" else
                     "\x00".join(map(str, data.ravel().tolist())).encode())
    return h.hexdigest()


def write_checkpoint(path, tree: dict[str, Any], provenance: dict[str, Any]) -> None:
    """Write a checkpoint atomically (a failed write -- a full disk -- leaves the previous
    one whole: :class:`~cfframe.errors.OutputWriteError`)."""
    with atomic_h5(path, "the checkpoint") as f:
        write_tree(f, tree)
        write_provenance(f, provenance)
        f.flush()
        f.attrs[_DIGEST_ATTR] = file_digest(f)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def read_checkpoint(path, *, verify: bool = True) -> tuple[dict[str, Any], dict[str, Any]]:
    """The checkpoint's tree and provenance; :class:`~cfframe.errors.CheckpointError` for a
    file that is not a whole, unaltered checkpoint.  ``tree["_verified"]`` says whether a
    stored checksum was checked (False for a checkpoint written before checksums)."""
    path = Path(path)
    where = f"checkpoint {str(path)!r}"
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise CheckpointError(f"{where} cannot be read: {exc.strerror or exc}") from None
    if size == 0:
        raise CheckpointError(f"{where} is empty (0 bytes); it cannot be resumed from "
                              "(rerun without --resume, with --overwrite)")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise CheckpointError(f"{where} is not a readable HDF5 file (truncated or corrupt: "
                              f"{_first_line(exc)}); it cannot be resumed from") from None
    try:
        with f:
            missing = [g for g in REQUIRED_GROUPS if g not in f]
            if missing:
                raise CheckpointError(f"{where} has no group /{missing[0]}; it is not a "
                                      "complete cfframe checkpoint")
            stored = f.attrs.get(_DIGEST_ATTR)
            verified = False
            if verify and stored is not None:
                stored = stored.decode() if isinstance(stored, bytes) else str(stored)
                actual = file_digest(f)
                if actual != stored:
                    raise CheckpointError(f"{where}: checksum mismatch (stored sha256 "
                                          f"{stored[:12]}..., contents {actual[:12]}...): the "
                                          "file was altered or damaged after it was written")
                verified = True
            prov = read_provenance(f)
            tree = read_tree(f)
    except CheckpointError:
        raise
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
        raise CheckpointError(f"{where} is damaged ({type(exc).__name__}: "
                              f"{_first_line(exc)}); it cannot be resumed from") from None
    tree.pop("Provenance", None)
    tree.pop("Units", None)
    tree.pop(_DIGEST_ATTR, None)
    tree["_verified"] = verified
    return tree, prov
