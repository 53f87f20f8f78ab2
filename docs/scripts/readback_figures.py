"""Figures of docs/output.md "Reading runs back": one made by xarray, one by gwpy.

Run from the repository root:

    python docs/scripts/readback_figures.py [OV1_RUN_DIR]

* ``docs/figures/readback_xarray.png``: ``xarray.open_dataset(timeseries.h5,
  engine="h5netcdf").rho_star_max.plot()`` of an OV1 quick run (OV1_RUN_DIR, default
  ``runs/ov1-quick``; it is run first, about two minutes on two cores, if it is missing);
* ``docs/figures/readback_gwpy.png``: ``gwpy.timeseries.TimeSeries.read(gw.h5,
  path="strain/h_plus").plot()`` of ``cfframe gw`` on the synthetic quasi-equilibrium "run"
  of docs/gw.md (100 Mpc, inclination 30 degrees);
* ``docs/figures/readback_numbers.json``: what each reader saw (t0, dt, unit; dimensions).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
FIG = ROOT / "docs" / "figures"
SEED = 2004   # the sample times of docs/scripts/gw_checks.py's quasi-equilibrium "run"


def xarray_figure(run_dir: Path) -> dict:
    import matplotlib.pyplot as plt
    import xarray as xr

    if not (run_dir / "timeseries.h5").is_file():
        subprocess.run([sys.executable, "-m", "cfframe.cli", "run", "ov1", "--preset", "quick",
                        "--out", str(run_dir), "--quiet"], check=True)
    ds = xr.open_dataset(run_dir / "timeseries.h5", engine="h5netcdf")
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    ds.rho_star_max.plot(ax=ax)                       # the recipe, axis labels from attrs
    ax.set_title('xr.open_dataset("runs/ov1-quick/timeseries.h5", engine="h5netcdf")'
                 ".rho_star_max.plot()", fontsize=8)
    fig.tight_layout()
    fig.savefig(FIG / "readback_xarray.png", dpi=110)
    plt.close(fig)
    out = {"dims": {k: int(v) for k, v in ds.sizes.items()},
           "t_units": ds.t.attrs.get("units"),
           "rho_star_max_units": ds.rho_star_max.attrs.get("units"),
           "rho_star_max_si_factor": float(ds.rho_star_max.attrs.get("si_factor", np.nan)),
           "quadrupole_dims": list(ds.quadrupole.dims) if "quadrupole" in ds else None}
    ds.close()
    return out


def gwpy_figure() -> dict:
    from gw_checks import write_synthetic_run  # the same synthetic run as docs/gw.md's
    from gwpy.timeseries import TimeSeries

    from cfframe import gw
    from cfframe.cli import gw as gw_cli

    rng = np.random.default_rng(SEED)
    t = np.cumsum(0.5 + 0.3 * rng.random(int(1490.0 / 0.65) + 10))
    t = np.concatenate([[0.0], t[t < 1490.0]])
    qd, _ = gw.quasi_equilibrium_signal(gw.paper_relations(1.0), t, f_initial=0.004)
    with tempfile.TemporaryDirectory() as tmp:
        run = write_synthetic_run(Path(tmp) / "run", t, qd)
        rc = gw_cli.main([str(run), "--inclination", "30", "--gps-start", "1000000000",
                          "--no-figures"])
        if rc != 0:
            sys.exit(f"cfframe gw failed with exit code {rc}")
        h = TimeSeries.read(run / "gw.h5", path="strain/h_plus")
        hc = TimeSeries.read(run / "gw.h5", path="strain/calculated_h_plus")
        end = hc.times[-1].value
        plot = h.crop(end - 0.06, end + 0.01).plot(color="0.55", linewidth=0.8,
                                                   figsize=(8, 3.8),
                                                   label="assembled (inspiral + run + ringdown)")
        ax = plot.gca()
        ax.plot(hc.crop(hc.t0.value, end), color="C0", linewidth=1.0, label="calculated")
        ax.set_ylabel(r"$h_+$ at 100 Mpc, $\iota = 30^\circ$")
        ax.set_title('TimeSeries.read("gw.h5", path="strain/h_plus").plot()', fontsize=9)
        ax.legend(fontsize=8, loc="upper left")
        plot.tight_layout()
        plot.savefig(FIG / "readback_gwpy.png", dpi=110)
        return {"t0_s": h.t0.value, "dt_s": h.dt.value, "unit": str(h.unit),
                "samples": int(h.size), "peak": float(np.max(np.abs(h.value))),
                "calculated_t0_s": hc.t0.value}


def main() -> None:
    FIG.mkdir(parents=True, exist_ok=True)
    run_dir = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "runs" / "ov1-quick"
    numbers = {"xarray": xarray_figure(run_dir), "gwpy": gwpy_figure()}
    (FIG / "readback_numbers.json").write_text(json.dumps(numbers, indent=1) + "\n")
    print(json.dumps(numbers, indent=1))


if __name__ == "__main__":
    main()
