"""Reading runs back (issue 19, item 4): ``cfframe.open_run``, ``timeseries.h5`` as a
netCDF-4 file xarray opens with a time coordinate and units, and time-dependent headline
numbers of ``analysis.json`` as records (the time a field, not in a key name)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from types import SimpleNamespace

import h5py
import numpy as np
import pytest
from conftest import STANDIN_SCENE

import cfframe
from cfframe.analyses import Headline, Records, TOVStarAnalysis, flat_numbers, time_record
from cfframe.analyses.base import _REGISTRY, Analysis, register_analysis
from cfframe.io import TimeSeries, read_snapshot, read_timeseries
from cfframe.units import MSUN_SI, Units

PROBE = "records_probe"


class RecordsProbe(Analysis):
    """A scene analysis with one time-dependent number per snapshot time."""

    def __init__(self, options):
        super().__init__(options)
        self.seen: list[tuple[float, float]] = []

    def step(self, run, step):
        if not self.seen or step.t >= self.seen[-1][0] + 0.5 - 1e-12:
            self.seen.append((float(step.t), float(np.abs(step.state.positions).max())))

    def finish(self, run):
        out = Headline({"steps_seen": float(len(self.seen))})
        out["extent"] = Records(time_record(t, quantity="extent", value=v)
                                for t, v in self.seen)
        for t, v in self.seen:
            out.alias(f"extent_t{t:g}", v)
        return out


@pytest.fixture
def standin_run(standin, tmp_path):
    """A stand-in run (40 particles, 41 rows, 5 snapshots) with the probe analysis and
    the quadrupole diagnostics recorded by the run loop."""
    from cfframe.evolve import Run
    from cfframe.scene import loads_scene

    register_analysis(PROBE)(RecordsProbe)
    try:
        out = tmp_path / "run"
        run = Run(loads_scene(STANDIN_SCENE + f'\n[analysis]\nkind = "{PROBE}"\n'), out,
                  quiet=True)
        assert run.execute() == 0, run.message
    finally:
        _REGISTRY.pop(PROBE, None)
    return run, out


def test_analysis_json_holds_time_dependent_numbers_as_records(standin_run):
    run, out = standin_run
    table = json.loads((out / "analysis.json").read_text())
    assert not [k for k in table if re.search(r"_t\d", k)], sorted(table)
    recs = table["extent"]
    assert [r["t"] for r in recs] == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0])
    assert all(set(r) == {"t", "quantity", "value"} for r in recs)
    # in the process the former flat keys still answer (not stored, not listed)
    assert run.headline["extent_t0.5"] == recs[1]["value"]
    assert run.headline.get("extent_t0.5") == recs[1]["value"] and "extent_t0.5" not in \
        run.headline
    assert flat_numbers(table)["extent_value_t1.5"] == recs[3]["value"]
    assert "t=0.5, quantity=extent" in str(run.headline["extent"])   # cfframe run's line


def test_open_run_reads_the_series_analysis_scene_and_snapshots(standin_run, monkeypatch):
    run, out = standin_run
    reads = []
    import cfframe.io.snapshots as snapshots_mod

    real = snapshots_mod.read_snapshot
    monkeypatch.setattr(snapshots_mod, "read_snapshot",
                        lambda p: reads.append(p) or real(p))
    r = cfframe.open_run(out)
    assert reads == []                                    # nothing read yet: lazy
    ds = r.timeseries
    ts = read_timeseries(out)
    assert ds.sizes["t"] == 41 and np.array_equal(ds["t"].values, ts["t"])
    assert ds["t"].attrs["units"] == "M" and ds["t"].attrs["units_si"] == "s"
    assert np.allclose(ds["t_s"].values, ts["t"] * Units(1.0).time_s, rtol=1e-15)
    assert ds["quadrupole"].dims == ("t", "i", "j")
    assert list(ds["i"].values) == ["x", "y", "z"]
    assert ds["layout_centers"].dims == ("t", "body", "i")
    assert ds["angular_momentum_sph"].attrs["units"] == "M^2"
    assert ds["rho_star_max"].attrs["units"] == "M^-2"
    assert np.array_equal(ds["quadrupole"].sel(i="x", j="y").values, ts["quadrupole"][:, 0, 1])
    assert ds["baryon_mass"].attrs["si_factor"] == pytest.approx(MSUN_SI)
    assert r.analysis["steps_seen"] == 5.0
    assert r.analysis_table("extent")["t"].tolist() == pytest.approx([0, 0.5, 1, 1.5, 2])
    assert r.scene["scene"]["name"] == "standin" and "[hydro]" in r.scene_toml
    assert r.provenance["components"]["hydro"]["name"] == "standin"
    assert r.units == Units(1.0)
    assert len(r) == 5 and np.allclose(r.snapshot_times, [0.0, 0.5, 1.0, 1.5, 2.0])
    assert reads == []                                    # headers only
    last = r.snapshot(-1)
    assert len(reads) == 1 and reads[0].name == "snap_0004.h5"
    ref = read_snapshot(out / "snap_0004.h5")
    assert last.time == ref.time and np.array_equal(last.state.positions, ref.state.positions)
    it = iter(r)
    first = next(it)
    assert len(reads) == 2 and first.time == 0.0
    assert [s.step for s in it] == [10, 20, 30, 40] and len(reads) == 6
    with pytest.raises(IndexError, match="out of range"):
        r.snapshot(7)
    assert "5 snapshots" in repr(r)


def test_xarray_opens_timeseries_h5_with_a_time_coordinate_and_units(standin_run):
    import xarray as xr

    run, out = standin_run
    with xr.open_dataset(out / "timeseries.h5", engine="h5netcdf") as ds:
        ds.load()
    assert not [d for d in ds.dims if d.startswith("phony_dim")], dict(ds.sizes)
    assert "t" in ds.coords and ds.indexes["t"].is_monotonic_increasing
    assert ds["adm_mass_sph"].dims == ("t",) and ds["quadrupole_dot"].dims == ("t", "i", "j")
    assert ds["adm_mass_sph"].attrs["units"] == "M" and ds["omega"].attrs["units"] == "M^-1"
    assert ds["gw_luminosity"].attrs["units"] == "1"
    assert ds["wall_time"].attrs["units"] == "s"
    assert ds.attrs["UnitMass_in_Msun"] == 1.0
    mine = cfframe.open_run(out).timeseries
    assert set(ds.data_vars) == set(mine.data_vars)
    for v in ds.data_vars:
        assert ds[v].dims == mine[v].dims, v
        assert ds[v].attrs == mine[v].attrs, v
        np.testing.assert_array_equal(ds[v].values, mine[v].values)
    # the scales are coordinates, not quantities, for the plain reader
    assert not {"i", "j", "body", "semi_axis"} & set(read_timeseries(out))


def test_time_series_si_factors_follow_the_mass_unit(tmp_path):
    ts = TimeSeries()
    for k in range(4):
        ts.append({"t": 0.5 * k, "quadrupole": np.eye(3) * k, "gw_luminosity": 1.0,
                   "angular_momentum_sph": np.ones(3), "plugin_thing": np.arange(4.0)})
    units = Units(1.4)
    ts.write(tmp_path / "timeseries.h5", {"units": units.as_attrs()})
    with h5py.File(tmp_path / "timeseries.h5", "r") as f:
        a = {k: dict(f[k].attrs) for k in ("t", "quadrupole", "gw_luminosity",
                                            "angular_momentum_sph")}
        assert f["plugin_thing"].dims[1][0].name == "/plugin_thing_dim1"   # its own scale
    msun = 1.4 * MSUN_SI
    assert a["t"]["si_factor"] == pytest.approx(units.time_s)
    assert a["quadrupole"]["si_factor"] == pytest.approx(msun * (units.length_km * 1e3) ** 2)
    c5_over_g = (299792458.0 ** 5) / 6.67430e-11     # the luminosity unit c^5/G, in W
    assert a["gw_luminosity"]["si_factor"] == pytest.approx(c5_over_g, rel=1e-9)
    assert a["angular_momentum_sph"]["units"] == "M^2"
    ds = cfframe.open_run(tmp_path).timeseries
    assert ds["plugin_thing"].dims == ("t", "plugin_thing_dim1")


def test_open_run_reads_a_time_series_written_before_the_scales(tmp_path):
    d = tmp_path / "old"
    d.mkdir()
    with h5py.File(d / "timeseries.h5", "w") as f:   # the former layout: plain datasets
        f["t"] = np.linspace(0.0, 3.0, 4)
        f["quadrupole_dot"] = np.zeros((4, 3, 3))
        f["baryon_mass"] = np.ones(4)
        for k, v in Units(2.0).as_attrs().items():
            f.attrs[k] = v
    r = cfframe.open_run(d)
    ds = r.timeseries
    assert ds["quadrupole_dot"].dims == ("t", "i", "j")
    assert ds["baryon_mass"].attrs["units"] == "M"
    assert ds["baryon_mass"].attrs["si_factor"] == pytest.approx(2.0 * MSUN_SI)
    assert np.allclose(ds["t_s"].values, ds["t"].values * Units(2.0).time_s)
    assert r.analysis is None and len(r) == 0 and r.scene == {}
    with pytest.raises(IndexError, match="no snapshots"):
        r.snapshot(0)
    with pytest.raises(FileNotFoundError, match="no such run directory"):
        cfframe.open_run(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="not a run directory"):
        cfframe.open_run(tmp_path / "empty")


def test_tov_star_headline_records_and_the_former_keys():
    """tov_star's N, A errors at t = 0 and at the comparison time as records."""
    from cfframe.initial_data import tov

    eos = cfframe.create("eos", "polytrope", gamma=2.0, k=100.0)
    rho_c = 1.28e-3
    star = tov.solve(eos, central_density=rho_c)
    r = np.linspace(0.1, 0.9 * star.radius, 50)
    prof = star.profile(r)
    an = TOVStarAnalysis(TOVStarAnalysis.Options(compare_time=100.0))
    an.snapshots = {
        "initial": {"t": np.array(0.0), "r": r, "lapse": prof["lapse"] * (1 + 1e-3),
                    "conformal_factor": prof["conformal_factor"]},
        "compare": {"t": np.array(100.25), "r": r, "lapse": prof["lapse"] * (1 - 2e-3),
                    "conformal_factor": prof["conformal_factor"] * (1 + 4e-3)}}
    ts = TimeSeries()
    for k in range(3):
        ts.append({"t": 50.0 * k, "baryon_mass": 1.0, "adm_mass_sph": 0.95,
                   "rho_star_max": 0.004})
    run = SimpleNamespace(eos=eos, initial_info={"central_density": rho_c}, timeseries=ts,
                          scene=SimpleNamespace(run=SimpleNamespace(figures=False)))
    h = an.finish(run)
    recs = {(x["label"], x["quantity"]): x for x in h["field_errors"]}
    assert recs[("initial", "lapse")]["error_max"] == pytest.approx(1e-3, rel=1e-9)
    assert recs[("compare", "lapse")]["error_max"] == pytest.approx(2e-3, rel=1e-9)
    assert recs[("compare", "conformal_factor")]["error_rms"] == pytest.approx(4e-3, rel=1e-9)
    assert recs[("compare", "lapse")]["t"] == 100.25
    assert recs[("compare", "lapse")]["t_requested"] == 100.0
    assert h["lapse_error_max_t100.25"] == recs[("compare", "lapse")]["error_max"]
    assert h["conformal_factor_error_rms_t0"] == recs[("initial", "conformal_factor")][
        "error_rms"]
    text = json.dumps(cfframe.io.provenance.jsonable(h))
    back = json.loads(text)
    assert not [k for k in back if re.search(r"_t\d", k)]
    flat = flat_numbers(back)
    assert flat["lapse_error_max_t100"] == recs[("compare", "lapse")]["error_max"]
    assert flat["lapse_error_max_t0"] == recs[("initial", "lapse")]["error_max"]
    assert flat["baryon_mass"] == pytest.approx(star.baryon_mass)


