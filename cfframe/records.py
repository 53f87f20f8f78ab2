"""The records the seams exchange: plain data, no behaviour beyond validation.

The contracts that produce and consume them are in :mod:`cfframe.interfaces` (which
re-exports every name here, so ``from cfframe.interfaces import Layout`` keeps working).
Conventions (units, shapes, index order) are those of :mod:`cfframe.interfaces`.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "Symmetry",
    "EOSState",
    "ParticleState",
    "MatterSample",
    "MatterSampler",
    "ParticleQuantities",
    "Body",
    "Layout",
    "DomainSet",
    "MetricAtPoints",
    "SolveRecord",
    "BackReactionResult",
]


# ----------------------------------------------------------------------------------------
# Symmetry
# ----------------------------------------------------------------------------------------
class Symmetry(enum.StrEnum):
    """What a run, a layout or a discretization assumes about the matter and the fields.

    A :class:`enum.StrEnum`: a member equals its name as a string (``Symmetry.EQUATORIAL ==
    "equatorial"``), so scene files, option values and outputs keep the plain names, while
    the code asks the record what a symmetry means instead of interpreting the string:

    ============  ======  ======  ===============  =====================================
    member        mirror  images  vector parity    fields
    ============  ======  ======  ===============  =====================================
    NONE          no      1       (+1, +1, +1)     full 3D
    EQUATORIAL    z -> -z 2       (+1, +1, -1)     z >= 0 half; z components odd
    SPHERICAL     z -> -z 2       (+1, +1, -1)     l = 0 only; vectors radial
    ============  ======  ======  ===============  =====================================

    Under a mirror the particles stored are the z >= 0 half and their mirror images stand
    for the other half (``images`` bodies of matter per stored particle).
    """

    NONE = "none"
    EQUATORIAL = "equatorial"
    SPHERICAL = "spherical"

    @classmethod
    def of(cls, value) -> Symmetry:
        """The member for ``value`` (a member or its name); ValueError naming the allowed
        names otherwise."""
        try:
            return cls(value)
        except ValueError:
            raise ValueError(f"symmetry = {value!r}: allowed values are "
                             f"{', '.join(repr(m.value) for m in cls)}") from None

    @property
    def mirror(self) -> bool:
        """True when z -> -z is a symmetry (the stored particles and nodes have z >= 0)."""
        return self is not Symmetry.NONE

    @property
    def spherical(self) -> bool:
        """True for l = 0 only (vectors radial, no angular structure)."""
        return self is Symmetry.SPHERICAL

    @property
    def images(self) -> int:
        """Copies of the stored matter the symmetry stands for (2 under a mirror)."""
        return 2 if self.mirror else 1

    @property
    def vector_parity(self) -> tuple[int, int, int]:
        """z-parity of the Cartesian components of a vector under the mirror."""
        return (1, 1, -1) if self.mirror else (1, 1, 1)


# ----------------------------------------------------------------------------------------
# Equation of state
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EOSState:
    """Thermodynamic state at a set of points (all arrays of one shape).

    pressure : P
    eps : specific internal energy epsilon
    enthalpy : specific enthalpy h = 1 + eps + P/rho (paper Eq. 11)
    cs2 : squared sound speed (dP/de at fixed entropy, e = rho (1 + eps)), in units of c^2
    """

    pressure: np.ndarray
    eps: np.ndarray
    enthalpy: np.ndarray
    cs2: np.ndarray



# ----------------------------------------------------------------------------------------
# Particles and matter sampling
# ----------------------------------------------------------------------------------------
@dataclass
class ParticleState:
    """The evolved particle data (what a snapshot or checkpoint stores).

    ids : (n,) int64, stable across the run whatever order particles are stored in
    positions : (n, 3) x^i
    u_tilde : (n, 3) specific momentum u~_i = h u_i (Eq. 10); at half steps in the leapfrog
    masses : (n,) rest masses m_a (conserved)
    smoothing_length : (n,) h_a (kernel support 2 h_a)
    entropy : (n,) EOS entropy label s (k for a polytrope)
    """

    ids: np.ndarray
    positions: np.ndarray
    u_tilde: np.ndarray
    masses: np.ndarray
    smoothing_length: np.ndarray
    entropy: np.ndarray

    def __post_init__(self):
        self.ids = np.ascontiguousarray(self.ids, dtype=np.int64)
        self.positions = np.ascontiguousarray(self.positions, dtype=float).reshape(-1, 3)
        self.u_tilde = np.ascontiguousarray(self.u_tilde, dtype=float).reshape(-1, 3)
        for name in ("masses", "smoothing_length", "entropy"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=float).ravel())
        n = len(self.ids)
        for name in ("positions", "u_tilde", "masses", "smoothing_length", "entropy"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"ParticleState.{name} has {len(getattr(self, name))} rows, "
                                 f"ids has {n}")

    @property
    def n(self) -> int:
        return len(self.ids)

    def copy(self) -> ParticleState:
        return ParticleState(*(np.array(getattr(self, f.name), copy=True)
                               for f in dataclasses.fields(self)))

    def sorted_by_id(self) -> ParticleState:
        order = np.argsort(self.ids, kind="stable")
        return ParticleState(*(getattr(self, f.name)[order] for f in dataclasses.fields(self)))


@dataclass(frozen=True)
class MatterSample:
    """Matter at a set of points, as the field sources need it (DESIGN.md, Decisions).

    rho_star : (m,) rest-mass density rho_* (Eq. 8 evaluated at the points)
    entropy : (m,) mass-weighted entropy label (sum m s W / sum m W; any value where
        rho_star = 0)
    u_tilde : (m, 3) density-weighted specific momentum (sum m u~ W / sum m W; zero where
        rho_star = 0)
    """

    rho_star: np.ndarray
    entropy: np.ndarray
    u_tilde: np.ndarray


@dataclass(frozen=True, eq=False)
class ParticleQuantities(Mapping):
    """Derived per-particle quantities of a hydro scheme, in its storage order.

    The values of the scheme's last ``prepare`` (density at its positions, gamma_n and the
    thermodynamics with the metric it was given).  Each field is ``(n,)`` or None where the
    scheme does not provide it; ``extra`` holds scheme-specific arrays (e.g. neighbour
    numbers).  It reads as a mapping of the fields that are present (``q["rho_star"]``,
    ``q.get("rho")``, ``dict(q)``), so snapshot writers and older code see the same names;
    the core uses the attributes and :meth:`require`.

    rho_star : rho_* = gamma_n A^3 rho (Eq. 8), the SPH density
    pressure : P
    lorentz_factor : gamma_n = N u^0 (Eq. 12)
    enthalpy : h = 1 + eps + P / rho
    rho : the rest-frame rest-mass density
    """

    rho_star: np.ndarray | None = None
    pressure: np.ndarray | None = None
    lorentz_factor: np.ndarray | None = None
    enthalpy: np.ndarray | None = None
    rho: np.ndarray | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    NAMES = ("rho_star", "pressure", "lorentz_factor", "enthalpy", "rho")

    @classmethod
    def of(cls, quantities) -> ParticleQuantities:
        """The record from what a scheme returned: a record, or a mapping of names to
        arrays (unknown names go to ``extra``); None is the empty record."""
        if isinstance(quantities, ParticleQuantities):
            return quantities
        q = dict(quantities or {})
        known = {k: q.pop(k) for k in cls.NAMES if k in q}
        return cls(**known, extra=q)

    def require(self, *names: str, who: str = "") -> None:
        """Raise KeyError (one line, naming ``who`` and the first missing field) unless
        every field in ``names`` is present."""
        missing = [n for n in names if self.get(n) is None]
        if missing:
            raise KeyError(f"{who + ': ' if who else ''}the hydro scheme's particle quantities "
                           f"lack {missing[0]!r} (present: {', '.join(self) or 'none'})")

    def _present(self) -> dict[str, np.ndarray]:
        out = {n: getattr(self, n) for n in self.NAMES if getattr(self, n) is not None}
        out.update(self.extra)
        return out

    def __getitem__(self, key: str) -> np.ndarray:
        return self._present()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._present())

    def __len__(self) -> int:
        return len(self._present())


#: ``sampler(points (m,3), weights (n,) or None) -> MatterSample``; ``weights`` are the
#: optional per-particle weights f_a of a binary's star split (paper Eqs. 62-64).
MatterSampler = Callable[[np.ndarray, "np.ndarray | None"], MatterSample]


# ----------------------------------------------------------------------------------------
# Where the bodies are, and the domain sets of a field solve
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Body:
    """One body of a layout: centre, the radius of its matter, and its particle weights.

    center : (3,) centre of mass of the body
    surface_radius : radius of the sphere (from ``center``) enclosing the particles whose
        density exceeds the layout's density cut (the spectral nucleus boundary)
    support_radius : radius enclosing the full kernel support of every particle of the body
    axes : (3,) ellipsoid semi-axes (a, b, c) of the body in its own frame (Eqs. 30-38);
        equal to ``surface_radius`` for a sphere
    angle : tidal-lag angle Phi_q of the ellipsoid in the rotated frame (Eq. 30)
    weights : (n,) per-particle weights f_a for this body's sources, or None (all 1)
    """

    center: np.ndarray
    surface_radius: float
    support_radius: float
    axes: np.ndarray | None = None
    angle: float = 0.0
    weights: np.ndarray | None = None


@dataclass(frozen=True)
class Layout:
    """Where the matter is this step, computed from the particles (cfframe/layout.py).

    bodies : one :class:`Body` for a single star, two for a binary
    symmetry : a :class:`Symmetry` (given as a member or its name): NONE, EQUATORIAL
        (z -> -z) or SPHERICAL (l = 0 only)
    frame_angle : rotation angle phi' of the binary frame (Eq. 25), 0 for one body
    frame_center : (3,) origin of the rotated frame (Eq. 26)
    merged : True for the one body a binary became (the binary -> single switch); a
        merged layout stays one body
    neck_ratio : the density at the neck between the two stars over the smaller of their
        peak densities (the switch criterion, :func:`cfframe.layout.neck_ratio`); NaN for
        a layout that is not a binary
    """

    bodies: tuple[Body, ...]
    symmetry: Symmetry = Symmetry.NONE
    frame_angle: float = 0.0
    frame_center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    merged: bool = False
    neck_ratio: float = float("nan")

    def __post_init__(self):
        object.__setattr__(self, "symmetry", Symmetry.of(self.symmetry))

    @property
    def kind(self) -> str:
        """'single', 'binary', or 'merged' (the one body a binary became)."""
        if len(self.bodies) > 1:
            return "binary"
        return "merged" if self.merged else "single"

    @property
    def separation(self) -> float:
        """Distance R of the two centres in the orbital plane (Eq. 29); NaN for one body."""
        if len(self.bodies) != 2:
            return float("nan")
        d = np.asarray(self.bodies[1].center) - np.asarray(self.bodies[0].center)
        return float(np.hypot(d[0], d[1]))


@dataclass(frozen=True)
class DomainSet:
    """One domain set of a field solve: a discretization and the matter it carries.

    The core CF iteration (:func:`cfframe.fields.solve_cf`) runs over a list of domain
    sets.  Every field is the sum of the sets' expansions ("auto" parts); each set solves
    its own part from its share of the sources, and reads the other sets' parts at its
    nodes ("comp" parts).  A single star, or a grid or mesh covering every body, is a list
    of one set.

    discretization : the :class:`cfframe.interfaces.Discretization` of this set
    body : index into ``Layout.bodies`` of the body whose matter this set carries (its
        particle weights ``Body.weights`` select it), or None for all the matter
    """

    discretization: Any
    body: int | None = None


# ----------------------------------------------------------------------------------------
# Field-solve results
# ----------------------------------------------------------------------------------------
@dataclass
class MetricAtPoints:
    """The CF metric and its first derivatives at ``m`` points.

    lapse : (m,) N;  d_lapse : (m, 3) d_i N
    conformal_factor : (m,) A;  d_conformal_factor : (m, 3) d_i A
    shift : (m, 3) N^i;  d_shift : (m, 3, 3) with ``d_shift[a, i, j] = d_i N^j``
    """

    lapse: np.ndarray
    conformal_factor: np.ndarray
    shift: np.ndarray
    d_lapse: np.ndarray
    d_conformal_factor: np.ndarray
    d_shift: np.ndarray

    @classmethod
    def flat(cls, m: int) -> MetricAtPoints:
        """Minkowski space at ``m`` points: N = A = 1, no shift."""
        return cls(np.ones(m), np.ones(m), np.zeros((m, 3)), np.zeros((m, 3)),
                   np.zeros((m, 3)), np.zeros((m, 3, 3)))

    def take(self, index) -> MetricAtPoints:
        return MetricAtPoints(*(getattr(self, f.name)[index] for f in dataclasses.fields(self)))


@dataclass
class SolveRecord:
    """What a field solve did: iterations, residuals, convergence, timing, method."""

    iterations: int = 0
    residual_history: list[float] = field(default_factory=list)
    converged: bool = True
    wall_time: float = 0.0
    formulation: str = ""
    acceleration: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def residual(self) -> float:
        return self.residual_history[-1] if self.residual_history else 0.0



# ----------------------------------------------------------------------------------------
# Back-reaction
# ----------------------------------------------------------------------------------------
@dataclass
class BackReactionResult:
    """An extra acceleration ``(n, 3)`` and the quantities it used (recorded each step)."""

    acceleration: np.ndarray
    record: dict[str, Any] = field(default_factory=dict)
