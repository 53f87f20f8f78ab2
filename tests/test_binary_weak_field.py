"""Binary field solves in weak field against superposed Newtonian potentials.

Two n = 1 polytropes (radius R = 1, rest mass M = 1e-14 each, :mod:`cfframe.exact.weak_field`)
at centre distances 2.2, 3, 4 and 8 R, each its own body with its own weights (as
``binary_layout`` / ``stars_sampler`` in ``tests/test_fields_domain_sets.py``).  In weak
field ``nu = ln N`` tends to the Newtonian potential of the rest-mass density, so every
solver's nu is compared with ``Phi_1 + Phi_2`` at probe points in and between the stars.

Weak-field bookkeeping:

* the sampled rho_* integrates to M per star, and the closed form uses that M; the
  differences rest mass / ADM mass / gravitating ``E + S`` are all O(M/R) relative, i.e.
  O(Phi^2) in nu: ``test_the_nonlinear_part_is_second_order_in_the_mass`` measures it
  (0.87 (M/R) relative at 2.2 R), so at M/R = 1e-14 it lies far below every resolution's
  error; M_ADM -> 2M is checked on the way;
* the entropy label is the Newtonian equilibrium constant of the n = 1 polytrope,
  ``k = 2 R^2 / pi`` (P = k rho^2): then ``P / rho <= M / 2R`` is O(Phi) too;
* nu is read from the metric's primitive fields (``nu`` itself in the (nu, beta)
  formulation, ``log1p(N psi - 1) - log1p(psi - 1)`` in the (psi, N psi) one), not as
  ``log(N)``, which would lose everything to round-off at N - 1 ~ 1e-14.

Parametrised over every installed field solver with ``max_bodies >= 2`` except ``flat``,
so a solver that starts solving binaries (fem) joins the day it declares it.  Each runs
2-3 rungs of its ``resolution_ladder()``; the fitted convergence is asserted per solver
(table ``PLANS``; a solver without a plan is held to "the error falls with resolution and
is below 1e-2 at its finest rung").  The measured numbers are in the docstrings of the
tests and in ``docs/binary-field-solves.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from cfframe import registry
from cfframe.exact.weak_field import (
    HomogeneousEllipsoid,
    polytrope_n1_density,
    polytrope_n1_potential,
)
from cfframe.fields import CFMetric
from cfframe.interfaces import Body, Layout, MatterSample

R = 1.0
MASS = 1e-14
#: Newtonian equilibrium constant of the n = 1 polytrope, R = sqrt(pi k / 2)
K_EQ = 2.0 * R**2 / np.pi
EOS = registry.create("eos", "polytrope", gamma=2.0, k=K_EQ)
SEPARATIONS = (2.2, 3.0, 4.0, 8.0)
#: fields of order 1e-14: the CF iteration's convergence test must not use its 1e-10 floor
WEAK = {"absolute_floor": 1e-30}


def _binary_solvers() -> list[str]:
    names = []
    for name in registry.available("field_solver"):
        if name == "flat":  # N = A = 1 whatever the matter
            continue
        if registry.load("field_solver", name).max_bodies >= 2:
            names.append(name)
    return names


SOLVERS = _binary_solvers()


@dataclass(frozen=True)
class Plan:
    """How a solver is run and what its convergence must show.

    rungs / slow_rungs : labels of its ``resolution_ladder()`` (quick / slow test)
    resolution : the option whose value is the resolution the rate is fitted against
    kind : "geometric" (ln error linear in the resolution: rate per point) or
        "algebraic" (ln error linear in ln resolution: order)
    rate : lower bound on the fitted rate (quick rungs)
    finest : separation -> bound on the error at the finest quick rung
    adm : bound on |M_ADM / 2M - 1| at the finest quick rung (None: not checked)
    extra : options on top of every rung
    quick_separations : the separations of the quick test (the slow one runs all)
    slow_rate, slow_finest : the slow test's bounds (default: ``rate``, ``finest``)
    """

    rungs: tuple[str, ...]
    slow_rungs: tuple[str, ...]
    resolution: str
    kind: str
    rate: float
    finest: dict[float, float]
    adm: float | None = None
    extra: dict = field(default_factory=dict)
    quick_separations: tuple[float, ...] = SEPARATIONS
    slow_rate: float | None = None
    slow_finest: dict[float, float] | None = None


PLANS = {
    # measured (quick rungs 9x7x6, 13x9x8, 17x13x12), max error / max |Phi| at the probes:
    #   2.2 R: 3.42e-6, 4.22e-9, 4.77e-12; 8 R: 2.30e-6, 2.85e-9, 3.22e-12
    #   fitted rate 1.69 per radial point (an e-fold every 0.59 points), the two
    #   intervals' slopes agreeing to 2 % (algebraic convergence would give a ratio 0.73)
    "spectral": Plan(rungs=("9x7x6", "13x9x8", "17x13x12"),
                     slow_rungs=("9x7x6", "13x9x8", "17x13x12", "21x15x14"),
                     resolution="n_r", kind="geometric", rate=1.4,
                     finest=dict.fromkeys(SEPARATIONS, 1e-11), adm=1e-10, slow_rate=1.2),
    # order-4 (Mehrstellen) stencil; the density's kink at the surface holds the order
    # below 4 and uneven (docs/multigrid.md saw the same on the OV star).  Box half-width
    # 2.25 x the matter radius about the grid centre, so h grows with d.
    "multigrid": Plan(rungs=("32^3", "48^3", "64^3"),
                      slow_rungs=("48^3", "64^3", "96^3"),
                      resolution="cells", kind="algebraic", rate=2.0,
                      finest={2.2: 8e-4, 3.0: 1e-3, 4.0: 1.6e-3, 8.0: 1e-2},
                      extra={"order": 4}),
    # one graded mesh around both stars (plugins/cfframe_fem/binary_mesh.py).  P2 binary
    # solves take 20 s (4 cells) and 80 s (6 cells) here, so the quick test runs P1 at
    # 3 R only (P1 n=6 8 s, n=10 26 s) and the slow one P2 at every separation.
    "fem": Plan(rungs=("P1 n=6", "P1 n=10"), slow_rungs=("P2 n=4", "P2 n=6"),
                resolution="cells", kind="algebraic", rate=1.8, finest={3.0: 3.5e-3},
                quick_separations=(3.0,), slow_rate=2.0,
                # set from the slow test's own measurement (200 random points per star):
                # 3.6e-4 - 6.3e-4 at P2 n=6
                slow_finest=dict.fromkeys(SEPARATIONS, 9e-4)),
}


def _plan(name: str) -> Plan | None:
    return PLANS.get(name)


# ------------------------------------------------------------------------------ matter
def polytrope_sampler(centers, mass=MASS):
    """n = 1 polytropes at ``centers``; ``weights`` (one per star) select them."""
    centers = [np.asarray(c, dtype=float) for c in centers]

    def sampler(points, weights=None):
        w = np.ones(len(centers)) if weights is None else np.asarray(weights, dtype=float)
        rs = np.zeros(len(points))
        for c, wi in zip(centers, w):
            rs += wi * polytrope_n1_density(np.linalg.norm(points - c, axis=1), mass, R)
        return MatterSample(rs, np.full(len(points), K_EQ), np.zeros((len(points), 3)))

    return sampler


def binary_layout(centers):
    n = len(centers)
    return Layout(bodies=tuple(Body(center=np.asarray(c, dtype=float), surface_radius=R,
                                    support_radius=R, axes=np.full(3, R),
                                    weights=np.eye(n)[i])
                               for i, c in enumerate(centers)),
                  symmetry="equatorial")


def centers_at(d):
    return [np.array([d / 2, 0.0, 0.0]), np.array([-d / 2, 0.0, 0.0])]


def probes(d, n_random=0, seed=7):
    """Centres, interior points, points just inside the surfaces (both the far side and
    the side facing the companion), the midpoint and points between and beside the stars;
    z >= 0 (equatorial symmetry).  ``n_random`` more points uniformly in each star."""
    c1, c2 = centers_at(d)
    pts = [c1, c2, c1 + [0.5, 0.3, 0.2], c2 + [-0.3, 0.6, 0.1], c1 + [0.0, 0.9, 0.0],
           c1 + [-0.95, 0.0, 0.05], c2 + [0.6, -0.6, 0.3], [0.0, 0.0, 0.0],
           [0.0, 0.7, 0.4], [0.0, 2.0, 0.5]]
    pts = np.array(pts, dtype=float) * R
    if n_random:
        rng = np.random.default_rng(seed)
        extra = []
        for c in (c1, c2):
            u = rng.normal(size=(n_random, 3))
            u /= np.linalg.norm(u, axis=1)[:, None]
            x = c + u * (R * rng.uniform(0, 1, n_random) ** (1 / 3))[:, None]
            x[:, 2] = np.abs(x[:, 2])
            extra.append(x)
        pts = np.vstack([pts, *extra])
    return pts


def newtonian(d, points, mass=MASS):
    return sum(polytrope_n1_potential(np.linalg.norm(points - c, axis=1), mass, R)
               for c in centers_at(d))


def lapse_log(metric, points):
    """nu = ln N at ``points`` from the metric's primitive fields (module docstring)."""
    if isinstance(metric, CFMetric):
        v, _ = metric.primitives(points, gradient=False)
        if metric.formulation == "nu_beta":
            return v[0]
        if metric.formulation == "psi":
            return np.log1p(v[1]) - np.log1p(v[0])
    return np.log(metric.at(points).lapse)  # loses precision: such a solver will show it


