"""The whole loop with the flat solver and a stand-in hydro registered through a temporary
entry point: discovery, validation, steps, hooks, snapshots, time series, checkpoint,
bit-identical resume, and the failure exit codes."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from conftest import STANDIN_SCENE, run_cli

from cfframe.evolve import Run
from cfframe.hookspecs import hookimpl
from cfframe.io import read_snapshot, read_timeseries
from cfframe.registry import plugin_manager
from cfframe.scene import loads_scene


def _run(text, out, overrides=(), resume=False):
    r = Run(loads_scene(text, overrides), out, resume=resume, quiet=True)
    status = r.execute()
    return r, status


def test_run_writes_gadget_snapshots_timeseries_checkpoint(standin, tmp_path):
    out = tmp_path / "run"
    r, status = _run(STANDIN_SCENE, out)
    assert status == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["checkpoint.h5", "scene.toml", "snap_0000.h5", "snap_0001.h5",
                     "snap_0002.h5", "snap_0003.h5", "snap_0004.h5", "timeseries.h5"]
    with h5py.File(out / "snap_0004.h5", "r") as f:
        h = f["Header"].attrs
        assert h["Time"] == pytest.approx(2.0)
        assert list(h["NumPart_ThisFile"]) == [40, 0, 0, 0, 0, 0]
        assert list(h["NumPart_Total"]) == [40, 0, 0, 0, 0, 0]
        for key in ("MassTable", "BoxSize", "NumFilesPerSnapshot", "Redshift", "Dimension"):
            assert key in h
        g = f["PartType0"]
        for key in ("ParticleIDs", "Coordinates", "Velocities", "Masses", "SmoothingLength",
                    "Density", "SpecificMomentum", "Entropy", "Pressure", "LorentzFactor",
                    "Lapse", "ConformalFactor", "Shift"):
            assert key in g, key
        ids = g["ParticleIDs"][()]
        assert np.array_equal(ids, np.arange(40) + 1000)  # sorted, stable ids
        assert np.all(g["Lapse"][()] == 1.0)
        prov = f["Provenance"].attrs
        assert "[hydro]" in prov["scene_toml"]
        assert '"standin"' in prov["components"] and "cfframe" in prov["versions"]
        # snapshots carry cfframe's units as root attributes (SWIFT readers allow only
        # SWIFT's five in /Units, docs/output.md)
        assert f.attrs["UnitSystem"] == "G=c=1"
        assert f.attrs["UnitLength_in_km"] > 0
    ts = read_timeseries(out)
    assert len(ts["t"]) == 41 and ts["t"][-1] == pytest.approx(2.0)
    for key in ("t", "dt", "baryon_mass", "adm_mass_sph", "adm_mass_surface",
                "angular_momentum_sph", "angular_momentum_surface", "rho_star_max",
                "field_iterations", "field_residual"):
        assert key in ts, key
    assert ts["angular_momentum_sph"].shape == (41, 3)
    assert np.allclose(ts["baryon_mass"], 1.0)
    assert ts["_provenance"]["units"]["UnitMass_in_Msun"] == 1.0


def test_leapfrog_is_second_order(standin, tmp_path):
    """Harmonic motion x(t) = x0 cos t + v0 sin t: the error falls as dt^2."""
    errs = []
    for c in (0.1, 0.05, 0.025):
        out = tmp_path / f"c{c}"
        _run(STANDIN_SCENE, out, (f"hydro.courant={c}", "run.output_every=2.0"))
        s0, s1 = read_snapshot(out / "snap_0000.h5"), read_snapshot(out / "snap_0001.h5")
        t = s1.time
        exact = s0.state.positions * np.cos(t) + s0.state.u_tilde * np.sin(t)
        errs.append(np.abs(s1.state.positions - exact).max())
    order = np.polyfit(np.log([0.1, 0.05, 0.025]), np.log(errs), 1)[0]
    assert abs(order - 2.0) < 0.1, (errs, order)


def test_hooks_fire_in_order(standin, tmp_path):
    calls = []

    class Recorder:
        @hookimpl
        def cfframe_run_start(self, run):
            calls.append("start")

        @hookimpl
        def cfframe_step_end(self, run, step):
            calls.append("step")

        @hookimpl
        def cfframe_snapshot_written(self, run, path):
            calls.append("snap")

        @hookimpl
        def cfframe_run_end(self, run, status):
            calls.append(f"end{status}")

        @hookimpl
        def cfframe_diagnostics(self, run, step):
            return {"extra_quantity": step.t * 2}

    pm = plugin_manager()
    rec = Recorder()
    pm.register(rec)
    try:
        _run(STANDIN_SCENE, tmp_path / "h")
    finally:
        pm.unregister(rec)
    assert calls[0] == "start" and calls[-1] == "end0"
    assert calls.count("step") == 41 and calls.count("snap") == 5
    ts = read_timeseries(tmp_path / "h")
    assert np.allclose(ts["extra_quantity"], 2 * ts["t"])


def _compare_runs(a, b):
    sa, sb = read_snapshot(a / "snap_0004.h5"), read_snapshot(b / "snap_0004.h5")
    assert sa.time == sb.time
    for k in sa.data:
        assert np.array_equal(sa.data[k], sb.data[k]), k
    ta, tb = read_timeseries(a), read_timeseries(b)
    for k in ta:
        if k.startswith("_") or k == "wall_time":
            continue
        assert np.array_equal(ta[k], tb[k], equal_nan=True), k


def test_resume_is_bit_identical(standin, tmp_path):
    full = tmp_path / "full"
    _run(STANDIN_SCENE, full, ("run.checkpoint_every=7",))
    part = tmp_path / "part"
    _, status = _run(STANDIN_SCENE, part, ("run.checkpoint_every=7", "run.t_end=1.05"))
    assert status == 0
    _, status = _run(STANDIN_SCENE, part, ("run.checkpoint_every=7",), resume=True)
    assert status == 0
    _compare_runs(full, part)


def test_resume_rejects_a_different_scene(standin, tmp_path):
    from cfframe.errors import SceneError

    part = tmp_path / "part"
    _run(STANDIN_SCENE, part, ("run.t_end=0.5",))
    with pytest.raises(SceneError, match="differs from the checkpoint"):
        _run(STANDIN_SCENE, part, ("hydro.omega=2.0",), resume=True)


def test_nonempty_output_directory_is_refused(standin, tmp_path):
    from cfframe.errors import SceneError

    out = tmp_path / "o"
    _run(STANDIN_SCENE, out, ("run.t_end=0.1",))
    with pytest.raises(SceneError, match="is not empty"):
        _run(STANDIN_SCENE, out, ("run.t_end=0.1",))
    r = Run(loads_scene(STANDIN_SCENE, ("run.t_end=0.1",)), out, quiet=True, overwrite=True)
    assert r.execute() == 0


def test_field_solve_failure_exit_3_writes_final_snapshot(standin, tmp_path):
    out = tmp_path / "fail"
    proc = run_cli(["run", str(_scene_file(tmp_path)), "--out", str(out), "--quiet",
                    "--set", "field_solver.name=failing", "--set",
                    "field_solver.fail_after=10"], env=standin["env"])
    assert proc.returncode == 3, proc.stderr
    msg = proc.stderr.strip().splitlines()[0]
    assert "field solve failed at t = 0.5" in msg and "5.00e-03" in msg
    ts = read_timeseries(out)
    assert len(ts["t"]) == 10 and ts["t"][-1] == pytest.approx(0.45)
    snaps = sorted(out.glob("snap_*.h5"))
    last = read_snapshot(snaps[-1])
    assert last.time == pytest.approx(0.5)


def test_non_finite_state_exit_4(standin, tmp_path):
    out = tmp_path / "nan"
    proc = run_cli(["run", str(_scene_file(tmp_path)), "--out", str(out), "--quiet",
                    "--set", "hydro.nan_at_step=4"], env=standin["env"])
    assert proc.returncode == 4, proc.stderr
    assert "non-finite acceleration of particle id" in proc.stderr
    assert (out / "timeseries.h5").exists()


def test_cli_run_prints_summary(standin, tmp_path):
    out = tmp_path / "cli"
    proc = run_cli(["run", str(_scene_file(tmp_path)), "--out", str(out)], env=standin["env"])
    assert proc.returncode == 0, proc.stderr
    assert "standin (quick): 40 steps to t = 2" in proc.stdout
    assert "t=" in proc.stderr  # the progress bar went to stderr


def _scene_file(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text(STANDIN_SCENE)
    return p
