"""The binary -> single switch on a real configuration (issue 15; paper Sec. III B, Fig. 13).

Two OV1 stars released from rest at d = 2.3 r_s (docs/scripts/tov_pair_collision.toml,
smaller) fall together until the neck ratio reaches merge_neck_ratio and the layout
becomes one merged body.  On the particles of the last binary snapshot the metric is
solved both ways -- two domain sets, and one set about the centre of mass -- and N, A at
every particle are compared, each side also against a multigrid solve of the same
particles (one grid, no split).  Measured with 600 particles per star at t = 44.1
(docs/binary-field-solves.md): single vs binary at 17x13x12 N max 3.4e-3, mean 8.5e-4;
paper Fig. 13: max 0.8 %, mean 0.2 %.  What sets it is the single expansion's angular
resolution of the two cores (3 % at 13x9x8).

Slow (a 300-particle-per-star run to the merge, about 5 minutes on one core):
python -m pytest -m slow tests/test_binary_transition.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cfframe import registry
from cfframe.evolve import Run
from cfframe.interfaces import Layout, MetricAtPoints
from cfframe.io import read_timeseries
from cfframe.io.snapshots import read_snapshot
from cfframe.layout import LayoutOptions, layout_from_tree, particle_layout
from cfframe.scene import loads_scene

SCENE = Path(__file__).parents[1] / "docs" / "scripts" / "tov_pair_collision.toml"


@pytest.mark.slow
def test_binary_and_merged_descriptions_agree_at_the_switch(tmp_path):
    scene = loads_scene(SCENE.read_text(), ["initial_data.particles=300", "run.t_end=60.0"])
    run = Run(scene, tmp_path / "run", quiet=True)
    assert run.execute() == 0
    ts = read_timeseries(tmp_path / "run")
    merged = np.flatnonzero(ts["layout_merged"] > 0)
    assert len(merged), "the stars did not merge by t = 60"
    # separation at the switch: the neck reaches half the peak density in contact
    assert ts["layout_neck_ratio"][merged[0] - 1] < 0.5
    assert 1.3 * 6.874 < ts["layout_separation"][merged[0] - 1] < 1.8 * 6.874
    snaps = [read_snapshot(p) for p in sorted((tmp_path / "run").glob("snap_*.h5"))]
    snap = [s for s in snaps if len(s.layout["bodies"]) == 2][-1]
    eos = registry.create("eos", "polytrope", gamma=2.0, k=1.0)
    hydro = registry.create("hydro", "sph")
    hydro.initialize(snap.state, eos, "equatorial")
    hydro.prepare(MetricAtPoints.flat(snap.state.n))
    st = hydro.state()
    rho = hydro.particle_quantities()["rho_star"]
    binary = particle_layout(st.positions, st.masses, st.smoothing_length, rho,
                             symmetry="equatorial", ids=st.ids,
                             previous=layout_from_tree(snap.layout),
                             options=LayoutOptions(merge_neck_ratio=2.0))
    assert binary.kind == "binary"
    single = particle_layout(st.positions, st.masses, st.smoothing_length, rho,
                             symmetry="equatorial", ids=st.ids,
                             previous=Layout(bodies=binary.bodies[:1], merged=True,
                                             symmetry="equatorial"))
    assert single.kind == "merged"
    spectral = registry.create("field_solver", "spectral", n_r=17, n_theta=13, n_phi=12)
    at_b = spectral.solve(hydro.sample, eos, binary).at(st.positions)
    at_s = spectral.solve(hydro.sample, eos, single).at(st.positions)
    grid = registry.create("field_solver", "multigrid", cells=64, order=4)
    at_g = grid.solve(hydro.sample, eos, binary).at(st.positions)
    for q in ("lapse", "conformal_factor"):
        switch = np.abs(getattr(at_s, q) / getattr(at_b, q) - 1)
        # within the paper's Fig. 13 (max 0.8 %, mean 0.2 %)
        assert switch.max() < 8e-3 and switch.mean() < 2e-3, (q, switch.max(), switch.mean())
        # the binary side is at least as close to the one-grid solve as the single side
        db = np.abs(getattr(at_b, q) / getattr(at_g, q) - 1).max()
        ds = np.abs(getattr(at_s, q) / getattr(at_g, q) - 1).max()
        assert db < 5e-3 and db <= ds * 1.05, (q, db, ds)
