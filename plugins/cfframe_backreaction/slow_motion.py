"""Back-reaction ``slow_motion``: the Burke-Thorne radiation-reaction force (Eqs. 45-53).

The acceleration added to d u~_i/dt (Eq. 9) is, with the sign that removes energy
(ERRATA.md, Eq. 45),

    a_i = -rho~ d_i chi,   chi = (1/5) x^k x^l Q^[5]_kl   (46),   rho~ = rho_1 / rho_*  (42)

The weight is derived, not the paper's ``N^2 h u^0 = N h gamma_n``: since
``dM_ADM/du~_a = m_a v_a`` (Eq. 40; docs/gw.md, tested in
tests/test_backreaction_energy.py), the force removes ``dM_ADM/dt = sum m v.a =
-(2/5) Q^[5]_kl sum m w v^k x^l``, which equals the quadrupole formula's particle part
``-(1/5) Q^[5] : dQ_1/dt`` (Eq. 49) for every configuration iff ``w = rho~``, the weight
of Q_1 (Eq. 48).  (``N h gamma_n`` is 1 in the flat limit as rho~ is, and ~10 % below it in
an OV1 star.)  The rho_2 part of dQ/dt (Eqs. 50-51) is carried by no particle force.

``d_i chi = (2/5) Q^[5]_il x^l``, with x measured from the centre X of the quadrupole's
weights m rho~ (``cfframe.quadrupole.center_of_mass``; the moments and omega are taken
about the same X), so that a binary displaced from the origin feels the same force and in
the flat limit the force sums to zero.  Q^[5] is estimated from the quadrupole rate as
``16 omega^4 dQ/dt`` (Eq. 52; option ``fifth_derivative``), with dQ/dt from the particle
velocities (Eq. 49) plus the rotating rho_2 part (Eqs. 50-51), and omega from the estimator
chosen by ``omega_estimator``:

* ``inertia`` (the paper, Eq. 53): angular momentum over moment of inertia; exact only
  for synchronised stars: for an irrotational binary it is low by
  ``mu r^2 / (mu r^2 + I_spin)``, and the loss rates (proportional to omega^4) by the
  fourth power of that (about 1/2 for the paper's stars near contact, cf. Fig. 20);
* ``quadrupole_phase``: half the phase rate of the quadrupole's m = 2 pattern, computed
  from Q and dQ/dt at the same instant (no history);
* ``centers_of_mass``: the relative motion of the two halves' centres of mass (split
  perpendicular to the quadrupole's long axis); ill-defined after a merger.

In the Newtonian limit the force's power ``sum m v.a = -(1/5) Q^[5]_ij dQ_ij/dt`` and torque
``sum m x x a = -(2/5) eps Q Q^[5]`` average to the quadrupole losses, Eqs. (96)-(97) as
corrected in ERRATA.md; for a circular orbit they equal ``-(32/5) mu^2 r^4 omega^6`` and
``-(32/5) mu^2 r^4 omega^5`` at every instant.

Recorded each step (the run loop writes the record into ``timeseries.h5``):
``backreaction_power`` (sum m v.a), ``backreaction_torque`` (3,) (sum m x x a),
``backreaction_omega`` (the omega used), ``backreaction_omega_<estimator>`` for all three
estimators, ``backreaction_quadrupole_dot`` and ``backreaction_quadrupole_fifth`` (3, 3).
The names ``quadrupole``, ``quadrupole_dot``, ``omega``, ``gw_luminosity``, ``gw_torque``
are left to the run's own diagnostics (:func:`cfframe.quadrupole.step_quadrupole` at the
synchronised velocities); the force sees the hydro's current u~,
which the second-order step predicts to the force time t^n.

The plugin keeps no history (every estimator is instantaneous), so ``extra_state`` is
empty and a resumed run continues bit-identically.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cfframe.interfaces import BackReaction, BackReactionResult, ParticleQuantities
from cfframe.options import option
from cfframe.quadrupole import (
    FIFTH_DERIVATIVE_RULES,
    OMEGA_ESTIMATORS,
    fifth_derivative,
    step_quadrupole,
)

__all__ = ["SlowMotion", "SlowMotionOptions"]

#: the registered estimators (cfframe.quadrupole.OMEGA_ESTIMATORS) at import time
_ESTIMATORS = tuple(OMEGA_ESTIMATORS)


@dataclass(frozen=True)
class SlowMotionOptions:
    omega_estimator: str = option(
        "inertia", "angular velocity in Q^[5] = 16 omega^4 dQ/dt: 'inertia' (Eq. 53, the "
        "paper's), 'quadrupole_phase' (phase rate of the m = 2 quadrupole) or "
        "'centers_of_mass' (two halves' relative motion)", choices=_ESTIMATORS)
    fifth_derivative: str = option(
        "paper", "Q^[5] rule: 'paper' (16 omega^4 dQ/dt for every component, Eq. 52) or "
        "'rigid_rotation' (omega^4 ad_W^4 dQ/dt: exact for each m of a rotating tensor)",
        choices=FIFTH_DERIVATIVE_RULES)
    enabled_from: float = option(
        0.0, "time from which the force acts (the paper: from the start)", unit="code time")


class SlowMotion(BackReaction):
    """Slow-motion (Burke-Thorne) radiation reaction with a choice of omega estimator."""

    Options = SlowMotionOptions

    def acceleration(self, t, hydro, metric, metric_at) -> BackReactionResult:
        """``a_i = -rho~ d_i chi`` at the particles, storage order of ``hydro``.

        Reads ``hydro.positions``, masses and u~ from ``hydro.state()`` (which must be in
        the same storage order), ``lorentz_factor``, ``enthalpy``, ``rho`` and ``pressure``
        from ``hydro.particle_quantities()``, N and A from ``metric_at`` and
        ``metric.globals.get("rho2_moment")``.
        """
        from cfframe.physics import cf

        x = np.asarray(hydro.positions, dtype=float)
        n = x.shape[0]
        state = hydro.state()
        if state.positions.shape != x.shape or not np.array_equal(state.positions, x):
            raise ValueError("slow_motion: hydro.state() is not in the storage order of "
                             "hydro.positions (positions differ)")
        pq = ParticleQuantities.of(hydro.particle_quantities())
        pq.require("lorentz_factor", "enthalpy", "rho", "pressure", who="slow_motion")
        gamma = np.asarray(pq.lorentz_factor, dtype=float).reshape(n)
        enthalpy = np.asarray(pq.enthalpy, dtype=float).reshape(n)

        velocity = cf.coordinate_velocity(metric_at, state.u_tilde, gamma, enthalpy)
        rho_tilde = self._rho_tilde(gamma, pq, enthalpy, metric_at)
        rho2 = None if metric is None else metric.globals.get("rho2_moment")
        diag = step_quadrupole(state.masses, x, velocity, rho_tilde, rho2,
                               omega_estimator=self.options.omega_estimator,
                               all_estimators=True,
                               symmetry=getattr(hydro, "symmetry", "none") or "none")
        q5 = fifth_derivative(diag["quadrupole_dot"], diag["omega"],
                              self.options.fifth_derivative)
        if t < self.options.enabled_from:
            q5 = np.zeros((3, 3))
        # chi about the quadrupole's centre X (cfframe.quadrupole.center_of_mass)
        grad_chi = 0.4 * (x - diag["quadrupole_center"]) @ q5    # d_i chi = (2/5) Q5_il x^l
        # the weight of Q_1: sum m v.a = -(1/5) Q5 : dQ_1/dt (module docstring)
        acc = -rho_tilde[:, None] * grad_chi
        if not np.all(np.isfinite(acc)):
            raise FloatingPointError("slow_motion: non-finite back-reaction acceleration")
        m = np.asarray(state.masses, dtype=float)
        record = {
            "backreaction_omega": diag["omega"],
            "backreaction_center": diag["quadrupole_center"],
            "backreaction_quadrupole_dot": diag["quadrupole_dot"],
            "backreaction_quadrupole_fifth": q5,
            "backreaction_power": float(np.sum(m * np.einsum("ai,ai->a", velocity, acc))),
            "backreaction_torque": np.einsum("a,ai->i", m, np.cross(x, acc)),
        }
        record.update({f"backreaction_omega_{name}": diag[f"omega_{name}"]
                       for name in _ESTIMATORS})
        return BackReactionResult(acc, record)

    @staticmethod
    def _rho_tilde(gamma, pq, enthalpy, metric_at):
        """rho~ = rho_1 / rho_* at the particles (Eq. 42) from the physics module."""
        from cfframe.interfaces import EOSState
        from cfframe.physics import cf

        rho = np.asarray(pq.rho, dtype=float).reshape(gamma.shape)
        pressure = np.asarray(pq.pressure, dtype=float).reshape(gamma.shape)
        eps = enthalpy - 1.0 - pressure / rho
        # rho~ needs P, h (and rho); cs2 is not part of it: NaN here would surface as the
        # non-finite-quadrupole error of step_quadrupole, never silently
        state = EOSState(pressure, eps, enthalpy, np.full_like(rho, np.nan))
        return cf.rho1_over_rho_star(gamma, rho, state, metric_at.conformal_factor)

    def extra_state(self) -> dict[str, np.ndarray]:
        """No history: every estimator works from the current particles only."""
        return {}

    def restore(self, extra: dict[str, np.ndarray]) -> None:
        if extra:
            raise ValueError(f"slow_motion keeps no history; unexpected checkpoint entries "
                             f"{sorted(extra)}")
