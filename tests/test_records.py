"""Typed records of cfframe.records: the symmetry (what each one means, parsed once, equal
to its name so scene files and outputs keep the plain strings) and the particle quantities
of a hydro scheme (declared fields instead of a string-keyed dict)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cfframe.fields import volume_moment
from cfframe.interfaces import Body, Layout, ParticleQuantities, Symmetry


def test_members_equal_their_names_and_say_what_they_mean():
    assert Symmetry.EQUATORIAL == "equatorial" and f"{Symmetry.SPHERICAL}" == "spherical"
    assert json.dumps({"s": Symmetry.NONE}) == '{"s": "none"}'
    table = {m: (m.mirror, m.spherical, m.images, m.vector_parity) for m in Symmetry}
    assert table == {Symmetry.NONE: (False, False, 1, (1, 1, 1)),
                     Symmetry.EQUATORIAL: (True, False, 2, (1, 1, -1)),
                     Symmetry.SPHERICAL: (True, True, 2, (1, 1, -1))}


def test_unknown_symmetry_is_one_line_naming_the_allowed_values():
    with pytest.raises(ValueError, match=r"symmetry = 'axial': allowed values are 'none', "
                                         r"'equatorial', 'spherical'"):
        Symmetry.of("axial")
    with pytest.raises(ValueError, match="axial"):
        Layout(bodies=(), symmetry="axial")


def test_layout_holds_the_record():
    lay = Layout(bodies=(Body(center=np.zeros(3), surface_radius=1.0, support_radius=1.0),),
                 symmetry="equatorial")
    assert lay.symmetry is Symmetry.EQUATORIAL and lay.symmetry.mirror


class _Nodes:
    """Nodes of a mirrored discretization: the z >= 0 half with doubled weights."""

    def __init__(self, symmetry):
        rng = np.random.default_rng(2)
        x = rng.normal(size=(4000, 3)) + [0.3, -0.2, 0.0]
        self.symmetry = symmetry
        self.center = np.zeros(3)
        if Symmetry.of(symmetry).mirror:
            x[:, 2] = np.abs(x[:, 2])
            self.volume_weights = np.full(4000, 2.0)
        else:
            self.volume_weights = np.ones(4000)
        self.nodes = x


def test_moments_use_the_symmetry_of_the_record_and_of_its_name():
    """volume_moment takes a discretization's symmetry as member or name alike; under the
    mirror the odd (xz, yz) moments vanish exactly, the even ones are those of the full
    sample (the mirror images of the stored half)."""
    for sym in ("equatorial", Symmetry.EQUATORIAL):
        d = _Nodes(sym)
        M = volume_moment(d, np.ones(4000))
        assert M[0, 2] == M[1, 2] == 0.0
        full = np.concatenate([d.nodes, d.nodes * [1, 1, -1]])
        np.testing.assert_allclose(M[0, 0], (full[:, 0] ** 2).sum(), rtol=1e-12)
        np.testing.assert_allclose(M[2, 2], (full[:, 2] ** 2).sum(), rtol=1e-12)


def test_particle_quantities_from_a_mapping_and_as_one():
    n = 4
    q = ParticleQuantities.of({"rho_star": np.ones(n), "pressure": np.zeros(n),
                               "n_neighbours": np.full(n, 50.0)})
    assert q.rho_star is not None and q.rho is None and set(q.extra) == {"n_neighbours"}
    assert list(q) == ["rho_star", "pressure", "n_neighbours"] and len(q) == 3
    np.testing.assert_array_equal(q["n_neighbours"], 50.0)
    assert q.get("enthalpy") is None
    assert ParticleQuantities.of(q) is q
    assert ParticleQuantities() == {} and ParticleQuantities.of(None) == {}


def test_particle_quantities_require_names_the_missing_field():
    q = ParticleQuantities(rho_star=np.ones(3))
    q.require("rho_star")
    with pytest.raises(KeyError, match="slow_motion: .* lack 'lorentz_factor' "
                                       r"\(present: rho_star\)"):
        q.require("rho_star", "lorentz_factor", who="slow_motion")