def solve(name, label, sampler, layout, extra=None):
    ladder = registry.load("field_solver", name).resolution_ladder()
    plan = _plan(name)
    opts = {**ladder[label], **(plan.extra if plan else {}), **WEAK, **(extra or {})}
    return registry.create("field_solver", name, opts).solve(sampler, EOS, layout)


def rung_errors(name, rungs, d, n_random=0):
    """(resolutions, errors, finest metric): max |nu - Phi| / max |Phi| at the probes."""
    pts = probes(d, n_random)
    exact = newtonian(d, pts)
    ladder = registry.load("field_solver", name).resolution_ladder()
    plan = _plan(name)
    res, err, metric = [], [], None
    for label in rungs:
        metric = solve(name, label, polytrope_sampler(centers_at(d)),
                       binary_layout(centers_at(d)))
        err.append(float(np.abs(lapse_log(metric, pts) - exact).max()
                         / np.abs(exact).max()))
        if plan is not None:
            res.append(float(ladder[label][plan.resolution]))
    return np.array(res), np.array(err), metric


def fitted_rate(kind, res, err):
    """Least-squares rate: -d ln(err)/d res (geometric) or -d ln(err)/d ln(res)."""
    x = res if kind == "geometric" else np.log(res)
    return -np.polyfit(x, np.log(err), 1)[0]


