"""OV1 with the fem and the spectral field solver: time series side by side (docs/fem.md).

The two runs (quick preset; about 45 min for fem and 1 min for spectral on two loaded
cores):

    cfframe run ov1 --preset quick --set field_solver.name=fem --out runs/ov1-fem
    cfframe run ov1 --preset quick --out runs/ov1-spectral
    python docs/scripts/fem_ov1_compare.py runs/ov1-fem runs/ov1-spectral

Writes ``docs/figures/fem_ov1_run.png`` and prints the table of docs/fem.md.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

FIG = Path(__file__).resolve().parents[2] / "docs" / "figures"
KEYS = ("rho_star_max", "lapse_min", "adm_mass_sph", "adm_mass_surface", "field_iterations")


def load(run: Path):
    with h5py.File(run / "timeseries.h5", "r") as f:
        data = {k: np.array(f[k]) for k in ("t", "wall_time") + KEYS}
    data["analysis"] = json.loads((run / "analysis.json").read_text())
    return data


def main(fem_dir: str, spectral_dir: str) -> None:
    runs = {"fem": load(Path(fem_dir)), "spectral": load(Path(spectral_dir))}
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for name, d in runs.items():
        axes[0].plot(d["t"], d["rho_star_max"], label=name)
        axes[1].plot(d["t"], d["lapse_min"], label=name)
        axes[2].plot(d["t"], d["adm_mass_sph"], label=f"{name} (Eq. 42)")
        axes[2].plot(d["t"], d["adm_mass_surface"], "--", label=f"{name} (Eq. 41)")
    for ax, title in zip(axes, ("max rho_* (SPH)", "min lapse (particles)", "ADM mass")):
        ax.set_title(title)
        ax.set_xlabel("t / M0")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(FIG / "fem_ov1_run.png", dpi=120)
    print("| | fem | spectral |")
    print("|---|---|---|")
    a, b = runs["fem"], runs["spectral"]
    print(f"| steps to t = 120 | {len(a['t']) - 1} | {len(b['t']) - 1} |")
    print(f"| wall time [s] | {a['wall_time'][-1]:.0f} | {b['wall_time'][-1]:.0f} |")
    print(f"| CF iterations per step (mean) | {a['field_iterations'].mean():.1f} | "
          f"{b['field_iterations'].mean():.1f} |")
    for k in ("rho_star_max", "lapse_min", "adm_mass_sph", "adm_mass_surface"):
        print(f"| {k} min / max | {a[k].min():.6f} / {a[k].max():.6f} | "
              f"{b[k].min():.6f} / {b[k].max():.6f} |")
    # the comparison time is the first output time >= compare_time: it differs per run
    na, nb = _by_quantity(a["analysis"]), _by_quantity(b["analysis"])
    for k in sorted(set(na) & set(nb)):
        (ka, va), (kb, vb) = na[k], nb[k]
        if isinstance(va, (int, float)) and isinstance(vb, (int, float)):
            label = k if ka == kb else f"{k} (t = {ka.rsplit('_t', 1)[1]} / "\
                f"{kb.rsplit('_t', 1)[1]})"
            print(f"| {label} | {va:.4g} | {vb:.4g} |")


def _by_quantity(analysis):
    if isinstance(analysis.get("field_errors"), list):  # records: the time is a field
        out = {k: (k, v) for k, v in analysis.items() if not isinstance(v, list)}
        for r in analysis["field_errors"]:
            when = "_t_compare" if r.get("label") == "compare" else "_t0"
            for f in ("max", "rms"):
                name = f"{r['quantity']}_error_{f}"
                out[name + when] = (f"{name}_t{r['t']:g}", r[f"error_{f}"])
        return out
    out = {}
    for key, v in analysis.items():
        head, _, tail = key.rpartition("_t")
        if head and tail.replace(".", "", 1).isdigit() and tail != "0":
            out[head + "_t_compare"] = (key, v)
        else:
            out[key] = (key, v)
    return out


if __name__ == "__main__":
    main(*sys.argv[1:3])
