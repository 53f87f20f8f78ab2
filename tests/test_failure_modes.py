"""Failure modes (issue 20, part): every bad input or damaged file ends with one line and
exit code 2, resume refuses what would corrupt a run, outputs respect the umask.

Most runs use the stand-in hydro (a run takes well under a second); the CLI is driven
in-process through :func:`cfframe.cli.main` so that a case costs no interpreter start."""

from __future__ import annotations

import dataclasses
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
import tomllib

import h5py
import numpy as np
import pytest
from conftest import STANDIN_SCENE
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cfframe.cli import main
from cfframe.errors import CheckpointError, RunDirectoryError, SceneError
from cfframe.evolve import Run
from cfframe.io.checkpoint import read_checkpoint
from cfframe.io.lock import LOCK_NAME, RunLock
from cfframe.scene import (
    BYTES_PER_PARTICLE,
    MIN_LATTICE_PARTICLES,
    _physical_memory,
    dumps_toml,
    load_scene,
    loads_scene,
)

SHORT = ("run.t_end=0.5", "run.checkpoint_every=5")


def _cli(capsys, *args):
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("cfframe: error: "), err
    return lines[0]


def _scene_file(tmp_path, text=STANDIN_SCENE, name="scene.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _run(out, overrides=SHORT, text=STANDIN_SCENE, resume=False):
    r = Run(loads_scene(text, overrides), out, resume=resume, quiet=True)
    assert r.execute() == 0
    return r


def _same_scene(a, b):
    assert a.info == b.info
    assert a.components() == b.components()
    assert a.initial_data == b.initial_data
    assert a.run == b.run and a.layout == b.layout and a.analysis == b.analysis
    assert a.resolved == b.resolved


# ---------------------------------------------------------------- 1. the TOML writer
AWKWARD = 'two\nlines, "quoted", back\\slash, tab\t, bell\x07, unicode \u00e9\u2603'


def test_scene_toml_with_newline_description_round_trips_and_resumes(standin, tmp_path):
    text = STANDIN_SCENE.replace('description = "framework test: harmonic particles in flat '
                                 'space"', f"description = {dumps_toml({'d': AWKWARD})[4:]}")
    sc = loads_scene(text, SHORT)
    assert sc.info.description == AWKWARD
    out = tmp_path / "run"
    _run(out, text=text)
    written = (out / "scene.toml").read_text()
    again = loads_scene(written, preset=None)
    _same_scene(sc, again)
    # the checkpoint's provenance reads back too: resume to a later t_end works
    _run(out, ("run.t_end=1.0", "run.checkpoint_every=5"), text=text, resume=True)


def test_quoted_and_dotted_keys_round_trip():
    data = {"scene": {"a b": 1, "": "empty key", "x.y": [1, 2.5, "s"], 'q"uote': True},
            "t": {"sub table": {"deep": {"k": 1e-300}}, "empty": {}},
            "u": {"inf": float("inf"), "big": 1e300, "neg": -0.0}}
    assert tomllib.loads(dumps_toml(data)) == data


SCENE_TEXT = st.text(st.characters(blacklist_categories=("Cs",)), max_size=40)


@settings(max_examples=250, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(description=SCENE_TEXT, paper=SCENE_TEXT,
       name=st.text(st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=20),
       particles=st.integers(MIN_LATTICE_PARTICLES, min(
           10**7, (_physical_memory() or 2**34) // BYTES_PER_PARTICLE)),
       t_end=st.floats(0, 1e6, allow_nan=False),
       output_every=st.floats(0, 1e3, allow_nan=False),
       gamma=st.floats(1.0, 5.0, exclude_min=True, allow_nan=False),
       tolerance=st.floats(1e-14, 1e-2),
       figures=st.booleans(),
       symmetry=st.sampled_from(["none", "equatorial", "spherical"]),
       preset=st.sampled_from(["quick", "paper", None]))
def test_property_valid_scenes_round_trip_through_the_writer(description, paper, name,
                                                             particles, t_end, output_every,
                                                             gamma, tolerance, figures,
                                                             symmetry, preset):
    """write -> read -> identical Scene, for the built-in ov1 scene with any strings and
    in-range values (through the Python API's mapping, which writes them as TOML)."""
    sc = load_scene("ov1", {"scene.description": description, "scene.paper": paper,
                            "scene.name": name, "initial_data.particles": particles,
                            "run.t_end": t_end, "run.output_every": output_every,
                            "eos.gamma": gamma, "field_solver.tolerance": tolerance,
                            "run.figures": figures, "run.symmetry": symmetry},
                    preset=preset)
    again = loads_scene(sc.resolved_toml() + "\n", preset=None)
    _same_scene(sc, again)
    assert again.info.description == description and again.run.t_end == t_end


# ---------------------------------------------------------------- 2. resume and the lock
@pytest.mark.parametrize("override, key", [
    ("run.symmetry=equatorial", "run.symmetry"),
    ("run.mass_unit_msun=1.4", "run.mass_unit_msun"),
    ("run.dt_max=0.01", "run.dt_max"),
    ("hydro.omega=2.0", "hydro.omega"),
    ("initial_data.particles=41", "initial_data.particles"),
])
def test_resume_refuses_a_key_that_changes_the_physics_or_units(standin, tmp_path, capsys,
                                                                 override, key):
    out = tmp_path / "run"
    _run(out)
    before = sorted(p.name for p in out.iterdir())
    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", out, "--resume",
                      "--quiet", "--set", "run.t_end=1.0", "--set", override)
    assert rc == 2
    line = _one_line_error(err)
    assert f"--resume: {key} = " in line and "differs from the checkpoint" in line
    assert sorted(p.name for p in out.iterdir()) == before  # nothing written, no lock left


def test_resume_allows_the_safe_keys_and_warns_on_threads(standin, tmp_path, capsys):
    out = tmp_path / "run"
    _run(out)
    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", out, "--resume",
                      "--quiet", "--set", "run.t_end=1.0", "--set", "run.output_every=0.25",
                      "--set", "run.checkpoint_every=3", "--set", "run.figures=false",
                      "--set", "run.max_steps=1000", "--set", "run.threads=2",
                      "--set", 'scene.description="resumed"')
    assert rc == 0, err
    assert "warning: run.threads = 2 differs from the checkpoint's 1" in err
    assert "not bit-identical" in err
    assert not (out / LOCK_NAME).exists()


def test_a_locked_directory_is_refused_naming_the_lock(standin, tmp_path, capsys):
    out = tmp_path / "run"
    _run(out)
    with RunLock(out):
        rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", out, "--resume",
                          "--quiet", "--set", "run.t_end=1.0")
        assert rc == 2
        line = _one_line_error(err)
        assert "in use by another cfframe run" in line and LOCK_NAME in line
        assert f"pid {os.getpid()}" in line
        # a fresh run into the locked directory is refused by the lock, not as "not empty"
        with pytest.raises(RunDirectoryError, match="in use by another cfframe run"):
            Run(loads_scene(STANDIN_SCENE, SHORT), out, quiet=True, overwrite=True).execute()
    assert not (out / LOCK_NAME).exists()


def test_a_lock_held_by_another_process_is_refused(standin, tmp_path):
    out = tmp_path / "run"
    _run(out)
    code = ("import sys, time; from cfframe.io.lock import RunLock; "
            f"RunLock({str(out)!r}).acquire(); print('locked', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(RunDirectoryError, match=f"pid {holder.pid}"):
            _run(out, ("run.t_end=1.0",), resume=True)
    finally:
        holder.kill()
        holder.wait()
    # the holder died without releasing: its lock is stale and is taken over
    assert (out / LOCK_NAME).read_text().split()[0] == str(holder.pid)
    _run(out, ("run.t_end=1.0",), resume=True)
    assert not (out / LOCK_NAME).exists()


def test_a_stale_lock_of_a_dead_pid_is_taken_over(standin, tmp_path):
    out = tmp_path / "run"
    _run(out)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    (out / LOCK_NAME).write_text(f"{dead} {os.uname().nodename}\n")
    r = _run(out, ("run.t_end=1.0",), resume=True)
    assert r.t >= 1.0 and not (out / LOCK_NAME).exists()
    # a directory holding only a stale lock counts as empty for a new run
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / LOCK_NAME).write_text(f"{dead}\n")
    _run(fresh)


# ---------------------------------------------------------------- 3. damaged checkpoints
def _truncate(p):
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


def _empty(p):
    p.write_bytes(b"")


def _garbage(p):
    p.write_bytes(np.random.default_rng(1).bytes(4096))


def _missing_group(p):
    with h5py.File(p, "r+") as f:
        del f["particles"]


def _flip_particle_byte(p):
    with h5py.File(p, "r") as f:
        offset = f["particles/positions"].id.get_offset()
    assert offset is not None
    with open(p, "r+b") as fh:
        fh.seek(offset + 13)
        b = fh.read(1)
        fh.seek(offset + 13)
        fh.write(bytes([b[0] ^ 0x10]))


def _flip_attribute(p):
    with h5py.File(p, "r+") as f:
        f["run"].attrs["t"] = f["run"].attrs["t"] + 1e-3


@pytest.mark.parametrize("damage, message", [
    (_truncate, "not a readable HDF5 file"),
    (_empty, "is empty (0 bytes)"),
    (_garbage, "not a readable HDF5 file"),
    (_missing_group, "has no group /particles"),
    (_flip_particle_byte, "checksum mismatch"),
    (_flip_attribute, "checksum mismatch"),
])
def test_a_damaged_checkpoint_is_a_one_line_exit_2(standin, tmp_path, capsys, damage,
                                                   message):
    out = tmp_path / "run"
    _run(out)
    damage(out / "checkpoint.h5")
    with pytest.raises(CheckpointError, match=re.escape(message)):
        read_checkpoint(out / "checkpoint.h5")
    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", out, "--resume",
                      "--quiet", "--set", "run.t_end=1.0")
    assert rc == 2
    line = _one_line_error(err)
    assert message in line and "checkpoint.h5" in line
    assert not (out / LOCK_NAME).exists()


