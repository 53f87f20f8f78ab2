"""Headline numbers with time-dependent entries as structured records.

An analysis' ``finish`` returns a dict that the run prints and stores in ``analysis.json``.
A number measured at some time goes into a list of records, the time a field of the
record, not part of a key name::

    "field_errors": [
      {"t": 100.321, "t_requested": 100.0, "label": "compare", "quantity": "lapse",
       "error_max": 0.00165, "error_rms": 0.00089},
      ...
    ]

:class:`Headline` is that dict; for code written against the former flat keys
(``lapse_error_max_t100.321``) it still answers ``headline["lapse_error_max_t100.321"]``
and ``.get`` with the record's value (those keys are not stored, listed or written).
:class:`Records` is a list that prints one compact line per record (``cfframe run``
prints the headline with ``str``).  :func:`flat_numbers` turns a headline (or a loaded
analysis.json) into one flat table of numbers with stable names, for tables over runs.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Headline", "Records", "time_record", "flat_numbers"]


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


class Records(list):
    """A list of dict records; ``str`` gives one ``k=v`` group per record."""

    def __str__(self) -> str:
        return "; ".join(", ".join(f"{k}={_fmt(v)}" for k, v in r.items()) for r in self)


def time_record(t: float, **fields) -> dict[str, Any]:
    """A record measured at time ``t`` (``{"t": t, **fields}``)."""
    return {"t": float(t), **fields}


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def flat_numbers(headline: dict[str, Any]) -> dict[str, float]:
    """One flat ``{name: number}`` table of a headline (or a loaded analysis.json), for
    tables over many runs (a sweep's columns).

    Top-level numbers (and booleans) as they are; every record of a record list becomes
    ``<quantity>_<field>_t<t_requested>`` for each numeric field (``<list>_<field>_...``
    without a ``quantity``; the record's ``t`` when it has no ``t_requested``), so that
    ``field_errors`` gives ``lapse_error_max_t0``, ``lapse_error_max_t100``: the requested
    time, the same in every run whatever its time steps.  Strings are left out.
    """
    out: dict[str, float] = {}
    for key, value in headline.items():
        if _is_number(value) or isinstance(value, bool):
            out[key] = float(value)
            continue
        if not (isinstance(value, list) and value and all(isinstance(r, dict) for r in value)):
            continue
        for rec in value:
            when = rec.get("t_requested", rec.get("t"))
            stem = str(rec.get("quantity", key))
            tag = f"_t{float(when):g}" if _is_number(when) else ""
            for field, v in rec.items():
                if field in ("t", "t_requested") or not _is_number(v):
                    continue
                out[f"{stem}_{field}{tag}"] = float(v)
    return out


class Headline(dict):
    """The headline dict, with read-only aliases for former flat key names.

    ``alias(old_key, value)`` makes ``headline[old_key]`` and ``headline.get(old_key)``
    answer ``value``; aliases are not keys (not iterated, not in ``len``, not written to
    analysis.json).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._aliases: dict[str, Any] = {}

    def alias(self, key: str, value) -> None:
        self._aliases[key] = value

    def __missing__(self, key):
        try:
            return self._aliases[key]
        except KeyError:
            raise KeyError(key) from None

    def get(self, key, default=None):
        if dict.__contains__(self, key):
            return dict.__getitem__(self, key)
        return self._aliases.get(key, default)

    @property
    def aliases(self) -> dict[str, Any]:
        """The former flat keys and their values (for migration)."""
        return dict(self._aliases)
