"""A binary in the run loop: two OV stars released from rest (initial data ``tov_pair``),
the binary layout computed every step and written to the time series, the spectral
solver's two domain sets, and a resumed run continuing bit-identically (the layout's
membership depends on the previous step's frame, so it must come back from the
checkpoint).

The pull is checked against independent limits: two masses at rest attract less than
Newton says, at first post-Newtonian order (Einstein-Infeld-Hoffmann at rest, in harmonic
coordinates, which agree with the CF ones at this order: each body falls with
a = (M_2/d^2)(1 - 5 M_1/d - 4 M_2/d)).  Measured at d = 24 = 3.5 r_s with M = 1.01 per
star: d'' = 0.71 x Newton's; 1PN alone gives 0.62.
"""

from __future__ import annotations

import numpy as np
import pytest

from cfframe.evolve import Run
from cfframe.io import read_timeseries
from cfframe.scene import loads_scene

PAIR = """\
[scene]
name = "tov_pair_test"
description = "two OV1-like stars released from rest (binary layout test)"
[eos]
name = "polytrope"
gamma = 2.0
k = 1.0
[hydro]
name = "sph"
[field_solver]
name = "spectral"
tolerance = 1e-9
[field_solver.spectral]
n_r = 13
n_theta = 9
n_phi = 8
[backreaction]
name = "none"
[initial_data]
kind = "tov_pair"
adm_mass = 1.0
radius = 6.874
particles = 300
separation = 24.0
[run]
t_end = 8.0
symmetry = "equatorial"
output_every = 4.0
checkpoint_every = 4.0
figures = false
"""


@pytest.fixture(scope="module")
def pair_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pair") / "full"
    run = Run(loads_scene(PAIR), out, quiet=True)
    assert run.execute() == 0
    return out, read_timeseries(out)


def test_the_layout_is_a_binary_in_the_time_series_and_the_stars_fall(pair_run):
    _, ts = pair_run
    assert np.all(ts["layout_bodies"] == 2) and np.all(ts["layout_merged"] == 0)
    np.testing.assert_allclose(ts["layout_centers"][0], [[-12, 0, 0], [12, 0, 0]], atol=1e-9)
    assert ts["layout_centers"].shape[1:] == (2, 3) and ts["layout_axes"].shape[1:] == (2, 3)
    # the ellipsoid through the particles of a lattice star: nearly a sphere, inside the
    # stellar radius by about the outermost particles' depth (measured 0.89-0.96 r_s)
    assert np.all((ts["layout_axes"][0] > 0.85 * 6.874) & (ts["layout_axes"][0] < 6.874))
    np.testing.assert_array_equal(ts["layout_neck_ratio"], 0.0)
    t, d = ts["t"], ts["layout_separation"]
    assert np.all(np.diff(d) < 0)  # released from rest, they fall together
    dd = 2 * np.polyfit(t, d, 2)[0]
    M = ts["adm_mass_surface"][0] / 2  # each star's mass, less half the binding
    newton = -2 * M / 24.0**2
    eih = newton * (1 - 9 * M / 24.0)
    # weaker than Newton's pull, of the first post-Newtonian size (measured 0.71)
    assert eih / newton - 0.05 < dd / newton < 0.85
    # the surface ADM mass (Eq. 41) and the particle form (Eq. 42, rho_2 = 0 at rest):
    # measured 1.4e-4 apart, the sampling error of 300-particle stars
    np.testing.assert_allclose(ts["adm_mass_sph"], ts["adm_mass_surface"], rtol=3e-4)


def test_a_resumed_binary_run_continues_bit_identically(pair_run, tmp_path):
    out, ts = pair_run
    first = Run(loads_scene(PAIR, ["run.t_end=4.0"]), tmp_path / "r", quiet=True)
    assert first.execute() == 0
    again = Run(loads_scene(PAIR), tmp_path / "r", resume=True, quiet=True)
    assert again.execute() == 0
    ts2 = read_timeseries(tmp_path / "r")
    for key in ("t", "layout_centers", "layout_axes", "layout_lag_angles",
                "layout_separation", "adm_mass_surface", "rho_star_max"):
        assert np.array_equal(ts2[key], ts[key]), key


def test_tov_pair_labels_its_stars_and_refuses_overlapping_lattices():
    from cfframe import registry
    from cfframe.errors import SceneError
    from cfframe.evolve import _initial_layout
    from cfframe.initial_data.registry import InitialData, SceneComponents, get
    from cfframe.layout import LayoutOptions
    from cfframe.options import build_options

    eos = registry.create("eos", "polytrope", gamma=2.0, k=1.0)
    b = get("tov_pair")
    comps = SceneComponents(eos=eos, hydro=registry.create("hydro", "sph"),
                            symmetry="equatorial")
    init = b.build(build_options(b.Options, {"particles": 100, "separation": 16.0},
                                 where="initial_data"), comps)
    n = init.state.n // 2
    np.testing.assert_array_equal(init.bodies, np.repeat([0, 1], n))
    # star 2 is star 1 moved by d along x, with ids after star 1's
    np.testing.assert_allclose(init.state.positions[n:] - init.state.positions[:n],
                               [[16.0, 0, 0]] * n)
    assert init.state.ids[n:].min() > init.state.ids[:n].max()
    lay = _initial_layout(init, "equatorial", LayoutOptions())
    assert lay.kind == "binary" and lay.separation == pytest.approx(16.0)
    with pytest.raises(SceneError, match=r"separation = 12\.0 must exceed twice the stellar"):
        b.build(build_options(b.Options, {"particles": 100, "separation": 12.0},
                              where="initial_data"), comps)
    bad = InitialData(state=init.state, bodies=np.zeros(init.state.n))
    with pytest.raises(SceneError, match=r"\[initial_data\] bodies: expected a label 0 or 1"):
        _initial_layout(bad, "equatorial", LayoutOptions())
