"""The figures of docs/output.md#snapshots, each made by the reader it shows: yt, swiftsimio,
pynbody, from a snapshot of OV1 (quick preset) opened with no arguments.

Run from the repository root:

    python docs/scripts/snapshot_reader_figures.py [RUN_DIR]

RUN_DIR is a run of the ov1 scene; without it the script runs ov1 at the quick preset to
t = 1 into /tmp/cfframe-ov1-readers first (half a minute on one core).  The figures show
the last snapshot: docs/figures/snapshot_yt.png, snapshot_swiftsimio.png and
snapshot_pynbody.png; docs/figures/snapshot_readers.json has the total mass and the
central densities each reader gives for the first (t = 0) and the last snapshot, with the
exact OV model's.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cfframe.evolve import Run  # noqa: E402
from cfframe.initial_data import tov  # noqa: E402
from cfframe.io import read_snapshot  # noqa: E402
from cfframe.scene import load_scene  # noqa: E402
from cfframe.units import Units  # noqa: E402

FIG = Path(__file__).resolve().parents[1] / "figures"


def main(argv):
    out = Path(argv[0]) if argv else Path("/tmp/cfframe-ov1-readers")
    if not argv:
        scene = load_scene("ov1", ["run.t_end=1.0", "run.output_every=1.0",
                                   "run.figures=false"], preset="quick")
        run = Run(scene, out, quiet=True, overwrite=True)
        assert run.execute() == 0, run.message
    paths = sorted(out.glob("snap_*.h5"))
    snap = read_snapshot(paths[0])
    info = snap.provenance["initial_data"]["info"]
    u = Units(float(snap.provenance["units"]["UnitMass_in_Msun"]))
    eos = load_scene("ov1", preset="quick").eos.create()  # tov.solve rescales k
    star = tov.solve(eos, adm_mass=info["adm_mass"], radius=info["radius"])
    ov = {"rho_star": float(star.profile(np.zeros(1))["rho_star"][0]) * u.density_cgs,
          "rho": star.central_density * u.density_cgs}
    numbers = {"ov_central_rho_star_g_cm3": ov["rho_star"], "ov_central_rho_g_cm3": ov["rho"],
               "snapshots": [readers(p, ov, figures=(p == paths[-1])) for p in
                             (paths[0], paths[-1])]}
    (FIG / "snapshot_readers.json").write_text(json.dumps(numbers, indent=2) + "\n")
    print(json.dumps(numbers, indent=2))


def readers(path: Path, ov: dict, figures: bool) -> dict:
    """Centre densities and total mass as each reader gives them; the figures if asked."""
    import pynbody
    import pynbody.plot.sph
    import swiftsimio
    import yt
    from swiftsimio.visualisation import slice_gas

    out = {"snapshot": path.name}
    # ---- yt: the recipe of docs/output.md, and the rest-frame rho derived field
    ds = yt.load(str(path))
    ds.add_field(("gas", "rho_rest"), lambda field, data: data["gas", "density"] / (
        data["gas", "lorentz_factor"] * data["gas", "conformal_factor"] ** 3),
        sampling_type="local", units="g/cm**3")
    out["time_s"] = float(ds.current_time.to("s"))
    if figures:
        p = yt.SlicePlot(ds, "z", ("gas", "density"), center="c", width=(40, "km"))
        p.set_log(("gas", "density"), False)
        p.annotate_title(f"yt SlicePlot, OV1 at t = {float(ds.current_time.to('ms')):.4f} ms")
        p.save(str(FIG / "snapshot_yt.png"))
    frb = ds.slice("z", ds.domain_center[2]).to_frb((40, "km"), 257)
    out["yt_slice_centre_rho_star"] = float(frb["gas", "density"][128, 128].to("g/cm**3"))
    out["yt_slice_centre_rest_frame_density"] = float(
        frb["gas", "rest_frame_density"][128, 128].to("g/cm**3"))
    out["yt_slice_centre_rho_rest_derived"] = float(frb["gas", "rho_rest"][128, 128].to(
        "g/cm**3"))
    out["yt_total_mass_msun"] = float(ds.all_data()["gas", "mass"].sum().to("Msun"))

    # ---- swiftsimio
    d = swiftsimio.load(str(path))
    img = slice_gas(d, 513, z_slice=d.metadata.boxsize[2] / 2, periodic=False).to("g/cm**3")
    out["swiftsimio_slice_centre_rho_star"] = float(img[256, 256])
    out["swiftsimio_total_mass_msun"] = float(d.gas.masses.sum().to("Msun"))
    if figures:
        half = float(d.metadata.boxsize[0].to("km")) / 2
        fig, ax = plt.subplots(figsize=(5.4, 4.4))
        im = ax.imshow(img.v.T, origin="lower", extent=(-half, half, -half, half))
        ax.set(xlim=(-20, 20), ylim=(-20, 20), xlabel="x - Shift [km]", ylabel="y - Shift [km]",
               title=f"swiftsimio slice_gas, t = {float(d.metadata.t.to('s')) * 1e3:.4f} ms")
        fig.colorbar(im, label=r"$\rho_*$ [g cm$^{-3}$]")
        fig.tight_layout()
        fig.savefig(FIG / "snapshot_swiftsimio.png", dpi=110)
        plt.close(fig)

    # ---- pynbody
    s = pynbody.load(str(path))
    s.physical_units(distance="km", velocity="km s^-1", mass="Msol")
    s["pos"] -= s["pos"].mean(axis=0)  # the full star is centred on the box
    plt.figure(figsize=(5.4, 4.4))
    arr = pynbody.plot.sph.image(s.g, qty="rho", width="40 km", units="g cm**-3", log=False,
                                 resolution=401, return_array=True, noplot=not figures)
    out["pynbody_image_centre_rho_star"] = float(arr[200, 200])
    out["pynbody_total_mass_msun"] = float(s.g["mass"].sum().in_units("Msol"))
    if figures:
        t_ms = float(s.properties["time"].in_units("s")) * 1e3
        plt.title(f"pynbody sph.image, t = {t_ms:.4f} ms")
        plt.tight_layout()
        plt.savefig(FIG / "snapshot_pynbody.png", dpi=110)
    plt.close("all")

    for k in list(out):
        if k.endswith("rho_star") and "centre" in k:
            out[k.replace("rho_star", "over_ov_minus_1")] = out[k] / ov["rho_star"] - 1
    out["yt_slice_centre_rest_frame_over_ov_minus_1"] = \
        out["yt_slice_centre_rest_frame_density"] / ov["rho"] - 1
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
