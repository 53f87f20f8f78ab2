"""Initial data read from an HDF5 particle file (entry point ``hdf5_particles``)."""

from .builder import HDF5ParticlesOptions, build_hdf5_particles

__all__ = ["HDF5ParticlesOptions", "build_hdf5_particles"]