def test_checkpoint_carries_a_checksum_that_verifies(standin, tmp_path):
    out = tmp_path / "run"
    _run(out)
    with h5py.File(out / "checkpoint.h5", "r") as f:
        assert len(f.attrs["sha256"]) == 64
    tree, _ = read_checkpoint(out / "checkpoint.h5")
    assert tree["_verified"] is True


# ---------------------------------------------------------------- 4. malformed input
def test_non_utf8_scene_file(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_bytes(STANDIN_SCENE.encode().replace(b"framework", b"fr\xe9mework"))
    rc, _, err = _cli(capsys, "run", p, "--out", tmp_path / "o")
    assert rc == 2
    assert "not UTF-8 text (byte 0xe9 at offset" in _one_line_error(err)
    assert not (tmp_path / "o").exists()


def test_non_utf8_set_value(tmp_path, capsys):
    rc, _, err = _cli(capsys, "run", "ov1", "--set", "scene.description=\udcff",
                      "--out", tmp_path / "o")
    assert rc == 2
    assert "not UTF-8 text" in _one_line_error(err)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("text", [
    "[run]\nt_end = " + "[" * 3000 + "]" * 3000 + "\n",
    "[run]\nt_end = 1\n[" + ".".join(["scene"] * 3000) + "]\n",
    "[run]\nt = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n",
])
def test_deep_nesting_in_a_file(tmp_path, capsys, text):
    p = _scene_file(tmp_path, text, "deep.toml")
    rc, _, err = _cli(capsys, "run", p, "--out", tmp_path / "o")
    assert rc == 2
    assert "nested" in _one_line_error(err)


@pytest.mark.parametrize("override", [
    "run.t_end=" + "[" * 3000 + "]" * 3000,
    ".".join(["run"] * 3000) + "=1",
    "run.t_end=" + "{a = " * 3000 + "1" + "}" * 3000,
])
def test_deep_nesting_in_set(capsys, tmp_path, override):
    rc, _, err = _cli(capsys, "run", "ov1", "--set", override, "--out", tmp_path / "o")
    assert rc == 2
    line = _one_line_error(err)
    assert "nested" in line or "parts" in line
    assert len(line) < 400


@pytest.mark.parametrize("override, message", [
    ("initial_data.kind=[1]", "[initial_data] kind = [1]: unknown"),
    ("analysis.kind={a = 1}", "[analysis] kind = {'a': 1}: unknown"),
    ("eos.name=[1]", "[eos] name = [1]: expected a string"),
])
def test_unhashable_kind_or_name(capsys, tmp_path, override, message):
    rc, _, err = _cli(capsys, "run", "ov1", "--set", override, "--out", tmp_path / "o")
    assert rc == 2
    assert message in _one_line_error(err)


def test_a_preset_section_that_is_not_a_table(standin, tmp_path, capsys):
    p = _scene_file(tmp_path, STANDIN_SCENE + "\n[presets.quick]\nrun = 5\n")
    rc, _, err = _cli(capsys, "run", p, "--out", tmp_path / "o")
    assert rc == 2
    assert "[presets.quick] run = 5: must be a table" in _one_line_error(err)


def test_python_api_takes_numpy_scalars():
    sc = load_scene("ov1", {"initial_data.particles": np.int64(500),
                            "run.t_end": np.float64(2.5), "run.figures": np.bool_(False),
                            "field_solver.spectral.n_r": np.int32(9),
                            "scene.description": np.str_("numpy")})
    assert sc.initial_data.options.particles == 500 and sc.run.t_end == 2.5
    assert sc.run.figures is False and sc.info.description == "numpy"
    assert "initial_data.particles=500" in sc.overrides
    with pytest.raises(SceneError, match="TOML has no null"):
        load_scene("ov1", {"run.t_end": None})
    with pytest.raises(SceneError, match="not a TOML value"):
        load_scene("ov1", {"run.t_end": object()})


# ---------------------------------------------------------------- 5. file modes
@pytest.mark.parametrize("umask", [0o022, 0o002])
def test_outputs_respect_the_umask(standin, tmp_path, umask):
    old = os.umask(umask)
    try:
        out = tmp_path / "run"
        _run(out)
    finally:
        os.umask(old)
    want = 0o666 & ~umask
    files = sorted(out.iterdir())
    assert {p.name for p in files} >= {"checkpoint.h5", "timeseries.h5", "snap_0000.h5",
                                       "scene.toml"}
    for p in files:
        assert p.stat().st_mode & 0o777 == want, (p.name, oct(p.stat().st_mode))


def test_the_atomic_writers_temporary_file_respects_the_umask(tmp_path):
    from cfframe.io.atomic import atomic_h5

    old = os.umask(0o022)
    try:
        with atomic_h5(tmp_path / "x.h5") as f:
            f["a"] = np.arange(3)
            (tmp,) = tmp_path.glob(".x.h5.*.tmp")
            assert tmp.stat().st_mode & 0o777 == 0o644
    finally:
        os.umask(old)
    assert (tmp_path / "x.h5").stat().st_mode & 0o777 == 0o644


# ---------------------------------------------------------------- 6. output directories
def test_empty_out_is_refused(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _cli(capsys, "run", "ov1", "--out", "")
    assert rc == 2
    assert "--out '': the output directory name is empty" in _one_line_error(err)
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("name", ["../../x", "/tmp/cfframe-abs-name", "..", "a/b", "a\\\\b"])
def test_scene_name_cannot_steer_the_default_output_directory(capsys, tmp_path, monkeypatch,
                                                              name):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    rc, _, err = _cli(capsys, "run", "ov1", "--set", f'scene.name="{name}"')
    assert rc == 2
    assert "cannot name the default output directory" in _one_line_error(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]
    assert list(work.iterdir()) == []


def test_plain_scene_names_keep_the_default_directory(standin, tmp_path, monkeypatch):
    from cfframe.evolve import default_out_dir

    monkeypatch.chdir(tmp_path)
    sc = loads_scene(STANDIN_SCENE, ('scene.name="my run.v2"',))
    assert default_out_dir(sc).as_posix() == "runs/my run.v2-quick"


def test_scene_file_with_bytes_api():
    with pytest.raises(SceneError, match="not UTF-8"):
        loads_scene(b"[scene]\nname = '\xff'\n")
    text = textwrap.dedent("""\
        [scene]
        name = "x"
        """)
    with pytest.raises(SceneError, match="missing section"):
        loads_scene(text.encode())


# ---------------------------------------------------------------- fuzz of the scene loader
_KEYS = st.sampled_from(["scene", "eos", "hydro", "field_solver", "backreaction",
                         "initial_data", "run", "layout", "analysis", "presets", "name", "kind",
                         "t_end", "particles", "gamma", "spectral", "quick", "paper", "a b",
                         "symmetry", "n_r", "threads"])
_SCALARS = st.one_of(st.integers(-10**20, 10**20), st.floats(), st.booleans(),
                     st.text(max_size=10),
                     st.sampled_from(["polytrope", "sph", "spectral", "tov", "none",
                                      "spherical", "tov_star"]))
_VALUES = st.recursive(_SCALARS, lambda c: st.one_of(st.lists(c, max_size=3),
                                                     st.dictionaries(_KEYS, c, max_size=3)),
                       max_leaves=8)
_OVERRIDES = st.lists(st.one_of(
    st.text(max_size=20),
    st.builds(lambda a, b, v: f"{a}.{b}={v}", _KEYS, _KEYS,
              st.one_of(st.text(max_size=8), _SCALARS.map(lambda v: dumps_toml({"v": v})[4:])))),
    max_size=2)


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(path=st.lists(_KEYS, min_size=1, max_size=3), value=_VALUES, overrides=_OVERRIDES)
def test_fuzz_scene_loader_raises_only_one_line_scene_errors(path, value, overrides):
    """ov1 with one key set to anything (and any --set text): a Scene or a one-line
    SceneError, never another exception."""
    import copy
    import importlib.resources

    data = tomllib.loads(importlib.resources.files("cfframe.scenes").joinpath("ov1.toml")
                         .read_text())
    data = copy.deepcopy(data)
    node = data
    for p in path[:-1]:
        if not isinstance(node.get(p), dict):
            node[p] = {}
        node = node[p]
    node[path[-1]] = value
    text = dumps_toml(data)
    for ov in ((), tuple(overrides)):
        try:
            loads_scene(text, ov)
        except SceneError as exc:
            assert "\n" not in str(exc), str(exc)


# ================================================================ issue 20, the rest
# ---------------------------------------------------------------- helpers
@pytest.fixture
def faulty(standin, tmp_path, monkeypatch):
    """The stand-in plugins plus the faulty ones of tests/faulty_plugins.py."""
    import faulty_plugins

    env = faulty_plugins.install(tmp_path / "faulty-site", monkeypatch, standin["env"],
                                 {"cfframe-faulty": faulty_plugins.FAULTY_EPS})
    return {**standin, "env": env}


def _fail_writes(monkeypatch, name: str, code: int, after: int = 0):
    """``os.write`` raises ``OSError(code)`` for the temporary file of ``name`` (the
    atomic writer's ``.NAME.XXXXXXXX.tmp``) from its ``after + 1``-th version on."""
    real = os.write

    class Seen(set):
        def restore(self):
            monkeypatch.setattr(os, "write", real)

    seen = Seen()

    def write(fd, data):
        try:
            target = os.path.basename(os.readlink(f"/proc/self/fd/{fd}"))
        except OSError:
            target = ""
        if target.startswith(f".{name}.") and target.endswith(".tmp"):
            seen.add(target)
            if len(seen) > after:
                raise OSError(code, os.strerror(code))
        return real(fd, data)

    monkeypatch.setattr(os, "write", write)
    return seen


def _rows(out):
    from cfframe.io.timeseries import read_timeseries

    ts = read_timeseries(out)
    return {k: v for k, v in ts.items() if not k.startswith("_") and k != "wall_time"}


def _assert_same_run(a, b):
    """Two run directories hold the same time series (wall time aside) and snapshots."""
    ra, rb = _rows(a), _rows(b)
    assert ra.keys() == rb.keys()
    for k in ra:
        x, y = np.asarray(ra[k]), np.asarray(rb[k])
        assert np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"), k
    sa, sb = sorted(p.name for p in a.glob("snap_*.h5")), sorted(p.name for p in b.glob(
        "snap_*.h5"))
    assert sa == sb and sa
    for name in sa:
        with h5py.File(a / name, "r") as fa, h5py.File(b / name, "r") as fb:
            assert fa["Header"].attrs["Time"] == fb["Header"].attrs["Time"]
            ga, gb = fa["PartType0"], fb["PartType0"]
            assert sorted(ga) == sorted(gb)
            for k in ga:
                assert np.array_equal(ga[k][()], gb[k][()]), (name, k)


def _no_debris(out):
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
    assert not (out / LOCK_NAME).exists()


# ---------------------------------------------------------------- a. disk full
def test_disk_full_in_a_checkpoint_keeps_the_previous_one_and_resumes(standin, tmp_path,
                                                                      capsys, monkeypatch):
    """ENOSPC while writing the second checkpoint: exit 2, one line naming the file and
    the checkpoint that survives; that checkpoint verifies, and --resume from it ends
    exactly where an uninterrupted run ends."""
    import errno

    args = ("run", _scene_file(tmp_path), "--quiet", "--set", "run.checkpoint_every=10")
    out = tmp_path / "full"
    seen = _fail_writes(monkeypatch, "checkpoint.h5", errno.ENOSPC, after=1)
    rc, _, err = _cli(capsys, *args, "--out", out)
    assert rc == 2 and len(seen) == 2
    line = _one_line_error(err)
    assert "cannot write the checkpoint" in line and "checkpoint.h5" in line
    assert "No space left on device (ENOSPC)" in line
    assert "the last checkpoint (step 10, t = 0.5) is intact" in line and "--resume" in line
    _no_debris(out)
    tree, _ = read_checkpoint(out / "checkpoint.h5")
    assert tree["_verified"] and tree["run"]["step"] == 10
    seen.restore()  # the disk has room again
    rc, _, err = _cli(capsys, *args, "--out", out, "--resume")
    assert rc == 0, err
    ref = tmp_path / "ref"
    assert _cli(capsys, *args, "--out", ref)[0] == 0
    _assert_same_run(out, ref)


@pytest.mark.parametrize("name, code, after, errname", [
    ("snap_0002.h5", "EDQUOT", 0, "EDQUOT"),
    ("timeseries.h5", "EFBIG", 1, "EFBIG"),
    ("scene.toml", "ENOSPC", 0, "ENOSPC"),
])
def test_a_failed_write_is_one_line_and_leaves_no_partial_file(standin, tmp_path, capsys,
                                                               monkeypatch, name, code,
                                                               after, errname):
    import errno

    out = tmp_path / "run"
    _fail_writes(monkeypatch, name, getattr(errno, code), after=after)
    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", out, "--quiet")
    assert rc == 2
    line = _one_line_error(err)
    assert f"{name}" in line and f"({errname})" in line
    assert os.strerror(getattr(errno, code)) in line
    if name == "scene.toml":  # the first write: a fresh run leaves nothing behind
        assert not out.exists()
        return
    _no_debris(out)
    if after == 0:
        assert not (out / name).exists()
    else:  # the previous version is whole
        from cfframe.io.timeseries import read_timeseries

        assert len(read_timeseries(out)["t"]) > 0


def test_an_unwritable_output_directory_is_refused_before_the_set_up(standin, tmp_path,
                                                                     capsys, monkeypatch):
    """mkdir failing (a read-only file system, /sys, a name too long) is exit 2 at once:
    the initial data are never built."""
    import errno

    import cfframe.evolve as evolve

    def never(*a, **k):
        raise AssertionError("the set-up ran before the directory was checked")

    monkeypatch.setattr(evolve, "_validate_initial", never)
    real = os.mkdir

    def mkdir(path, *a, **k):
        if "readonly" in str(path):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return real(path, *a, **k)

    monkeypatch.setattr(os, "mkdir", mkdir)
    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", tmp_path / "readonly",
                      "--quiet")
    assert rc == 2
    line = _one_line_error(err)
    assert "cannot create the output directory" in line and "(EROFS)" in line
    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out",
                      tmp_path / ("x" * 300), "--quiet")
    assert rc == 2 and "(ENAMETOOLONG)" in _one_line_error(err)


