"""Every installed field solver against closed-form answers (cfframe.compare problems).

Parametrised over the installed ``cfframe.field_solvers`` entry points, so a newly
installed solver is cross-checked the day it is installed.  Tolerances are stated per
solver at its default options (the resolution the scenes use); an unknown solver is held
to the loose default row.  Convergence rates are fitted in each plugin's own tests; the
sharp-surfaced problems (uniform sphere) are shown in the docs, not fitted.
"""

from __future__ import annotations

import pytest

import cfframe
from cfframe.compare import solve_problem

# solver -> problem -> quantity -> tolerance (default options of the solver)
TOLERANCES = {
    "spectral": {"tov": {"lapse": 1e-8, "conformal_factor": 1e-8, "adm_mass_surface": 1e-8,
                         "adm_mass_volume": 1e-8},
                 # one expansion centred between two off-centre sources: slow l-convergence
                 "two-gaussians": {"potential": 1e-2},
                 "gaussian": {"potential": 1e-8}},
    "multigrid": {"tov": {"lapse": 2e-3, "conformal_factor": 2e-3, "adm_mass_surface": 1e-3,
                          "adm_mass_volume": 1e-3},
                  "two-gaussians": {"potential": 2e-2},
                  "gaussian": {"potential": 1e-2}},
    "fem": {"tov": {"lapse": 2e-3, "conformal_factor": 2e-3, "adm_mass_surface": 1e-2,
                    "adm_mass_volume": 1e-2},
            "two-gaussians": {"potential": 1e-2},
            "gaussian": {"potential": 5e-3}},
}
DEFAULT = {"tov": {"lapse": 1e-2, "conformal_factor": 1e-2, "adm_mass_surface": 2e-2},
           "two-gaussians": {"potential": 5e-2}, "gaussian": {"potential": 5e-2}}

SOLVERS = [s for s in cfframe.available("field_solver") if s != "flat"]


@pytest.mark.parametrize("problem", ["tov", "two-gaussians", "gaussian"])
@pytest.mark.parametrize("solver", SOLVERS)
def test_solver_against_closed_form(solver, problem):
    res = solve_problem(problem, solver, {})
    tol = TOLERANCES.get(solver, DEFAULT)[problem]
    print(solver, problem, res["errors"], f"{res['seconds']:.2f} s")
    for quantity, bound in tol.items():
        assert quantity in res["errors"], f"{solver} did not report {quantity}"
        assert res["errors"][quantity] < bound, (quantity, res["errors"][quantity], bound)


@pytest.mark.slow
@pytest.mark.parametrize("solver", SOLVERS)
def test_surface_angular_momentum_matches_matter(solver):
    """Eq. (43) at infinity against Eq. (20) for a rotating star (the sign of Eq. 13)."""
    res = solve_problem("rotating-tov", solver, {})
    bound = {"spectral": 1e-6, "multigrid": 1e-2, "fem": 3e-2}.get(solver, 5e-2)
    print(solver, res["errors"], res["extra"])
    assert res["errors"]["angular_momentum"] < bound
    assert res["extra"]["j_surface"] > 0  # same sense as the matter's rotation


@pytest.mark.slow
@pytest.mark.parametrize("solver", SOLVERS)
def test_surface_angular_momentum_about_the_origin_of_a_moving_star(solver):
    """Eq. (43) = Eq. (44) for a star moving off the origin: J_z = -y P_x (a solver that
    takes J about its domain centre gets 0 here)."""
    res = solve_problem("moving-tov", solver, {})
    bound = {"spectral": 3e-4, "multigrid": 1e-2, "fem": 2e-2}.get(solver, 5e-2)
    print(solver, res["errors"], res["extra"])
    assert res["errors"]["angular_momentum"] < bound
