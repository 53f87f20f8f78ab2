"""The CF metric returned by the core iteration: primitive fields -> N, A, N^i at points.

A :class:`CFMetric` holds one or more *expansions* of the primitive fields of its
formulation, each a :class:`~cfframe.interfaces.FieldEvaluator` of five rows
``(f1, f2, N^x, N^y, N^z)``:

=============  =========================  =====================================
formulation    f1, f2                     metric
=============  =========================  =====================================
``nu_beta``    nu = ln N, beta = ln(A N)  N = e^nu, A = e^(beta - nu)
``psi``        psi - 1, N psi - 1          A = psi^2, N = (N psi) / psi
=============  =========================  =====================================

The expansions are summed (a binary's field is the sum of two "auto" parts, each on its
star's domain set), then converted with their gradients into :class:`MetricAtPoints`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..interfaces import FieldEvaluator, Metric, MetricAtPoints, SolveRecord

__all__ = ["CFMetric", "CFWarmStart", "CFWarmStartPart", "metric_from_primitives",
           "primitives_from_metric"]


def metric_from_primitives(formulation: str, values, gradients) -> MetricAtPoints:
    """N, A, N^i and first derivatives from the primitive fields ``(5, m)`` and their
    gradients ``(5, m, 3)``."""
    f1, f2 = values[0], values[1]
    g1, g2 = gradients[0], gradients[1]
    if formulation == "nu_beta":
        N = np.exp(f1)
        A = np.exp(f2 - f1)
        dN = N[:, None] * g1
        dA = A[:, None] * (g2 - g1)
    elif formulation == "psi":
        psi = 1.0 + f1
        npsi = 1.0 + f2
        N = npsi / psi
        A = psi * psi
        dN = g2 / psi[:, None] - (npsi / psi**2)[:, None] * g1
        dA = (2.0 * psi)[:, None] * g1
    else:
        raise ValueError(f"formulation = {formulation!r}: allowed values are 'nu_beta', 'psi'")
    shift = np.ascontiguousarray(values[2:5].T)
    d_shift = np.ascontiguousarray(np.transpose(gradients[2:5], (1, 2, 0)))  # [a, i, j]
    return MetricAtPoints(N, A, shift, dN, dA, d_shift)


def primitives_from_metric(formulation: str, lapse, conformal_factor, shift) -> np.ndarray:
    """Inverse of :func:`metric_from_primitives` for the values: (5, m)."""
    N = np.asarray(lapse, dtype=float)
    A = np.asarray(conformal_factor, dtype=float)
    if formulation == "nu_beta":
        f1, f2 = np.log(N), np.log(A * N)
    elif formulation == "psi":
        psi = np.sqrt(A)
        f1, f2 = psi - 1.0, N * psi - 1.0
    else:
        raise ValueError(f"formulation = {formulation!r}: allowed values are 'nu_beta', 'psi'")
    return np.concatenate([f1[None], f2[None], np.asarray(shift, dtype=float).T], axis=0)


@dataclass(frozen=True)
class CFWarmStartPart:
    """One domain set's own part of a solve over several sets: its nodes, its primitive
    values there and its expansion (evaluated at new nodes when the set moved)."""

    nodes: np.ndarray
    values: np.ndarray  # (5, q_i)
    expansion: FieldEvaluator


@dataclass(frozen=True)
class CFWarmStart:
    """What a later solve starts from: primitive node values on the old nodes, and the
    metric itself (evaluated at new nodes when the domains moved).  For a solve over
    several domain sets ``nodes`` and ``values`` are those of all sets one after the
    other and ``parts`` holds each set's own part; a single set has no parts."""

    formulation: str
    nodes: np.ndarray
    values: np.ndarray  # (5, q)
    metric: CFMetric
    parts: tuple[CFWarmStartPart, ...] = ()


class CFMetric(Metric):
    """The CF metric as the sum of expansions of the primitive fields (module docstring).

    Parameters
    ----------
    expansions : FieldEvaluator or list of them, each of the five primitive rows
    formulation : "nu_beta" or "psi"
    record : the :class:`SolveRecord` of the solve
    globals : global quantities (keys documented in :class:`cfframe.interfaces.Metric`)
    nodes, node_values : the solve's nodes and primitive values there (warm start, state)
    state : what :meth:`to_state` returns (the solver rebuilds the metric from it)
    parts : for several domain sets, each set's own part (:class:`CFWarmStartPart`)
    """

    def __init__(self, expansions, formulation: str, record: SolveRecord,
                 globals: dict[str, Any] | None = None, *, nodes=None, node_values=None,
                 state: dict[str, Any] | None = None, parts=()):
        if isinstance(expansions, FieldEvaluator):
            expansions = [expansions]
        self.expansions = list(expansions)
        if not self.expansions:
            raise ValueError("CFMetric needs at least one expansion")
        self.formulation = formulation
        self.record = record
        self.globals = dict(globals or {})
        self._nodes = None if nodes is None else np.asarray(nodes)
        self._node_values = None if node_values is None else np.asarray(node_values)
        self._state = state
        self.parts = tuple(parts)

    def primitives(self, points, gradient: bool = True):
        """Summed primitive fields (5, m) and gradients (5, m, 3) at ``points``."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        v, g = self.expansions[0].evaluate(pts, gradient)
        v = np.array(v, dtype=float)
        g = None if g is None else np.array(g, dtype=float)
        for e in self.expansions[1:]:
            dv, dg = e.evaluate(pts, gradient)
            v += dv
            if gradient:
                g += dg
        return v, g

    def at(self, points) -> MetricAtPoints:
        v, g = self.primitives(points, True)
        out = metric_from_primitives(self.formulation, v, g)
        bad = ~(np.isfinite(out.lapse) & np.isfinite(out.conformal_factor)
                & (out.lapse > 0) & (out.conformal_factor > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"CFMetric.at: lapse {out.lapse[i]!r} / conformal factor "
                             f"{out.conformal_factor[i]!r} at point {i} are not finite positive")
        return out

    def warm_start(self) -> CFWarmStart | None:
        if self._nodes is None or self._node_values is None:
            return None
        return CFWarmStart(self.formulation, self._nodes, self._node_values, self, self.parts)

    def to_state(self) -> dict[str, Any] | None:
        """The solver-provided state (nodes, primitive values, discretization description),
        from which the solver's ``metric_from_state`` rebuilds this metric exactly."""
        if self._state is None:
            return None
        return dict(self._state)