def test_disk_full_under_a_file_size_limit_in_a_subprocess(standin, tmp_path):
    """A real limit (RLIMIT_FSIZE, EFBIG) in a real `cfframe run`: the limit lets the
    checkpoints up to step 30 through and not the one of step 40 (their sizes measured by
    reference runs); exit 2 in one line, the step-30 checkpoint whole (the resume from
    such a checkpoint is checked above)."""
    import resource

    def ref(t_end):
        out = tmp_path / f"ref{t_end}"
        _run(out, (f"run.t_end={t_end}", "run.checkpoint_every=10"))
        return out

    r30, r40 = ref(1.5), ref(2.0)
    limit = max([(r30 / "checkpoint.h5").stat().st_size]
                + [p.stat().st_size for p in r40.iterdir() if p.name != "checkpoint.h5"])
    assert (r40 / "checkpoint.h5").stat().st_size > limit  # else the test proves nothing
    scene = _scene_file(tmp_path)
    out = tmp_path / "limited"
    args = ["run", str(scene), "--out", str(out), "--quiet", "--set", "run.t_end=2.0",
            "--set", "run.checkpoint_every=10"]
    cmd = [sys.executable, "-c", "import sys, standin_plugins; standin_plugins."
           "register_cloud(); from cfframe.cli import main; sys.exit(main(sys.argv[1:]))",
           *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=standin["env"],
                          timeout=300, preexec_fn=lambda: resource.setrlimit(
                              resource.RLIMIT_FSIZE, (limit, limit)))
    assert proc.returncode == 2, proc.stderr
    line = _one_line_error(proc.stderr)
    assert "File too large (EFBIG)" in line and "checkpoint.h5" in line
    assert "the last checkpoint (step 30, t = 1.5) is intact" in line
    _no_debris(out)
    tree, _ = read_checkpoint(out / "checkpoint.h5")
    assert tree["_verified"] and tree["run"]["step"] == 30