def default_rungs(name):
    return tuple(registry.load("field_solver", name).resolution_ladder())[-3:]


def check_convergence(name, d, rungs, finest_bound=True, n_random=0):
    plan = _plan(name)
    if plan is None:
        res, err, _ = rung_errors(name, default_rungs(name), d, n_random)
        print(name, d, err)
        assert np.all(np.diff(err) < 0), err
        assert err[-1] < 1e-2, err
        return None
    res, err, metric = rung_errors(name, rungs, d, n_random)
    rate = fitted_rate(plan.kind, res, err)
    print(f"{name} d={d}: errors {', '.join(f'{e:.3g}' for e in err)}; "
          f"{plan.kind} rate {rate:.3g}")
    assert np.all(np.diff(err) < 0), (res, err)
    assert rate > plan.rate, (res, err, rate)
    if plan.kind == "geometric" and len(err) >= 3:
        # ln err straight in the resolution: the last interval's slope is not the one
        # an algebraic order would leave (ln(17/13) / ln(13/9) = 0.73 of the first)
        s = -np.diff(np.log(err)) / np.diff(res)
        assert s[-1] > 0.85 * s[0], (res, err, s)
    if finest_bound:
        assert err[-1] < plan.finest[d], (res, err)
        if plan.adm is not None:
            m_adm = metric.globals["adm_mass_surface"]
            assert abs(m_adm / (2 * MASS) - 1.0) < plan.adm, m_adm / (2 * MASS)
    return res, err, rate


# ------------------------------------------------------------------------------ tests
@pytest.mark.parametrize("d", SEPARATIONS)
@pytest.mark.parametrize("name", SOLVERS)
def test_binary_lapse_converges_to_the_superposed_newtonian_potential(name, d):
    """nu against Phi_1 + Phi_2 at 10 probe points, 2-3 rungs per solver (``PLANS``).

    Measured (max |nu - Phi| / max |Phi|):

    ========  ===========  =====================================  =================
    solver    separation   errors (coarse -> fine)                fitted rate
    ========  ===========  =====================================  =================
    spectral  2.2 R        3.42e-6, 4.22e-9, 4.77e-12 (n_r 9-17)  1.69 per point
    spectral  3 R          3.49e-6, 4.50e-9, 4.76e-12              1.69 per point
    spectral  4 R          4.35e-6, 5.38e-9, 6.08e-12              1.69 per point
    spectral  8 R          2.30e-6, 2.85e-9, 3.22e-12              1.69 per point
    multigrid 2.2 R        3.54e-3, 8.97e-4, 5.18e-4 (32-64^3)    order 2.8
    multigrid 3 R          9.97e-3, 1.34e-3, 6.68e-4               order 4.0
    multigrid 4 R          1.47e-2, 2.69e-3, 1.07e-3               order 3.8
    multigrid 8 R          3.59e-2, 1.43e-2, 6.53e-3               order 2.5
    fem       3 R          6.97e-3, 2.12e-3 (P1, 6 and 10 cells)   order 2.3
    ========  ===========  =====================================  =================

    The spectral error does not depend on the separation: in weak field each set's part
    is its own star's potential (the comp parts are exact expansions read elsewhere).
    The multigrid grid grows with the separation at fixed cells (h = 0.15 R at 2.2 R,
    0.35 R at 8 R, 64^3), and the surface kink of the density keeps its order below the
    stencil's 4 and uneven between rungs.
    """
    plan = _plan(name)
    if plan is not None and d not in plan.quick_separations:
        pytest.skip(f"{name}: quick test at {plan.quick_separations} R only (slow: all)")
    check_convergence(name, d, plan.rungs if plan else ())


