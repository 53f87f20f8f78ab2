"""``cfframe gw RUN_DIR``: reads a run's timeseries.h5, writes gw.h5 and the figures."""

from __future__ import annotations

import argparse

import h5py
import numpy as np
import pytest
from conftest import STANDIN_SCENE

from cfframe import gw
from cfframe.cli import gw as gw_cli
from cfframe.cli import main as cfframe_main
from cfframe.units import Units

# fixed seed: the jittered sample times must be the same on every run
RNG_SEED = 18
MCH_MSUN = 1.4 * 2 ** -0.2


def write_timeseries(run_dir, t, qd, **extra):
    """The run loop's layout: root datasets, unit attributes at the root."""
    run_dir.mkdir(parents=True, exist_ok=True)
    with h5py.File(run_dir / "timeseries.h5", "w") as h5:
        h5["t"] = t
        h5["quadrupole_dot"] = qd
        for k, v in extra.items():
            h5[k] = v
        for k, v in Units(MCH_MSUN).as_attrs().items():
            h5.attrs[k] = v


@pytest.fixture(scope="module")
def inspiral_run(tmp_path_factory):
    """A quasi-equilibrium inspiral (the paper's relations) from M_ch f = 0.004."""
    rng = np.random.default_rng(RNG_SEED)
    t = np.concatenate([[0.0], np.cumsum(0.5 + 0.3 * rng.random(2200))])
    t = t[t < 1480.0]
    qd, f = gw.quasi_equilibrium_signal(gw.paper_relations(1.0), t, f_initial=0.004)
    run_dir = tmp_path_factory.mktemp("runs") / "qe"
    write_timeseries(run_dir, t, qd, omega=np.pi * f)
    return run_dir, t, qd, f


