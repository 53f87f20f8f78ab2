"""The worked third-party initial-data plugin (docs/examples/cfframe-hdf5-particles): its
entry point registered in-process (nothing pip-installed), a scene built from a small
GADGET-like HDF5 file, `cfframe run` for a few steps, and the one-line input errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import ROOT, make_distribution

import cfframe
from cfframe import registry
from cfframe.initial_data.lattice import hcp_points
from cfframe.scene import loads_scene

EXAMPLE = ROOT / "docs" / "examples" / "cfframe-hdf5-particles"
SPACING = 0.25


def write_gadget_like(path, *, names=None, h=True):
    """A Gamma = 2 blob (z >= 0 half) on an HCP lattice in a plain GADGET-like layout."""
    import h5py

    names = {"Coordinates": "Coordinates", "Velocities": "Velocities", "Masses": "Masses",
             "SmoothingLength": "SmoothingLength", "ParticleIDs": "ParticleIDs",
             "Entropy": "Entropy", **(names or {})}
    x = hcp_points(SPACING, [-1, -1, 0], [1, 1, 1])
    x = x[np.linalg.norm(x, axis=1) <= 1.0]
    n = len(x)
    rho = 1e-3 * (1 - 0.5 * np.sum(x**2, axis=1))
    m = rho * SPACING**3 / np.sqrt(2) * np.where(x[:, 2] > 1e-9, 2.0, 1.0)
    v = np.zeros((n, 3))
    v[:, 0] = 1e-3 * x[:, 1]
    with h5py.File(path, "w") as f:
        f.create_group("Header").attrs["NumPart_ThisFile"] = [n, 0, 0, 0, 0, 0]
        g = f.create_group("PartType0")
        g[names["Coordinates"]] = x
        g[names["Velocities"]] = v
        g[names["Masses"]] = m
        if h:
            g[names["SmoothingLength"]] = np.full(n, 1.1 * SPACING)
        g[names["ParticleIDs"]] = np.arange(n) + 1
        g[names["Entropy"]] = np.full(n, 100.0)
    return {"x": x, "v": v, "m": m, "n": n}


def scene_text(path, extra=""):
    return textwrap.dedent(f"""\
        [scene]
        name = "hdf5_blob"
        description = "a polytropic blob read from another code's HDF5 file, flat space"

        [eos]
        name = "polytrope"
        gamma = 2.0
        k = 100.0

        [hydro]
        name = "sph"

        [field_solver]
        name = "flat"

        [initial_data]
        kind = "hdf5_particles"
        path = "{path}"
        {extra}

        [run]
        t_end = 1000.0
        max_steps = 3
        symmetry = "equatorial"
        checkpoint_every = 0
        figures = false
        """)


@pytest.fixture
def hdf5_plugin(tmp_path, monkeypatch):
    """The example's entry points as a temporary distribution, its source on sys.path."""
    import tomllib

    meta = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())["project"]
    site = tmp_path / "h5-site"
    make_distribution(site, meta["name"], meta["entry-points"], version=meta["version"])
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.syspath_prepend(str(EXAMPLE / "src"))
    registry.reset_caches()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), str(EXAMPLE / "src"),
                                         env.get("PYTHONPATH", "")])
    yield env
    registry.reset_caches()


def _build(text):
    from cfframe.initial_data.registry import SceneComponents, get

    sc = loads_scene(text)
    comps = SceneComponents(eos=sc.eos.create(), hydro=sc.hydro.create(),
                            symmetry=sc.run.symmetry)
    return get(sc.initial_data.kind).build(sc.initial_data.options, comps)


def test_example_is_discovered_and_listed(hdf5_plugin):
    assert "hdf5_particles" in cfframe.available("initial_data")
    proc = subprocess.run([sys.executable, "-m", "cfframe.cli", "plugins", "--json"],
                          capture_output=True, text=True, env=hdf5_plugin, timeout=120)
    rows = {(r["group"], r["name"]): r for r in json.loads(proc.stdout)}
    row = rows[("cfframe.initial_data", "hdf5_particles")]
    assert row["distribution"] == "cfframe-hdf5-particles" and row["version"] == "0.1.0"


def test_scene_reads_the_file(hdf5_plugin, tmp_path):
    f = tmp_path / "ics.h5"
    ref = write_gadget_like(f)
    init = _build(scene_text(f))
    st = init.state
    assert st.n == ref["n"]
    assert np.array_equal(st.positions, ref["x"]) and np.array_equal(st.masses, ref["m"])
    assert np.array_equal(st.u_tilde, ref["v"]) and np.array_equal(st.ids, np.arange(st.n) + 1)
    assert np.all(st.smoothing_length == 1.1 * SPACING) and np.all(st.entropy == 100.0)
    # other dataset names, units, h from the hydro scheme, entropy from the EOS
    f2 = tmp_path / "other.h5"
    write_gadget_like(f2, names={"Coordinates": "pos", "Masses": "mass"}, h=False)
    init = _build(scene_text(f2, 'positions = "pos"\nmasses = "mass"\nsmoothing_length = ""\n'
                                 'entropy = ""\nlength_unit = 2.0\nneighbours = 40'))
    st = init.state
    assert np.array_equal(st.positions, 2.0 * ref["x"])
    assert np.all(st.entropy == 100.0)                 # the polytrope's k
    assert init.info["smoothing_length_from"].startswith("hydro scheme")
    from cfframe_sph.density import density

    n_s = density(st.positions, st.smoothing_length, 1.0, mirror=True)[2]
    assert np.max(np.abs(n_s / 40.0 - 1)) < 1e-6     # the SPH scheme's own N_N rule


def test_bad_input_is_one_line(hdf5_plugin, tmp_path):
    f = tmp_path / "ics.h5"
    write_gadget_like(f)
    with pytest.raises(cfframe.SceneError, match=r"^\[initial_data\] hdf5_particles .*: "
                                                 r"masses = 'Mass': no such dataset in "
                                                 r"/PartType0 \(it has: Coordinates, "):
        _build(scene_text(f, 'masses = "Mass"'))
    with pytest.raises(cfframe.SceneError, match="cannot open"):
        _build(scene_text(tmp_path / "missing.h5"))
    with pytest.raises(cfframe.SceneError, match=r"\[initial_data\] unknown key 'mases'"):
        loads_scene(scene_text(f, 'mases = "Masses"'))


def test_cfframe_run_from_the_file(hdf5_plugin, tmp_path):
    f = tmp_path / "ics.h5"
    ref = write_gadget_like(f)
    scene = tmp_path / "blob.toml"
    scene.write_text(scene_text(f))
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "cfframe.cli", "run", str(scene), "--out",
                           str(out), "--quiet"], capture_output=True, text=True,
                          env=hdf5_plugin, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "3 steps" in proc.stdout
    from cfframe.io.snapshots import read_snapshot

    snap = read_snapshot(out / "snap_0000.h5")
    assert snap.state.n == ref["n"]
    assert np.array_equal(np.sort(snap.state.ids), np.arange(ref["n"]) + 1)