@pytest.mark.slow
@pytest.mark.parametrize("d", SEPARATIONS)
@pytest.mark.parametrize("name", SOLVERS)
def test_binary_lapse_convergence_thorough(name, d):
    """The slow rungs (spectral to 21x15x14, multigrid 48-96^3, fem P2 4 and 6 cells) at
    the 10 probes plus 200 random points in each star.  Measured (max error / max |Phi|):

    spectral 9x7x6 .. 21x15x14: 2.2 R 3.42e-6, 4.22e-9, 4.77e-12, 3.14e-13; 8 R 2.30e-6,
    2.85e-9, 3.22e-12, 3.64e-13 -- the last rung at the round-off floor, so the rate over
    all four is 1.34-1.40 per point (asserted > 1.2) and the geometric-shape test is left
    to the quick rungs;
    multigrid 48, 64, 96^3: 2.2 R 1.44e-3, 5.47e-4, 2.51e-4 (order 2.5); 3 R 1.62e-3,
    8.54e-4, 2.16e-4 (2.9); 4 R 3.75e-3, 1.49e-3, 6.35e-4 (2.5); 8 R 2.38e-2, 6.53e-3,
    3.53e-3 (2.7);
    fem P2 4, 6 cells: 2.2 R 2.09e-3, 3.63e-4 (4.3); 3 R 1.38e-3, 4.97e-4 (2.5); 4 R
    1.95e-3, 4.28e-4 (3.7); 8 R 1.68e-3, 6.29e-4 (2.4).  fem takes 1-5 min per separation.
    """
    plan = _plan(name)
    if plan is None:
        check_convergence(name, d, (), n_random=200)
        return
    res, err, metric = rung_errors(name, plan.slow_rungs, d, n_random=200)
    rate = fitted_rate(plan.kind, res, err)
    print(f"{name} d={d}: errors {', '.join(f'{e:.3g}' for e in err)}; rate {rate:.3g}")
    assert np.all(np.diff(err[:3]) < 0), (res, err)
    assert rate > (plan.slow_rate or plan.rate), (res, err, rate)
    assert err[-1] < (plan.slow_finest or plan.finest)[d], (res, err)


def test_the_nonlinear_part_is_second_order_in_the_mass():
    """What the comparison leaves out: nu - Phi at M/R = 1e-6 and 1e-5 (spectral,
    17x13x12, 2.2 R, discretisation error 4.8e-12 relative).  Measured relative
    deviations 8.678e-7 and 8.679e-6: (nu - Phi)/max|Phi| = 0.868 (M/R) -- the O(Phi^2) of
    the rest-mass / gravitating-mass difference (Eq. 14's A^2 (E + S) against rho_*) --
    so at the tests' M/R = 1e-14 it is 1e-14, below the finest discretisation error."""
    if "spectral" not in registry.available("field_solver"):
        pytest.skip("spectral is not installed")
    d = 2.2
    pts = probes(d)
    dev = []
    for mass in (1e-6, 1e-5):
        m = solve("spectral", "17x13x12", polytrope_sampler(centers_at(d), mass),
                  binary_layout(centers_at(d)))
        exact = newtonian(d, pts, mass)
        dev.append(float(np.abs(lapse_log(m, pts) - exact).max() / np.abs(exact).max()))
    print(dev)
    assert dev[1] / dev[0] == pytest.approx(10.0, rel=1e-3)
    assert 0.5 < dev[0] / 1e-6 < 2.0


# ------------------------------------------------------------------ homogeneous ellipsoid
ELLIPSOID = HomogeneousEllipsoid((1.0, 0.8, 0.6), density=3 * MASS / (4 * np.pi * 0.48),
                                 angle=0.2)
