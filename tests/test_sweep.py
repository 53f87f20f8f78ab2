"""``cfframe sweep`` (issue 21): surveys on Dask.

The real sweep is three short ov1 runs (200, 300 and 400 particles, one step) on a
2-worker LocalCluster, run once through the command line (module fixture); the tests read
its output, resume it (nothing rerun) and rerun one task's recorded scene with
``cfframe run`` alone.  A second sweep of three tasks, one of which fails (its field solve
cannot converge), is killed (SIGKILL of its whole process group) after one task finished
and another has checkpointed, then resumed.  Time and memory limits are checked on the
task runner itself; bad sweep files need no cluster.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("distributed")
xr = pytest.importorskip("xarray")

from cfframe.cli import main as cfframe_main  # noqa: E402
from cfframe.errors import SceneError  # noqa: E402
from cfframe.sweep import load_sweep, loads_sweep  # noqa: E402
from cfframe.sweep.results import collect_row  # noqa: E402
from cfframe.sweep.tasks import read_record, run_task  # noqa: E402

PARTICLES = [200, 300, 400]
BASE = '[sweep]\nscene = "ov1"\n'
#: one step (dt ~ 1.25 at these resolutions), no figures, one snapshot: seconds per task
SHORT = """
[set]
run.t_end = 1.0
run.output_every = 1.0
run.figures = false
"""


def sweep_file(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def ov1_sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    path = sweep_file(tmp, f"""
[sweep]
name = "ov1-particles"
description = "ov1, one step, three particle counts"
scene = "ov1"
timeout = 300
{SHORT}
[grid]
initial_data.particles = {PARTICLES}

