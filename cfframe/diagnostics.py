"""Diagnostics recorded every step: baryon and ADM masses, angular momentum, rho_* max.

Eq. (19) M_b = sum m_a; Eq. (42) M_ADM = (int rho_2)_sb + sum m_a rho~_a with
rho~ = rho_1 / rho_* at the particles; Eq. (44) J_i = eps_ijk sum m_a x^j u~_k; the surface
forms Eqs. (41) and (43) come from the field solver (``Metric.globals``).  Under equatorial
symmetry each stored particle stands for itself and its mirror image (z -> -z, u~_z -> -u~_z),
each with half the mass; the sums include the mirror.
"""

from __future__ import annotations

import numpy as np

from .interfaces import EquationOfState, Metric, MetricAtPoints, ParticleState
from .records import ParticleQuantities, Symmetry

__all__ = ["angular_momentum_particles", "adm_mass_particles", "core_diagnostics", "mirrored"]


def mirrored(state: ParticleState, symmetry: str):
    """Positions, momenta and masses including mirror images under equatorial symmetry."""
    if not Symmetry.of(symmetry).mirror:
        return state.positions, state.u_tilde, state.masses
    flip = np.array([1.0, 1.0, -1.0])
    x = np.concatenate([state.positions, state.positions * flip])
    u = np.concatenate([state.u_tilde, state.u_tilde * flip])
    m = np.concatenate([state.masses, state.masses]) * 0.5
    return x, u, m


def angular_momentum_particles(state: ParticleState, symmetry: str = "none",
                               u_tilde: np.ndarray | None = None) -> np.ndarray:
    """Eq. (44): J_i = eps_ijk sum_a m_a x^j u~_k (3,)."""
    if u_tilde is not None:
        state = ParticleState(state.ids, state.positions, u_tilde, state.masses,
                              state.smoothing_length, state.entropy)
    x, u, m = mirrored(state, symmetry)
    return (m[:, None] * np.cross(x, u)).sum(0)


def adm_mass_particles(masses, rho_tilde, metric: Metric) -> float:
    """Eq. (42): the rho_2 volume integral from the solver plus sum m_a rho~_a."""
    rho2 = metric.globals.get("adm_mass_rho2", np.nan)
    return float(rho2 + np.dot(masses, rho_tilde))


def rho_tilde_at_particles(hydro, eos: EquationOfState, metric_at: MetricAtPoints):
    """rho~ = rho_1 / rho_* at the particles (Eq. 42), from the hydro's particle state."""
    from .physics import cf

    q = ParticleQuantities.of(hydro.particle_quantities())
    gamma_n, rho = q.lorentz_factor, q.rho
    if gamma_n is None or rho is None:
        return None
    state = eos.evaluate(rho, hydro.state().entropy)
    return cf.rho1_over_rho_star(gamma_n, rho, state, metric_at.conformal_factor)


def core_diagnostics(*, state: ParticleState, hydro, eos: EquationOfState, metric: Metric,
                     metric_at: MetricAtPoints, u_tilde_sync: np.ndarray,
                     velocities: np.ndarray | None = None,
                     symmetry: str, omega_estimator: str = "inertia") -> dict[str, object]:
    """The core time-series row entries for one step (NaN where not computable).

    With ``velocities`` (v^i at the observed time) the quadrupole diagnostics of
    :func:`cfframe.quadrupole.step_quadrupole` are added (Eqs. 48-53, 96, 97): ``omega``,
    ``gw_luminosity``, ``gw_torque`` and the rho_2 part of ``quadrupole_dot`` with the
    ``omega_estimator`` of the run's back-reaction
    (:func:`cfframe.quadrupole.omega_estimator_of`), every estimator as ``omega_<name>``,
    and ``quadrupole_center``, the centre they are taken about.
    """
    rho_star = ParticleQuantities.of(hydro.particle_quantities()).rho_star
    rho_tilde = rho_tilde_at_particles(hydro, eos, metric_at)
    g = metric.globals
    gw = {}
    if velocities is not None:
        from .quadrupole import step_quadrupole

        gw = step_quadrupole(state.masses, state.positions, velocities,
                             rho_tilde if rho_tilde is not None else 1.0,
                             g.get("rho2_moment"), symmetry=symmetry,
                             omega_estimator=omega_estimator, all_estimators=True)
    return {**gw,
        "baryon_mass": float(state.masses.sum()),
        "adm_mass_sph": (adm_mass_particles(state.masses, rho_tilde, metric)
                         if rho_tilde is not None else np.nan),
        "adm_mass_surface": float(g.get("adm_mass_surface", np.nan)),
        "angular_momentum_sph": angular_momentum_particles(state, symmetry, u_tilde_sync),
        "angular_momentum_surface": np.asarray(g.get("angular_momentum_surface",
                                                     np.full(3, np.nan)), dtype=float),
        "rho_star_max": float(rho_star.max()) if rho_star is not None and len(rho_star)
        else np.nan,
        "lapse_min": float(metric_at.lapse.min()) if len(metric_at.lapse) else np.nan,
        "conformal_factor_max": float(metric_at.conformal_factor.max())
        if len(metric_at.conformal_factor) else np.nan,
    }