SPECTRAL_LADDER = ("9x7x6", "13x9x8", "17x13x12", "21x15x14", "25x17x16")


def ellipsoid_errors(resolutions, n=400, seed=1):
    """(n_r, errors, M_ADM / M - 1) of the spectral solve of :data:`ELLIPSOID` at each
    ``(n_r, n_theta, n_phi)``: max |nu - Phi| / |Phi(centre)| at ``n`` points in r < 2a."""
    e = ELLIPSOID

    def sampler(points, weights=None):
        return MatterSample(e.density_at(points), np.full(len(points), K_EQ),
                            np.zeros((len(points), 3)))

    layout = Layout(bodies=(Body(center=e.center, surface_radius=e.axes[0],
                                 support_radius=e.axes[0], axes=np.array(e.axes),
                                 angle=e.angle),), symmetry="equatorial")
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3))
    pts /= np.linalg.norm(pts, axis=1)[:, None]
    pts *= 2.0 * e.axes[0] * rng.uniform(0, 1, n)[:, None] ** (1 / 3)
    pts[:, 2] = np.abs(pts[:, 2])
    exact = e.potential(pts)
    scale = abs(float(e.potential(e.center[None])[0]))
    err, mass = [], []
    for n_r, n_theta, n_phi in resolutions:
        m = registry.create("field_solver", "spectral",
                            {"n_r": n_r, "n_theta": n_theta, "n_phi": n_phi, **WEAK}
                            ).solve(sampler, EOS, layout)
        err.append(float(np.abs(lapse_log(m, pts) - exact).max() / scale))
        mass.append(m.globals["adm_mass_surface"] / e.mass - 1.0)
    res = np.array([r[0] for r in resolutions], dtype=float)
    return res, np.array(err), np.array(mass)


def _ladder_resolutions(labels):
    ladder = registry.load("field_solver", "spectral").resolution_ladder()
    return [(ladder[k]["n_r"], ladder[k]["n_theta"], ladder[k]["n_phi"]) for k in labels]


@pytest.mark.skipif("spectral" not in registry.available("field_solver"),
                    reason="spectral is not installed")
def test_ellipsoid_on_a_spherical_nucleus_baseline():
    """Homogeneous ellipsoid 1 : 0.8 : 0.6, lag angle 0.2 about z, M/R = 1e-14, one body
    on the spectral solver's spherical nucleus (radius a): the density jump at the
    ellipsoid's surface runs through the nucleus, so convergence is algebraic.  The
    baseline a surface-fitted nucleus must beat (max |nu - Phi| / |Phi(0)| at 400 points
    in r < 2a; M_ADM / M - 1):

    =========  ========  ===========
    rung       error     M_ADM / M-1
    =========  ========  ===========
    9x7x6      1.52e-2   -1.4e-2
    13x9x8     9.97e-3   -6.5e-3
    17x13x12   5.06e-3   +2.5e-3
    21x15x14   3.25e-3   +7.3e-4
    25x17x16   2.67e-3   -1.3e-3
    =========  ========  ===========

    Fitted order 1.8 in n_r; beyond the ladder (slow test) 33x21x20 gives 1.56e-3 and
    41x25x24 2.12e-3: the decrease is not monotone at the 1e-3 level (the jump's
    sampling on the nodes; the mass error changes sign).  Asserted: the finest-rung
    bound, an algebraic order between 1 and 3 over the ladder, a reduction 9 -> 25 far
    short of geometric (the smooth polytrope gains 1e6 from 9 to 17), and the mass.
    """
    res, err, mass = ellipsoid_errors(_ladder_resolutions(SPECTRAL_LADDER))
    order = fitted_rate("algebraic", res, err)
    print(err, mass, order)
    assert err[-1] < 4e-3, err
    assert err[-1] < err[0] / 3, err
    assert 1.0 < order < 3.0, (err, order)
    assert err[0] / err[-1] < 30, err  # algebraic, not spectral convergence
    assert np.abs(mass[2:]).max() < 4e-3, mass


@pytest.mark.slow
@pytest.mark.skipif("spectral" not in registry.available("field_solver"),
                    reason="spectral is not installed")
def test_ellipsoid_spherical_nucleus_beyond_the_ladder():
    """33x21x20 and 41x25x24 (measured 1.56e-3 and 2.12e-3; M_ADM / M - 1 = 1.2e-3,
    2.3e-3): the error stays at the 1e-3 level, not monotone."""
    res, err, mass = ellipsoid_errors([(33, 21, 20), (41, 25, 24)])
    print(err, mass)
    assert err.max() < 3e-3, err
    assert np.abs(mass).max() < 4e-3, mass
