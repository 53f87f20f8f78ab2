"""A TOV star on the HCP lattice, evolved in the exact OV metric held fixed (paper Sec. IV A).

Gamma = 2, M0 = 1, conformal radius r_s = 6.874 (tov.solve); the lattice masses are fitted
to rho_* = A^3 rho within 0.25 %; the metric at the particles is the exact isotropic OV
metric (lapse, conformal factor and their gradients from ``TOVStar.profile``), so Eq. (39)
runs with its real metric factors.  The star must stay in equilibrium to the SPH noise
level: the largest rho_* stays within a few per cent of the OV value and the mass-weighted
rms velocity stays a small fraction of the central sound speed, with no secular drift.
"""

from __future__ import annotations

import numpy as np
import pytest
from cfframe_eos.polytrope import Polytrope, PolytropeOptions
from cfframe_sph import SPH
from sph_helpers import evolve

from cfframe.initial_data import tov
from cfframe.initial_data.builders import spherical_metric
from cfframe.initial_data.lattice import build_lattice


def run_star(n_particles, t_end, symmetry="equatorial", n_neighbours=50.0):
    star = tov.solve(Polytrope(PolytropeOptions(gamma=2.0, k=100.0)), adm_mass=1.0,
                     radius=6.874)
    eos = star.eos

    def target(x):
        return star.profile(np.linalg.norm(x, axis=1))["rho_star"]

    sph = SPH(SPH.Options(n_neighbours=n_neighbours))
    lat = build_lattice(target, hydro=sph, radius=star.radius, n_particles=n_particles,
                        symmetry=symmetry, n_neighbours=n_neighbours,
                        entropy=eos.reference_entropy, adapt_smoothing=True)
    metric = spherical_metric(star.profile)
    centre = star.profile(np.zeros(1))
    sph.initialize(lat.state, eos, symmetry)
    rows = []

    def observe(t, s, acc, v):
        st = s.state()
        u = st.u_tilde                                  # synchronised to t
        v_rms = np.sqrt(np.sum(st.masses * np.sum(u * u, axis=1)) / st.masses.sum())
        rows.append((t, s.particle_quantities()["rho_star"].max(), v_rms))

    steps = evolve(sph, t_end, metric=metric, observe=observe)
    rows = np.array(rows)
    cs_c = float(np.sqrt(centre["cs2"][0]))
    return {"lattice": lat, "rows": rows, "steps": steps, "rho_c": float(centre["rho_star"][0]),
            "cs_c": cs_c, "baryon_mass": star.baryon_mass}


def summary(res):
    rows, rho_c = res["rows"], res["rho_c"]
    drift = rows[:, 1] / rho_c - 1
    half = len(rows) // 2
    return {"max_rho_dev": float(np.abs(drift).max()),
            "mean_rho_dev_first_half": float(drift[:half].mean()),
            "mean_rho_dev_second_half": float(drift[half:].mean()),
            "max_v_rms": float(rows[:, 2].max()), "cs_c": res["cs_c"], "steps": res["steps"],
            "particles": res["lattice"].state.n,
            "lattice_deviation": res["lattice"].max_deviation}


def test_tov_star_stays_in_equilibrium_in_fixed_metric():
    res = run_star(2500, 40.0)
    s = summary(res)
    print(s)
    assert s["lattice_deviation"] < 0.0025
    assert s["max_rho_dev"] < 0.06
    assert s["max_v_rms"] < 0.1 * s["cs_c"]
    # no secular drift: the two halves' mean density agree to the noise level
    assert abs(s["mean_rho_dev_second_half"] - s["mean_rho_dev_first_half"]) < 0.03


@pytest.mark.slow
def test_tov_equilibrium_noise_falls_with_resolution():
    coarse = summary(run_star(2500, 40.0))
    fine = summary(run_star(20000, 40.0))
    print(coarse, fine)
    assert fine["max_v_rms"] < coarse["max_v_rms"]
    assert fine["max_rho_dev"] < 0.04
