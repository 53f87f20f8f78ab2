"""Combining field evaluators: stacking rows, summing expansions (a binary's two parts)."""

from __future__ import annotations

import numpy as np

from ..interfaces import FieldEvaluator

__all__ = ["StackedEvaluator", "stack_evaluators", "SummedEvaluator", "ZeroEvaluator"]


class StackedEvaluator(FieldEvaluator):
    """The rows of several evaluators, one after the other."""

    def __init__(self, evaluators):
        self.parts = list(evaluators)

    def evaluate(self, points, gradient: bool = True):
        vals, grads = zip(*(e.evaluate(points, gradient) for e in self.parts))
        v = np.concatenate([np.atleast_2d(a) for a in vals], axis=0)
        g = None
        if gradient:
            g = np.concatenate([a.reshape(-1, *a.shape[-2:]) for a in grads], axis=0)
        return v, g


def stack_evaluators(evaluators) -> FieldEvaluator:
    """One evaluator for the rows of ``evaluators`` (merged into a single pass over the
    points when their class implements :meth:`FieldEvaluator.concat`, e.g. the spectral
    evaluator)."""
    evaluators = list(evaluators)
    if len(evaluators) == 1:
        return evaluators[0]
    cls = type(evaluators[0])
    if all(type(e) is cls for e in evaluators):
        merged = cls.concat(evaluators)
        if merged is not None:
            return merged
    return StackedEvaluator(evaluators)


class SummedEvaluator(FieldEvaluator):
    """The sum of several expansions of the same fields (e.g. the "auto" parts of the two
    stars of a binary, each on its own domain set): values and gradients add."""

    def __init__(self, evaluators):
        self.parts = list(evaluators)
        if not self.parts:
            raise ValueError("SummedEvaluator needs at least one evaluator")

    def evaluate(self, points, gradient: bool = True):
        v, g = self.parts[0].evaluate(points, gradient)
        v = np.array(v, dtype=float)
        g = None if g is None else np.array(g, dtype=float)
        for e in self.parts[1:]:
            dv, dg = e.evaluate(points, gradient)
            v += dv
            if gradient:
                g += dg
        return v, g


class ZeroEvaluator(FieldEvaluator):
    """``k`` fields that are identically zero (e.g. the shift of a static star)."""

    def __init__(self, k: int):
        self.k = int(k)

    def evaluate(self, points, gradient: bool = True):
        m = np.asarray(points).reshape(-1, 3).shape[0]
        return np.zeros((self.k, m)), (np.zeros((self.k, m, 3)) if gradient else None)
