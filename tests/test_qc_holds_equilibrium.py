"""The quasi-equilibrium data held by the evolution (issue 17, item 7): the ``qc3`` scene,
coarsened (300 particles per star, 9x7x6 for the QE solve and the run's field solver),
run over the first 0.2 of an orbit (t = 104 M_ch) without radiation reaction.

If the initial data are a circular orbit in equilibrium, the separation neither
accelerates nor oscillates, and M_ADM (Eq. 42) and J (Eq. 44) stay constant:

* |d''| / (Omega^2 d) < 1e-2 (the ``binary_orbit`` analysis' quadratic fit of d(t));
* M_ADM constant to 1e-3 and J to 1e-2 (largest relative change over the run);
* the orbital angular velocity of the line of centres within 1 % of the QE Omega.

About two minutes on one core (the QE solve at 9x7x6 is ~40 s of it).
"""

from __future__ import annotations

import json

import pytest

from cfframe.evolve import Run
from cfframe.scene import load_scene

COARSE = ["run.t_end=104.0", "run.checkpoint_every=0", "run.figures=false",
          "run.output_every=52.0",
          "initial_data.particles=300", "initial_data.resolution=9x7x6",
          "field_solver.spectral.n_r=9", "field_solver.spectral.n_theta=7",
          "field_solver.spectral.n_phi=6"]


@pytest.fixture(scope="module")
def qc3_start(tmp_path_factory):
    out = tmp_path_factory.mktemp("qc3") / "run"
    run = Run(load_scene("qc3", COARSE, preset="quick"), out, quiet=True)
    assert run.execute() == 0
    return json.loads((out / "analysis.json").read_text())


def _number(a, key):
    return float(a[key])


def test_the_separation_does_not_accelerate(qc3_start):
    assert _number(qc3_start, "orbits_covered") == pytest.approx(0.2, abs=0.02)
    assert _number(qc3_start, "radial_acceleration_ratio") < 1e-2


def test_adm_mass_and_angular_momentum_hold(qc3_start):
    assert _number(qc3_start, "adm_mass_drift_max") < 1e-3
    assert _number(qc3_start, "angular_momentum_drift_max") < 1e-2


def test_the_stars_turn_at_the_qe_angular_velocity(qc3_start):
    assert abs(_number(qc3_start, "orbital_period_vs_qe")) < 1e-2