# ---------------------------------------------------------------- b. SIGINT / SIGTERM
def _start(cmd, env, out):
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    deadline = time.monotonic() + 120
    while not (out / "checkpoint.h5").exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    return proc


@pytest.fixture
def signals_not_ignored():
    """A shell starts background jobs (nohup, ``&``, some CI runners) with SIGINT ignored,
    and cfframe leaves an ignored signal ignored (by design): the in-process signal tests
    restore the default handlers first, and put the inherited ones back afterwards."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    yield
    for s, h in saved.items():
        signal.signal(s, h)


def test_sigint_checkpoints_the_step_and_resume_is_bit_identical(standin, tmp_path, capfd,
                                                               signals_not_ignored):
    """SIGINT (sent to the process by a hook in the middle of step 13): the run ends the
    step, checkpoints it and exits 130 with one line; --resume then ends exactly where an
    uninterrupted run ends.  (The test below sends SIGTERM to a real `cfframe run`.)"""
    from cfframe import registry
    from cfframe.hookspecs import hookimpl

    class CtrlC:
        @hookimpl
        def cfframe_diagnostics(self, run, step):
            if step.step == 13 and not run.resume:
                os.kill(os.getpid(), signal.SIGINT)

    args = ("run", _scene_file(tmp_path), "--quiet", "--set", "run.t_end=2.0",
            "--set", "run.checkpoint_every=10")
    out, ref = tmp_path / "stopped", tmp_path / "ref"
    pm = registry.plugin_manager()
    plugin = CtrlC()
    pm.register(plugin)
    try:
        rc, _, err = _cli(capfd, *args, "--out", out)  # capfd: the handler uses os.write(2)
    finally:
        pm.unregister(plugin)
    assert rc == 130
    assert err.strip().splitlines() == [
        "cfframe: SIGINT received: stopping at the end of this step with a checkpoint (send "
        "it again to stop at once)",
        "cfframe: interrupted: SIGINT: stopped at t = 0.7 (step 14); checkpoint written at "
        "step 14: continue with --resume"]
    tree, _ = read_checkpoint(out / "checkpoint.h5")
    assert tree["run"]["step"] == 14 and len(tree["timeseries"]["t"]) == 14
    assert len(_rows(out)["t"]) == 14  # the time series is written up to the stop
    _no_debris(out)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    rc, _, err = _cli(capfd, *args, "--out", out, "--resume")
    assert rc == 0, err
    assert _cli(capfd, *args, "--out", ref)[0] == 0
    _assert_same_run(out, ref)


def test_sigterm_to_a_real_cfframe_run_resumes_bit_identically(standin, tmp_path):
    """SIGTERM from outside to a real `cfframe run` subprocess (the stand-in scene, 100
    steps) after its first checkpoint: exit 143 with a checkpoint of the step it was in;
    --resume ends exactly where an uninterrupted run (run beside it) ends."""
    over = ["--set", "run.t_end=5", "--set", "run.checkpoint_every=10",
            "--set", "run.output_every=1", "--quiet"]
    base = [sys.executable, "-c", "import sys, standin_plugins; standin_plugins."
            "register_cloud(); from cfframe.cli import main; sys.exit(main(sys.argv[1:]))",
            "run", str(_scene_file(tmp_path))]
    out, ref = tmp_path / "stopped", tmp_path / "ref"
    reference = subprocess.Popen([*base, "--out", str(ref), *over], env=standin["env"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc = _start([*base, "--out", str(out), *over], standin["env"], out)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    lines = err.strip().splitlines()
    assert lines[0].startswith("cfframe: SIGTERM received: stopping at the end of this step")
    step = int(re.search(r"\(step (\d+)\)", lines[-1]).group(1))
    assert len(lines) == 2 and f"checkpoint written at step {step}: continue with --resume" \
        in lines[1]
    assert 10 <= step < 100 and read_checkpoint(out / "checkpoint.h5")[0]["run"]["step"] == step
    _no_debris(out)
    done = subprocess.run([*base, "--out", str(out), *over, "--resume"], env=standin["env"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert reference.wait(timeout=120) == 0, reference.communicate()
    _assert_same_run(out, ref)


@pytest.mark.slow
def test_sigterm_on_the_real_ov1_scene_resumes_bit_identically(tmp_path):
    """The same with `cfframe run ov1` (SPH, spectral solver; 100 particles, 7 steps): the
    continuation after SIGTERM is bit-identical to the uninterrupted run, the spectral warm
    start included.  Slow (three runs of the real scene, 10-20 s): `pytest -m slow`."""
    over = ["--set", "initial_data.particles=100", "--set", "run.t_end=9",
            "--set", "run.figures=false", "--set", "run.checkpoint_every=2",
            "--set", "run.output_every=3", "--quiet"]
    base = [sys.executable, "-m", "cfframe.cli", "run", "ov1"]
    out, ref = tmp_path / "stopped", tmp_path / "ref"
    reference = subprocess.Popen([*base, "--out", str(ref), *over], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
    proc = _start([*base, "--out", str(out), *over], None, out)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    assert "checkpoint written at step" in err.strip().splitlines()[-1]
    step = read_checkpoint(out / "checkpoint.h5")[0]["run"]["step"]
    done = subprocess.run([*base, "--out", str(out), *over, "--resume"], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert reference.wait(timeout=300) == 0, reference.communicate()
    assert 2 <= step < len(_rows(ref)["t"]) - 1  # stopped in the middle
    _assert_same_run(out, ref)


def test_stop_signals_outside_the_steps_stop_at_once(signals_not_ignored):
    """Outside the steps (set-up, analysis) a signal raises at once; during them the first
    is recorded and the second raises; the old handlers come back."""
    from cfframe.errors import Interrupted
    from cfframe.evolve import _StopSignals

    before = signal.getsignal(signal.SIGTERM)
    guard = _StopSignals()
    with guard:
        with pytest.raises(Interrupted) as info:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)
        assert info.value.exit_code == 143 and not info.value.checkpointed
        assert str(info.value) == ("SIGTERM: stopped during the set-up; nothing to resume: "
                                   "run it again")
        guard.deferred, guard.phase = True, "steps"
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        assert guard.received == signal.SIGINT
        with pytest.raises(Interrupted) as info:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        assert info.value.exit_code == 130 and "a second signal" in str(info.value)
    assert signal.getsignal(signal.SIGTERM) is before


# ---------------------------------------------------------------- c. plugin seams
@pytest.mark.parametrize("overrides, plugin, quantity", [
    (("eos.name=nan_polytrope", "eos.nan_quantity=cs2", "eos.nan_after_calls=60"),
     "eos 'nan_polytrope' (faulty_plugins.NaNEOS)", "non-finite cs2 (nan) from evaluate(rho"),
    (("eos.name=nan_polytrope", "eos.nan_quantity=eps"),
     "eos 'nan_polytrope'", "non-finite eps (nan) from evaluate(rho = 0.0276311, s = 1)"),
    (("field_solver.name=nan_flat", "field_solver.nan_after_solves=5"),
     "field_solver 'nan_flat' (faulty_plugins.NaNSolver)", "non-finite metric lapse of "
                                                           "particle id"),
    (("field_solver.name=nan_flat", "field_solver.nan_after_solves=0",
      'field_solver.nan_field="shift"'), "field_solver 'nan_flat'", "non-finite metric shift"),
    (("hydro.name=faulty", 'hydro.fault="sample"', "field_solver.name=nan_flat",
      "field_solver.sample=true"), "hydro 'faulty' (faulty_plugins.FaultyHydro)",
     "non-finite matter sample rho_star of point 1"),
    (("hydro.name=faulty", 'hydro.fault="timestep_nan"'), "hydro 'faulty'",
     "returned the time step nan"),
    (("hydro.name=faulty", 'hydro.fault="timestep_zero"'), "hydro 'faulty'",
     "returned the time step 0.0"),
    (("hydro.name=faulty", 'hydro.fault="velocity"'), "hydro 'faulty'",
     "non-finite velocity of particle id"),
    (("hydro.name=faulty", 'hydro.fault="rho_star"'), "hydro 'faulty'",
     "non-finite rho_star of particle id"),
    (("backreaction.name=nan_force",), "backreaction 'nan_force' (faulty_plugins."
                                       "NaNBackReaction)", "non-finite acceleration"),
])
def test_a_non_finite_plugin_output_is_caught_at_the_seam(faulty, tmp_path, capsys,
                                                          overrides, plugin, quantity):
    """Exit 4; the first line names the plugin (seam, entry point, class) and the
    quantity; the time series up to the step before is written."""
    out = tmp_path / "run"
    args = [a for o in overrides for a in ("--set", o)]
    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", out, "--quiet", *args)
    assert rc == 4, err
    first = err.strip().splitlines()[0]
    assert first.startswith("cfframe: invalid state at t = ") and "Traceback" not in err
    assert plugin in first and quantity in first, first
    if "(step 0)" in first:  # nothing to keep: the directory is taken away again
        assert not out.exists()
    else:
        assert (out / "timeseries.h5").exists()
        _no_debris(out)


def test_an_eos_returning_nan_with_sph_and_the_spectral_solver_is_exit_4(tmp_path,
                                                                         monkeypatch):
    """The issue's cases: a NaN sound speed ran on silently (the CFL step took no
    notice), a NaN pressure ended as a field solve that did not converge (exit 3).  Both
    are exit 4 now, naming the EOS, from inside the SPH and the CF iteration.  One short
    ov1 run with the good EOS, then a resume of a copy of it per broken quantity."""
    import shutil

    from cfframe_eos.polytrope import Polytrope

    over = ("initial_data.particles=300", "run.figures=false")
    base = tmp_path / "base"
    assert Run(load_scene("ov1", (*over, "run.t_end=1")), base, quiet=True).execute() == 0
    good = Polytrope.evaluate
    for quantity in ("cs2", "pressure"):
        def bad(self, rho, s, quantity=quantity):
            st = good(self, rho, s)
            v = np.where(np.asarray(rho) > 0, np.nan, getattr(st, quantity))
            return dataclasses.replace(st, **{quantity: v})

        out = tmp_path / quantity
        shutil.copytree(base, out)
        monkeypatch.setattr(Polytrope, "evaluate", bad)
        r = Run(load_scene("ov1", (*over, "run.t_end=3")), out, resume=True, quiet=True)
        assert r.execute() == 4, r.message
        monkeypatch.setattr(Polytrope, "evaluate", good)
        assert "eos 'polytrope' (cfframe_eos.polytrope.Polytrope) returned a non-finite " \
               f"{quantity} (nan) from evaluate(rho = " in r.message
        assert r.message.startswith(f"invalid state at t = {r.t:.6g} (step 1): ")


def test_an_internal_error_is_one_line_and_debug_shows_the_traceback(faulty, tmp_path,
                                                                     capsys):
    args = ("run", _scene_file(tmp_path), "--quiet", "--set", "hydro.name=faulty",
            "--set", 'hydro.fault="crash"')
    rc, _, err = _cli(capsys, *args, "--out", tmp_path / "a")
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith("cfframe: internal error (a bug): RuntimeError: faulty hydro")
    assert "--log-level debug" in lines[0]
    rc, _, err = _cli(capsys, *args, "--out", tmp_path / "b", "--log-level", "debug")
    assert rc == 1
    assert "Traceback (most recent call last)" in err and "faulty_plugins.py" in err
    assert err.strip().splitlines()[-1].startswith("cfframe: internal error")


# ---------------------------------------------------------------- d. broken distributions
@pytest.fixture
def broken(faulty, tmp_path, monkeypatch):
    import faulty_plugins

    env = faulty_plugins.install(tmp_path / "broken-site", monkeypatch, faulty["env"],
                                 faulty_plugins.BROKEN_DISTS)
    return {**faulty, "env": env}


@pytest.mark.parametrize("override, fragments", [
    ("eos.name=missing", ["eos 'missing' cannot be used", "cfframe.eos:missing",
                          "cfframe-broken-import 0.0.1",
                          "ModuleNotFoundError: No module named 'no_such_module_cfframe'"]),
    ("eos.name=abstract", ["cfframe.eos:abstract", "cfframe-broken-classes",
                           "does not implement evaluate, reference_entropy"]),
    ("hydro.name=notacomponent", ["cfframe.hydro:notacomponent", "cfframe-broken-classes",
                                  "not a subclass of cfframe.interfaces.HydroScheme"]),
])
def test_a_broken_plugin_is_one_line_naming_its_distribution(broken, tmp_path, capsys,
                                                             override, fragments):
    out = tmp_path / "run"
    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", out, "--set", override)
    assert rc == 2
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("cfframe: error")]
    assert len(lines) == 1, err
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    assert "Traceback" not in err and not out.exists()


def test_broken_distributions_do_not_break_runs_or_the_listing(broken, tmp_path, capsys):
    """A run that does not use them ends normally, warning once about each hook plugin
    it skipped; `cfframe plugins` lists everything, the broken ones with the reason."""
    import json

    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", tmp_path / "run",
                      "--quiet")
    assert rc == 0, err
    warned = [ln for ln in err.splitlines() if "skipped the hook plugin" in ln]
    assert len(warned) == 2, err
    assert any("cfframe:misspelled" in ln and "cfframe-broken-hooks" in ln
               and "cfframe_step_ends" in ln for ln in warned), warned
    assert any("cfframe:gone" in ln and "no_such_hook_module_cfframe" in ln for ln in warned)
    rc, out, err = _cli(capsys, "plugins", "--json")
    assert rc == 0
    rows = {(r["group"], r["name"]): r for r in json.loads(out)}
    for key in (("cfframe.eos", "missing"), ("cfframe.eos", "abstract"),
                ("cfframe.hydro", "notacomponent"), ("cfframe", "misspelled"),
                ("cfframe", "gone")):
        assert "error" in rows[key], key
    assert "error" not in rows[("cfframe.eos", "polytrope")]
    assert "error" not in rows[("cfframe.hydro", "standin")]
    assert "error" not in rows[("cfframe", "core_writers")]
    assert rows[("cfframe", "core_writers")]["kind"] == "hook"
    assert "No module named 'no_such_module_cfframe'" in rows[("cfframe.eos", "missing")][
        "error"]
    assert sum("cannot be used" in ln for ln in err.splitlines()) == 5
    rc, table, _ = _cli(capsys, "plugins")
    assert rc == 0
    assert re.search(r"cfframe\.eos\s+polytrope\s.*\bok$", table, re.M)
    assert re.search(r"cfframe\.eos\s+missing\s.*BROKEN", table, re.M)


# ---------------------------------------------------------------- f. stale temporaries
def test_stale_temporary_files_are_removed_and_never_read(standin, tmp_path, capsys):
    out = tmp_path / "run"
    _run(out)
    debris = [out / ".checkpoint.h5.k1ll3d00.tmp", out / ".snap_0001.h5.abc_1234.tmp",
              out / ".timeseries.h5.zzzzzzzz.tmp"]
    for p in debris:
        p.write_bytes(b"half a file")
    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", out, "--resume",
                      "--quiet", "--set", "run.t_end=1.0")
    assert rc == 0, err
    assert not [p for p in debris if p.exists()]
    assert err.count("the temporary file of an interrupted write") == 3
    # a directory holding only debris and a stale lock counts as empty
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / ".checkpoint.h5.k1ll3d00.tmp").write_bytes(b"x")
    (fresh / LOCK_NAME).write_text("999999999\n")
    _run(fresh)
    _no_debris(fresh)


def test_overwrite_removes_the_old_run_and_its_figures(standin, tmp_path):
    out = tmp_path / "run"
    _run(out)
    (out / "old_fields.png").write_bytes(b"\x89PNG old figure")
    (out / "notes.txt").write_text("mine")
    r = Run(loads_scene(STANDIN_SCENE, ("run.t_end=0.1",)), out, quiet=True, overwrite=True)
    assert r.execute() == 0
    assert not (out / "old_fields.png").exists() and (out / "notes.txt").exists()
    assert sorted(p.name for p in out.glob("snap_*.h5")) == ["snap_0000.h5", "snap_0001.h5"]


# ---------------------------------------------------------------- g. the lock of setup()
def test_setup_without_execute_releases_the_lock_on_close(standin, tmp_path):
    out = tmp_path / "run"
    with Run(loads_scene(STANDIN_SCENE, SHORT), out, quiet=True) as r:
        r.setup()
        assert (out / LOCK_NAME).exists()
        with pytest.raises(RunDirectoryError, match="in use by another cfframe run"):
            Run(loads_scene(STANDIN_SCENE, SHORT), out, quiet=True, overwrite=True).execute()
    assert not (out / LOCK_NAME).exists()
    # nothing but the scene was written: the directory is gone, the command runs again
    assert not out.exists()
    _run(out)
    # a Run dropped after setup() alone lets go of the lock too
    import gc

    dropped = tmp_path / "dropped"
    r = Run(loads_scene(STANDIN_SCENE, SHORT), dropped, quiet=True)
    r.setup()
    assert (dropped / LOCK_NAME).exists()
    del r
    gc.collect()
    assert not (dropped / LOCK_NAME).exists()
    # set up, then executed: the set-up is not done twice
    other = tmp_path / "other"
    with Run(loads_scene(STANDIN_SCENE, SHORT), other, quiet=True) as r:
        r.setup()
        assert r.execute() == 0
    assert not (other / LOCK_NAME).exists() and (other / "checkpoint.h5").exists()


# ---------------------------------------------------------------- e. allowed values that crashed
@pytest.mark.parametrize("scene, override, fragment", [
    ("ov1", "initial_data.particles=1e12", "[initial_data] particles = 1000000000000: needs "
                                           "at least"),
    ("ov1", "initial_data.particles=10", "[initial_data] particles = 10: out of range for a "
                                         "lattice star, allowed [20, inf)"),
    ("dc5", "initial_data.particles=19", "[initial_data] particles = 19: out of range"),
    ("dc5", "initial_data.areal_radius=2.0001", "[initial_data] areal_radius = 2.0001: too "
                                                "compact for [analysis] kind = "
                                                "'dust_collapse'"),
    ("ov1", "eos.k=1e-300", "[initial_data] kind = 'tov': the initial data cannot be built "
                            "with these values (OverflowError"),
    ("ov1", "run.mass_unit_msun=1e-300", "[run] mass_unit_msun = 1e-300: out of range"),
    ("ov1", "run.mass_unit_msun=1e300", "[run] mass_unit_msun = 1e+300: out of range"),
])
def test_allowed_values_that_crashed_are_one_line_exit_2(tmp_path, capsys, scene, override,
                                                         fragment):
    """The issue's and the probe's cases: each was a traceback (exit 1) or a MemoryError;
    now exit 2 in one line naming the key, and nothing left behind."""
    out = tmp_path / "run"
    rc, _, err = _cli(capsys, "run", scene, "--set", override, "--out", out, "--quiet")
    assert rc == 2
    line = _one_line_error(err)
    assert fragment in line, line
    assert override.split("=")[0].split(".")[-1] in line  # the key
    assert not out.exists()


def test_a_builder_that_does_not_converge_is_bad_input_naming_the_keys(tmp_path, capsys):
    """The probe's dc5 with adm_mass = 1e-9 (R0 / M = 5e9): the exact solution of the
    initial metric found no limiting slice (a RuntimeError, exit 1); now exit 2 naming the
    command line's keys, nothing left behind."""
    out = tmp_path / "run"
    rc, _, err = _cli(capsys, "run", "dc5", "--set", "initial_data.adm_mass=1e-9", "--set",
                      "initial_data.particles=400", "--out", out, "--quiet")
    assert rc == 2
    line = _one_line_error(err)
    assert line.startswith("cfframe: error: [initial_data] kind = 'dust_ball': the initial "
                           "data cannot be built with these values (RuntimeError: "
                           "OppenheimerSnyder: no limiting slice found); the keys set on the "
                           "command line: initial_data.adm_mass=1e-9, "
                           "initial_data.particles=400"), line
    assert not out.exists()


