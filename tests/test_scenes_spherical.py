"""The paper's spherical tests end to end at the quick preset (issue: OV1-OV3, DC10).

Each runs a built-in scene through the CLI's Run and checks it against an independent
reference: the exact isotropic OV solution (OV1, OV3), the linear F-mode of the radial
pulsation solver (OV2), and the exact Oppenheimer-Snyder collapse in maximal slicing (DC10).
The paper-preset versions are marked ``paper`` (hours on two cores; numbers in the docs).
"""

from __future__ import annotations

import numpy as np
import pytest

from cfframe.evolve import Run
from cfframe.io import read_snapshot, read_timeseries
from cfframe.scene import load_scene


def _run(name, tmp_path, preset="quick", overrides=()):
    run = Run(load_scene(name, overrides, preset=preset), tmp_path / name, quiet=True)
    status = run.execute()
    return run, status


def test_ov1_quick_fields_stay_exact(tmp_path):
    run, status = _run("ov1", tmp_path)
    assert status == 0, run.message
    h = run.headline
    # time-dependent numbers are records: the time is a field (analysis.json too)
    cmp = {r["quantity"]: r for r in h["field_errors"] if r["label"] == "compare"}
    print(h["field_errors"])
    assert cmp["lapse"]["t"] >= 100.0 and cmp["lapse"]["t_requested"] == 100.0
    # the paper: every particle within 1% at 1e5 particles; the quick preset: 2%
    assert cmp["lapse"]["error_max"] < 0.02
    assert cmp["conformal_factor"]["error_max"] < 0.02
    # the former flat key still answers
    assert h[f"lapse_error_max_t{cmp['lapse']['t']:g}"] == cmp["lapse"]["error_max"]
    ts = read_timeseries(run.out_dir)
    # conserved exactly (the sum changes only by round-off as the particles are re-sorted)
    assert np.ptp(ts["baryon_mass"]) / ts["baryon_mass"][0] < 1e-13
    assert np.ptp(ts["adm_mass_sph"]) / ts["adm_mass_sph"][0] < 5e-3
    # The SPH star carries ~1% more rest mass than the OV model (the kernel halo beyond r_s,
    # docs/ov-tests.md); its binding energy is the model's: M_ADM / M_b as for the OV star
    model_ratio = h["adm_mass"] / h["baryon_mass"]
    assert abs(ts["adm_mass_sph"][-1] / ts["baryon_mass"][-1] / model_ratio - 1) < 3e-3
    assert abs(ts["adm_mass_surface"][-1] / ts["adm_mass_sph"][-1] - 1) < 5e-3
    # rho_*max stays near the OV value (SPH noise of a few per cent, no drift or collapse)
    assert np.max(np.abs(ts["rho_star_max"] / h["exact_central_rho_star"] - 1)) < 0.06
    assert (run.out_dir / "ov1_fields.png").exists() and (run.out_dir / "ov1_rho_max.png").exists()


def test_ov2_quick_period_matches_the_linear_f_mode(tmp_path):
    run, status = _run("ov2", tmp_path)
    assert status == 0, run.message
    h = run.headline
    print({k: v for k, v in h.items() if "period" in k or "oscillation" in k})
    assert h["oscillation_cycles"] >= 3.0
    assert abs(h["oscillation_period"] / h["linear_f_mode_period"] - 1) < 0.05
    assert abs(h["linear_f_mode_period"] - 110.81) < 0.05      # the pulsation solver's value


def test_ov3_quick_relaxes_to_the_ov_equilibrium(tmp_path):
    run, status = _run("ov3", tmp_path)
    assert status == 0, run.message
    h = run.headline
    ts = read_timeseries(run.out_dir)
    exact = h["exact_central_rho_star"]
    print(h["rho_star_max_initial"], h["rho_star_max_final"], exact)
    assert abs(h["rho_star_max_initial"] / exact - 1) > 0.2     # started far (stretched 1.1)
    dev = np.abs(ts["rho_star_max"] / exact - 1)
    # overdamped approach (t_relax = 7.9 M0): within 1% from t = 100 on, 0.5% at the end
    assert np.max(dev[ts["t"] >= 100]) < 0.01 and dev[-1] < 5e-3
    cmp = {r["quantity"]: r for r in h["field_errors"] if r["label"] == "compare"}
    assert cmp["lapse"]["error_max"] < 0.02


def test_dc10_quick_tracers_then_breakdown_reported(tmp_path):
    run, status = _run("dc10", tmp_path)
    h = run.headline
    print(h)
    assert h["horizon_forms_at_centre"] == pytest.approx(38.41, abs=0.01)
    assert h["horizon_encloses_cloud"] == pytest.approx(43.63, abs=0.01)
    assert h["tracer_error_max_until"] < 0.02 and h["agreement_until_time"] == 30.0
    if status == 3:
        # the breakdown is reported: one message with the time and the residual history,
        # the final snapshot and the time series written
        assert "field solve failed at t =" in run.message and "residuals" in run.message
        assert (run.out_dir / "timeseries.h5").exists()
        last = sorted(run.out_dir.glob("snap_*.h5"))[-1]
        assert read_snapshot(last).time == pytest.approx(run.t)
        assert h["field_solve_failed"]
    else:
        assert status == 0, run.message
        assert run.t >= 43.63  # ran through horizon formation
    assert (run.out_dir / "dc10_tracers.png").exists()


@pytest.mark.paper
@pytest.mark.parametrize("name", ["ov1", "ov2", "ov3", "dc5", "dc10", "dc50"])
def test_paper_preset_runs(name, tmp_path):
    run, status = _run(name, tmp_path, preset="paper")
    print(run.headline)
    assert status in (0, 3), run.message
