"""The OV star sampled by SPH particles (paper Sec. IV A, Fig. 3): the CF solve from the
SPH matter at the spectral nodes gives N and A at the particles within 1 % of the exact
isotropic solution at 1e4 particles and 0.5 % at 1e5 (the paper: "within 1 % for all
particles")."""

from __future__ import annotations

import numpy as np
import pytest

tov = pytest.importorskip("cfframe.initial_data.tov")
lattice = pytest.importorskip("cfframe.initial_data.lattice")
sph_scheme = pytest.importorskip("cfframe_sph.scheme")

from cfframe_eos.polytrope import Polytrope, PolytropeOptions  # noqa: E402
from cfframe_spectral.solver import SpectralSolver  # noqa: E402

from cfframe.interfaces import Layout, MetricAtPoints  # noqa: E402
from cfframe.layout import single_body  # noqa: E402


def _sph_star(n, symmetry):
    eos = Polytrope(PolytropeOptions(gamma=2.0, k=100.0))
    star = tov.solve(eos, central_density=1.28e-3)
    sph = sph_scheme.SPH(sph_scheme.SPH.Options())
    lat = lattice.build_lattice(
        lambda p: star.profile(np.linalg.norm(p, axis=1))["rho_star"], hydro=sph,
        radius=star.radius, n_particles=n, symmetry=symmetry, entropy=100.0,
        max_iterations=100, raise_on_failure=False)
    sph.initialize(lat.state, eos, symmetry)
    x = sph.positions
    p = star.profile(np.linalg.norm(x, axis=1))
    z3 = np.zeros((len(x), 3))
    sph.prepare(MetricAtPoints(p["lapse"], p["conformal_factor"], z3, z3, z3,
                               np.zeros((len(x), 3, 3))))
    return eos, star, lat, sph


def _errors(n, symmetry):
    eos, star, lat, sph = _sph_star(n, symmetry)
    st = sph.state()
    body = single_body(st.positions, st.masses, st.smoothing_length,
                       sph.particle_quantities().get("rho_star"), symmetry=symmetry)
    m = SpectralSolver().solve(sph.sample, eos, Layout(bodies=(body,), symmetry=symmetry))
    at = m.at(sph.positions)
    exact = star.profile(np.linalg.norm(sph.positions - body.center, axis=1))
    eN = np.abs(at.lapse / exact["lapse"] - 1).max()
    eA = np.abs(at.conformal_factor / exact["conformal_factor"] - 1).max()
    print(f"SPH OV star, {sph.positions.shape[0]} particles ({symmetry}), lattice deviation "
          f"{lat.max_deviation:.2e}: max rel. error N {eN:.2e}, A {eA:.2e}; M_ADM "
          f"{m.globals['adm_mass_surface'] / star.adm_mass - 1:+.2e} (surface), "
          f"{m.record.iterations} iterations")
    return eN, eA


def test_sph_sampled_ov_star_1e4():
    eN, eA = _errors(10_000, "none")
    assert eN < 0.01 and eA < 0.01


@pytest.mark.slow
def test_sph_sampled_ov_star_1e5():
    eN, eA = _errors(100_000, "equatorial")
    assert eN < 0.005 and eA < 0.005
