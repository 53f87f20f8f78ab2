"""The command line's habits (issue 19, item 6): --log-level / -v on every command, --json
and --print-config on `run`, plain progress lines when stderr is not a terminal, `compare`
refusing a used directory and failing when a rung fails, `scenes` showing the files, a
progress estimate that leaves the first step's compilation out."""

from __future__ import annotations

import json
import re

import pytest
from conftest import STANDIN_SCENE

from cfframe.cli import build_parser, main
from cfframe.progress import Estimate, _Display, format_eta, plain_line
from cfframe.scene import builtin_scenes, load_scene, loads_scene


def _cli(capsys, *args):
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _scene_file(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text(STANDIN_SCENE)
    return p


# ---------------------------------------------------------------- logging options
def test_every_command_takes_log_level_and_verbose():
    parser, handlers = build_parser()
    sub = next(a for a in parser._actions if isinstance(a.choices, dict))
    assert set(handlers) <= set(sub.choices)
    assert {"plugins", "scenes", "run", "bench", "compare", "qe-sequence"} <= set(handlers)
    for name, sp in sub.choices.items():
        opts = {o for a in sp._actions for o in a.option_strings}
        assert {"--log-level", "-v", "--verbose"} <= opts, name
    # before or after the command, the same
    assert parser.parse_args(["-v", "scenes"]).verbose == 1
    assert parser.parse_args(["scenes", "-vv"]).verbose == 2
    assert parser.parse_args(["scenes", "--log-level", "DEBUG"]).log_level == "debug"
    assert parser.parse_args(["--log-level", "info", "scenes"]).log_level == "info"


def test_log_level_info_shows_a_plugins_log_records(capsys):
    import logging

    rc = main(["scenes", "-v"])
    assert rc == 0
    logging.getLogger("cfframe.sph").info("a record of the sph plugin")
    assert "cfframe: info: [cfframe.sph] a record of the sph plugin" in capsys.readouterr().err
    main(["scenes"])  # back to warnings only
    logging.getLogger("cfframe.sph").info("not shown")
    assert "not shown" not in capsys.readouterr().err


# ---------------------------------------------------------------- run --json, --print-config
def test_run_json_prints_the_outcome_and_the_headline(standin, tmp_path, capsys):
    out = tmp_path / "run"
    rc, stdout, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", out, "--json",
                           "--set", "run.t_end=1.0")
    assert rc == 0, err
    rec = json.loads(stdout)  # stdout is the JSON object and nothing else
    assert rec["status"] == 0 and rec["message"] is None
    assert rec["scene"] == "standin" and rec["preset"] == "quick"
    assert rec["steps"] == 20 and rec["t"] == pytest.approx(1.0) and rec["t_end"] == 1.0
    assert rec["out"] == str(out) and rec["snapshots"] == 3 and rec["wall_time"] > 0
    assert isinstance(rec["headline"], dict)
    assert "t=" in err  # progress stays on stderr
    rc, stdout, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", tmp_path / "f",
                           "--json", "--quiet", "--set", "field_solver.name=failing",
                           "--set", "field_solver.fail_after=4")
    assert rc == 3
    rec = json.loads(stdout)
    assert rec["status"] == 3 and "field solve failed at t = 0.2" in rec["message"]
    assert "field solve failed" in err