def test_a_compact_dust_ball_is_fine_without_the_analysis_that_cannot_follow_it():
    sc = load_scene("dc5", ("initial_data.areal_radius=4.3",))
    assert sc.initial_data.options.areal_radius == 4.3
    with pytest.raises(SceneError, match="areal_radius = 4.1: too compact"):
        load_scene("dc5", ("initial_data.areal_radius=4.1",))


@pytest.mark.parametrize("fault, at, rc, fragment", [
    ("value_error", 0, 2, "cfframe: error: the first step (t = 0) fails with these values "
                          "(ValueError: faulty hydro: cannot take these values (stand-in)); "
                          "the keys set on the command line: hydro.name=faulty, "
                          'hydro.fault="value_error", hydro.fault_at_step=0'),
    ("value_error", 3, 1, "cfframe: internal error (a bug): ValueError: faulty hydro"),
    ("memory", 2, 2, "cfframe: error: out of memory at t = 0.1 (step 2) (MemoryError: "
                     "Unable to allocate 7.29 TiB (stand-in)): the scene needs more memory "
                     "than this machine has; give fewer [initial_data] particles = 40"),
])
def test_value_errors_of_the_first_step_and_memory_are_bad_input(faulty, tmp_path, capsys,
                                                                 fault, at, rc, fragment):
    """A ValueError in the first step is a value the code cannot take (exit 2, naming the
    command line's keys); later it is a bug (exit 1); running out of memory is exit 2."""
    got, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", tmp_path / "run",
                       "--quiet", "--set", "hydro.name=faulty", "--set", f'hydro.fault="{fault}"',
                       "--set", f"hydro.fault_at_step={at}")
    assert got == rc
    (line,) = err.strip().splitlines()
    assert line.startswith(fragment), line


