"""Initial data against the run's declared symmetry (refused before anything is written).

A run declared ``equatorial`` or ``spherical`` solves less than the full problem: under a
mirror the stored particles are the z >= 0 half and every field is taken even (z
components of vectors odd) in z; under ``spherical`` only the radial part of u~ reaches
the shift source, vectors are forced radial, J and the rho_2 moment are set to zero and
the metric is centred at the origin.  Initial data that break the declared symmetry would
therefore run, quietly wrong (a rotating star declared spherical runs with no frame
dragging and J = 0).  :func:`check_symmetry` makes them an error instead: a one-line
:class:`~cfframe.errors.SceneError` (exit code 2) naming the particle id, or the moment,
and the property violated.

What is checked (each with a tolerance far above round-off and far below a violation that
matters):

* mirror (``equatorial`` and ``spherical``): every stored particle has z >= 0; the initial
  metric callable, if the builder gives one, is reflection-even -- N, A and the x, y
  components of N^i, d N and d A agree at (x, y, z) and (x, y, -z), the z components are
  odd, and d_i N^j has the parity of i times that of j (checked at up to
  :data:`METRIC_POINTS` particles and their mirror points).  Any set of z >= 0 particles
  defines reflection-symmetric matter (a particle in the plane with u~_z != 0 is a pair
  of half-mass images separating, which the mirror represents), so nothing more is asked
  of the particles.
* ``spherical``: the tangential part of u~ (|u~ x x^|) is below :data:`RADIAL_TOLERANCE`
  times max |u~| at every particle (rotation or any non-radial flow is refused); the
  centre of mass lies at the origin (within :data:`CENTRE_TOLERANCE` times the extent of
  the matter); the mass distribution is isotropic at l = 2 (the trace-free second moment
  sum m x^i x^j, over the traced one, below :data:`ANISOTROPY_TOLERANCE`: the HCP lattice
  of the built-in scenes stays below 0.013 at 300 particles, 1.3e-3 at 16 000, while a
  spheroid with axis ratio 0.9 reaches 0.045 and two separated stars order 0.5); and the
  initial metric is spherical about the origin (N and A unchanged under a rotation of the
  point, d N, d A and N^i radial).
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError
from ..records import MetricAtPoints, ParticleState, Symmetry

__all__ = ["check_symmetry", "RADIAL_TOLERANCE", "CENTRE_TOLERANCE", "ANISOTROPY_TOLERANCE",
           "METRIC_TOLERANCE", "METRIC_POINTS"]

#: largest tangential |u~ x x^| allowed under spherical symmetry, relative to max |u~|
RADIAL_TOLERANCE = 1e-8
#: largest distance of the centre of mass from the origin under spherical symmetry,
#: relative to the largest particle radius (below a smoothing length at any resolution)
CENTRE_TOLERANCE = 1e-3
#: largest trace-free second mass moment (relative to its trace) under spherical symmetry
ANISOTROPY_TOLERANCE = 0.05
#: largest mismatch of a metric quantity with its mirror (or rotated) value, relative to
#: the largest magnitude of that quantity at the points checked (plus 1e-14 absolute)
METRIC_TOLERANCE = 1e-9
#: metric values are compared at up to this many particles (evenly spaced in storage order)
METRIC_POINTS = 512

_CYCLE = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # a rotation by 2pi/3


def _fail(symmetry: Symmetry, what: str) -> None:
    raise SceneError(f"initial data break [run] symmetry = {symmetry.value!r}: {what}")


def check_symmetry(state: ParticleState, symmetry, metric=None) -> None:
    """Raise :class:`~cfframe.errors.SceneError` (one line) if the initial particles
    ``state`` or the initial metric callable ``metric`` (``points (m, 3) ->
    MetricAtPoints``, or None) break ``symmetry`` (a :class:`Symmetry` or its name)."""
    sym = Symmetry.of(symmetry)
    if not sym.mirror:
        return
    x = np.asarray(state.positions, dtype=float).reshape(-1, 3)
    u = np.asarray(state.u_tilde, dtype=float).reshape(-1, 3)
    m = np.asarray(state.masses, dtype=float).ravel()
    ids = np.asarray(state.ids)
    below = np.flatnonzero(x[:, 2] < 0)
    if len(below):
        i = int(below[0])
        _fail(sym, f"particle id {int(ids[i])} has z = {float(x[i, 2])!r} < 0 (under a mirror "
                   f"symmetry only the z >= 0 half is stored; {len(below)} particle(s))")
    if sym.spherical and len(x):
        _check_spherical_particles(sym, x, u, m, ids)
    if metric is not None and len(x):
        _check_metric(sym, metric, x, ids)


def _check_spherical_particles(sym, x, u, m, ids) -> None:
    r = np.linalg.norm(x, axis=1)
    umax = float(np.linalg.norm(u, axis=1).max())
    if umax > 0:
        with np.errstate(invalid="ignore", divide="ignore"):
            tangential = np.where(r > 0, np.linalg.norm(np.cross(u, x), axis=1)
                                  / np.where(r > 0, r, 1.0), 0.0) / umax
        i = int(np.argmax(tangential))
        if tangential[i] > RADIAL_TOLERANCE:
            _fail(sym, f"particle id {int(ids[i])} has a non-radial u~ (tangential part "
                       f"|u~ x x^| = {tangential[i]:.3g} max|u~|; rotation or any non-radial "
                       f"flow is dropped by a spherical run: no frame dragging, J = 0)")
    extent = float(r.max())
    com = (m[:, None] * x).sum(0) / m.sum()
    offset = float(np.hypot(com[0], com[1]))  # the mirror images put the centre at z = 0
    if offset > CENTRE_TOLERANCE * extent:
        _fail(sym, f"the centre of mass ({com[0]:.6g}, {com[1]:.6g}, 0) is off the origin "
                   f"by {offset:.3g} (> {CENTRE_TOLERANCE:g} x the extent {extent:.6g}; a "
                   f"spherical run centres the metric at the origin)")
    second = np.einsum("a,ai,aj->ij", m, x, x)
    second[0, 2] = second[2, 0] = second[1, 2] = second[2, 1] = 0.0  # odd in z: images cancel
    trace = float(np.trace(second))
    if trace > 0:
        q = (second - np.eye(3) * trace / 3.0) / trace
        aniso = float(np.abs(q).max())
        if aniso > ANISOTROPY_TOLERANCE:
            _fail(sym, f"the matter is anisotropic (trace-free second mass moment "
                       f"{aniso:.3g} of its trace, > {ANISOTROPY_TOLERANCE:g}; a spherical "
                       f"run keeps l = 0 only)")


def _metric_values(mt: MetricAtPoints) -> dict[str, np.ndarray]:
    return {f: np.asarray(getattr(mt, f), dtype=float) for f in
            ("lapse", "conformal_factor", "shift", "d_lapse", "d_conformal_factor", "d_shift")}


def _mismatch(a: np.ndarray, b: np.ndarray, reference=None) -> tuple[float, int]:
    """Largest |a - b| over the tolerance (relative to the largest magnitude of ``a``,
    ``b`` or ``reference``), and the point where it is."""
    refs = (a, b) if reference is None else (reference,)
    scale = METRIC_TOLERANCE * max(float(np.abs(r).max(initial=0.0)) for r in refs) + 1e-14
    d = np.abs(a - b).reshape(len(a), -1).max(1) / scale
    i = int(np.argmax(d))
    return float(d[i]), i


def _check_metric(sym, metric, x, ids) -> None:
    pick = np.unique(np.linspace(0, len(x) - 1, min(len(x), METRIC_POINTS)).astype(int))
    p = x[pick]
    mirrored = p * np.array([1.0, 1.0, -1.0])
    blocks = [p, mirrored]
    if sym.spherical:
        blocks.append(p @ _CYCLE.T)
    values = _metric_values(metric(np.concatenate(blocks)))
    k = len(p)
    par = np.array(sym.vector_parity, dtype=float)
    expected_parity = {"lapse": 1.0, "conformal_factor": 1.0, "shift": par, "d_lapse": par,
                       "d_conformal_factor": par, "d_shift": par[:, None] * par[None, :]}
    for name, v in values.items():
        here, there = v[:k], v[k:2 * k]
        bad, i = _mismatch(here, expected_parity[name] * there)
        if bad > 1.0:
            _fail(sym, f"the initial metric is not mirror-symmetric at particle id "
                       f"{int(ids[pick[i]])}: {name} at (x, y, -z) is not its value at "
                       f"(x, y, z) with z-parity {sym.vector_parity} (mismatch {bad:.3g} x "
                       f"the tolerance {METRIC_TOLERANCE:g})")
    if not sym.spherical:
        return
    for name in ("lapse", "conformal_factor"):
        v = values[name]
        bad, i = _mismatch(v[:k], v[2 * k:])
        if bad > 1.0:
            _fail(sym, f"the initial metric is not spherical about the origin at particle id "
                       f"{int(ids[pick[i]])}: {name} changes under a rotation of the point "
                       f"(mismatch {bad:.3g} x the tolerance {METRIC_TOLERANCE:g})")
    r = np.linalg.norm(p, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nhat = np.where(r[:, None] > 0, p / np.where(r > 0, r, 1.0)[:, None], 0.0)
    for name in ("shift", "d_lapse", "d_conformal_factor"):
        v = values[name][:k]
        tangential = np.cross(v, nhat)
        bad, i = _mismatch(tangential, np.zeros_like(tangential), reference=v)
        if bad > 1.0:
            _fail(sym, f"the initial metric is not spherical about the origin at particle id "
                       f"{int(ids[pick[i]])}: {name} is not radial (mismatch {bad:.3g} x the "
                       f"tolerance {METRIC_TOLERANCE:g})")