def test_print_config_prints_the_resolved_scene_and_runs_nothing(standin, tmp_path, capsys,
                                                                 monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = _cli(capsys, "run", _scene_file(tmp_path), "--print-config",
                        "--set", "run.t_end=7", "--set", "hydro.omega=2.0")
    assert rc == 0 and err == ""
    again = loads_scene(out, preset=None)
    want = loads_scene(STANDIN_SCENE, ("run.t_end=7", "hydro.omega=2.0"))
    assert again.resolved == want.resolved and again.run.t_end == 7.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.toml", "site"]  # no runs/
    rc, out, _ = _cli(capsys, "run", "ov1", "--print-config", "--preset", "paper")
    assert rc == 0 and load_scene("ov1", preset="paper").resolved == loads_scene(
        out, preset=None).resolved
    rc, _, err = _cli(capsys, "run", "ov1", "--print-config", "--set", "run.t_end=-1")
    assert rc == 2 and "[run] t_end = -1.0: out of range" in err  # still validated


# ---------------------------------------------------------------- plain progress lines
def test_progress_is_plain_lines_when_stderr_is_not_a_terminal(standin, tmp_path, capsys):
    rc, _, err = _cli(capsys, "run", _scene_file(tmp_path), "--out", tmp_path / "run")
    assert rc == 0
    assert "\r" not in err and "\x1b" not in err
    lines = err.strip().splitlines()
    pattern = re.compile(r"^standin: step (\d+)  t=([0-9.e+-]+)/2 \((\d+)%\)  dt=\S+  "
                         r"iters=\d+  (first step [0-9.]+ s \(compilation included\)|"
                         r"\S+ steps/s  ETA \d+:\d\d:\d\d|done)$")
    for ln in lines:
        assert pattern.match(ln), ln
    assert pattern.match(lines[0]).group(4).startswith("first step")
    assert lines[-1].endswith("done") and pattern.match(lines[-1]).group(1) == "40"
    assert 3 <= len(lines) <= 13  # a line per tenth of t_end at most, plus first and last


def test_the_estimate_leaves_the_first_steps_compilation_out():
    """A first step of 10 s (JIT) and then steps of 0.1 s: 10 steps/s and the ETA of the
    remaining time at that pace, not the mean over the first step."""
    est = Estimate()
    est.start(wall=0.0, t=0.0, step=0)
    est.update(wall=10.0, t=1.0, step=1)  # the first step, compilation included
    assert est.steps_per_second is None and est.eta(100.0) is None
    assert est.first_step_seconds == 10.0
    line = plain_line("x", 1, 1.0, 100.0, 1.0, 3, est)
    assert line.endswith("first step 10.0 s (compilation included)")
    for k in range(2, 12):
        est.update(wall=10.0 + 0.1 * (k - 1), t=float(k), step=k)
    assert est.steps_per_second == pytest.approx(10.0)
    assert est.eta(100.0) == pytest.approx((100.0 - 11.0) / 10.0)  # 8.9 s
    assert plain_line("x", 11, 11.0, 100.0, 1.0, 3, est).endswith(
        "10 steps/s  ETA 0:00:09")
    assert format_eta(3725.4) == "1:02:05" and format_eta(None) == "?"


def test_plain_lines_come_per_tenth_of_the_run_or_interval():
    import io

    stream = io.StringIO()
    d = _Display("x", 100.0, False, stream, interval=30.0)
    d.est.start(0.0, 0.0, 0)
    for k in range(100):  # 100 steps of dt = 1, 0.01 s each
        d.step_end(float(k), k, 1.0, 2, k == 99, wall=0.01 * (k + 1))
    lines = stream.getvalue().splitlines()
    assert len(lines) == 11, lines  # the first step, each 10 %, the end
    stream = io.StringIO()
    d = _Display("x", 1e6, False, stream, interval=30.0)
    d.est.start(0.0, 0.0, 0)
    for k in range(100):  # a slow run: 10 s per step, far from 10 % of t_end
        d.step_end(float(k), k, 1.0, 2, False, wall=10.0 * (k + 1))
    assert len(stream.getvalue().splitlines()) == 1 + 99 // 3  # every 30 s


# ---------------------------------------------------------------- compare
def test_compare_refuses_a_used_directory_and_fails_when_a_rung_fails(tmp_path, capsys):
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "compare.json").write_text("[]")
    args = ("compare", "gaussian", "--solvers", "spectral", "--ladder", "9x7x6", "--out", out)
    rc, _, err = _cli(capsys, *args)
    assert rc == 2
    (line,) = err.strip().splitlines()
    assert line.startswith("cfframe: error: output directory") and "--overwrite" in line
    assert (out / "compare.json").read_text() == "[]"
    # a rung that cannot finish in time fails: exit 3, and --json keeps progress on stderr
    rc, stdout, err = _cli(capsys, *args, "--overwrite", "--json", "--timeout", "0.001")
    assert rc == 3, err
    (rec,) = json.loads(stdout)
    assert rec["failed"].startswith("timeout")
    assert "gaussian: spectral 9x7x6 ..." in err
    assert "compare: spectral 9x7x6 failed: timeout" in err
    assert json.loads((out / "compare.json").read_text()) == [rec]


@pytest.mark.parametrize("args, key", [(("--timeout", "-5"), "--timeout"),
                                       (("--t-end", "0"), "--t-end")])
def test_compare_refuses_non_positive_times(tmp_path, capsys, args, key):
    rc, _, err = _cli(capsys, "compare", "gaussian", "--solvers", "spectral", *args,
                      "--out", tmp_path / "x")
    assert rc == 2
    (line,) = err.strip().splitlines()
    assert line.startswith(f"cfframe: error: {key}") and "positive" in line
    assert not (tmp_path / "x").exists()


# ---------------------------------------------------------------- scenes
def test_scenes_show_their_files(capsys):
    rc, out, _ = _cli(capsys, "scenes")
    assert rc == 0
    lines = out.strip().splitlines()
    assert len(lines) == len(builtin_scenes())
    for ln, name in zip(lines, builtin_scenes()):
        got_name, path, *_ = ln.split()
        assert got_name == name and path.endswith(f"{name}.toml")
        assert load_scene(path).resolved == load_scene(name).resolved
    rc, out, _ = _cli(capsys, "scenes", "--json")
    rows = json.loads(out)
    assert [r["name"] for r in rows] == list(builtin_scenes())
    assert all(set(r) == {"name", "description", "path"} for r in rows)


def test_a_directory_named_like_a_scene_does_not_hide_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ov1").mkdir()  # e.g. an earlier `--out ov1`
    assert load_scene("ov1").source == "builtin:ov1"
