"""Exact reference solutions the runs are compared with (dust collapse:
:mod:`~cfframe.exact.oppenheimer_snyder`; Newtonian weak-field potentials of the n = 1
polytrope and the homogeneous ellipsoid: :mod:`~cfframe.exact.weak_field`)."""

from .oppenheimer_snyder import OppenheimerSnyder
from .weak_field import HomogeneousEllipsoid, polytrope_n1_density, polytrope_n1_potential

__all__ = ["OppenheimerSnyder", "HomogeneousEllipsoid", "polytrope_n1_density",
           "polytrope_n1_potential"]