_PROBED = ("ov1", "dc5", "qc1")


def _probe_values(d):
    lo, hi = d["min"], d["max"]
    if d["type"] == "int":
        vals = [0, -1, 1, 2, 10**12] + [v for v in (lo, hi) if v is not None]
    else:
        vals = [0.0, -1.0, 1e-300, 1e300] + [v for v in (lo, hi) if v is not None]
    return vals


def test_probe_every_numeric_key_of_the_built_in_scenes_at_load():
    """Each numeric key of the components, initial data, run, layout and analysis of the
    built-in scene kinds (single star, dust ball, binary) at 0, -1, 1, 2, tiny, huge and
    its bounds: a Scene or a one-line SceneError naming the key -- never another error.
    (A run-time probe of ov1 and dc5 found the cases the test above keeps.)"""
    from cfframe import registry
    from cfframe.analyses import get_analysis
    from cfframe.initial_data import registry as initial_data
    from cfframe.layout import LayoutOptions
    from cfframe.options import describe_options
    from cfframe.scene import RunOptions

    tried = 0
    for name in _PROBED:
        sc = load_scene(name)
        tables = {kind: registry.load(kind, spec.name).Options
                  for kind, spec in sc.components().items()}
        tables.update(initial_data=initial_data.get(sc.initial_data.kind).Options,
                      run=RunOptions, layout=LayoutOptions)
        if sc.analysis is not None:
            tables["analysis"] = get_analysis(sc.analysis.kind).Options
        for section, cls in tables.items():
            for d in describe_options(cls):
                if d["type"] not in ("int", "float"):
                    continue
                for v in _probe_values(d):
                    try:
                        load_scene(name, {f"{section}.{d['name']}": v})
                    except SceneError as exc:
                        msg = str(exc)
                        assert "\n" not in msg and d["name"] in msg, (name, section, d, v, msg)
                    tried += 1
    assert tried > 300


@pytest.mark.parametrize("every", [1e-12, 1e-300])
def test_an_output_cadence_far_below_the_step_does_not_hang(standin, tmp_path, every):
    """`run.output_every = 1e-12` added the cadence 10^12 times per snapshot (the probe's
    timeouts); 1e-300 is lost in round-off.  A snapshot per step now, at once."""
    t0 = time.perf_counter()
    r = _run(tmp_path / "run", ("run.t_end=0.2", f"run.output_every={every!r}"))
    assert time.perf_counter() - t0 < 30
    assert r.snapshot_index == r.step + 1 == 5
    assert r.t < r.next_output_time <= r.t * (1 + 1e-9) + 1e-9
