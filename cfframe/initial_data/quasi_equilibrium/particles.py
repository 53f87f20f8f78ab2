"""SPH particles from a quasi-equilibrium binary (paper Sec. III A), and how well the
particles' own first field solve reproduces the QE fields.

:func:`binary_particles`: one HCP lattice of constant spacing over a box holding both stars
(smoothing lengths relaxed to the neighbour number by the scheme's own rule, or the paper's
constant h) (z >= 0 under equatorial symmetry), sites kept where the QE
rho_* is positive, masses iterated until the SPH density matches rho_* to ``tolerance``
of the central value (:func:`cfframe.initial_data.lattice.build_lattice`, the scheme's own
density sum), ``u~_i`` the QE specific momentum at each site (``d_i Psi`` for an
irrotational binary), the cold EOS' entropy label, and each particle's star.

:func:`particle_field_differences`: the first field solve from the particles (the run's
own route: the hydro scheme's sampler, the binary layout of the two labelled stars)
against the QE metric at the particles.  The differences are what sets the spurious
initial motion (the paper blames its 4 % separation wobble on them).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..lattice import LatticeResult, build_lattice
from .solver import QEBinary

__all__ = ["binary_particles", "particle_field_differences"]


def binary_particles(qe: QEBinary, *, hydro, symmetry: str = "equatorial",
                     particles_per_star: int = 2000, neighbours: float = 50.0,
                     tolerance: float = 0.0025, relaxed_smoothing: bool = True
                     ) -> tuple[LatticeResult, np.ndarray]:
    """The lattice (module docstring) and the star label (0, 1) of every particle.

    ``relaxed_smoothing``: fit the masses with h relaxed to ``neighbours`` by the scheme's
    own rule (``build_lattice(adapt_smoothing=True)``), the h the evolution keeps; False
    gives the paper's constant h, which the scheme's relaxation shrinks by ~10 % in the
    interior over the first steps (for ``sph`` with 50 neighbours), so the fitted masses
    are out of equilibrium from the start (docs/binary-runs.md)."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for s in qe.stars:
        R = 1.02 * s.grid.max_radius
        lo = np.minimum(lo, s.center - R)
        hi = np.maximum(hi, s.center + R)
    if symmetry in ("equatorial", "spherical"):
        lo[2] = 0.0

    def rho_star(x):
        return qe.matter(x)["rho_star"]

    def u_tilde(x):
        return qe.matter(x)["u_tilde"]

    lat = build_lattice(rho_star, hydro=hydro, bounds=(lo, hi),
                        n_particles=2 * particles_per_star,
                        symmetry=symmetry, n_neighbours=neighbours, u_tilde=u_tilde,
                        entropy=float(qe.eos.reference_entropy), tolerance=tolerance,
                        adapt_smoothing=relaxed_smoothing)
    labels = qe.matter(lat.state.positions)["star"]
    if np.any(labels < 0):
        raise ValueError(f"{int(np.sum(labels < 0))} lattice sites lie outside both stars")
    return lat, labels


def particle_field_differences(qe: QEBinary, state, labels, *, hydro, eos, field_solver,
                               symmetry: str = "equatorial", layout_options=None
                               ) -> dict[str, Any]:
    """Relative differences of N, A and N^i between the particles' first field solve and
    the QE fields, at the particles (max and mass-weighted mean): ``lapse``,
    ``conformal_factor``, ``shift`` (relative to the largest |N^i|)."""
    from ...layout import binary_layout

    hydro.initialize(state, eos, symmetry)
    hydro.prepare(qe.metric_at(np.asarray(hydro.positions)))
    # the scheme may reorder its particles while preparing: read them back afterwards
    m_qe = qe.metric_at(np.asarray(hydro.positions))
    # the layout in the scheme's storage order (its sampler's weights are in that order)
    st = hydro.state()
    order = np.argsort(np.asarray(state.ids))
    lab = np.asarray(labels)[order][np.searchsorted(np.asarray(state.ids)[order],
                                                    np.asarray(st.ids))]
    layout = binary_layout(st.positions, st.masses, st.smoothing_length, None, lab == 1,
                           symmetry=symmetry, options=layout_options)
    metric = field_solver.solve(hydro.sample, eos, layout)
    m_p = metric.at(np.asarray(hydro.positions))
    w = np.asarray(st.masses) / np.sum(st.masses)
    out: dict[str, Any] = {}
    for name in ("lapse", "conformal_factor"):
        a, b = getattr(m_p, name), getattr(m_qe, name)
        rel = np.abs(a - b) / np.abs(b)
        out[name] = {"max": float(rel.max()), "mean": float(w @ rel)}
    scale = float(np.linalg.norm(m_qe.shift, axis=1).max())
    rel = np.linalg.norm(m_p.shift - m_qe.shift, axis=1) / scale
    out["shift"] = {"max": float(rel.max()), "mean": float(w @ rel)}
    g_p, g_qe = metric.globals, qe.metric.globals
    for key in ("adm_mass_surface", "komar_mass_surface"):
        if key in g_p and key in g_qe:
            out[key] = {"particles": float(g_p[key]), "qe": float(g_qe[key])}
    Jp = np.asarray(g_p.get("angular_momentum_surface", np.full(3, np.nan)))[2]
    Jq = np.asarray(g_qe.get("angular_momentum_surface", np.full(3, np.nan)))[2]
    out["angular_momentum"] = {"particles": float(Jp), "qe": float(Jq)}
    out["baryon_mass"] = {"particles": float(np.sum(st.masses)),
                          "qe": float(sum(s.baryon_mass for s in qe.stars))}
    out["particles"] = int(state.n)
    return out
