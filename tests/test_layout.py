"""The layout of a run (cfframe.layout): the single body, its checkpoint record, and the
hook a change of the number of bodies fires (the binary -> single switch of a merger)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import STANDIN_SCENE

from cfframe import evolve
from cfframe.evolve import Run
from cfframe.hookspecs import hookimpl
from cfframe.interfaces import Body, Layout
from cfframe.io.checkpoint import read_checkpoint
from cfframe.layout import layout_changed, layout_from_tree, layout_to_tree, single_body
from cfframe.registry import plugin_manager
from cfframe.scene import loads_scene


def test_single_body_centre_and_radii_off_the_origin():
    """Mass-weighted centre; surface radius from the density cut; support adds 2h."""
    rng = np.random.default_rng(0)
    c = np.array([3.0, -2.0, 1.0])
    x = c + rng.normal(size=(500, 3))
    m = rng.uniform(0.5, 1.5, 500)
    x -= (m[:, None] * (x - c)).sum(0) / m.sum()  # centre of mass exactly at c
    rho = np.exp(-np.linalg.norm(x - c, axis=1) ** 2)
    h = np.full(500, 0.1)
    b = single_body(x, m, h, rho)
    np.testing.assert_allclose(b.center, c, atol=1e-12)
    r = np.linalg.norm(x - c, axis=1)
    keep = rho >= 1e-4 * rho.max()
    assert b.surface_radius == pytest.approx(r[keep].max(), rel=1e-13)
    assert b.support_radius == pytest.approx((r + 0.2).max(), rel=1e-13)
    # under a mirror symmetry the centre lies in the plane
    assert single_body(x, m, h, rho, symmetry="equatorial").center[2] == 0.0


def test_layout_tree_round_trip_is_exact():
    lay = Layout(bodies=(Body(center=np.array([1.0, 2.0, 0.0]), surface_radius=3.25,
                              support_radius=4.5, axes=np.array([3.25, 3.0, 2.9]),
                              angle=0.1, weights=np.linspace(0, 1, 7)),
                         Body(center=np.array([-1.0, 0.5, 0.0]), surface_radius=2.0,
                              support_radius=2.5)),
                 symmetry="equatorial", frame_angle=0.3,
                 frame_center=np.array([0.1, 0.2, 0.0]))
    back = layout_from_tree(layout_to_tree(lay))
    assert back.symmetry == "equatorial" and back.frame_angle == 0.3
    np.testing.assert_array_equal(back.frame_center, lay.frame_center)
    for a, b in zip(lay.bodies, back.bodies):
        np.testing.assert_array_equal(a.center, b.center)
        assert (a.surface_radius, a.support_radius, a.angle) == \
            (b.surface_radius, b.support_radius, b.angle)
        assert (a.axes is None) == (b.axes is None) and (a.weights is None) == (b.weights is None)
    np.testing.assert_array_equal(back.bodies[0].weights, lay.bodies[0].weights)
    assert not layout_changed(None, lay)
    assert layout_changed(lay, Layout(bodies=lay.bodies[:1]))
    assert not layout_changed(lay, back)


def test_layout_change_fires_the_hook_and_the_layout_is_checkpointed(standin, tmp_path,
                                                                     monkeypatch):
    """A layout that goes from two bodies to one mid-run (the flat solver accepts both)
    calls cfframe_layout_changed once, before the solve on the new layout; the checkpoint
    keeps the last layout and a resumed run restores it."""
    real = evolve.compute_layout
    state = {"calls": 0}

    def two_then_one(hydro, symmetry="none", options=None, previous=None):
        lay = real(hydro, symmetry, options)
        state["calls"] += 1
        if state["calls"] <= 20:  # ten steps of two bodies (two layouts per step)
            b = lay.bodies[0]
            other = Body(center=b.center + 50.0, surface_radius=1.0, support_radius=1.0)
            return Layout(bodies=(b, other), symmetry=lay.symmetry)
        return lay

    monkeypatch.setattr(evolve, "compute_layout", two_then_one)
    seen = []

    class Watcher:
        @hookimpl
        def cfframe_layout_changed(self, run, before, after):
            seen.append((run.step, len(before.bodies), len(after.bodies)))

    pm = plugin_manager()
    w = Watcher()
    pm.register(w)
    try:
        run = Run(loads_scene(STANDIN_SCENE), tmp_path / "r", quiet=True)
        assert run.execute() == 0
    finally:
        pm.unregister(w)
    assert seen == [(10, 2, 1)]
    tree, _ = read_checkpoint(tmp_path / "r" / "checkpoint.h5")
    saved = layout_from_tree(tree["layout"])
    assert len(saved.bodies) == 1 and len(run.layout.bodies) == 1
    restored = []

    class AtStart:
        @hookimpl
        def cfframe_run_start(self, run):
            restored.append(run.layout)

    a = AtStart()
    pm.register(a)
    try:
        again = Run(loads_scene(STANDIN_SCENE, ("run.t_end=3",)), tmp_path / "r",
                    resume=True, quiet=True)
        assert again.execute() == 0
    finally:
        pm.unregister(a)
    np.testing.assert_array_equal(restored[0].bodies[0].center, saved.bodies[0].center)
    assert restored[0].bodies[0].surface_radius == saved.bodies[0].surface_radius