[collect]
timeseries = ["rho_star_max", "adm_mass_sph"]
""")
    out = tmp / "out"
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "cfframe.cli", "sweep", str(path), "--out",
                           str(out), "--workers", "2"], capture_output=True, text=True,
                          timeout=600)
    return SimpleNamespace(path=path, out=out, proc=proc, seconds=time.monotonic() - t0,
                           spec=load_sweep(path))


# ----------------------------------------------------------------------------------------
# the real sweep on a 2-worker LocalCluster
# ----------------------------------------------------------------------------------------
def test_local_cluster_sweep_runs_every_task_and_writes_the_table(ov1_sweep):
    proc = ov1_sweep.proc
    assert proc.returncode == 0, proc.stderr[-3000:]
    # the cluster and its dashboard address (or why there is none), then progress
    assert "LocalCluster: 2 worker processes, 1 thread each" in proc.stderr
    assert "dashboard: " in proc.stderr
    assert "3 tasks: 0 finished before, 3 to run" in proc.stderr
    assert "3/3" in proc.stderr  # the progress bar's last state
    assert "3 of 3 tasks finished" in proc.stdout
    out = ov1_sweep.out
    rows = read_csv(out / "results.csv")
    assert [int(r["initial_data.particles"]) for r in rows] == PARTICLES
    assert {r["status"] for r in rows} == {"done"}
    for r in rows:
        for col in ("particles_adm_mass_sph", "rho_star_max_final", "final_rho_star_max",
                    "final_adm_mass_sph", "steps", "t_final", "wall_time"):
            assert math.isfinite(float(r[col])), col
        assert float(r["steps"]) >= 1
    # more particles, an SPH ADM mass (Eq. 42) closer to the star's exact 1 (1.042 at 200
    # particles, 1.032 at 300, 1.024 at 500: measured)
    excess = [float(r["particles_adm_mass_sph"]) - 1 for r in rows]
    assert excess[0] > excess[-1] > 0
    np.testing.assert_array_equal([float(r["final_adm_mass_sph"]) for r in rows],
                                  [float(r["particles_adm_mass_sph"]) for r in rows])
    # every task is an ordinary run directory holding the scene it ran
    for r, n in zip(rows, PARTICLES):
        run_dir = out / "tasks" / r["task"]
        for name in ("scene.toml", "timeseries.h5", "analysis.json", "checkpoint.h5"):
            assert (run_dir / name).is_file(), (run_dir, name)
        assert f"particles = {n}\n" in (run_dir / "scene.toml").read_text()
        rec = read_record(out / "tasks" / f"{r['task']}.json")
        assert rec["status"] == "done" and rec["exit_code"] == 0 and rec["attempt"] == 1
        assert rec["command"].startswith("cfframe run ov1 --preset quick ")
        assert f"--set initial_data.particles={n}" in rec["command"]
        assert rec["threads"] == 1 and rec["memory_limit"] > 0
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["tasks"] == 3 and summary["ran"] == 3 and summary["failed"] == []
    assert (out / "sweep.toml").read_text() == ov1_sweep.path.read_text()


def test_the_dataset_has_one_dimension_per_swept_key_and_matches_the_csv(ov1_sweep):
    out = ov1_sweep.out
    with xr.open_dataset(out / "results.nc", engine="h5netcdf") as ds:
        ds.load()
    assert dict(ds.sizes) == {"initial_data.particles": 3}
    assert ds["initial_data.particles"].values.tolist() == PARTICLES
    rows = read_csv(out / "results.csv")
    for q in ("particles_adm_mass_sph", "final_rho_star_max", "wall_time"):
        assert ds[q].dims == ("initial_data.particles",)
        np.testing.assert_array_equal(ds[q].values, [float(r[q]) for r in rows])
    assert ds["status"].values.tolist() == ["done"] * 3
    assert ds.attrs["kind"] == "scene" and ds.attrs["base_scene"] == "ov1"
    assert "initial_data.particles" in ds.attrs["sweep_toml"]
    # figures: every quantity against the swept parameter, real PNG files
    fig = out / "figures" / "particles_adm_mass_sph.png"
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list((out / "figures").glob("*.png"))) >= 8


def test_resume_of_a_finished_sweep_reruns_nothing(ov1_sweep, capsys):
    out = ov1_sweep.out
    before = {p.name: p.stat().st_mtime_ns for p in (out / "tasks").glob("*.json")}
    logs = {p.name: p.read_text() for p in (out / "tasks").glob("*.log")}
    code = cfframe_main(["sweep", str(ov1_sweep.path), "--out", str(out), "--resume",
                         "--quiet", "--no-figures"])
    err = capsys.readouterr()
    assert code == 0
    assert "3 finished before, 0 to run" in err.err
    assert "dask:" not in err.err  # no cluster is started for nothing
    assert {p.name: p.stat().st_mtime_ns for p in (out / "tasks").glob("*.json")} == before
    assert {p.name: p.read_text() for p in (out / "tasks").glob("*.log")} == logs
    assert "3 of 3 tasks finished (3 before this run, 0 run now)" in err.out


def test_an_existing_sweep_is_refused_without_resume_or_overwrite(ov1_sweep, capsys):
    code = cfframe_main(["sweep", str(ov1_sweep.path), "--out", str(ov1_sweep.out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "holds a sweep" in err[0] and "--resume" in err[0]


def test_cfframe_run_of_a_tasks_recorded_scene_reproduces_its_row(ov1_sweep, tmp_path):
    out = ov1_sweep.out
    row = read_csv(out / "results.csv")[1]
    scene = out / "tasks" / row["task"] / "scene.toml"
    alone = tmp_path / "alone"
    assert cfframe_main(["run", str(scene), "--out", str(alone), "--quiet"]) == 0
    again, _, warnings = collect_row(ov1_sweep.spec, alone)
    assert not warnings
    compared = [k for k in again if k != "wall_time"]
    assert len(compared) >= 10
    for k in compared:
        assert again[k] == float(row[k]), k  # same scene, same threads: the same numbers


# ----------------------------------------------------------------------------------------
# killed midway, resumed; a failing task
# ----------------------------------------------------------------------------------------
def test_a_killed_sweep_resumes_and_a_failing_task_does_not_stop_the_others(tmp_path,
                                                                           capsys):
    """Three tasks on two workers: one whose field solve cannot converge (one CF
    iteration allowed: exit 3), one of one step, one of ~16 steps checkpointing every
    step.  The sweep is killed (SIGKILL of its process group: the client, the workers and
    their tasks) once the failure is recorded, the short task is done and the long one
    has checkpointed; ``--resume`` (on a cluster given by ``--scheduler``) then leaves the
    finished task alone, resumes the long one from its checkpoint, runs the failed one
    again (it fails again) and exits 5 naming it."""
    path = sweep_file(tmp_path, """
[sweep]
name = "kill"
scene = "ov1"

[set]
run.output_every = 100.0
run.figures = false
run.checkpoint_every = 1
initial_data.particles = 200