def test_import_cfframe_does_not_import_xarray():
    code = ("import sys, cfframe; cfframe.open_run; "
            "print(int('xarray' in sys.modules), int('pandas' in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["0", "0"]


def test_dust_collapse_headline_records_at_the_field_times():
    """dust_collapse's N, A errors as records: t the step's time, t_requested the field
    time (the former key ``lapse_error_max_t20`` used the requested time)."""
    from cfframe.analyses import DustCollapseAnalysis
    from cfframe.initial_data.dust import DustBall

    ball = DustBall(1.0, 10.0)
    exact = ball.exact
    an = DustCollapseAnalysis(DustCollapseAnalysis.Options(tracers=2, field_times=(0.0, 20.0)))
    r0 = np.array([2.0, 4.0])
    an.tracer_ids, an.tracer_r0 = np.array([1, 2]), r0
    an.t = [0.0, 10.0, 20.04]
    an.r = [exact.tracer_radius(np.full(2, t), r0) * (1 + 1e-3 * k) for k, t in enumerate(an.t)]
    rr = np.linspace(0.5, 4.0, 30)
    an.fields = {}
    for key, t in (("0", 0.0), ("20", 20.04)):
        f = exact.fields(np.full(rr.shape, t), rr)
        an.fields[key] = {"t": np.array(t), "r": rr, "lapse": f["lapse"] * (1 + 5e-3),
                          "conformal_factor": f["conformal_factor"]}
    run = SimpleNamespace(initial_info={"adm_mass": 1.0, "areal_radius": 10.0}, status=0,
                          scene=SimpleNamespace(run=SimpleNamespace(figures=False)))
    h = an.finish(run)
    recs = {(x["t_requested"], x["quantity"]): x for x in h["field_errors"]}
    assert recs[(20.0, "lapse")]["t"] == 20.04
    assert recs[(20.0, "lapse")]["error_max"] == pytest.approx(5e-3, rel=1e-9)
    assert recs[(0.0, "conformal_factor")]["error_max"] == pytest.approx(0.0, abs=1e-15)
    assert h["lapse_error_max_t20"] == recs[(20.0, "lapse")]["error_max"]
    assert h["tracer_error_final"] == pytest.approx(2e-3, rel=1e-6)
    back = json.loads(json.dumps(cfframe.io.provenance.jsonable(h)))
    assert not [k for k in back if re.search(r"_t\d", k)]
    assert flat_numbers(back)["lapse_error_max_t20"] == recs[(20.0, "lapse")]["error_max"]
