"""The example plugin reads a small GADGET-like file into cfframe particles."""

import h5py
import numpy as np
from cfframe_hdf5_particles import HDF5ParticlesOptions, build_hdf5_particles

from cfframe import registry
from cfframe.initial_data.registry import SceneComponents
from cfframe.options import build_options


def test_reads_a_gadget_like_file(tmp_path):
    rng = np.random.default_rng(1)  # fixed seed: reproducible test data
    n = 50
    x = rng.uniform(-1, 1, (n, 3))
    with h5py.File(tmp_path / "ics.h5", "w") as f:
        g = f.create_group("PartType0")
        g["Coordinates"] = x
        g["Velocities"] = np.zeros((n, 3))
        g["Masses"] = np.full(n, 1.0 / n)
        g["SmoothingLength"] = np.full(n, 0.4)
        g["ParticleIDs"] = np.arange(n)
    opts = build_options(HDF5ParticlesOptions, {"path": str(tmp_path / "ics.h5"),
                                                "entropy": ""}, where="initial_data")
    eos = registry.create("eos", "polytrope", gamma=2.0, k=100.0)
    init = build_hdf5_particles(opts, SceneComponents(eos=eos, symmetry="none"))
    assert np.array_equal(init.state.positions, x)
    assert np.all(init.state.entropy == 100.0)