[zip]
field_solver.max_iterations = [1, 200, 200]
run.t_end = [1.0, 1.0, 20.0]
""")
    spec = load_sweep(path)
    bad, fast, slow = (t.id for t in spec.tasks)
    out = tmp_path / "out"
    tasks = out / "tasks"
    proc = subprocess.Popen([sys.executable, "-m", "cfframe.cli", "sweep", str(path),
                             "--out", str(out), "--workers", "2", "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            st = {t: (read_record(tasks / f"{t}.json") or {}).get("status")
                  for t in (bad, fast, slow)}
            if st == {bad: "failed", fast: "done", slow: "running"} \
                    and (tasks / slow / "checkpoint.h5").is_file():
                break
            assert proc.poll() is None, f"the sweep ended before it could be killed: {st}"
            time.sleep(0.2)
        else:
            pytest.fail(f"no state with one task failed, one done and one checkpointed "
                        f"within 240 s: {st}")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep, its workers and their tasks
        proc.wait()
    time.sleep(0.5)
    done_before = (tasks / f"{fast}.json").read_text()
    fast_log = (tasks / f"{fast}.log").read_text()
    assert read_record(tasks / f"{slow}.json")["status"] == "running"
    first = read_record(tasks / f"{bad}.json")
    assert first["reason"] == "exit" and first["exit_code"] == 3
    assert "field solve" in first["error"]

    # resumed on a running cluster given by its address (--scheduler)
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        code = cfframe_main(["sweep", str(path), "--out", str(out), "--resume", "--quiet",
                             "--scheduler", cluster.scheduler_address, "--no-figures"])
    cap = capsys.readouterr()
    assert code == 5, cap.err[-2000:]
    assert f"dask: scheduler {cluster.scheduler_address}" in cap.err
    assert "1 finished before, 2 to run (1 resumed from their checkpoints)" in cap.err
    # the finished task was not touched; the stopped one resumed from its checkpoint
    assert (tasks / f"{fast}.json").read_text() == done_before
    assert (tasks / f"{fast}.log").read_text() == fast_log
    rec = read_record(tasks / f"{slow}.json")
    assert rec["status"] == "done" and rec["mode"] == "resume" and rec["attempt"] == 2
    assert rec["resumed_from_step"] >= 1
    headers = [ln for ln in (tasks / f"{slow}.log").read_text().splitlines()
               if ln.startswith("=== attempt")]
    assert len(headers) == 2 and "(resume)" in headers[1] and headers[1].endswith("--resume")
    # the failing task: run again from scratch, failed again, named; the others are done
    rec = read_record(tasks / f"{bad}.json")
    assert rec["status"] == "failed" and rec["mode"] == "overwrite" and rec["attempt"] == 2
    assert "1 of 3 tasks failed" in cap.err
    named = [ln for ln in cap.err.splitlines() if ln.startswith(f"  {bad} ")]
    assert named and "exit 3" in named[0] and "field solve" in named[0]
    assert not any(ln.startswith((f"  {fast} ", f"  {slow} ")) for ln in cap.err.splitlines())
    rows = read_csv(out / "results.csv")
    assert [r["status"] for r in rows] == ["failed", "done", "done"]
    assert rows[0]["reason"] == "exit" and rows[0]["exit_code"] == "3"
    assert rows[0]["particles_adm_mass_sph"] == ""
    assert math.isfinite(float(rows[1]["particles_adm_mass_sph"]))
    assert float(rows[2]["t_final"]) >= 20.0
    summary = json.loads((out / "sweep.json").read_text())
    assert [f["id"] for f in summary["failed"]] == [bad]


def test_a_scheduler_that_cannot_be_reached_is_bad_input(tmp_path, capsys):
    import dask

    path = sweep_file(tmp_path, f"{BASE}{SHORT}")
    out = tmp_path / "out"
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        code = cfframe_main(["sweep", str(path), "--out", str(out), "--scheduler",
                             "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "--scheduler 'tcp://127.0.0.1:9': cannot connect" in err[0]
    assert not out.exists()


def test_a_task_over_its_time_limit_is_stopped_and_recorded(tmp_path):
    run_dir = tmp_path / "tasks" / "slow"
    payload = {"id": "slow", "params": {"run.t_end": 1000.0}, "mode": "fresh",
               "argv": ["run", "ov1", "--set", "run.t_end=1000", "--set",
                        "initial_data.particles=200", "--out", str(run_dir), "--quiet"],
               "command": "cfframe run ov1 ...", "run_dir": str(run_dir),
               "record": str(tmp_path / "tasks" / "slow.json"),
               "log": str(tmp_path / "tasks" / "slow.log"), "threads": 1, "timeout": 1.5,
               "memory_limit": 0, "attempt": 1}
    t0 = time.monotonic()
    rec = run_task(payload)
    assert time.monotonic() - t0 < 10
    assert rec["status"] == "failed" and rec["reason"] == "timeout"
    assert "time limit" in rec["error"]
    assert read_record(payload["record"]) == json.loads(json.dumps(rec))


def test_a_task_over_its_memory_limit_is_stopped_and_recorded(tmp_path):
    run_dir = tmp_path / "tasks" / "big"
    payload = {"id": "big", "params": {}, "mode": "fresh",
               "argv": ["run", "ov1", "--out", str(run_dir), "--quiet"],
               "command": "cfframe run ov1 ...", "run_dir": str(run_dir),
               "record": str(tmp_path / "tasks" / "big.json"),
               "log": str(tmp_path / "tasks" / "big.log"), "threads": 1, "timeout": 60,
               "memory_limit": 20 * 2**20, "attempt": 1}  # 20 MB: less than Python's own
    rec = run_task(payload)
    assert rec["status"] == "failed" and rec["reason"] == "memory"
    assert "memory limit" in rec["error"]


# ----------------------------------------------------------------------------------------
# the sweep file: bad input is one line naming the key, exit 2, nothing written
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, words", [
    (BASE + "[grids]\na = 1\n", "unknown table [grids]"),
    (BASE + "[grid]\ninitial_data.particles = 500\n", "[grid] initial_data.particles = 500"),
    (BASE + "[grid]\ninitial_data.particles = []\n", "non-empty list"),
    (BASE + "[grid]\ninitial_data.particles = [500, -3]\n", "particles"),
    (BASE + "[grid]\neos.gammma = [2, 3]\n", "gammma"),
    (BASE + "[zip]\ninitial_data.particles = [1, 2]\nrun.t_end = [1]\n", "[zip] run.t_end"),
    (BASE + "[set]\nrun.t_end = 1\n[grid]\nrun.t_end = [1, 2]\n", "[set] run.t_end"),
    (BASE + "[collect]\nsequence = true\n", "[collect] unknown key 'sequence'"),
    (BASE + "timeout = -1\n", "timeout"),
    (BASE + 'memory_limit = "lots"\n', "memory_limit"),
    ('[sweep]\nscene = "ov9"\n', "scene = 'ov9'"),
    ('[sweep]\nkind = "qe-sequence"\n[grid]\ncompactnes = [0.1]\n', "compactnes"),
    ('[sweep]\nkind = "qe-sequence"\n[grid]\ncompactness = ["a"]\n', "compactness[0]"),
    ('[sweep]\nkind = "qe-sequence"\n[set]\nseparations = "26:19"\n', "separations"),
    ('[sweep]\nkind = "qe-sequence"\n[set]\nout = "x"\n', "'out'"),
])
def test_bad_sweep_files_exit_2_with_one_line_naming_the_key(tmp_path, capsys, text, words):
    path = sweep_file(tmp_path, text)
    out = tmp_path / "out"
    code = cfframe_main(["sweep", str(path), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert words in err[0], err[0]
    assert not out.exists()


def test_tasks_ids_are_stable_and_change_with_a_fixed_key():
    a = loads_sweep(BASE + "[grid]\ninitial_data.particles = [500, 1000]\n")
    b = loads_sweep(BASE + "[grid]\ninitial_data.particles = [250, 500, 1000]\n")
    c = loads_sweep(BASE + "[set]\nrun.t_end = 5\n[grid]\ninitial_data.particles = [500]\n")
    assert [t.id for t in a.tasks] == [t.id for t in b.tasks][1:]
    assert c.tasks[0].id != a.tasks[0].id
    assert a.tasks[0].id.startswith("particles=500_")


def test_grid_and_zip_make_the_product_of_dimensions():
    spec = loads_sweep(BASE + "[grid]\neos.gamma = [2.0, 2.5]\n[zip]\n"
                       "initial_data.particles = [500, 1000, 2000]\n"
                       "field_solver.spectral.n_r = [9, 13, 17]\n")
    assert [(d.name, d.size) for d in spec.dims] == [("eos.gamma", 2),
                                                     ("initial_data.particles", 3)]
    assert len(spec.tasks) == 6
    t = spec.tasks[4]
    assert t.index == (1, 1)
    assert t.params == {"eos.gamma": 2.5, "initial_data.particles": 1000,
                        "field_solver.spectral.n_r": 13}
    assert "n_r = 13" in t.expected_scene and "gamma = 2.5" in t.expected_scene


def test_collect_takes_keys_paths_and_named_paths(tmp_path):
    spec = loads_sweep(BASE + '[collect]\nanalysis = {lapse0 = '
                       '"field_errors[label=initial,quantity=lapse].error_max", m = "adm_mass"}\n')
    run = tmp_path / "run"
    run.mkdir()
    (run / "analysis.json").write_text(json.dumps({"adm_mass": 1.0, "field_errors": [
        {"label": "initial", "quantity": "conformal_factor", "error_max": 0.25},
        {"label": "initial", "quantity": "lapse", "error_max": 0.5}]}))
    row, _, warnings = collect_row(spec, run)
    assert row["lapse0"] == 0.5 and row["m"] == 1.0
    assert warnings == [f"{run / 'timeseries.h5'} cannot be read"]
    spec = loads_sweep(BASE + '[collect]\nanalysis = ["adm_mass", "nope"]\n')
    row, _, warnings = collect_row(spec, run)
    assert row["adm_mass"] == 1.0 and math.isnan(row["nope"])
    assert any("'nope'" in w for w in warnings)


def test_a_qe_sweep_names_the_qe_sequence_options():
    spec = loads_sweep('[sweep]\nkind = "qe-sequence"\n[set]\nresolution = "9x7x6"\n'
                       "separations = [50.6, 46.4]\n[grid]\ncompactness = [0.12, 0.14]\n")
    from cfframe.sweep.engine import _command

    argv, command = _command(spec, spec.tasks[1], Path("/x/tasks/t"))
    assert argv[0] == "qe-sequence"
    assert argv[argv.index("--compactness") + 1] == "0.14"
    assert argv[argv.index("--separations") + 1] == "50.6,46.4"
    assert command.startswith("cfframe qe-sequence ")
    with pytest.raises(SceneError, match=r"\[grid\] compactness\[1\]"):
        loads_sweep('[sweep]\nkind = "qe-sequence"\n[grid]\ncompactness = [0.1, true]\n')


def test_cfframe_sweep_is_callable_and_import_cfframe_stays_light():
    code = ("import sys, cfframe; assert 'dask' not in sys.modules; "
            "import cfframe.sweep; assert 'dask' not in sys.modules; "
            "assert callable(cfframe.sweep) and cfframe.sweep.run_sweep; print('ok')")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.stdout.strip() == "ok", res.stderr


# ----------------------------------------------------------------------------------------
# a small QE grid (slow: two sequences of two configurations at 9x7x6)
# ----------------------------------------------------------------------------------------
@pytest.mark.slow
def test_qe_grid_sweep_collects_break_frequency_quantities(tmp_path):
    path = sweep_file(tmp_path, """
[sweep]
name = "qe-grid"
kind = "qe-sequence"

[set]
resolution = "9x7x6"
separations = [50.6, 46.4]
tolerance = 1e-6

[grid]
compactness = [0.12, 0.14]
""")
    import cfframe

    result = cfframe.sweep(path, tmp_path / "out", workers=2)
    assert result.ok, [result.records[i]["error"] for i in result.failed]
    ds = result.dataset
    assert dict(ds.sizes) == {"compactness": 2, "configuration": 2}
    assert np.isfinite(ds["chirp_mass"].values).all()
    assert ds["chirp_mass"].values[0] != ds["chirp_mass"].values[1]
    sep = ds["sequence_separation_over_Mch"].values
    np.testing.assert_allclose(sep, [[50.6, 46.4]] * 2, rtol=1e-3)
    assert np.isfinite(ds["sequence_omega_times_Mch"].values).all()
    assert (result.out / "figures" / "qe_sequences.png").is_file()
    assert (result.out / "configurations.csv").is_file()
