"""Quasi-equilibrium sequences (issue 16 item 2): ``run_sequence``, the isolated stars of a
compactness, the break frequency, and ``cfframe qe-sequence`` (table, figures, bad input).

The real sequence is two configurations at d/M_ch = 50.6 and 46.4 (code units ~6.0 and
~5.5, d/M ~ 22 and 20) at 9x7x6, run once through the command line (module fixture); the
second is solved once more from scratch to measure what continuing saves.
"""

from __future__ import annotations

import csv
import math
from types import SimpleNamespace

import pytest

from cfframe import registry
from cfframe.cli import main as cfframe_main
from cfframe.initial_data.quasi_equilibrium import sequence as seq
from cfframe.initial_data.quasi_equilibrium.solver import QEError, solve_binary

MB_PAPER = 0.14614          # the paper's star: k = 1, Gamma = 2, M/R = 0.14 (issue 16)
RES = "9x7x6"
SEPS_MCH = (50.6, 46.4)
#: a looser convergence threshold than the default 1e-7 keeps the file under two minutes
TOL = 1e-6


@pytest.fixture(scope="module")
def eos():
    return registry.create("eos", "polytrope", gamma=2.0, k=1.0)


def read_csv(path):
    with open(path) as fh:
        lines = fh.readlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    rows = list(csv.DictReader(ln for ln in lines if not ln.startswith("#")))
    return comments, rows


#: the star quadrature of these well-separated configurations (d/M_ch ~ 50): the coarse
#: azimuth that near contact is too coarse (docs/quasi-equilibrium.md) changes Omega by
#: 1.1e-5 at d/M_ch = 34 (measured at d = 4), less further out, in half the default's time
STAR_GRID = "16x10x16"


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("qe") / "seq"
    code = cfframe_main(["qe-sequence", "--eos", "polytrope", "--gamma", "2",
                         "--compactness", "0.14", "--separations",
                         ",".join(map(str, SEPS_MCH)), "--separation-kind", "centers",
                         "--flow", "irrotational", "--mass-ratio", "1", "--resolution", RES,
                         "--tolerance", str(TOL), "--star-grid", STAR_GRID, "--out",
                         str(out), "--quiet"])
    comments, rows = read_csv(out / "sequence.csv")
    return SimpleNamespace(code=code, out=out, comments=comments, rows=rows)


# ----------------------------------------------------------------------------------------
# isolated stars
# ----------------------------------------------------------------------------------------
def test_baryon_mass_for_compactness_is_the_papers_star(eos):
    mb = seq.baryon_mass_for_compactness(eos, 0.14)
    assert mb == pytest.approx(MB_PAPER, rel=1e-4)


# ----------------------------------------------------------------------------------------
# the real sequence, through the command line
# ----------------------------------------------------------------------------------------
def test_cli_sequence_runs_and_writes_table_and_figures(cli_run):
    assert cli_run.code == 0
    rows = cli_run.rows
    assert [r["status"] for r in rows] == ["converged", "converged"]
    head = "".join(cli_run.comments)
    assert "M_ch = " in head and "G = c = 1" in head and "chirp mass" in head
    for col in ("separation_over_Mch", "omega_times_Mch", "adm_mass_over_Mch", "J_over_Mch2",
                "binding_energy_over_Mch", "f_gw_times_Mch", "separation", "omega",
                "adm_mass", "angular_momentum", "binding_energy", "star1_chi"):
        assert col in rows[0], col
    mch = float(rows[0]["separation"]) / float(rows[0]["separation_over_Mch"])
    assert mch == pytest.approx(2 ** -0.2 * float(rows[0]["star1_isolated_adm_mass"]),
                                rel=1e-12)
    for r, d in zip(rows, SEPS_MCH):
        assert float(r["separation_over_Mch"]) == pytest.approx(d, rel=1e-12)
        assert float(r["omega_times_Mch"]) == pytest.approx(float(r["omega"]) * mch, rel=1e-12)
    # Omega grows as the separation shrinks, near the 1PN law at d/M ~ 20 (the coordinate
    # separation of the centres stands in for the harmonic one: 1 % only)
    om = [float(r["omega"]) for r in rows]
    assert om[1] > om[0]
    for r in rows:
        m, d = 2 * float(r["star1_isolated_adm_mass"]), float(r["separation"])
        pn1 = math.sqrt(m / d ** 3 * (1.0 - (3.0 - 0.25) * m / d))
        assert float(r["omega"]) == pytest.approx(pn1, rel=0.01)
    for name in ("separation", "omega", "energy"):
        png = cli_run.out / f"qe_sequence_{name}.png"
        assert png.is_file() and png.stat().st_size > 10_000
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (cli_run.out / "sequence.json").is_file()


