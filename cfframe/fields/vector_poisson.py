"""Vector Poisson equation of the shift (Eq. 18) by four scalar Poisson solves, for any
discretization.

The operator of Eq. (18), ``Lap N^i + (1/3) d_i d_j N^j = S^i``, is inverted with

    N^i = W^i - (1/8) d_i (chi + x_k W^k),    Lap W^i = S^i,    Lap chi = -x_k S^k.

Proof: ``Lap(x_k W^k) = 2 d_k W^k + x_k S^k``, so ``Lap(chi + x_k W^k) = 2 d_k W^k``;
then ``Lap N^i = S^i - (1/4) d_i d_k W^k`` and ``d_j N^j = (3/4) d_k W^k``, whose
gradient over 3 cancels the extra term (checked symbolically in
``tests/test_fields_vector_poisson.py``).  All four fields decay at infinity when S does.

The non-decaying product x_k W^k is never formed: ``d_i(x_k W^k) = W^i + x_k d_i W^k``.
x is measured from the discretization's ``center``; any origin gives the same N.  A
discretization that declares ``has_vector_poisson`` provides ``solve_vector_poisson``
itself (e.g. a faster coupled solve); it is then used instead.
"""

from __future__ import annotations

import numpy as np

from ..records import Symmetry

__all__ = ["solve_vector_poisson", "vector_kwargs", "apply_vector_operator"]


def vector_kwargs(disc) -> dict:
    """Keyword telling a discretization that a batch holds Cartesian vectors.

    Only passed when the discretization assumes a symmetry (the z components are odd
    under equatorial symmetry; vectors are radial under spherical symmetry); without a
    symmetry the representation of a vector component is that of a scalar.
    """
    return {"vector": True} if Symmetry.of(disc.symmetry).mirror else {}


def _center(disc) -> np.ndarray:
    return np.asarray(disc.center, dtype=float).reshape(3)


def solve_vector_poisson(disc, source) -> np.ndarray:
    """Solve ``Lap N^i + (1/3) d_i d_j N^j = S^i``, N -> 0 at infinity.

    Parameters
    ----------
    disc : a :class:`cfframe.interfaces.Discretization`
    source : (3, q) Cartesian components S^i at the nodes (or (3k, q): k vectors)

    Returns
    -------
    (3, q) or (3k, q) N^i at the nodes
    """
    src = np.asarray(source, dtype=float)
    if src.ndim != 2 or src.shape[0] % 3:
        raise ValueError(f"solve_vector_poisson: source must have shape (3k, q), got {src.shape}")
    if disc.has_vector_poisson:
        return disc.solve_vector_poisson(src)
    vec = vector_kwargs(disc)
    x = disc.nodes - _center(disc)  # (q, 3)
    k = src.shape[0] // 3
    # the 3k scalar solves of W and the k solves of chi, batched
    W = disc.solve_poisson(src, **vec)  # (3k, q)
    xs = np.einsum("qi,kiq->kq", x, src.reshape(k, 3, -1))  # x_k S^k
    chi = disc.solve_poisson(-xs)  # (k, q)
    dW = disc.gradient(W, **vec).reshape(k, 3, -1, 3)  # [v, comp, q, i] = d_i W^comp
    dchi = disc.gradient(chi)  # (k, q, 3)
    # d_i (x_k W^k) = W^i + x_k d_i W^k
    d_xw = W.reshape(k, 3, -1).transpose(0, 2, 1) + np.einsum("qc,vcqi->vqi", x, dW)
    N = W.reshape(k, 3, -1) - 0.125 * (dchi + d_xw).transpose(0, 2, 1)
    return N.reshape(3 * k, -1)


def apply_vector_operator(disc, field) -> np.ndarray:
    """``Lap N^i + (1/3) d_i d_j N^j`` at the nodes from two gradient passes (for checks).

    Only for a discretization without symmetry: the derivative fields d_i N^j are neither
    scalars nor vectors under a reflection.
    """
    if Symmetry.of(disc.symmetry).mirror:
        raise NotImplementedError("apply_vector_operator: use a discretization without symmetry")
    N = np.asarray(field, dtype=float)
    dN = disc.gradient(N)  # (3, q, 3): [j, q, i] = d_i N^j
    div = np.einsum("jqj->q", dN)
    lap = np.empty_like(N)
    for j in range(3):
        dd = disc.gradient(dN[j].T)  # (3, q, 3): [i, q, l] = d_l d_i N^j
        lap[j] = dd[0, :, 0] + dd[1, :, 1] + dd[2, :, 2]
    return lap + disc.gradient(div).T / 3.0
