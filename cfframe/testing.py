"""Contract checks a third-party component runs on itself (``from cfframe.testing import ...``).

One check per seam of :mod:`cfframe.interfaces`:

* :func:`check_eos` -- thermodynamics of an equation of state;
* :func:`check_field_solver` -- options, resolution ladder, and for a
  :class:`~cfframe.fields.CFFieldSolver` its domain sets (nodes, quadrature, Poisson solve,
  evaluator, centre/symmetry) and a full CF solve of a weak OV star against the exact
  solution, the checkpoint round trip and the refusal of too many bodies;
* :func:`check_hydro_scheme` -- a uniform static cube lattice in flat space: state round
  trip, density, pressure force (interior balance, momentum conservation, virial),
  kick / drift / velocity, time step, bit-identical restore;
* :func:`check_backreaction` -- a rigidly rotating bar: shape, finiteness, the
  quadrupole-formula power and torque (for a radiation reaction), restore;
* :func:`check_plugin` -- any of them by registry name (``check_plugin("field_solver",
  "spectral")``).

Each check raises ``AssertionError`` with a message naming the plugin and the violated
property, so it works inside any test runner, and returns a dict of the measured errors
(print it to see how much room a tolerance leaves).  The references are independent of
the plugin under test: closed forms (a Gaussian's integral and potential, the OV star of
:mod:`cfframe.initial_data.tov`, the quadrupole formula), exact lattice symmetries and
conservation laws.  cfframe's own plugins pass the same checks (``tests/test_conformance.py``).
Plugins come in as objects or classes, or by registry name; nothing here imports one.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from . import registry
from .errors import OptionError, SceneError
from .fields import CFFieldSolver
from .interfaces import (
    BackReaction,
    EquationOfState,
    FieldEvaluator,
    FieldSolver,
    HydroScheme,
    Metric,
)
from .options import build_options
from .records import (
    BackReactionResult,
    Body,
    DomainSet,
    Layout,
    MatterSample,
    MetricAtPoints,
    ParticleState,
    SolveRecord,
)

__all__ = ["check_eos", "check_field_solver", "check_hydro_scheme", "check_backreaction",
           "check_plugin", "check_options", "gaussian_potential", "cube_lattice"]


# ----------------------------------------------------------------------------------------
# shared helpers
# ----------------------------------------------------------------------------------------
def _label(obj) -> str:
    cls = obj if isinstance(obj, type) else type(obj)
    name = cls.__dict__.get("entry_point_name")  # not a registered base's name
    where = f"{cls.__module__}.{cls.__qualname__}"
    return f"{name!r} ({where})" if name else where


class _Check:
    """Collects measured errors and raises AssertionError naming plugin and property."""

    def __init__(self, kind: str, obj):
        self.prefix = f"{kind} {_label(obj)}"
        self.measured: dict[str, Any] = {}

    def fail(self, prop: str, detail: str = ""):
        raise AssertionError(f"{self.prefix}: {prop}" + (f": {detail}" if detail else ""))

    def require(self, ok, prop: str, detail: str = ""):
        if not bool(ok):
            self.fail(prop, detail)

    def close(self, name: str, error: float, tol: float, prop: str):
        """Record ``error`` under ``name`` and require ``error <= tol``."""
        error = float(error)
        self.measured[name] = error
        if not (np.isfinite(error) and error <= tol):
            self.fail(prop, f"error {error:.3g} > tolerance {tol:.3g}")

    def shape(self, arr, shape, what: str):
        arr = np.asarray(arr)
        self.require(arr.shape == tuple(shape), f"{what} has the wrong shape",
                     f"{arr.shape}, expected {tuple(shape)}")
        self.require(np.all(np.isfinite(arr)), f"{what} is not finite")
        return arr


def check_options(cls_or_obj, kind: str = "component") -> None:
    """``Options`` is a frozen dataclass whose defaults build the component."""
    cls = cls_or_obj if isinstance(cls_or_obj, type) else type(cls_or_obj)
    ck = _Check(kind, cls)
    opts_cls = getattr(cls, "Options", None)
    ck.require(isinstance(opts_cls, type) and dataclasses.is_dataclass(opts_cls),
               "Options is not a dataclass")
    ck.require(opts_cls.__dataclass_params__.frozen, "Options is not a frozen dataclass")
    try:
        opts = build_options(opts_cls, {})
    except OptionError as exc:
        ck.fail("the default Options do not validate", str(exc))
    fields = dataclasses.fields(opts_cls)
    if fields:
        try:
            setattr(opts, fields[0].name, getattr(opts, fields[0].name))
        except dataclasses.FrozenInstanceError:
            pass
        else:
            ck.fail("Options instances can be modified")
    try:
        cls(opts)
    except Exception as exc:  # noqa: BLE001 - reported, whatever it is
        ck.fail("cannot be constructed from its default Options",
                f"{type(exc).__name__}: {exc}")


def _begin(obj, base: type, kind: str) -> tuple[type, _Check]:
    """The class of ``obj`` (a class or an instance) and its check record, after the
    properties every seam shares: a subclass of ``base`` and valid frozen Options."""
    cls = obj if isinstance(obj, type) else type(obj)
    ck = _Check(kind, cls)
    ck.require(issubclass(cls, base), f"is not a {base.__name__} subclass")
    check_options(cls, kind)
    return cls, ck


def _instance(obj, base: type, kind: str, options: dict[str, Any] | None):
    """An instance of ``obj`` (a class or an instance) with ``options`` overrides."""
    cls = obj if isinstance(obj, type) else type(obj)
    if not issubclass(cls, base):
        raise AssertionError(f"{kind} {_label(cls)}: is not a {base.__name__} subclass")
    if isinstance(obj, type) or options:
        base_opts = {} if isinstance(obj, type) else {
            f.name: getattr(obj.options, f.name) for f in dataclasses.fields(obj.options)}
        try:
            opts = build_options(cls.Options, {**base_opts, **(options or {})}, where=kind)
        except OptionError as exc:
            raise AssertionError(f"{kind} {_label(cls)}: options {options!r} do not "
                                 f"validate: {exc}") from None
        return cls(opts)
    return obj


def _fresh(obj):
    """A new instance of the same class with the same options (what a resumed run has)."""
    return type(obj)(obj.options)


def gaussian_potential(r, s: float = 1.0):
    """The solution u -> 0 at infinity of ``Lap u = exp(-r^2/s^2)``:
    ``u = -(M / 4 pi) erf(r/s) / r`` with ``M = pi^(3/2) s^3`` (``-s^2/2`` at r = 0)."""
    from scipy.special import erf

    r = np.asarray(r, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = -(s**3 * math.sqrt(math.pi) / 4) * erf(r / s) / r
    return np.where(r > 1e-12 * s, u, -s**2 / 2)


def _gaussian_potential_gradient(d, s: float = 1.0):
    """Gradient of :func:`gaussian_potential` at offsets ``d (m, 3)``."""
    from scipy.special import erf

    r = np.linalg.norm(d, axis=1)
    c = s**3 * math.sqrt(math.pi) / 4
    with np.errstate(invalid="ignore", divide="ignore"):
        dudr = c * (erf(r / s) / r**2 - 2 / (math.sqrt(math.pi) * s) * np.exp(-(r / s)**2) / r)
        g = (dudr / r)[:, None] * d
    return np.where((r > 1e-12 * s)[:, None], g, 0.0)


def _directions(n: int, seed: int, upper: bool) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    if upper:
        d[:, 2] = np.abs(d[:, 2])
    return d


def _eos_for_checks(eos, k: float = 100.0):
    if eos is not None:
        return eos
    return registry.create("eos", "polytrope", gamma=2.0, k=k)


# ----------------------------------------------------------------------------------------
# Equation of state
# ----------------------------------------------------------------------------------------
def check_eos(eos: EquationOfState, rho: np.ndarray, entropy=None, *, rtol: float = 1e-9,
              fd_rtol: float = 1e-6) -> None:
    """Thermodynamic contract of an EOS plugin on the densities ``rho``.

    * vectorised: arrays in, arrays of the same shape out; ``rho = 0`` gives vacuum;
    * h = 1 + eps + P/rho (paper Eq. 11); P, eps >= 0; 0 <= c_s^2;
    * c_s^2 = (dP/de) at fixed entropy label, e = rho (1 + eps) (central difference);
    * first law at fixed entropy label: d eps = (P / rho^2) d rho;
    * ``cold(rho)`` equals ``evaluate(rho, reference_entropy)``;
    * every inversion the EOS offers round-trips.
    """
    rho = np.asarray(rho, dtype=float)
    s = np.full_like(rho, eos.reference_entropy) if entropy is None else \
        np.broadcast_to(np.asarray(entropy, dtype=float), rho.shape)
    st = eos.evaluate(rho, s)
    for name in ("pressure", "eps", "enthalpy", "cs2"):
        arr = np.asarray(getattr(st, name))
        assert arr.shape == rho.shape, f"{name} has shape {arr.shape}, rho has {rho.shape}"
        assert np.all(np.isfinite(arr)), f"{name} is not finite"
    assert np.all(st.pressure >= 0) and np.all(st.eps >= 0), "P or eps negative"
    assert np.all(st.cs2 >= 0), "negative squared sound speed"
    np.testing.assert_allclose(st.enthalpy, 1 + st.eps + st.pressure / rho, rtol=rtol,
                               err_msg="h != 1 + eps + P/rho (Eq. 11)")
    vac = eos.evaluate(np.zeros(2), np.full(2, eos.reference_entropy))
    assert np.all(vac.pressure == 0) and np.all(vac.enthalpy == 1), "rho = 0 is not vacuum"
    cold = eos.cold(rho)
    if entropy is None:
        np.testing.assert_allclose(cold.pressure, st.pressure, rtol=rtol,
                                   err_msg="cold() != evaluate(rho, reference_entropy)")
    d = 1e-6 * rho
    lo, hi = eos.evaluate(rho - d, s), eos.evaluate(rho + d, s)
    de = (rho + d) * (1 + hi.eps) - (rho - d) * (1 + lo.eps)
    np.testing.assert_allclose(st.cs2, (hi.pressure - lo.pressure) / de, rtol=fd_rtol,
                               atol=1e-14, err_msg="cs2 != dP/de at fixed entropy")
    np.testing.assert_allclose((hi.eps - lo.eps) / (2 * d), st.pressure / rho**2,
                               rtol=fd_rtol, atol=1e-14,
                               err_msg="first law d eps = P/rho^2 d rho violated")
    for name, fn, args, want in (
            ("entropy_from_pressure", eos.entropy_from_pressure, (rho, st.pressure), s),
            ("density_from_pressure", eos.density_from_pressure, (st.pressure, s), rho)):
        try:
            got = fn(*args)
        except NotImplementedError:
            continue
        ok = st.pressure > 0
        np.testing.assert_allclose(np.asarray(got)[ok], np.asarray(want)[ok], rtol=1e-8,
                                   err_msg=f"{name} does not invert evaluate()")


# ----------------------------------------------------------------------------------------
# Field solver
# ----------------------------------------------------------------------------------------
#: default tolerances of :func:`check_field_solver` (loose: the smallest rung of a ladder)
FIELD_SOLVER_TOLERANCES: dict[str, float] = {
    "gaussian_integral": 1e-1,    # |sum(w exp(-r^2)) / pi^1.5 - 1|
    "gaussian_moment": 2e-1,      # |sum(w r^2 exp(-r^2)) / (1.5 pi^1.5) - 1|
    "poisson": 5e-2,              # max |u - exact| / max |exact|, r < 2 R
    "poisson_gradient": 2e-1,     # max |grad u - exact| / max |exact grad|, r < R
    "far_field": 2e-2,            # |far_field(u) / (-M / 4 pi) - 1| (far_radius = inf)
    "evaluator_at_nodes": 1e-8,   # max |evaluate(nodes) - values| / max |values|
    "linearity": 1e-6,            # solve_poisson of 2 f vs 2 x solve_poisson of f
    "star_lapse": 1e-2,           # max |N / N_exact - 1| at the probe points
    "star_conformal_factor": 1e-2,
    "star_shift": 1e-8,           # max |N^i| of a static star
    "star_adm_mass": 1e-1,        # |M_ADM / M - 1| (where the solver reports it)
}


def _smallest_rung(cls) -> dict[str, Any]:
    ladder = cls.resolution_ladder()
    return dict(next(iter(ladder.values()))) if ladder else {}


def _check_ladder(ck: _Check, cls):
    try:
        ladder = cls.resolution_ladder()
    except Exception as exc:  # noqa: BLE001
        ck.fail("resolution_ladder() raises", f"{type(exc).__name__}: {exc}")
    ck.require(isinstance(ladder, dict) and ladder, "resolution_ladder() is not a non-empty "
               "dict label -> option overrides", repr(ladder))
    for label, overrides in ladder.items():
        ck.require(isinstance(label, str) and isinstance(overrides, dict),
                   "resolution_ladder() entries must be str -> dict", f"{label!r}")
        try:
            build_options(cls.Options, overrides)
        except OptionError as exc:
            ck.fail(f"resolution_ladder() rung {label!r} is not a valid option override",
                    str(exc))
    ck.measured["ladder"] = list(ladder)


def _single_layout(center, radius, symmetry):
    return Layout(bodies=(Body(center=np.asarray(center, dtype=float), surface_radius=radius,
                               support_radius=radius, axes=np.full(3, radius)),),
                  symmetry=symmetry)


def _takes_layout_symmetry(solver) -> bool:
    return getattr(solver.options, "symmetry", "layout") == "layout"


def _check_domain_sets(ck: _Check, solver, tol):
    """Discretization of one offset body: quadrature, Poisson, evaluator, centre."""
    s, R = 1.0, 3.0
    c0 = np.array([0.6, -0.4, 0.3])
    layout = _single_layout(c0, R, "none")
    sets = solver.domain_sets(layout)
    ck.require(isinstance(sets, list) and len(sets) >= 1 and
               all(isinstance(d, DomainSet) for d in sets),
               "domain_sets(layout) must return a non-empty list of DomainSet")
    ck.require(all(d.body in (0, None) for d in sets),
               "DomainSet.body of a one-body layout must be 0 or None",
               repr([d.body for d in sets]))
    ck.measured["domain_sets"] = len(sets)
    if len(sets) != 1:
        return  # several sets for one body: the set-level checks below assume one
    disc = sets[0].discretization
    x = np.asarray(disc.nodes, dtype=float)
    ck.require(x.ndim == 2 and x.shape[1] == 3 and len(x) > 0, "nodes must be (q, 3)",
               repr(x.shape))
    ck.require(np.all(np.isfinite(x)), "nodes are not all finite")
    q = len(x)
    ck.measured["nodes"] = q
    center = np.asarray(disc.center, dtype=float)
    ck.require(center.shape == (3,) and np.all(np.isfinite(center)),
               "Discretization.center must be a finite (3,) point")
    off = float(np.linalg.norm(center - c0))
    ck.measured["center_offset"] = off
    ck.require(off <= 0.5 * R, "Discretization.center is not at the body of the layout",
               f"center {center.tolist()}, body at {c0.tolist()}")
    if _takes_layout_symmetry(solver):
        ck.require(disc.symmetry == layout.symmetry,
                   "Discretization.symmetry differs from the layout's",
                   f"{disc.symmetry!r} vs {layout.symmetry!r}")
    ck.require(disc.symmetry in ("none", "equatorial", "spherical"),
               "Discretization.symmetry is not 'none', 'equatorial' or 'spherical'")
    # quadrature
    w = ck.shape(disc.volume_weights, (q,), "volume_weights")
    ck.measured["negative_weights"] = int(np.count_nonzero(w < 0))
    d = x - c0
    r2 = np.einsum("ai,ai->a", d, d)
    g = np.exp(-r2 / s**2)
    ck.close("gaussian_integral", abs(np.sum(w * g) / (math.pi**1.5 * s**3) - 1),
             tol["gaussian_integral"], "volume_weights do not integrate a Gaussian "
             "(sum w exp(-r^2) vs pi^1.5)")
    ck.close("gaussian_moment", abs(np.sum(w * r2 * g) / (1.5 * math.pi**1.5 * s**5) - 1),
             tol["gaussian_moment"], "volume_weights do not integrate r^2 exp(-r^2) "
             "(vs 1.5 pi^1.5)")
    # Poisson
    src = np.stack([g, 2.0 * g])
    u = ck.shape(disc.solve_poisson(src), (2, q), "solve_poisson(source (2, q))")
    scale = np.max(np.abs(u[0]))
    ck.close("linearity", np.max(np.abs(u[1] - 2 * u[0])) / (2 * scale), tol["linearity"],
             "solve_poisson is not linear (2 f -> 2 u)")
    near = r2 < (2 * R) ** 2
    exact_nodes = gaussian_potential(np.sqrt(r2), s)
    ck.require(np.all(u[0][near] < 0), "solve_poisson of a positive source is not negative "
               "(sign of Lap u = source, u -> 0 at infinity)")
    pts = c0 + _directions(400, 11, False) * (2 * R * np.random.default_rng(12)
                                              .uniform(0, 1, 400) ** (1 / 3))[:, None]
    ev = disc.evaluator(u[:1])
    ck.require(isinstance(ev, FieldEvaluator), "evaluator() must return a FieldEvaluator")
    vals, grads = ev.evaluate(pts, gradient=True)
    vals = ck.shape(vals, (1, len(pts)), "evaluator values")
    grads = ck.shape(grads, (1, len(pts), 3), "evaluator gradients")
    exact = gaussian_potential(np.linalg.norm(pts - c0, axis=1), s)
    ck.close("poisson", np.max(np.abs(vals[0] - exact)) / np.max(np.abs(exact)),
             tol["poisson"], "solve_poisson of a Gaussian differs from -M erf(r/s)/(4 pi r)")
    ck.close("poisson_at_nodes", np.max(np.abs(u[0][near] - exact_nodes[near]))
             / np.max(np.abs(exact_nodes[near])), tol["poisson"],
             "solve_poisson of a Gaussian at the nodes differs from the exact potential")
    inner = np.linalg.norm(pts - c0, axis=1) < R
    gex = _gaussian_potential_gradient(pts - c0, s)
    ck.close("poisson_gradient", np.max(np.abs(grads[0][inner] - gex[inner]))
             / np.max(np.abs(gex[inner])), tol["poisson_gradient"],
             "evaluator gradient of the Gaussian potential differs from the exact one")
    gn = ck.shape(disc.gradient(u[:1]), (1, q, 3), "gradient(values (1, q))")
    nin = r2 < R**2
    gexn = _gaussian_potential_gradient(d, s)
    ck.close("node_gradient", np.max(np.abs(gn[0][nin] - gexn[nin]))
             / np.max(np.abs(gexn[nin])), tol["poisson_gradient"],
             "gradient() at the nodes differs from the exact gradient of the potential")
    # the evaluator reproduces node values at the nodes
    pick = np.flatnonzero(near)[:: max(1, int(np.count_nonzero(near)) // 300)]
    at_nodes, _ = disc.evaluator(u).evaluate(x[pick], gradient=False)
    at_nodes = ck.shape(at_nodes, (2, len(pick)), "evaluator values at nodes")
    ck.close("evaluator_at_nodes", np.max(np.abs(at_nodes - u[:, pick])) / scale,
             tol["evaluator_at_nodes"], "the evaluator does not reproduce the node values "
             "at the nodes")
    # far field
    if np.isinf(disc.far_radius):
        ff = ck.shape(disc.far_field(u[:1]), (1,), "far_field(values (1, q))")
        want = -(s**3 * math.sqrt(math.pi) / 4)
        ck.close("far_field", abs(ff[0] / want - 1), tol["far_field"],
                 "far_field (lim r u) of the Gaussian potential is not -M / 4 pi")
    else:
        ck.require(disc.far_radius > 0, "far_radius must be positive")


def _exact_sampler(star):
    def sampler(points, weights=None):
        pts = np.asarray(points, dtype=float)
        r = np.linalg.norm(pts, axis=1)
        prof = star.profile(r)
        rho_star = np.where(r < star.radius, prof["rho_star"], 0.0)
        return MatterSample(rho_star, np.full(len(pts), star.eos.reference_entropy),
                            np.zeros_like(pts))

    return sampler


def _check_metric_at(ck: _Check, m: MetricAtPoints, n: int, what: str):
    ck.require(isinstance(m, MetricAtPoints), f"{what}.at() must return MetricAtPoints")
    for name, shape in (("lapse", (n,)), ("conformal_factor", (n,)), ("shift", (n, 3)),
                        ("d_lapse", (n, 3)), ("d_conformal_factor", (n, 3)),
                        ("d_shift", (n, 3, 3))):
        ck.shape(getattr(m, name), shape, f"{what}.at().{name}")


def _check_round_trip(ck: _Check, solver, metric: Metric, pts):
    state = metric.to_state()
    if state is None:
        ck.measured["checkpoint"] = "not supported (to_state() is None)"
        return
    ck.require(isinstance(state, dict), "Metric.to_state() must be a dict or None")
    again = _fresh(solver).metric_from_state(state)
    ck.require(isinstance(again, Metric), "metric_from_state(metric.to_state()) did not "
               "rebuild a Metric (to_state() returned a state)")
    a, b = metric.at(pts), again.at(pts)
    for f in dataclasses.fields(MetricAtPoints):
        ck.require(np.array_equal(getattr(a, f.name), getattr(b, f.name)),
                   f"metric_from_state(to_state()) is not bit-identical in {f.name}",
                   f"max difference {np.max(np.abs(getattr(a, f.name) - getattr(b, f.name))):.3g}")
    ck.measured["checkpoint"] = "bit-identical"


def _star_points(radius):
    r = np.array([0.0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.8]) * radius
    d = _directions(len(r), 5, True)
    return d * r[:, None]


def check_field_solver(solver, *, options: dict[str, Any] | None = None,
                       expect: str | None = None, eos: EquationOfState | None = None,
                       central_density: float = 1e-4, symmetry: str = "spherical",
                       tolerances: dict[str, float] | None = None) -> dict[str, Any]:
    """Contract of a field-solver plugin (a class or an instance).

    ``options`` overrides the solver's options; for a class the default is the smallest
    rung of its ``resolution_ladder()``.  ``expect`` says what a full :meth:`solve` must
    give: ``"star"`` (the exact OV star, the default for a
    :class:`~cfframe.fields.CFFieldSolver`), ``"flat"`` (N = A = 1, N^i = 0) or None (only
    shapes and finiteness; the default for a solver implementing ``solve`` directly).
    ``tolerances`` overrides entries of :data:`FIELD_SOLVER_TOLERANCES`.  The star is a
    Gamma = 2 polytrope (``eos``: by default ``polytrope`` with k = 100 from the registry)
    of ``central_density`` (1e-4: compactness 0.019), its exact rho_* sampled at the nodes,
    solved under ``symmetry``.  Returns the measured errors.
    """
    cls, ck = _begin(solver, FieldSolver, "field_solver")
    ck.require(cls.max_bodies in (1, 2), "max_bodies must be 1 or 2", repr(cls.max_bodies))
    _check_ladder(ck, cls)
    if isinstance(solver, type) and options is None:
        options = _smallest_rung(cls)
    solver = _instance(solver, FieldSolver, "field_solver", options)
    ck.measured["options"] = dict(options or {})
    tol = {**FIELD_SOLVER_TOLERANCES, **(tolerances or {})}
    is_cf = isinstance(solver, CFFieldSolver)
    if expect is None:
        expect = "star" if is_cf else None
    if expect not in ("star", "flat", None):
        raise ValueError(f"expect = {expect!r}: 'star', 'flat' or None")
    if is_cf:
        _check_domain_sets(ck, _fresh(solver), tol)
    # a full solve of a weak OV star
    from .initial_data import tov

    eos = _eos_for_checks(eos)
    star = tov.solve(eos, central_density=central_density)
    layout = _single_layout(np.zeros(3), star.radius, symmetry)
    metric = solver.solve(_exact_sampler(star), star.eos, layout)
    ck.require(isinstance(metric, Metric), "solve() must return a Metric")
    ck.require(isinstance(metric.record, SolveRecord), "Metric.record must be a SolveRecord")
    ck.require(metric.record.converged, "the solve of a weak static star did not converge")
    ck.require(isinstance(metric.globals, dict), "Metric.globals must be a dict")
    pts = _star_points(star.radius)
    m = metric.at(pts)
    _check_metric_at(ck, m, len(pts), "Metric")
    ck.measured["iterations"] = metric.record.iterations
    if expect == "flat":
        ck.close("flat_metric", max(np.max(np.abs(m.lapse - 1)),
                                    np.max(np.abs(m.conformal_factor - 1)),
                                    np.max(np.abs(m.shift))), 0.0,
                 "the flat metric is not N = A = 1, N^i = 0")
    elif expect == "star":
        prof = star.profile(np.linalg.norm(pts, axis=1))
        ck.close("star_lapse", np.max(np.abs(m.lapse / prof["lapse"] - 1)), tol["star_lapse"],
                 "lapse of the OV star differs from the exact profile")
        ck.close("star_conformal_factor",
                 np.max(np.abs(m.conformal_factor / prof["conformal_factor"] - 1)),
                 tol["star_conformal_factor"],
                 "conformal factor of the OV star differs from the exact profile")
        ck.close("star_shift", np.max(np.abs(m.shift)), tol["star_shift"],
                 "a static star has a shift")
        # the lapse grows outward (gravity attracts)
        rr = np.linalg.norm(pts, axis=1)
        dn_r = np.einsum("ai,ai->a", m.d_lapse[1:], pts[1:]) / rr[1:]
        ck.require(np.all(dn_r > 0), "d_lapse does not point outward (dN/dr > 0)")
        if "adm_mass_surface" in metric.globals:
            ck.close("star_adm_mass", abs(float(metric.globals["adm_mass_surface"])
                                          / star.adm_mass - 1), tol["star_adm_mass"],
                     "globals['adm_mass_surface'] differs from the star's ADM mass")
    _check_round_trip(ck, solver, metric, pts)
    if is_cf:
        too_many = Layout(bodies=tuple(Body(center=np.array([4.0 * k * star.radius, 0, 0]),
                                            surface_radius=star.radius,
                                            support_radius=star.radius)
                                       for k in range(cls.max_bodies + 1)), symmetry=symmetry)
        try:
            _fresh(solver).solve(_exact_sampler(star), star.eos, too_many)
        except SceneError:
            pass
        except Exception as exc:  # noqa: BLE001 - reported, whatever it is
            ck.fail(f"a layout of {cls.max_bodies + 1} bodies is not refused with a "
                    f"SceneError (max_bodies = {cls.max_bodies})",
                    f"raised {type(exc).__name__}: {exc}")
        else:
            ck.fail(f"a layout of {cls.max_bodies + 1} bodies is not refused with a "
                    f"SceneError (max_bodies = {cls.max_bodies})", "it was solved")
        if cls.max_bodies == 2:
            binary = Layout(bodies=tuple(Body(center=np.array([x, 0.0, 0.0]),
                                              surface_radius=1.0, support_radius=1.0,
                                              axes=np.ones(3)) for x in (-2.5, 2.5)),
                            symmetry="equatorial")
            sets = _fresh(solver).domain_sets(binary)
            ck.require(sets and all(d.body in (0, 1, None) for d in sets),
                       "domain sets of a binary must carry body 0, 1 or None")
            bodies = [d.body for d in sets]
            ck.require(None in bodies or sorted(bodies) == [0, 1],
                       "the domain sets of a binary do not carry both bodies", repr(bodies))
            ck.measured["binary_domain_sets"] = len(sets)
    return ck.measured


# ----------------------------------------------------------------------------------------
# Hydro scheme
# ----------------------------------------------------------------------------------------
#: default tolerances of :func:`check_hydro_scheme`
HYDRO_TOLERANCES: dict[str, float] = {
    "density": 2e-2,          # |rho_* / rho_0 - 1| well inside the lattice
    "weights": 1e-12,         # sample(points, 0.5) vs 0.5 sample(points)
    "interior_force": 1e-6,   # max |a| deep inside / max |a|
    "momentum": 1e-10,        # |sum m a| / sum m |a|
    "virial": 0.35,           # |sum m a.x / (3 P V) - 1|
    "kick_drift": 1e-12,      # kick: / |a dt|; drift: / max |x| (round-off)
    "velocity": 1e-2,         # |v / (u~/h) - 1| inside, small uniform u~ (h = 1.2)
}


def cube_lattice(count: int, spacing: float = 1.0) -> np.ndarray:
    """``count^3`` simple-cubic sites of ``spacing``, centred on the origin."""
    g = (np.arange(count) - 0.5 * (count - 1)) * spacing
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)


def _lattice_state(hydro, eos, x, spacing, rho0, u=None, n_neighbours=None) -> ParticleState:
    n = len(x)
    m = rho0 * spacing**3
    if n_neighbours is None:
        n_neighbours = float(getattr(hydro.options, "n_neighbours", 50.0))
    try:
        h = float(hydro.smoothing_length_for_neighbours(1.0 / spacing**3, n_neighbours))
    except SceneError:
        h = 1.2 * spacing
    # ids deliberately not in position order: storage order and ids are different things
    ids = np.random.default_rng(7).permutation(n).astype(np.int64) + 100
    return ParticleState(ids, x, np.zeros((n, 3)) if u is None else u, np.full(n, m),
                         np.full(n, h), np.full(n, eos.reference_entropy))


def _by_id(state: ParticleState, arr=None):
    order = np.argsort(state.ids, kind="stable")
    return state.ids[order], (None if arr is None else np.asarray(arr)[order])


def check_hydro_scheme(hydro, *, options: dict[str, Any] | None = None,
                       eos: EquationOfState | None = None, count: int = 13,
                       density: float = 1e-3, tolerances: dict[str, float] | None = None
                       ) -> dict[str, Any]:
    """Contract of a hydro-scheme plugin (a class or an instance) in flat space.

    A static ``count^3`` simple-cubic lattice (spacing 1, rest-mass density ``density``;
    smoothing lengths from the scheme's ``smoothing_length_for_neighbours`` if it has
    one, else 1.2 spacings) of a Gamma = 2 polytrope (``eos``; by default ``polytrope``
    k = 100 from the registry: P / rho = 0.1), ids in random order.  Checked:

    * ``state()`` after ``initialize``: the same particles (matched by id), storage order
      consistent with ``positions``; ``prepare`` keeps every particle;
    * ``sample(points)``: shapes, rho_* >= 0, rho_* = density well inside, u~ = 0, rho_* = 0
      far away, linear in the particle weights;
    * ``acceleration(flat)``: (n, 3) finite; ~0 deeper than 5 spacings (where the lattice
      is symmetric); total momentum change sum(m a) = 0 to round-off; the virial
      sum(m a.x) = 3 P V of a free static body (pressure pushes it apart);
    * ``kick`` adds dt a to u~ only, ``drift`` adds dt v to x only; ``velocity`` of a small
      uniform u~ is u~ / h (special relativity, flat space);
    * ``timestep`` positive and finite;
    * ``extra_state``/``restore`` into a new instance: the next step (prepare,
      acceleration, timestep, kick, velocity, drift) is bit-identical.

    Returns the measured errors.
    """
    cls, ck = _begin(hydro, HydroScheme, "hydro")
    hydro = _instance(hydro, HydroScheme, "hydro", options)
    tol = {**HYDRO_TOLERANCES, **(tolerances or {})}
    eos = _eos_for_checks(eos)
    x0 = cube_lattice(count)
    n = len(x0)
    init = _lattice_state(hydro, eos, x0, 1.0, density)
    flat = MetricAtPoints.flat
    hydro.initialize(init.copy(), eos, "none")
    st = hydro.state()
    ck.require(isinstance(st, ParticleState), "state() must return a ParticleState")
    ck.require(st.n == n, "state() after initialize has a different number of particles",
               f"{st.n} vs {n}")
    ids_in, x_in = _by_id(init, init.positions)
    ids_out, x_out = _by_id(st, st.positions)
    ck.require(np.array_equal(ids_in, ids_out), "state() ids differ from the initial ids")
    ck.require(np.array_equal(x_in, x_out), "state() positions (by id) differ from the "
               "initial ones")
    ck.require(np.array_equal(np.asarray(hydro.positions), st.positions),
               "positions and state().positions are not in the same storage order")
    hydro.prepare(flat(n))
    st = hydro.state()
    ck.require(np.array_equal(_by_id(st)[0], ids_in), "prepare() lost or changed particles")
    ck.require(np.array_equal(np.asarray(hydro.positions), st.positions),
               "after prepare(), positions and state() are not in the same storage order")
    ck.require(np.array_equal(_by_id(st, st.positions)[1], x_in),
               "prepare() moved particles")
    # matter sampling
    inner = cube_lattice(4, 0.7) + 0.13
    far = np.array([[0.0, 0.0, 10.0 * count], [5.0 * count, 0.0, 0.0]])
    pts = np.concatenate([inner, far])
    smp = hydro.sample(pts)
    ck.require(isinstance(smp, MatterSample), "sample() must return a MatterSample")
    rs = ck.shape(smp.rho_star, (len(pts),), "sample().rho_star")
    ck.shape(smp.entropy, (len(pts),), "sample().entropy")
    us = ck.shape(smp.u_tilde, (len(pts), 3), "sample().u_tilde")
    ck.require(np.all(rs >= 0), "sample() gives a negative rho_*")
    ck.close("density", np.max(np.abs(rs[:len(inner)] / density - 1)), tol["density"],
             f"sample() rho_* inside a uniform lattice is not the density {density:g}")
    ck.require(np.all(rs[len(inner):] == 0), "sample() gives rho_* > 0 far from every particle")
    ck.require(np.all(us == 0), "sample() of particles at rest gives u~ != 0")
    np.testing.assert_allclose(smp.entropy[:len(inner)], eos.reference_entropy, rtol=1e-12,
                               err_msg=f"hydro {_label(cls)}: sample() entropy of a uniform "
                               f"lattice is not its label")
    half = hydro.sample(pts, 0.5 * np.ones(n))
    ck.close("weights", np.max(np.abs(half.rho_star - 0.5 * rs)) / density, tol["weights"],
             "sample(points, weights) is not linear in the weights")
    # forces in flat space
    acc = ck.shape(hydro.acceleration(flat(n)), (n, 3), "acceleration(flat metric)")
    st = hydro.state()
    x = st.positions
    m = st.masses
    amax = float(np.max(np.linalg.norm(acc, axis=1)))
    ck.require(amax > 0, "acceleration of a free static body with pressure is zero")
    deep = np.max(np.abs(x), axis=1) <= 0.5 * (count - 1) - 5.0
    ck.require(np.any(deep), f"count = {count} leaves no particle 5 spacings inside")
    ck.close("interior_force", np.max(np.linalg.norm(acc[deep], axis=1)) / amax,
             tol["interior_force"], "acceleration inside a uniform static lattice is not 0")
    ck.close("momentum", np.linalg.norm(np.sum(m[:, None] * acc, axis=0))
             / np.sum(m * np.linalg.norm(acc, axis=1)), tol["momentum"],
             "total momentum is not conserved: sum(m a) != 0")
    p0 = float(eos.cold(np.array([density])).pressure[0])
    virial = float(np.sum(m * np.einsum("ai,ai->a", acc, x))) / (3 * p0 * n)
    ck.measured["virial_ratio"] = virial
    ck.close("virial", abs(virial - 1), tol["virial"], "sum(m a.x) of a free static body "
             "is not 3 P V (pressure must push it apart)")
    dt = hydro.timestep(flat(n))
    ck.require(np.isfinite(dt) and dt > 0, "timestep() is not positive and finite", repr(dt))
    ck.measured["timestep"] = float(dt)
    # kick / drift / velocity
    rng = np.random.default_rng(3)
    a_test = 1e-3 * rng.normal(size=(n, 3))
    v_test = 1e-3 * rng.normal(size=(n, 3))
    before = hydro.state()
    hydro.kick(0.5, a_test)
    after = hydro.state()
    ck.close("kick", np.max(np.abs(after.u_tilde - before.u_tilde - 0.5 * a_test)) / 1e-3,
             tol["kick_drift"], "kick(dt, a) does not add dt a to u~ (storage order)")
    ck.require(np.array_equal(after.positions, before.positions), "kick() moved particles")
    hydro.drift(0.5, v_test)
    moved = hydro.state()
    ck.close("drift", np.max(np.abs(moved.positions - (before.positions + 0.5 * v_test)))
             / np.max(np.abs(before.positions)), tol["kick_drift"],
             "drift(dt, v) does not add dt v to x (storage order)")
    ck.require(np.array_equal(moved.u_tilde, after.u_tilde), "drift() changed u~")
    ck.require(np.array_equal(moved.masses, before.masses) and
               np.array_equal(moved.ids, before.ids), "kick()/drift() changed masses or ids")
    # predictions are provisional: kick and drift commit from the committed state
    hydro.prepare(flat(n))
    base = hydro.state()
    hydro.predict_momenta(0.25, v_test)
    pred = hydro.state()
    ck.close("predict_momenta", np.max(np.abs(pred.u_tilde - base.u_tilde - 0.25 * v_test))
             / 1e-3, tol["kick_drift"], "predict_momenta(dt, a) does not give u~ + dt a")
    hydro.kick(0.5, a_test)
    ck.close("kick after predict", np.max(np.abs(hydro.state().u_tilde - base.u_tilde
                                                 - 0.5 * a_test)) / 1e-3, tol["kick_drift"],
             "kick() after predict_momenta() does not start from the committed u~")
    hydro.predict_positions(0.25, a_test)
    ck.close("predict_positions", np.max(np.abs(np.asarray(hydro.positions) - base.positions
                                                - 0.25 * a_test))
             / np.max(np.abs(base.positions)), tol["kick_drift"],
             "predict_positions(dt, v) does not give x + dt v")
    order = hydro.prepare(flat(n))
    seen = hydro.state()
    perm = np.arange(n) if order is None else np.asarray(order)
    ck.require(np.array_equal(seen.ids, base.ids[perm]),
               "prepare() must return the permutation it applied (new = old[order])")
    hydro.drift(0.5, v_test[perm])
    ck.close("drift after predict", np.max(np.abs(hydro.state().positions
                                                  - (base.positions + 0.5 * v_test)[perm]))
             / np.max(np.abs(base.positions)), tol["kick_drift"],
             "drift() after predict_positions() does not start from the committed x")
    # velocity of a small uniform u~ (a fresh instance)
    u_small = np.tile([1e-3, -5e-4, 2e-4], (n, 1))
    mover = _fresh(hydro)
    mover.initialize(_lattice_state(hydro, eos, x0, 1.0, density, u=u_small), eos, "none")
    mover.prepare(flat(n))
    v = ck.shape(mover.velocity(flat(n)), (n, 3), "velocity(flat metric)")
    xs = mover.state().positions
    deep_v = np.max(np.abs(xs), axis=1) <= 0.5 * (count - 1) - 5.0
    h0 = float(eos.cold(np.array([density])).enthalpy[0])
    ck.close("velocity", np.max(np.abs(v[deep_v] * h0 / u_small[deep_v] - 1)),
             tol["velocity"], "velocity of a small uniform u~ is not u~ / h (Eq. 40, flat)")
    # restore: bit-identical continuation
    runner = _fresh(hydro)
    runner.initialize(_lattice_state(hydro, eos, x0, 1.0, density, u=u_small), eos, "none")
    _hydro_step(runner, n)
    saved, extra = runner.state().copy(), {k: np.array(v, copy=True)
                                           for k, v in runner.extra_state().items()}
    ck.require(isinstance(extra, dict), "extra_state() must be a dict of arrays")
    twin = _fresh(hydro)
    twin.restore(saved, extra, eos, "none")
    ra, rb = _hydro_step(runner, n), _hydro_step(twin, n)
    sa, sb = runner.state(), twin.state()
    ia, ib = np.argsort(sa.ids), np.argsort(sb.ids)
    ck.require(ra[1] == rb[1], "restore(): the time step after a restore differs",
               f"{ra[1]!r} vs {rb[1]!r}")
    ck.require(np.array_equal(ra[0][ia], rb[0][ib]),
               "restore(): the acceleration after a restore is not bit-identical")
    for f in dataclasses.fields(ParticleState):
        ck.require(np.array_equal(getattr(sa, f.name)[ia], getattr(sb, f.name)[ib]),
                   f"restore(): {f.name} after a step from a restore is not bit-identical")
    return ck.measured


def _hydro_step(hydro, n):
    """One step in the core's order, flat space; returns (acceleration, dt)."""
    flat = MetricAtPoints.flat(n)
    hydro.prepare(flat)
    acc = hydro.acceleration(flat)
    dt = float(hydro.timestep(flat))
    dt = min(dt, 1.0)
    hydro.kick(dt, acc)
    hydro.drift(dt, hydro.velocity(flat))
    return np.array(acc), dt