def test_gw_writes_strain_spectrum_and_figures(inspiral_run, capsys):
    run_dir, t, qd, f = inspiral_run
    assert cfframe_main(["gw", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "inspiral (paper) matched at t/M_ch = 250" in out
    with h5py.File(run_dir / "gw.h5", "r") as h5:
        for name in ("t", "h_plus", "h_cross", "f", "dE_df", "f_Hz", "gw_luminosity",
                     "gw_torque", "radiated_energy", "signal/t"):
            assert name in h5, name
        assert h5.attrs["UnitMass_in_Msun"] == pytest.approx(MCH_MSUN)
        assert h5.attrs["match_time"] == pytest.approx(250.0)
        assert "unit" in h5["h_plus"].attrs and "unit" in h5["dE_df"].attrs
        st = gw.strain(t, qd)
        assert np.allclose(h5["h_plus"][()], st.h_plus)
        assert np.allclose(h5["t"][()], t)
        fr, de = h5["f"][()], h5["dE_df"][()]
        assert np.allclose(h5["f_Hz"][()], fr / Units(MCH_MSUN).time_s)
        assert h5.attrs["energy_parseval"] == pytest.approx(h5.attrs["energy_luminosity"],
                                                            rel=1e-5)
    # the spectrum follows -dE/df of the relation the signal was made with (Eq. 92)
    rel = gw.paper_relations(1.0)
    band = (fr > 0.003) & (fr < 0.0045)
    assert np.mean(de[band]) / np.mean(-rel.slope(fr[band])) == pytest.approx(1.0, abs=0.02)
    for png in ("gw_strain.png", "gw_spectrum.png"):
        assert (run_dir / png).stat().st_size > 10_000


def test_gw_options_newtonian_no_inspiral_and_output(inspiral_run, tmp_path, capsys):
    run_dir, *_ = inspiral_run
    out_file = tmp_path / "other.h5"
    assert cfframe_main(["gw", str(run_dir), "--inspiral", "none", "--stencil", "3",
                         "--output", str(out_file), "--no-figures"]) == 0
    with h5py.File(out_file, "r") as h5:
        assert "dE_df_inspiral" not in h5 and h5.attrs["stencil_points"] == 3
    assert cfframe_main(["gw", str(run_dir), "--inspiral", "newtonian", "--match-time", "5000",
                         "--no-figures", "--output", str(out_file)]) == 0
    assert "outside the run" in capsys.readouterr().out


def test_gw_bad_inputs_exit_2_with_one_line(tmp_path, capsys):
    assert cfframe_main(["gw", str(tmp_path / "nothing")]) == 2
    assert capsys.readouterr().err.strip() == f"cfframe gw: error: no run directory " \
                                               f"{tmp_path / 'nothing'}"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cfframe_main(["gw", str(empty)]) == 2
    assert "timeseries.h5: no such file" in capsys.readouterr().err
    short = tmp_path / "short"
    write_timeseries(short, np.arange(10.0), np.zeros((10, 3, 3)))
    assert cfframe_main(["gw", str(short)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "has 10 finite samples of quadrupole_dot; a spectrum needs at least 16" in err
    nods = tmp_path / "nods"
    nods.mkdir()
    with h5py.File(nods / "timeseries.h5", "w") as h5:
        h5["t"] = np.arange(40.0)
    assert cfframe_main(["gw", str(nods)]) == 2
    assert "no dataset 'quadrupole_dot'" in capsys.readouterr().err
    back = tmp_path / "back"
    t = np.arange(40.0)
    t[20] = t[19]
    write_timeseries(back, t, np.zeros((40, 3, 3)))
    assert cfframe_main(["gw", str(back)]) == 2
    assert "not strictly increasing at row 20" in capsys.readouterr().err


def test_gw_on_a_run_without_signal(tmp_path, capsys):
    # a spherical star: Q = 0 throughout; strain zero, no precursor, still a gw.h5
    run_dir = tmp_path / "ov"
    t = np.linspace(0.0, 100.0, 200)
    qd = np.zeros((200, 3, 3))
    qd[:20] = np.nan                     # recorded late: NaN rows are skipped
    write_timeseries(run_dir, t, qd)
    assert gw_cli.main([str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "20 rows without quadrupole_dot (NaN) skipped" in out
    assert "spectrum without an inspiral precursor" in out
    with h5py.File(run_dir / "gw.h5", "r") as h5:
        assert np.all(h5["dE_df"][()] == 0.0) and h5["t"].shape == (180,)


def test_add_parser_registers_gw_on_any_subparsers():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command")
    gw_cli.add_parser(sub)
    args = p.parse_args(["gw", "somewhere", "--stencil", "3", "--match-time", "0"])
    assert args.command == "gw" and args.stencil == 3 and args.match_time == 0.0


def test_gw_on_the_run_loop_output(standin, tmp_path):
    """The run loop's own timeseries.h5, with the quadrupole recorded by a diagnostics hook
    that calls cfframe.quadrupole.quadrupole_diagnostics (as the core is to do)."""
    from cfframe.evolve import Run
    from cfframe.hookspecs import hookimpl
    from cfframe.quadrupole import quadrupole_diagnostics
    from cfframe.registry import plugin_manager
    from cfframe.scene import loads_scene

    class Recorder:
        @hookimpl
        def cfframe_diagnostics(self, run, step):
            return quadrupole_diagnostics(run, step)

    rec = Recorder()
    pm = plugin_manager()
    pm.register(rec)
    try:
        out = tmp_path / "run"
        run = Run(loads_scene(STANDIN_SCENE, ["run.t_end=8.0"]), out, quiet=True)
        assert run.execute() == 0
    finally:
        pm.unregister(rec)
    with h5py.File(out / "timeseries.h5", "r") as h5:
        assert h5["quadrupole_dot"].shape[1:] == (3, 3)
    assert cfframe_main(["gw", str(out)]) == 0
    with h5py.File(out / "gw.h5", "r") as h5:
        assert h5["h_plus"].shape == h5["t"].shape and np.all(np.isfinite(h5["dE_df"][()]))
