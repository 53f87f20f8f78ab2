"""``cfframe compare``: the records, the table, the chart, the scene mode and its errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import cfframe
from cfframe.errors import SceneError

SOLVERS = [s for s in cfframe.available("field_solver") if s != "flat"]
KEYS = {"solver", "resolution", "errors", "seconds", "peak_memory_mb"}


def _cli(*args, cwd=None):
    cmd = [sys.executable, "-c", "import sys; from cfframe.cli import main; "
           "sys.exit(main(sys.argv[1:]))", "compare", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=cwd)


def test_list_names_problems_and_every_ladder():
    proc = _cli("--list")
    assert proc.returncode == 0, proc.stderr
    for problem in ("gaussian", "two-gaussians", "tov", "tov-sph", "two-stars", "two-spheres"):
        assert problem in proc.stdout
    for solver in SOLVERS:
        assert f"ladder {solver}" in proc.stdout


def test_static_problem_json_table_chart(tmp_path):
    out = tmp_path / "cmp"
    proc = _cli("gaussian", "--solvers", "spectral", "--ladder", "9x7x6..17x13x12",
                "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    records = json.loads(proc.stdout)
    assert [r["resolution"] for r in records] == ["9x7x6", "13x9x8", "17x13x12"]
    for r in records:
        assert KEYS <= set(r) and r["solver"] == "spectral"
        assert r["peak_memory_mb"] > 10 and r["seconds"] >= 0
    errs = [r["errors"]["potential"] for r in records]
    assert errs[0] > 10 * errs[1] > 100 * errs[2]  # exponential convergence on a smooth source
    assert errs[2] < 1e-8
    assert json.loads((out / "compare.json").read_text()) == records
    assert (out / "accuracy_vs_cost.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    table = _cli("gaussian", "--solvers", "spectral", "--ladder", "9x7x6",
                 "--out", str(tmp_path / "t"))
    assert table.returncode == 0, table.stderr
    head, row = table.stdout.splitlines()[:2]
    assert head.split()[:3] == ["solver", "resolution", "potential"]
    assert row.split()[:2] == ["spectral", "9x7x6"]


def test_scene_problem_runs_each_rung(tmp_path):
    proc = _cli("ov1", "--solvers", "spectral", "--ladder", "9x7x6..13x9x8", "--t-end", "0.5",
                "--out", str(tmp_path / "ov1"), "--json")
    assert proc.returncode == 0, proc.stderr
    records = json.loads(proc.stdout)
    assert len(records) == 2
    for r in records:
        assert not r.get("failed"), r
        # the OV1 analysis has the exact solution: N and A at the particles against it
        assert 0 < r["errors"]["lapse"] < 5e-3 and 0 < r["errors"]["conformal_factor"] < 5e-3


def test_two_spheres_weak_field_against_the_newtonian_potential(tmp_path):
    """Two n = 1 polytropes (M/R = 1e-9) at the coarsest rungs: ln N and -ln A against
    the closed-form Newtonian potential of the pair (measured: spectral 9x7x6 4.1e-6,
    multigrid 24^3 3.9e-2, relative to max |Phi|); the CLI writes table and chart."""
    from cfframe.compare import compare

    out = tmp_path / "ws"
    proc = _cli("two-spheres", "--solvers", "spectral", "--ladder", "9x7x6", "--out", str(out),
                "--json")
    assert proc.returncode == 0, proc.stderr
    (spec,) = json.loads(proc.stdout)
    assert (out / "accuracy_vs_cost.png").read_bytes()[:4] == b"\x89PNG"
    (grid,) = compare("two-spheres", ["multigrid"], ladder="24^3..24^3")
    for r, bound in ((spec, 1e-4), (grid, 0.1)):
        assert KEYS <= set(r) and not r.get("failed"), r
        assert r["peak_memory_mb"] > 10
        # the deepest point of the pair: -Phi at a star's centre is (2 + 1/3) M/R (its own
        # 2 M/R and the companion's M/d); the probes come within 0.5 % of it
        assert 0.995 * 7 / 3 * 1e-9 < r["extra"]["max_abs_phi"] <= 7 / 3 * 1e-9
        for q in ("potential", "conformal_potential"):
            # far below the potential itself, far above the O(M/R) = 1e-9 weak-field floor
            assert 1e-8 < r["errors"][q] < bound, (r["solver"], q, r["errors"])


def test_two_stars_mass_identity_and_the_spectral_reference():
    """Two OV1 stars 3 R apart at the coarsest rungs: the surface ADM mass (Eq. 41)
    equals the volume form, an identity of the exact solution (measured 4.7e-4 spectral
    9x7x6, 1.1e-3 multigrid 24^3); the pair's mass lies below twice the single star's
    (binding); N, A come with their differences to spectral's finest rung, run once."""
    from cfframe.compare import compare

    records = compare("two-stars", ["spectral"], ladder="9x7x6..9x7x6") + \
        compare("two-stars", ["multigrid"], ladder="24^3..24^3")
    for r, identity, field in ((records[0], 2e-3, 2e-3), (records[1], 5e-3, 2e-2)):
        assert KEYS <= set(r) and not r.get("failed"), r
        assert "_probe" not in r
        e, x = r["errors"], r["extra"]
        assert 0 < e["adm_mass_identity"] < identity
        assert 1.9 < x["adm_mass_surface"] < 2.0  # two stars of M0 = 1, bound
        for q in ("lapse", "conformal_factor", "adm_mass"):
            assert 0 < e[f"{q}_vs_spectral_25x17x16"] < field, (r["solver"], q, e)
    # the rest mass is the quadrature of the exact matter: spectral's to 1e-5
    assert records[0]["extra"]["rest_mass_volume"] == pytest.approx(
        records[0]["extra"]["rest_mass_exact"], rel=1e-5)


def test_a_one_body_solver_gets_one_refusal_row(monkeypatch):
    """A solver declaring max_bodies = 1 is not run on a two-body problem: one record
    naming the refusal (no rung, no subprocess); run directly, the problem refuses too."""
    from cfframe_spectral.solver import SpectralSolver

    from cfframe.compare import compare, format_table, solve_problem

    monkeypatch.setattr(SpectralSolver, "max_bodies", 1)
    (r,) = compare("two-stars", ["spectral"])
    assert KEYS <= set(r) and r["solver"] == "spectral" and not r["errors"]
    assert r["failed"] == ("refused: 'spectral' solves at most 1 body (max_bodies), "
                           "'two-stars' has 2")
    assert "FAILED: refused" in format_table([r])
    with pytest.raises(SceneError, match="'spectral': solves at most 1 body"):
        solve_problem("two-spheres", "spectral", {"n_r": 9, "n_theta": 7, "n_phi": 6})


@pytest.mark.parametrize("args, key", [
    (("no-such-problem",), "no-such-problem"),
    (("gaussian", "--solvers", "spectral,nosolver"), "nosolver"),
    (("gaussian", "--solvers", "spectral", "--ladder", "9x9x9..13x9x8"), "9x9x9"),
])
def test_bad_input_is_one_line_exit_2(args, key, tmp_path):
    proc = _cli(*args, "--out", str(tmp_path / "x"))
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and key in lines[0], proc.stderr
    assert not (tmp_path / "x").exists()
