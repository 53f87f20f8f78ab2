"""Quadrupole moment of the matter and its time derivatives, omega estimators (Eqs. 47-53).

Pure functions of particle arrays (storage order does not matter as long as all arrays
share it).  :func:`step_quadrupole` takes the moments, the omega estimators and (through
``quadrupole_center``) the back-reaction potential about the centre of the quadrupole's
weights m rho~ (:func:`center_of_mass`), not the coordinate origin: displacing a binary
changes neither its losses nor its omega.

What the paper defines, and what is computed here:

* Eq. (48): ``Q_kl = STF[ sum_a m_a rho~_a x_a^k x_a^l + int rho_2 x^k x^l d^3x ]`` with
  ``rho~ = rho_1 / rho_*`` at the particles (Eq. 42; :func:`cfframe.physics.cf.rho1_over_rho_star`)
  and the rho_2 volume integral supplied by the field solver (``Metric.globals["rho2_moment"]``).
* Eq. (49): ``dQ_1/dt = STF[ sum_a m_a rho~_a (x^k v^l + x^l v^k) ]`` (d rho~/dt neglected).
* Eqs. (50)-(51): the rho_2 part is assumed to rotate rigidly about z at the angular velocity
  omega, ``dQ_2/dt = omega [W, Q_2]`` with ``W`` the generator of rotations about z.  For the
  in-plane components this is ``(dQ_2)_xx = -(dQ_2)_yy = -2 omega (Q_2)_xy`` and
  ``(dQ_2)_xy = omega ((Q_2)_xx - (Q_2)_yy)``: the printed Eq. (50) has the opposite sign,
  which is wrong for omega > 0 meaning counter-clockwise rotation (the sense of Eq. 53);
  Eq. (51) is right.  Both are checked against an exactly rotating tensor in the tests.
* Eq. (52): ``Q^[5] ~ 16 omega^4 dQ/dt`` (the m = 2 part of a tensor rotating at omega),
  or, with ``rule="rigid_rotation"``, ``omega^4 ad_W^4(dQ/dt)``, which gives the m = 1 part
  (xz, yz) ``omega^4`` and the m = 0 part zero.
* Eq. (53): ``omega = sum m (x v_y - y v_x) / sum m (x^2 + y^2)`` ("inertia"), exact for a
  synchronised (rigidly rotating) configuration only.  Two alternatives that are exact for
  an irrotational binary on a circular orbit as well: the phase rate of the quadrupole's
  m = 2 pattern ("quadrupole_phase") and the relative motion of the two halves' centres of
  mass ("centers_of_mass").
* Eqs. (96)-(97) as corrected in ERRATA.md: ``L = (1/5) Q^[3]_ij Q^[3]_ij`` and
  ``dJ_i/dt = -(2/5) eps_ijk Q^[2]_jl Q^[3]_kl`` (:func:`quadrupole_luminosity`,
  :func:`quadrupole_torque`).  During a run only Q and dQ/dt are known, so
  :func:`step_quadrupole` estimates Q^[2], Q^[3] with the same rigid-rotation model the
  back-reaction uses (``Q^[n+1] = omega ad_W Q^[n]``); :mod:`cfframe.gw` recomputes both
  afterwards from the recorded dQ/dt by finite differences (the paper's "after the fact"
  quadrupole value).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .records import Symmetry

__all__ = [
    "stf",
    "ROTATION_GENERATOR_Z",
    "particle_quadrupole",
    "particle_quadrupole_dot",
    "rotation_derivative",
    "rho2_quadrupole_dot",
    "fifth_derivative",
    "OMEGA_ESTIMATORS",
    "omega_estimator",
    "omega_inertia",
    "omega_quadrupole_phase",
    "omega_centers_of_mass",
    "quadrupole_luminosity",
    "quadrupole_torque",
    "step_quadrupole",
    "quadrupole_diagnostics",
    "center_of_mass",
    "omega_estimator_of",
    "FIFTH_DERIVATIVE_RULES",
]

#: Generator of rotations about z: d x / dt = omega W x for a counter-clockwise rotation.
ROTATION_GENERATOR_Z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
ROTATION_GENERATOR_Z.setflags(write=False)

_LEVI_CIVITA = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[_i, _j, _k] = 1.0
    _LEVI_CIVITA[_i, _k, _j] = -1.0
_LEVI_CIVITA.setflags(write=False)

#: Relative size of the m = 2 pattern (|Q_xx - Q_yy, 2 Q_xy| over the second moment
#: sum m rho~ |x|^2) below which its phase is not defined and the phase-rate estimator
#: falls back to Eq. (53).
PHASE_AMPLITUDE_FLOOR = 1e-10


def stf(tensor) -> np.ndarray:
    """Symmetric trace-free part of ``(..., 3, 3)`` tensors: (T + T^T)/2 - (tr T / 3) I."""
    t = np.asarray(tensor, dtype=float)
    if t.shape[-2:] != (3, 3):
        raise ValueError(f"stf: expected (..., 3, 3) tensors, got shape {t.shape}")
    sym = 0.5 * (t + np.swapaxes(t, -1, -2))
    trace = np.trace(sym, axis1=-2, axis2=-1)
    return sym - (trace / 3.0)[..., None, None] * np.eye(3)


def _weights(masses, rho_tilde, n: int) -> np.ndarray:
    m = np.asarray(masses, dtype=float).reshape(-1)
    if m.shape[0] != n:
        raise ValueError(f"masses has {m.shape[0]} entries, positions has {n} rows")
    rt = np.broadcast_to(np.asarray(rho_tilde, dtype=float), (n,)) if np.ndim(rho_tilde) == 0 \
        else np.asarray(rho_tilde, dtype=float).reshape(-1)
    if rt.shape[0] != n:
        raise ValueError(f"rho_tilde has {rt.shape[0]} entries, positions has {n} rows")
    return m * rt


def _points(name: str, x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (n, 3), got {x.shape}")
    return x


def particle_quadrupole(masses, positions, rho_tilde=1.0) -> np.ndarray:
    """Q_1 of Eq. (48): STF of sum_a m_a rho~_a x_a^k x_a^l, shape (3, 3).

    Parameters
    ----------
    masses : (n,) rest masses m_a
    positions : (n, 3) x_a
    rho_tilde : (n,) or scalar, rho~ = rho_1 / rho_* at the particles (1 in the Newtonian
        limit)
    """
    x = _points("positions", positions)
    w = _weights(masses, rho_tilde, len(x))
    return stf(np.einsum("a,ak,al->kl", w, x, x))


def particle_quadrupole_dot(masses, positions, velocities, rho_tilde=1.0) -> np.ndarray:
    """dQ_1/dt of Eq. (49): STF of sum_a m_a rho~_a (x^k v^l + x^l v^k), shape (3, 3).

    The Lagrangian derivative of rho~ is neglected, as in the paper.
    """
    x = _points("positions", positions)
    v = _points("velocities", velocities)
    if v.shape != x.shape:
        raise ValueError(f"velocities has shape {v.shape}, positions {x.shape}")
    w = _weights(masses, rho_tilde, len(x))
    xv = np.einsum("a,ak,al->kl", w, x, v)
    return stf(xv + xv.T)


def rotation_derivative(tensor, omega: float, order: int = 1) -> np.ndarray:
    """The ``order``-th time derivative of a tensor rotating rigidly about z at ``omega``.

    ``T(t) = R(omega t) T0 R^T``, so ``dT/dt = omega (W T - T W) = omega ad_W(T)`` and the
    n-th derivative is ``omega^n ad_W^n(T)``.  This is the model of Eqs. (50)-(52): an m = 2
    pattern (T_xx - T_yy, T_xy) turns at 2 omega, an m = 1 pattern (T_xz, T_yz) at omega and
    the m = 0 part (T_zz, T_xx + T_yy) is constant.
    """
    if order < 0:
        raise ValueError(f"rotation_derivative: order must be >= 0, got {order}")
    out = np.array(tensor, dtype=float)
    w = ROTATION_GENERATOR_Z
    for _ in range(order):
        out = float(omega) * (w @ out - out @ w)
    return out


def rho2_quadrupole_dot(q2, omega: float) -> np.ndarray:
    """dQ_2/dt of Eqs. (50)-(51) (sign of Eq. 50 corrected): ``omega [W, Q_2]``."""
    return rotation_derivative(q2, omega, 1)


#: Rules for Q^[5] from dQ/dt and omega (Eq. 52).
FIFTH_DERIVATIVE_RULES = ("paper", "rigid_rotation")


def fifth_derivative(q_dot, omega: float, rule: str = "paper") -> np.ndarray:
    """Q^[5] from dQ/dt (Eq. 52).

    ``rule="paper"``: ``16 omega^4 dQ/dt`` for every component (the paper's choice, exact
    for the m = 2 pattern of a rigidly rotating tensor).  ``rule="rigid_rotation"``:
    ``omega^4 ad_W^4(dQ/dt)``, exact for every component of a rigidly rotating tensor (it
    differs from "paper" only in the m = 1 and m = 0 parts of dQ/dt).
    """
    if rule == "paper":
        return 16.0 * float(omega) ** 4 * np.asarray(q_dot, dtype=float)
    if rule == "rigid_rotation":
        return rotation_derivative(q_dot, omega, 4)
    raise ValueError(f"fifth_derivative: rule {rule!r} unknown; allowed: "
                     + ", ".join(FIFTH_DERIVATIVE_RULES))


# ----------------------------------------------------------------------------------------
# Angular-velocity estimators: a dict registry filled by a decorator
# ----------------------------------------------------------------------------------------
#: name -> estimator(masses, positions, velocities, q1, q1_dot, q2, rho_tilde) -> omega
OMEGA_ESTIMATORS: dict[str, Callable[..., float]] = {}


def omega_estimator(name: str):
    """Register an angular-velocity estimator under ``name`` in :data:`OMEGA_ESTIMATORS`."""

    def deco(func):
        OMEGA_ESTIMATORS[name] = func
        return func

    return deco


def omega_inertia(masses, positions, velocities) -> float:
    """Eq. (53): angular momentum over moment of inertia about the z axis.

    ``omega = sum m (x v_y - y v_x) / sum m (x^2 + y^2)``.  Exact for a rigidly rotating
    (synchronised) configuration; for an irrotational binary of extended stars it is low
    by the factor ``mu r^2 / (mu r^2 + sum of the stars' own moments of inertia)``.
    Returns 0 when the moment of inertia vanishes (all matter on the axis).
    """
    m = np.asarray(masses, dtype=float).reshape(-1)
    x = _points("positions", positions)
    v = _points("velocities", velocities)
    lz = np.sum(m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]))
    iz = np.sum(m * (x[:, 0] ** 2 + x[:, 1] ** 2))
    return float(lz / iz) if iz > 0.0 else 0.0


@omega_estimator("inertia")
def _omega_inertia(masses, positions, velocities, q1, q1_dot, q2, rho_tilde) -> float:
    return omega_inertia(masses, positions, velocities)


def omega_quadrupole_phase(q1, q1_dot, q2=None) -> float | None:
    """Half the phase rate of the quadrupole's m = 2 pattern, from Q and dQ/dt at one time.

    With ``a = Q_xx - Q_yy`` and ``b = 2 Q_xy`` the pattern has phase ``atan2(b, a)``
    turning at 2 omega, so ``omega = (a db/dt - b da/dt) / (2 (a^2 + b^2))``.  The rho_2
    part's derivative is itself ``omega [W, Q_2]`` (Eqs. 50-51), which makes the equation
    linear in omega with the solution

        omega = (a db_1/dt - b da_1/dt) / (2 (a a_1 + b b_1)),

    ``a, b`` of the total Q, ``a_1, b_1`` and their rates of the particle part.  Exact for
    any tensor rotating rigidly (including an irrotational binary on a circular orbit,
    whose quadrupole pattern turns with the orbit although the fluid does not).  Needs no
    history.  Returns None where the pattern is too weak for a phase (see
    :data:`PHASE_AMPLITUDE_FLOOR`) or the denominator is not positive.
    """
    q1 = np.asarray(q1, dtype=float)
    q1_dot = np.asarray(q1_dot, dtype=float)
    q = q1 if q2 is None else q1 + np.asarray(q2, dtype=float)
    a, b = q[0, 0] - q[1, 1], 2.0 * q[0, 1]
    a1, b1 = q1[0, 0] - q1[1, 1], 2.0 * q1[0, 1]
    da1, db1 = q1_dot[0, 0] - q1_dot[1, 1], 2.0 * q1_dot[0, 1]
    den = 2.0 * (a * a1 + b * b1)
    if not den > 0.0:
        return None
    return float((a * db1 - b * da1) / den)


@omega_estimator("quadrupole_phase")
def _omega_phase(masses, positions, velocities, q1, q1_dot, q2, rho_tilde) -> float:
    x = _points("positions", positions)
    second_moment = np.sum(_weights(masses, rho_tilde, len(x)) * np.einsum("ak,ak->a", x, x))
    amp = np.hypot(q1[0, 0] - q1[1, 1], 2.0 * q1[0, 1])
    if not amp > PHASE_AMPLITUDE_FLOOR * abs(second_moment):
        return omega_inertia(masses, positions, velocities)
    om = omega_quadrupole_phase(q1, q1_dot, q2)
    return omega_inertia(masses, positions, velocities) if om is None else om


def omega_centers_of_mass(masses, positions, velocities, q1) -> float | None:
    """Orbital angular velocity of the two halves' centres of mass.

    The matter is split by the plane through the centre of mass perpendicular to the long
    axis of the m = 2 pattern of ``q1`` (the line of centres of a binary, as the paper
    assigns particles by the sign of x', Sec. III B); with ``D`` and ``U`` the in-plane
    differences of the halves' centres of mass and their velocities,
    ``omega = (D_x U_y - D_y U_x) / |D|^2``.  Exact for two bodies on a circular orbit
    whatever their spin; ill-defined for a single body (returns None if a half is empty
    or the centres coincide).
    """
    m = np.asarray(masses, dtype=float).reshape(-1)
    x = _points("positions", positions)
    v = _points("velocities", velocities)
    q1 = np.asarray(q1, dtype=float)
    psi = 0.5 * np.arctan2(2.0 * q1[0, 1], q1[0, 0] - q1[1, 1])
    axis = np.array([np.cos(psi), np.sin(psi), 0.0])
    mtot = m.sum()
    if not mtot > 0.0:
        return None
    center = (m @ x) / mtot
    side = (x - center) @ axis >= 0.0
    ma, mb = m[side].sum(), m[~side].sum()
    if not (ma > 0.0 and mb > 0.0):
        return None
    d = (m[side] @ x[side]) / ma - (m[~side] @ x[~side]) / mb
    u = (m[side] @ v[side]) / ma - (m[~side] @ v[~side]) / mb
    d2 = d[0] ** 2 + d[1] ** 2
    if not d2 > 0.0:
        return None
    return float((d[0] * u[1] - d[1] * u[0]) / d2)


@omega_estimator("centers_of_mass")
def _omega_com(masses, positions, velocities, q1, q1_dot, q2, rho_tilde) -> float:
    om = omega_centers_of_mass(masses, positions, velocities, q1)
    return omega_inertia(masses, positions, velocities) if om is None else om


# ----------------------------------------------------------------------------------------
# Radiated energy and angular momentum (Eqs. 96, 97 as corrected in ERRATA.md)
# ----------------------------------------------------------------------------------------
def center_of_mass(masses, positions, velocities, rho_tilde=1.0, symmetry: str = "none"):
    """The centre X and its velocity V of the weights ``m rho~`` of Q_1 (Eq. 48), (3,) each.

    The same weights as the quadrupole, so that ``sum m rho~ (x - X) = 0`` and dQ_1/dt
    about the moving X is Eq. (49) with x - X (no dX/dt term).  Under a mirror symmetry
    the images make X_z = V_z = 0.  In the flat limit (rho~ = 1) it is the rest-mass
    centre, where the back-reaction force of the potential about X has zero sum.
    """
    x = _points("positions", positions)
    v = _points("velocities", velocities)
    w = _weights(masses, rho_tilde, len(x))
    total = w.sum()
    if not total > 0.0:
        return np.zeros(3), np.zeros(3)
    X, V = (w @ x) / total, (w @ v) / total
    if Symmetry.of(symmetry).mirror:
        X[2] = V[2] = 0.0
    return X, V


def omega_estimator_of(backreaction) -> str:
    """The omega estimator a back-reaction uses (its ``options.omega_estimator``), else
    Eq. (53)'s "inertia"."""
    name = getattr(getattr(backreaction, "options", None), "omega_estimator", None)
    return name if name in OMEGA_ESTIMATORS else "inertia"


def quadrupole_luminosity(q3) -> np.ndarray:
    """Eq. (96), corrected: ``L = (1/5) Q^[3]_ij Q^[3]_ij`` for ``(..., 3, 3)`` tensors."""
    q3 = np.asarray(q3, dtype=float)
    return 0.2 * np.einsum("...ij,...ij->...", q3, q3)


def quadrupole_torque(q2, q3) -> np.ndarray:
    """Eq. (97), corrected: ``dJ_i/dt = -(2/5) eps_ijk Q^[2]_jl Q^[3]_kl``, shape (..., 3)."""
    q2 = np.asarray(q2, dtype=float)
    q3 = np.asarray(q3, dtype=float)
    return -0.4 * np.einsum("ijk,...jl,...kl->...i", _LEVI_CIVITA, q2, q3)


def step_quadrupole(masses, positions, velocities, rho_tilde=1.0, rho2_moment=None, *,
                    omega_estimator: str = "inertia", all_estimators: bool = False,
                    symmetry: str = "none") -> dict[str, np.ndarray | float]:
    """The per-step quadrupole diagnostics recorded in ``timeseries.h5``.

    Parameters
    ----------
    masses : (n,) rest masses m_a
    positions : (n, 3) x_a
    velocities : (n, 3) coordinate velocities v^i (Eq. 40)
    rho_tilde : (n,) or scalar, rho_1 / rho_* at the particles (Eq. 42)
    rho2_moment : (3, 3) ``int rho_2 x^k x^l d^3x`` from the field solver
        (``Metric.globals["rho2_moment"]``), or None (no rho_2 part, e.g. the flat metric)
    omega_estimator : one of :data:`OMEGA_ESTIMATORS` ("inertia" = Eq. 53,
        "quadrupole_phase", "centers_of_mass")
    all_estimators : also return ``omega_<name>`` for every registered estimator
    symmetry : "none", or "equatorial"/"spherical" when the particles stand for
        themselves and their mirror images z -> -z (half the mass each): the mirrored sums
        equal the stored ones except that the xz and yz components vanish

    Returns
    -------
    dict with

    ``quadrupole`` (3, 3)
        Q = Q_1 + STF(rho2_moment), Eq. (48).
    ``quadrupole_dot`` (3, 3)
        dQ/dt = dQ_1/dt (Eq. 49, particle velocities) + omega [W, Q_2] (Eqs. 50-51).
    ``omega``
        the chosen estimator's angular velocity (used for dQ_2/dt and the estimates below).
    ``gw_luminosity``
        (1/5) Q^[3]_ij Q^[3]_ij (Eq. 96) with the rigid-rotation estimate
        ``Q^[3] = omega^2 ad_W^2(dQ/dt)`` (= -4 omega^2 dQ/dt for an m = 2 pattern).
    ``gw_torque`` (3,)
        -(2/5) eps_ijk Q^[2]_jl Q^[3]_kl (Eq. 97) with ``Q^[2] = omega ad_W(dQ/dt)``.
    ``omega_<name>`` (only with ``all_estimators``)
        the estimate of each registered estimator (the chosen one is ``omega``).
    ``quadrupole_center`` (3,)
        the centre X of :func:`center_of_mass` about which all of the above are taken
        (positions x - X and velocities v - dX/dt enter Q_1, dQ_1/dt and the estimators;
        the back-reaction potential uses the same X).

    The rho_2 part (``rho2_moment``) is used as the solver gives it, about the origin:
    moving it to X needs its dipole ``int rho_2 x``, which the solvers do not provide yet
    (for rho_2 centred on X the difference is ``M_rho2 STF(X X)``, M_rho2 =
    ``adm_mass_rho2``).
    """
    if omega_estimator not in OMEGA_ESTIMATORS:
        raise ValueError(f"omega_estimator {omega_estimator!r} unknown; allowed: "
                         + ", ".join(sorted(OMEGA_ESTIMATORS)))
    positions = _points("positions", positions)
    velocities = _points("velocities", velocities)
    center, center_velocity = center_of_mass(masses, positions, velocities, rho_tilde,
                                             symmetry)
    positions = positions - center
    velocities = velocities - center_velocity
    q1 = particle_quadrupole(masses, positions, rho_tilde)
    q1_dot = particle_quadrupole_dot(masses, positions, velocities, rho_tilde)
    if Symmetry.of(symmetry).mirror:
        for q in (q1, q1_dot):
            q[0, 2] = q[2, 0] = q[1, 2] = q[2, 1] = 0.0
    if rho2_moment is None:
        q2 = np.zeros((3, 3))
    else:
        q2 = stf(rho2_moment)
        if q2.shape != (3, 3):
            raise ValueError(f"rho2_moment: expected shape (3, 3), got {np.shape(rho2_moment)}")
    if not (np.all(np.isfinite(q1)) and np.all(np.isfinite(q1_dot)) and np.all(np.isfinite(q2))):
        raise FloatingPointError("step_quadrupole: non-finite quadrupole (check positions, "
                                 "velocities, rho_tilde and rho2_moment)")
    names = sorted(OMEGA_ESTIMATORS) if all_estimators else [omega_estimator]
    estimates = {name: float(OMEGA_ESTIMATORS[name](masses, positions, velocities, q1, q1_dot,
                                                    q2, rho_tilde)) for name in names}
    omega = estimates[omega_estimator]
    q_dot = q1_dot + rho2_quadrupole_dot(q2, omega)
    q2nd = rotation_derivative(q_dot, omega, 1)
    q3rd = rotation_derivative(q_dot, omega, 2)
    out = {"quadrupole": q1 + q2, "quadrupole_dot": q_dot, "omega": omega,
           "gw_luminosity": float(quadrupole_luminosity(q3rd)),
           "gw_torque": quadrupole_torque(q2nd, q3rd), "quadrupole_center": center}
    if all_estimators:
        out.update({f"omega_{name}": value for name, value in estimates.items()})
    return out


def quadrupole_diagnostics(run, step) -> dict[str, np.ndarray | float]:
    """:func:`step_quadrupole` for one observed step of a run (hook-shaped helper).

    Meant for the run loop's ``cfframe_diagnostics(run, step)`` hook: uses the step's
    synchronised velocities and Lorentz factors (``step.velocities``,
    ``step.lorentz_factor``), its particles (``step.state``), rho~ = rho_1/rho_* from
    :func:`cfframe.physics.cf.rho1_over_rho_star` with the EOS at the particles' ``rho``
    (``step.quantities["rho"]``; rest-mass weights rho~ = 1, the Newtonian limit, when the
    hydro gives no ``rho``), ``step.metric.globals.get("rho2_moment")``, ``run.symmetry``
    and the omega estimator of the run's back-reaction if it has one (else Eq. 53).
    """
    state = step.state
    quantities = step.quantities or {}
    rho = quantities.get("rho")
    if rho is None:
        rho_tilde = 1.0
    else:
        from .physics import cf

        eos_state = run.eos.evaluate(np.asarray(rho, float), state.entropy)
        rho_tilde = cf.rho1_over_rho_star(step.lorentz_factor, rho, eos_state,
                                          step.metric_at.conformal_factor)
    estimator = omega_estimator_of(getattr(run, "backreaction", None))
    return step_quadrupole(state.masses, state.positions, step.velocities, rho_tilde,
                           step.metric.globals.get("rho2_moment"), omega_estimator=estimator,
                           all_estimators=True,
                           symmetry=getattr(run, "symmetry", "none") or "none")
