"""Fixed-point acceleration of the CF iteration: plain under-relaxation and Anderson mixing.

The CF iteration is a fixed point ``x = G(x)`` (G: sources from the current fields, then
the Poisson solves).  Plain relaxation takes ``x <- x + w (G(x) - x)``.  Anderson mixing
(Anderson 1965; Walker & Ni 2011, SIAM J. Numer. Anal. 49, 1715) keeps the last ``depth``
differences of x and of the residual f = G(x) - x, finds the combination gamma that
minimises the (weighted) residual ``|| f_k - dF gamma ||`` and steps to

    x_{k+1} = x_k + beta f_k - (dX + beta dF) gamma.

Weights put every field on the same footing (each block divided by its magnitude).  The
history is restarted when the least-squares problem becomes ill-conditioned or the
residual grows by more than a factor 10 (documented safeguards; the Gram matrix of
the weighted residual differences must have condition number below 1e12); it is never carried
from one solve to the next.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Relaxation", "Anderson", "make_accelerator"]


class Relaxation:
    """x <- x + w (G(x) - x)."""

    name = "relaxation"
    #: Relaxation never restarts (the solve record reports the count for every method).
    restarts = 0

    def __init__(self, factor: float):
        self.factor = float(factor)

    def step(self, x, gx, weights=None):
        return x + self.factor * (gx - x)


class Anderson:
    """Anderson mixing of depth ``depth`` with mixing factor ``beta``."""

    name = "anderson"

    def __init__(self, depth: int, beta: float = 1.0, cond_max: float = 1e12):
        self.depth, self.beta, self.cond_max = int(depth), float(beta), float(cond_max)
        self.restarts = 0
        self._reset()

    def _reset(self):
        self._x = None
        self._f = None
        self._fnorm = None
        self._w = None
        self._hist = None  # (3, depth, n): dX, dF, weighted dF; rows in insertion order
        self._count = 0

    def step(self, x, gx, weights=None):
        """The next iterate from x and G(x).  ``weights`` (per unknown) are taken at the
        first step after a (re)start and kept, so that stored differences stay valid."""
        f = gx - x
        if self._w is None:
            self._w = np.ones_like(x) if weights is None else np.array(weights, dtype=float)
        w = self._w
        fw = f * w
        fnorm = float(np.sqrt(fw @ fw))
        if self._fnorm is not None and fnorm > 10.0 * self._fnorm:
            self.restarts += 1
            self._reset()
            self._w = w
        if self._x is not None:
            if self._hist is None:
                self._hist = np.empty((3, self.depth, x.size))
            if self._count == self.depth:  # drop the oldest row
                self._hist[:, :-1] = self._hist[:, 1:]
                self._count -= 1
            row = self._hist[:, self._count]
            np.subtract(x, self._x, out=row[0])
            np.subtract(f, self._f, out=row[1])
            np.multiply(row[1], w, out=row[2])
            self._count += 1
        self._x, self._f, self._fnorm = x, f, fnorm
        while self._count:
            dFw = self._hist[2, :self._count]
            G = dFw @ dFw.T
            ev = np.linalg.eigvalsh(G)
            if ev[0] > ev[-1] / self.cond_max:
                break
            # ill-conditioned: drop the oldest difference
            self._hist[:, :self._count - 1] = self._hist[:, 1:self._count]
            self._count -= 1
        if not self._count:
            return x + self.beta * f
        k = self._count
        gamma = np.linalg.solve(G, self._hist[2, :k] @ fw)
        return x + self.beta * f - gamma @ (self._hist[0, :k] + self.beta * self._hist[1, :k])


def make_accelerator(options):
    """The accelerator named by ``options.acceleration`` (:class:`CFIterationOptions`)."""
    if options.acceleration == "anderson":
        return Anderson(options.anderson_depth, options.anderson_mixing)
    if options.acceleration == "relaxation":
        return Relaxation(options.relaxation)
    raise ValueError(f"acceleration = {options.acceleration!r}: allowed values are "
                     f"'anderson', 'relaxation'")
