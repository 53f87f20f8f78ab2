"""The paper's binary scenes (qc1-qc3, rr1, rr2): they load with both presets, name the
quasi-equilibrium initial data, and their k makes the chirp mass of the two isolated
M/R = 0.14 stars one (every time and length in M_ch)."""

from __future__ import annotations

import pytest

from cfframe.initial_data.quasi_equilibrium.isolated import (
    baryon_mass_for_compactness,
    star_for_baryon_mass,
)
from cfframe.scene import load_scene
from cfframe.units import chirp_mass

SCENES = {"qc1": (19.91, "none"), "qc2": (20.42, "none"), "qc3": (22.97, "none"),
          "rr1": (19.91, "slow_motion"), "rr2": (22.97, "slow_motion")}


@pytest.mark.parametrize("name", sorted(SCENES))
@pytest.mark.parametrize("preset", ["quick", "paper"])
def test_binary_scene_loads(name, preset):
    sc = load_scene(name, (), preset=preset)
    r0, br = SCENES[name]
    opts = sc.initial_data.options
    assert sc.initial_data.kind == "irrotational_binary"
    assert opts.separation == r0 and opts.compactness == 0.14 and opts.flow == "irrotational"
    assert sc.run.symmetry == "equatorial"
    assert sc.backreaction.name == br
    assert opts.particles == (1000 if preset == "quick" else 50000)


def test_the_scenes_k_makes_the_chirp_mass_one():
    sc = load_scene("qc3", (), preset="quick")
    eos = sc.eos.create()
    star = star_for_baryon_mass(eos, baryon_mass_for_compactness(eos, 0.14))
    assert chirp_mass(star.adm_mass, star.adm_mass) == pytest.approx(1.0, rel=1e-6)
    # and 1.4 M_sun stars: the mass unit M_ch = 1.4 x 2^-0.2 M_sun
    assert sc.run.mass_unit_msun == pytest.approx(1.4 * 2**-0.2, rel=1e-5)


@pytest.mark.parametrize("name", ["rr1", "rr2"])
def test_radiation_reaction_scenes_use_the_pattern_speed(name):
    """Irrotational stars: Eq. (53)'s omega (angular momentum over moment of inertia) is
    low by mu r^2 / (mu r^2 + I_spin) and the losses by its fourth power; the RR scenes use
    the m = 2 pattern speed with the rigid-rotation Q^[5] rule, exact for a rigidly turning
    quadrupole (issue 17, item 2)."""
    br = load_scene(name, (), preset="quick").backreaction.options
    assert br.omega_estimator == "quadrupole_phase"
    assert br.fifth_derivative == "rigid_rotation"
