"""cfframe snapshots opened by the readers researchers use: yt, swiftsimio and pynbody.

A short run of the OV star OV1 (quick preset, ~700 stored particles under spherical
symmetry, mass unit 1.4 Msun) writes real snapshots; each reader opens them with no
arguments and must find the run's total rest mass in solar masses, the time in seconds,
the star centred in a non-periodic box, and the central density in g/cm^3 of the exact OV
model (cfframe.initial_data.tov): rho_* (the SPH density) and the rest-frame rho.  A yt
slice and projection, a swiftsimio slice and a pynbody image through the centre must give
the model's central density (column density) to a few per cent, the yt slice the SPH sum
itself.  read_snapshot must give back the stored particles exactly, for the mirrored full
star, the stored half, a run without symmetry and the earlier GADGET-style layout.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from scipy.integrate import quad

from cfframe.evolve import Run
from cfframe.initial_data import tov
from cfframe.interfaces import ParticleState
from cfframe.io import read_snapshot, write_snapshot
from cfframe.io.snapshots import SWIFT_KERNEL_GAMMA
from cfframe.scene import load_scene
from cfframe.units import MSUN_SI

MASS_UNIT_MSUN = 1.4  # the ov1 scene's


@pytest.fixture(scope="module")
def ov1(tmp_path_factory):
    """OV1 at the quick preset with few particles, two snapshots (t = 0 and t ~ 1)."""
    out = tmp_path_factory.mktemp("ov1") / "run"
    scene = load_scene("ov1", ["initial_data.particles=800", "run.t_end=1.0",
                               "run.output_every=1.0", "run.figures=false"], preset="quick")
    run = Run(scene, out, quiet=True)
    assert run.execute() == 0, run.message
    star = tov.solve(run.eos, central_density=float(run.initial_info["central_density"]))
    snaps = sorted(out.glob("snap_*.h5"))
    assert len(snaps) == 2
    u = run.units
    model = {
        "rho_star_c": float(star.profile(np.zeros(1))["rho_star"][0]) * u.density_cgs,
        "rho_c": star.central_density * u.density_cgs,
        # column density of rho_* through the centre, g/cm^2
        "column_c": 2 * quad(lambda z: float(star.profile(np.array([z]))["rho_star"][0]),
                             0.0, star.radius, limit=200)[0] * u.density_cgs
        * u.length_km * 1e5,
    }
    return {"run": run, "snaps": snaps, "model": model, "units": u,
            "stored": [read_snapshot(p) for p in snaps]}


def _sph_centre(snap):
    """The SPH sum rho_*(0) = sum_b m_b W(|x_b|, h_b) over the full (mirrored) star."""
    x, m, h = snap["Coordinates"], snap["Masses"], snap["SmoothingLength"]
    x = np.concatenate([x, x * [1.0, 1.0, -1.0]])
    m, h = np.concatenate([m, m]) / 2, np.concatenate([h, h])
    q = np.linalg.norm(x, axis=1) / h
    w = np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3,
                 np.where(q < 2, 0.25 * np.clip(2 - q, 0, None) ** 3, 0.0)) / (np.pi * h**3)
    return float(np.sum(m * w))


def _stored_mass_g(snap):
    return float(snap["Masses"].sum()) * MASS_UNIT_MSUN * MSUN_SI * 1e3


def test_yt_opens_snapshots_with_units_time_and_geometry(ov1):
    import yt
    from yt.frontends.swift.data_structures import SwiftDataset

    yt.set_log_level(40)
    u, model = ov1["units"], ov1["model"]
    for path, snap in zip(ov1["snaps"], ov1["stored"], strict=True):
        ds = yt.load(str(path))  # no arguments
        assert isinstance(ds, SwiftDataset)
        assert float(ds.current_time.to("s")) == pytest.approx(snap.time * u.time_s,
                                                               rel=1e-12, abs=1e-30)
        box = float(snap.header["BoxSize"][0]) * u.length_km * 1e5
        assert np.allclose(ds.domain_left_edge.to("cm").v, 0.0)
        assert np.allclose(ds.domain_right_edge.to("cm").v, box, rtol=1e-12)
        assert list(ds.periodicity) == [False] * 3
        ad = ds.all_data()
        pos = ad["gas", "particle_position"].to("cm").v
        hsml = ad["gas", "smoothing_length"].to("cm").v
        assert len(pos) == 2 * snap.state.n  # the mirrored full star
        assert np.all(pos - hsml[:, None] > 0) and np.all(pos + hsml[:, None] < box)
        assert np.allclose(pos.mean(axis=0) / box, 0.5, atol=1e-3)  # centred
        # yt's smoothing length is the kernel's compact support, 2h
        assert np.allclose(np.sort(hsml), np.sort(np.repeat(
            2 * snap["SmoothingLength"] * u.length_km * 1e5, 2)), rtol=1e-12)
        mass = ad["gas", "mass"]
        assert float(mass.sum().to("g")) == pytest.approx(_stored_mass_g(snap), rel=1e-12)
        assert float(mass.sum().to("Msun")) == pytest.approx(
            ov1["run"].headline["particles_baryon_mass"] * MASS_UNIT_MSUN, rel=1e-5)
    # the initial star: its central rho_* and rho are the OV model's
    ds = yt.load(str(ov1["snaps"][0]))
    ad = ds.all_data()
    rho_star = float(ad["gas", "density"].max().to("g/cm**3"))
    rho = float(ad["gas", "rest_frame_density"].max().to("g/cm**3"))
    print(f"yt: rho_*max {rho_star:.6e} g/cm^3 (OV {model['rho_star_c']:.6e}), "
          f"rho max {rho:.6e} (OV {model['rho_c']:.6e})")
    assert rho_star == pytest.approx(model["rho_star_c"], rel=3e-3)
    assert rho == pytest.approx(model["rho_c"], rel=2e-2)  # A^3 of the solved metric


def test_yt_slice_and_projection_through_the_centre(ov1):
    import yt

    yt.set_log_level(40)
    u, model, snap = ov1["units"], ov1["model"], ov1["stored"][0]
    ds = yt.load(str(ov1["snaps"][0]))
    c = ds.arr(ds.parameters["header"]["Shift"], "code_length")
    width = ds.quan(16.0, "code_length")
    sl = ds.slice("z", c[2], center=c).to_frb(width, 257, center=c)
    centre = float(sl["gas", "density"][128, 128].to("g/cm**3"))
    sph = _sph_centre(snap) * u.density_cgs
    rest = float(sl["gas", "rest_frame_density"][128, 128].to("g/cm**3"))
    pr = ds.proj(("gas", "density"), "z", center=c).to_frb(width, 257, center=c)
    column = float(pr["gas", "density"][128, 128].to("g/cm**2"))
    print(f"yt slice centre rho_* {centre:.6e} g/cm^3: / SPH sum - 1 = {centre / sph - 1:.2e}, "
          f"/ OV - 1 = {centre / model['rho_star_c'] - 1:.2e}; rho / OV - 1 = "
          f"{rest / model['rho_c'] - 1:.2e}; column / OV - 1 = "
          f"{column / model['column_c'] - 1:.2e}")
    assert centre == pytest.approx(sph, rel=1e-6)  # yt smooths with cfframe's kernel
    assert centre == pytest.approx(model["rho_star_c"], rel=1e-2)
    assert rest == pytest.approx(model["rho_c"], rel=3e-2)
    assert column == pytest.approx(model["column_c"], rel=3e-2)


def test_swiftsimio_opens_snapshots_with_units_and_metadata(ov1):
    import swiftsimio
    from swiftsimio.visualisation import slice_gas

    u, model = ov1["units"], ov1["model"]
    for path, snap in zip(ov1["snaps"], ov1["stored"], strict=True):
        d = swiftsimio.load(str(path))  # no arguments
        # swiftsimio rounds the unit system to 5 significant figures
        assert float(d.metadata.t.to("s")) == pytest.approx(snap.time * u.time_s, rel=1e-4,
                                                            abs=1e-30)
        assert d.metadata.n_gas == 2 * snap.state.n
        assert d.metadata.run_name == "ov1"
        g = d.gas
        assert float(g.masses.sum().to("g")) == pytest.approx(_stored_mass_g(snap), rel=1e-4)
        assert "rho_*" in g.densities.name and "coordinate" in g.densities.name.lower()
        # SWIFT's smoothing length: 2 sigma of the kernel, its support / 1.825742
        assert np.allclose(np.sort(g.smoothing_lengths.to("km").v), np.sort(np.repeat(
            2 * snap["SmoothingLength"] / SWIFT_KERNEL_GAMMA * u.length_km, 2)), rtol=1e-4)
        for name in d.metadata.gas_properties.field_names:  # all with SWIFT unit metadata
            assert getattr(g, name) is not None, name
    d = swiftsimio.load(str(ov1["snaps"][0]))
    assert float(d.gas.densities.max().to("g/cm**3")) == pytest.approx(model["rho_star_c"],
                                                                       rel=3e-3)
    assert float(d.gas.rest_frame_densities.max().to("g/cm**3")) == pytest.approx(
        model["rho_c"], rel=2e-2)
    im = slice_gas(d, resolution=257, z_slice=d.metadata.boxsize[2] / 2, periodic=False)
    centre = float(im[128, 128].to("g/cm**3"))
    print(f"swiftsimio slice centre rho_* / OV - 1 = {centre / model['rho_star_c'] - 1:.2e}")
    assert centre == pytest.approx(model["rho_star_c"], rel=5e-2)


def test_pynbody_opens_snapshots_with_units_and_time(ov1):
    import pynbody
    from pynbody.snapshot.swift import SwiftSnap

    u, model = ov1["units"], ov1["model"]
    for path, snap in zip(ov1["snaps"], ov1["stored"], strict=True):
        s = pynbody.load(str(path))  # no arguments
        assert isinstance(s, SwiftSnap)
        assert float(s.properties["time"].in_units("s")) == pytest.approx(
            snap.time * u.time_s, rel=1e-12, abs=1e-30)
        assert float(s.gas["mass"].sum().in_units("g")) == pytest.approx(
            _stored_mass_g(snap), rel=1e-12)
        assert len(s.gas) == 2 * snap.state.n
    s = pynbody.load(str(ov1["snaps"][0]))
    assert float(s.gas["rho"].max().in_units("g cm**-3")) == pytest.approx(
        model["rho_star_c"], rel=3e-3)
    shift = s.gas["pos"].mean(axis=0)  # the full star is centred on the box
    s["pos"] -= shift
    width = f"{16 * u.length_km} km"
    im = pynbody.sph.render_image(s.gas, "rho", width=width, resolution=257,
                                  out_units="g cm**-3")
    centre = float(im[128, 128])
    print(f"pynbody image centre rho_* / OV - 1 = {centre / model['rho_star_c'] - 1:.2e}")
    assert centre == pytest.approx(model["rho_star_c"], rel=5e-2)


def test_header_strings_are_fixed_length_and_units_are_swifts(ov1):
    with h5py.File(ov1["snaps"][1], "r") as f:
        assert f["Header"].attrs["Code"] == b"SWIFT"
        groups = [f[k] for k in ("Header", "Code", "HydroScheme", "Parameters", "Policy",
                                 "Units", "InternalCodeUnits", "Cosmology")]
        groups += [f["PartType0"][k] for k in f["PartType0"]]
        for obj in groups:
            for k, v in obj.attrs.items():
                assert not isinstance(v, str), f"{obj.name}/{k} is a variable-length string"
        assert set(f["Units"].attrs) == {
            "Unit mass in cgs (U_M)", "Unit length in cgs (U_L)", "Unit time in cgs (U_t)",
            "Unit current in cgs (U_I)", "Unit temperature in cgs (U_T)"}
        u = ov1["units"]
        assert f["Units"].attrs["Unit length in cgs (U_L)"][0] == pytest.approx(
            u.length_km * 1e5, rel=1e-15)
        assert f["Header"].attrs["UnitVelocity_in_cm_per_s"] == pytest.approx(2.99792458e10)
        assert f.attrs["UnitMass_in_Msun"] == MASS_UNIT_MSUN and f.attrs["UnitSystem"] == \
            "G=c=1"
        assert f["Header"].attrs["Symmetry"] == b"spherical"
        assert f["Header"].attrs["SymmetryImages"] == b"full"
        # the GADGET names are the SWIFT datasets themselves
        g = f["PartType0"]
        assert g["Density"] == g["Densities"] and g["Pressure"] == g["Pressures"]


def test_read_snapshot_returns_the_stored_particles(ov1, tmp_path):
    run, snap = ov1["run"], ov1["stored"][1]
    # the last snapshot is the run's final state: compare with the hydro's particles
    st = run.hydro.state()
    o = np.argsort(st.ids)
    assert np.array_equal(snap.state.ids, st.ids[o])
    assert np.array_equal(snap.state.masses, st.masses[o])
    assert np.array_equal(snap.state.smoothing_length, st.smoothing_length[o])
    box = float(snap.header["BoxSize"][0])
    assert np.abs(snap.state.positions - st.positions[o]).max() <= 1e-15 * box
    assert snap.provenance["units"]["UnitMass_in_Msun"] == MASS_UNIT_MSUN
    assert snap.header["Symmetry"] == "spherical" and snap.time == run.t
    assert {"Density", "RestFrameDensity", "Pressure", "Lapse", "ConformalFactor",
            "Shift", "LorentzFactor", "Velocities"} <= set(snap.data)

    state, q = snap.state, {"rho_star": snap["Density"], "pressure": snap["Pressure"]}
    n = state.n
    for images, rows in (("full", 2 * n), ("half", n)):
        p = write_snapshot(tmp_path / f"{images}.h5", time=snap.time, step=snap.step,
                           state=state, quantities=q, symmetry="equatorial", images=images,
                           provenance={"units": snap.provenance["units"]})
        back = read_snapshot(p)
        with h5py.File(p, "r") as f:
            g = f["PartType0"]
            assert len(g["ParticleIDs"]) == rows
            # the readers see the upper half (half) or the whole star (full), mass M/2 or M
            assert g["Masses"][()].sum() == pytest.approx(state.masses.sum() * rows / n / 2)
            if images == "full":
                z = g["Coordinates"][()][:, 2] - f["Header"].attrs["Shift"][2]
                assert np.allclose(np.sort(z), np.sort(-z), atol=1e-13)
                assert f["Header"].attrs["MirrorIDOffset"] > state.ids.max()
        for name in ("ids", "masses", "smoothing_length", "entropy", "u_tilde"):
            assert np.array_equal(getattr(back.state, name), getattr(state, name)), name
        assert np.allclose(back.state.positions, state.positions, rtol=0, atol=1e-14)
        assert np.array_equal(back["Density"], snap["Density"])
    p = write_snapshot(tmp_path / "none.h5", time=0.0, step=0, state=state, symmetry="none")
    with h5py.File(p, "r") as f:
        assert len(f["PartType0/Masses"]) == n
        assert np.array_equal(f["PartType0/Masses"][()], state.masses)
        assert f["Header"].attrs["SymmetryImages"] == b"none"
    assert np.array_equal(read_snapshot(p).state.masses, state.masses)
    with pytest.raises(ValueError, match="images"):
        write_snapshot(tmp_path / "x.h5", time=0.0, step=0, state=state, images="mirror")


def test_read_snapshot_reads_the_earlier_layout(tmp_path):
    """Snapshots written before the SWIFT layout: scalar header, GADGET names, h."""
    rng = np.random.default_rng(3)
    n = 12
    st = ParticleState(ids=np.arange(n)[::-1] + 5, positions=rng.normal(size=(n, 3)),
                       u_tilde=rng.normal(size=(n, 3)), masses=rng.random(n),
                       smoothing_length=rng.random(n) + 0.5, entropy=np.ones(n))
    o = np.argsort(st.ids)
    path = tmp_path / "old.h5"
    with h5py.File(path, "w") as f:
        h = f.create_group("Header")
        h.attrs.update({"Time": 1.5, "Step": 7, "BoxSize": 3.0, "Symmetry": "equatorial",
                        "Code": "cfframe", "NumPart_ThisFile": np.array([n, 0, 0, 0, 0, 0])})
        g = f.create_group("PartType0")
        for name, arr in (("ParticleIDs", st.ids), ("Coordinates", st.positions),
                          ("Masses", st.masses), ("SmoothingLength", st.smoothing_length),
                          ("Density", st.masses * 2), ("SpecificMomentum", st.u_tilde),
                          ("Entropy", st.entropy)):
            g.create_dataset(name, data=arr[o])
    snap = read_snapshot(path)
    assert snap.time == 1.5 and snap.step == 7 and snap.header["Symmetry"] == "equatorial"
    for name in ("ids", "positions", "masses", "smoothing_length", "u_tilde", "entropy"):
        assert np.array_equal(getattr(snap.state, name), getattr(st, name)[o]), name
    assert np.array_equal(snap["Density"], 2 * st.masses[o])