# ----------------------------------------------------------------------------------------
# Back-reaction
# ----------------------------------------------------------------------------------------
#: default tolerances of :func:`check_backreaction`
BACKREACTION_TOLERANCES: dict[str, float] = {
    "power": 5e-2,   # |sum m v.a / (-(16/5) omega^4 |dQ/dt|^2) - 1|, rigid Newtonian bar
    "torque": 5e-2,  # |torque_z omega / power - 1|
}


class _FlatMetric(Metric):
    """Minkowski space (the back-reaction check's metric; globals of a flat solve)."""

    def __init__(self):
        self.record = SolveRecord(formulation="flat")
        self.globals = {"adm_mass_surface": 0.0, "adm_mass_rho2": 0.0,
                        "angular_momentum_surface": np.zeros(3), "linear_momentum": np.zeros(3),
                        "rho2_moment": np.zeros((3, 3))}

    def at(self, points):
        return MetricAtPoints.flat(len(np.asarray(points).reshape(-1, 3)))


def _quadrupole_rate(m, x, v):
    """d/dt of the trace-free sum m (x x - r^2/3)."""
    q1 = np.einsum("a,ai,aj->ij", m, v, x)
    q1 = q1 + q1.T
    return q1 - np.trace(q1) / 3.0 * np.eye(3)


