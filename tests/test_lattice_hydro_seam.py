"""The HCP lattice asks the hydro scheme for its density (the core imports no plugin):
the SPH scheme's three initial-data methods are the plugin's own functions, the lattice
goes through them only, and a scheme without them is refused with its name."""

from __future__ import annotations

import ast
import math

import numpy as np
import pytest
from cfframe_sph import SPH
from cfframe_sph.density import density
from cfframe_sph.kernel import smoothing_length_for_neighbours
from conftest import ROOT, STANDIN_SCENE, run_cli

from cfframe.errors import ParticleError, SceneError
from cfframe.initial_data.lattice import build_lattice, hcp_number_density, hcp_points


def n1_polytrope(x):
    r = np.linalg.norm(x, axis=1)
    return np.where(r < 1.0, np.sinc(r), 0.0)


class CountingSPH(SPH):
    """SPH, counting the initial-data calls (the lattice must use these and nothing else)."""

    def __init__(self, options=None):
        super().__init__(options)
        self.calls = {"smoothing_length_for_neighbours": 0, "relaxed_smoothing_length": 0,
                      "density_estimator": 0, "estimate": 0}

    def smoothing_length_for_neighbours(self, number_density, n_neighbours):
        self.calls["smoothing_length_for_neighbours"] += 1
        return super().smoothing_length_for_neighbours(number_density, n_neighbours)

    def relaxed_smoothing_length(self, positions, smoothing_length, n_neighbours,
                                 symmetry="none"):
        self.calls["relaxed_smoothing_length"] += 1
        return super().relaxed_smoothing_length(positions, smoothing_length, n_neighbours,
                                                symmetry)

    def density_estimator(self, positions, smoothing_length, symmetry="none"):
        self.calls["density_estimator"] += 1
        est = super().density_estimator(positions, smoothing_length, symmetry)

        def counted(masses):
            self.calls["estimate"] += 1
            return est(masses)

        return counted


def test_sph_methods_are_the_plugins_functions():
    sph = SPH()
    n_lat = hcp_number_density(0.2)
    assert sph.smoothing_length_for_neighbours(n_lat, 50.0) == \
        float(smoothing_length_for_neighbours(n_lat, 50.0))
    pts = hcp_points(0.2, [-1, -1, 0], [1, 1, 1])
    pts = pts[np.linalg.norm(pts, axis=1) < 1]
    h = np.full(len(pts), 0.3)
    m = np.random.default_rng(3).uniform(0.5, 1.5, len(pts))  # fixed seed
    for sym, mirror in (("none", False), ("equatorial", True), ("spherical", True)):
        est = sph.density_estimator(pts, h, sym)
        assert np.array_equal(est(m), density(pts, h, m, mirror=mirror)[0])
        assert np.array_equal(est(2 * m), density(pts, h, 2 * m, mirror=mirror)[0])
    hr = sph.relaxed_smoothing_length(pts, h, 50.0, "equatorial")
    n_s = density(pts, hr, 1.0, mirror=True)[2]
    assert np.max(np.abs(n_s / 50.0 - 1)) < 1e-6
    with pytest.raises(ParticleError, match="unknown symmetry 'axial'"):
        sph.density_estimator(pts, h, "axial")


def test_lattice_goes_through_the_seam_only():
    hydro = CountingSPH()
    res = build_lattice(n1_polytrope, hydro=hydro, radius=1.0, n_particles=600,
                        symmetry="equatorial", n_neighbours=50, adapt_smoothing=True,
                        tolerance=0.01)
    c = hydro.calls
    assert c["smoothing_length_for_neighbours"] == 1
    assert c["relaxed_smoothing_length"] >= 1
    assert c["density_estimator"] >= 1 and c["estimate"] == res.iterations + \
        c["density_estimator"]
    ref = build_lattice(n1_polytrope, hydro=SPH(), radius=1.0, n_particles=600,
                        symmetry="equatorial", n_neighbours=50, adapt_smoothing=True,
                        tolerance=0.01)
    for f in ("positions", "masses", "smoothing_length", "entropy"):
        assert np.array_equal(getattr(res.state, f), getattr(ref.state, f))


def test_core_lattice_imports_no_plugin():
    tree = ast.parse((ROOT / "cfframe" / "initial_data" / "lattice.py").read_text())
    mods = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    mods |= {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not [m for m in mods if m.startswith("cfframe_")]


def test_a_hydro_without_the_methods_is_named(standin):
    from standin_plugins import StandInHydro

    hydro = StandInHydro()
    hydro.entry_point_name = "standin"
    with pytest.raises(SceneError, match=r"hydro scheme 'standin' \(standin_plugins."
                                         r"StandInHydro\) does not provide "
                                         r"smoothing_length_for_neighbours\(\), needed for "
                                         r"HCP-lattice initial data"):
        build_lattice(n1_polytrope, hydro=hydro, radius=1.0, n_particles=300)
    with pytest.raises(SceneError, match=r"does not provide density_estimator\(\)"):
        build_lattice(n1_polytrope, hydro=hydro, radius=1.0, n_particles=300,
                      smoothing_length=0.2)
    with pytest.raises(SceneError, match="no hydro scheme given"):
        build_lattice(n1_polytrope, hydro=None, radius=1.0, n_particles=300)


def test_a_tov_scene_with_such_a_hydro_exits_2(standin, tmp_path):
    scene = tmp_path / "tov-standin.toml"
    scene.write_text(STANDIN_SCENE.replace('kind = "cloud"\nparticles = 40',
                                           'kind = "tov"\nparticles = 200'))
    proc = run_cli(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet"],
                   env=standin["env"])
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "hydro scheme 'standin'" in proc.stderr and "does not provide" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_builtin_builder_bit_identical_through_the_scene_components():
    """tov built with the components record equals a lattice built by hand with SPH."""
    from cfframe import registry
    from cfframe.initial_data import tov
    from cfframe.initial_data.registry import SceneComponents, get
    from cfframe.options import build_options

    eos = registry.create("eos", "polytrope", gamma=2.0, k=1.0)
    b = get("tov")
    init = b.build(build_options(b.Options, {"particles": 300}, where="initial_data"),
                   SceneComponents(eos=eos, hydro=registry.create("hydro", "sph"),
                                   symmetry="spherical"))
    star = tov.solve(eos, adm_mass=1.0, radius=6.874)
    lat = build_lattice(lambda x: star.profile(np.linalg.norm(x, axis=1))["rho_star"],
                        hydro=SPH(), radius=star.radius, n_particles=300,
                        symmetry="spherical", n_neighbours=50.0,
                        entropy=star.eos.reference_entropy, tolerance=0.0025)
    for f in ("positions", "masses", "smoothing_length", "entropy"):
        assert np.array_equal(getattr(init.state, f), getattr(lat.state, f))
    assert math.isclose(init.info["k"], star.eos.reference_entropy)