def test_sequence_continues_with_fewer_iterations_than_from_scratch(cli_run, eos):
    second = cli_run.rows[1]
    continued = int(second["iterations"])
    fs = registry.create("field_solver", "spectral",
                         {"symmetry": "equatorial", "n_r": 9, "n_theta": 7, "n_phi": 6})
    qe = solve_binary(eos, (float(second["star1_baryon_mass"]),) * 2,
                      float(second["separation"]), flow="irrotational", field_solver=fs,
                      tolerance=TOL, max_iterations=200,
                      grid=tuple(int(v) for v in STAR_GRID.split("x")))
    print(f"second configuration: {continued} iterations continued "
          f"({float(second['wall_time']):.1f} s), {qe.iterations} from scratch "
          f"({qe.wall_time:.1f} s)")
    assert continued < qe.iterations
    # the same configuration either way (to what the threshold 1e-6 on H gives Omega)
    assert qe.omega == pytest.approx(float(second["omega"]), rel=1e-3)


# ----------------------------------------------------------------------------------------
# bad input: exit 2, one line, nothing written
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("extra, words", [
    (["--separations", "26:19.5"], "--separations"),
    (["--separations", "26:19.5:0"], "--separations"),
    (["--separations", "26,abc"], "--separations"),
    (["--flow", "rigid"], "--flow"),
    (["--resolution", "9x7"], "--resolution"),
    (["--compactness", "0.25"], "above the maximum"),
])
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, extra, words):
    out = tmp_path / "seq"
    code = cfframe_main(["qe-sequence", "--resolution", RES, "--out", str(out), "--quiet",
                         *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert err.startswith("cfframe qe-sequence: error:") and words in err
    assert not (out / "sequence.csv").exists()


# ----------------------------------------------------------------------------------------
# run_sequence's logic with a stand-in solver (barycentres, the clean stop)
# ----------------------------------------------------------------------------------------
class _FakeQE:
    """d_G = d_c - 3e-4 - 1e-5 d_c^2 (a smooth, nonlinear offset); Kepler Omega."""

    def __init__(self, d, start):
        self.d = d
        self.iterations = 5 if start is not None else 30
        self.wall_time = 0.0
        self.start = start

    def summary(self):
        d = self.d
        return {"omega": d ** -1.5, "separation": d,
                "separation_barycenters": d - 3e-4 - 1e-5 * d * d,
                "star1_chi": 0.5 + 0.01 * d, "star2_chi": 0.6 + 0.01 * d,
                "iterations": self.iterations, "wall_time": 0.0}


def _fake_solver(fail_below):
    calls = []

    def solve(eos, mb, d, *, flow, field_solver, start, progress, **kw):
        calls.append((d, start))
        if d < fail_below:
            raise QEError("star fills its region (mass shedding or contact)")
        return _FakeQE(d, start)

    return solve, calls


def test_run_sequence_barycenters_secant_and_clean_stop(monkeypatch):
    solve, calls = _fake_solver(fail_below=4.0)
    monkeypatch.setattr(seq, "solve_binary", solve)
    seen = []
    rows = seq.run_sequence(None, (1.0, 1.0), [6.0, 5.5, 5.0, 3.5],
                            separation_kind="barycenters",
                            on_configuration=lambda row, qe: seen.append(row["index"]))
    assert [r["status"] for r in rows] == ["converged"] * 3 + ["stopped"]
    assert seen == [0, 1, 2]
    for r in rows.converged:
        assert abs(r["separation_barycenters"] - r["target_separation"]) <= \
            1e-6 * r["target_separation"]
        assert r["solves"] <= 4
    # the previous configuration's offset makes later first guesses better
    assert rows[2]["solves"] <= rows[0]["solves"]
    # every solve but the first continues from the latest converged one
    assert calls[0][1] is None and all(s is not None for _, s in calls[1:])
    assert rows.stopped and "mass shedding" in rows.stop_reason
    last = rows.converged[-1]
    assert rows.last_chi == pytest.approx(min(last["star1_chi"], last["star2_chi"]))
    assert rows[-1]["last_chi"] == rows.last_chi
    assert rows[-1]["target_separation"] == 3.5


def test_run_sequence_first_failure_is_a_stopped_row(monkeypatch):
    solve, _ = _fake_solver(fail_below=10.0)
    monkeypatch.setattr(seq, "solve_binary", solve)
    rows = seq.run_sequence(None, (1.0, 1.0), [6.0, 5.0])
    assert len(rows) == 1 and rows[0]["status"] == "stopped"
    assert math.isnan(rows.last_chi) and rows.converged == []