def check_backreaction(backreaction, *, options: dict[str, Any] | None = None,
                       radiates: bool | None = None, hydro=None,
                       eos: EquationOfState | None = None, omega: float = 2e-3,
                       tolerances: dict[str, float] | None = None) -> dict[str, Any]:
    """Contract of a back-reaction plugin (a class or an instance).

    The setting: a Newtonian bar (a 12 x 4 x 4 cubic lattice of density 1e-6, P / rho =
    1e-4) rotating rigidly with ``omega`` about z, in the hydro scheme ``hydro`` (an
    instance or class; by default ``sph`` from the registry), prepared in flat space, the
    flat metric.  Checked:

    * ``acceleration(t, hydro, metric, metric_at)`` returns a
      :class:`~cfframe.records.BackReactionResult` of an (n, 3) finite acceleration, a
      dict record;
    * ``radiates=True``: the power ``sum m v.a`` is the quadrupole-formula loss
      ``-(1/5) Q^(3):Q^(3) = -(16/5) omega^4 |dQ/dt|^2`` of the rigid bar (dQ/dt from the
      particles), negative, and the torque is ``power / omega``; ``radiates=False``: the
      acceleration is zero; None: only the generic properties;
    * ``extra_state`` / ``restore`` into a new instance gives the same acceleration.

    Returns the measured errors.
    """
    cls, ck = _begin(backreaction, BackReaction, "backreaction")
    br = _instance(backreaction, BackReaction, "backreaction", options)
    tol = {**BACKREACTION_TOLERANCES, **(tolerances or {})}
    eos = _eos_for_checks(eos, k=100.0)
    if hydro is None:
        hydro = registry.create("hydro", "sph")
    elif isinstance(hydro, type):
        hydro = hydro()
    else:
        hydro = _fresh(hydro)
    rho0 = 1e-6
    g = [(np.arange(c) - 0.5 * (c - 1)) for c in (12, 4, 4)]
    x = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3)
    rot = np.array([[math.cos(0.4), -math.sin(0.4), 0], [math.sin(0.4), math.cos(0.4), 0],
                    [0, 0, 1]])
    x = x @ rot.T                                    # the bar at an angle to the axes
    n = len(x)
    h0 = float(eos.cold(np.array([rho0])).enthalpy[0])
    vel = omega * np.stack([-x[:, 1], x[:, 0], np.zeros(n)], axis=1)
    hydro.initialize(_lattice_state(hydro, eos, x, 1.0, rho0, u=h0 * vel), eos, "none")
    flat = MetricAtPoints.flat(n)
    hydro.prepare(flat)
    metric = _FlatMetric()
    res = br.acceleration(0.0, hydro, metric, flat)
    ck.require(isinstance(res, BackReactionResult),
               "acceleration() must return a BackReactionResult")
    a = ck.shape(res.acceleration, (n, 3), "BackReactionResult.acceleration")
    ck.require(isinstance(res.record, dict), "BackReactionResult.record must be a dict")
    st = hydro.state()
    v = np.asarray(hydro.velocity(flat))
    power = float(np.sum(st.masses * np.einsum("ai,ai->a", v, a)))
    torque = np.einsum("a,ai->i", st.masses, np.cross(st.positions, a))
    ck.measured["power_value"] = power
    if radiates is False:
        ck.require(np.all(a == 0), "a back-reaction declared non-radiating gives a != 0")
    elif radiates:
        q1 = _quadrupole_rate(st.masses, st.positions, v)
        loss = (16.0 / 5.0) * omega**4 * float(np.sum(q1 * q1))
        ck.measured["quadrupole_loss"] = loss
        ck.require(power < 0, "the radiation reaction adds energy (sum m v.a > 0)",
                   f"power {power:.4g}, quadrupole formula {-loss:.4g}")
        ck.close("power", abs(power / -loss - 1), tol["power"],
                 "power sum m v.a differs from the quadrupole formula -(1/5) Q'''.Q'''")
        ck.close("torque", abs(torque[2] * omega / power - 1), tol["torque"],
                 "torque z-component is not power / omega (rigid rotation)")
    # restore into a new instance: the same acceleration
    extra = {k: np.array(val, copy=True) for k, val in br.extra_state().items()}
    twin = _fresh(br)
    twin.restore(extra)
    res1 = br.acceleration(1.0, hydro, metric, flat)
    res2 = twin.acceleration(1.0, hydro, metric, flat)
    ck.require(np.array_equal(np.asarray(res1.acceleration), np.asarray(res2.acceleration)),
               "restore(extra_state()) does not continue bit-identically")
    return ck.measured


# ----------------------------------------------------------------------------------------
# by registry name
# ----------------------------------------------------------------------------------------
def check_plugin(kind: str, name: str, **kwargs) -> dict[str, Any] | None:
    """Run the check of seam ``kind`` on the installed plugin ``name``.

    ``kwargs`` go to the check (``options=``, ``tolerances=``, ...); an EOS is checked with
    default options on ``rho`` (default: 50 densities from 1e-8 to 1e-2).
    """
    if kind == "eos":
        rho = kwargs.pop("rho", np.geomspace(1e-8, 1e-2, 50))
        eos = registry.create("eos", name, kwargs.pop("options", None))
        check_options(type(eos), "eos")
        check_eos(eos, rho, **kwargs)
        return None
    checks = {"field_solver": check_field_solver, "hydro": check_hydro_scheme,
              "backreaction": check_backreaction}
    if kind not in checks:
        raise ValueError(f"unknown component kind {kind!r}; valid: eos, {', '.join(checks)}")
    return checks[kind](registry.load(kind, name), **kwargs)
