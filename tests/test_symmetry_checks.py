"""Initial data against the declared symmetry (cfframe.initial_data.symmetry, issue 14 item 7).

A scene whose initial data break ``[run] symmetry`` ends with exit 2 and one line naming
the particle (or moment) and the property: rotation, an off-centre or anisotropic body,
or a non-spherical metric under "spherical"; a z < 0 particle or a metric that is not
reflection-even under "equatorial".  The built-in scenes' initial data pass.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

import numpy as np
import pytest

from cfframe.errors import SceneError
from cfframe.initial_data.lattice import hcp_points
from cfframe.initial_data.metric import spherical_metric
from cfframe.initial_data.registry import InitialData, register
from cfframe.initial_data.symmetry import check_symmetry
from cfframe.interfaces import MetricAtPoints, ParticleState
from cfframe.options import option


def hcp_ball(n=400, radius=5.0, half=True, stretch=(1.0, 1.0, 1.0)):
    """Particles of a uniform ball on an HCP lattice (the z >= 0 half if ``half``), at rest."""
    vol = 4.0 / 3.0 * np.pi * radius ** 3 / (2.0 if half else 1.0)
    sp = (vol / n * np.sqrt(2.0)) ** (1.0 / 3.0)
    x = hcp_points(sp, [-radius - sp] * 2 + [0.0 if half else -radius - sp],
                   [radius + sp] * 3)
    x = x[np.linalg.norm(x, axis=1) <= radius] * np.asarray(stretch)
    k = len(x)
    return ParticleState(np.arange(k) + 100, x, np.zeros((k, 3)), np.full(k, 1.0 / k),
                         np.full(k, 1.3 * sp), np.ones(k))


def spun(state, omega=0.01):
    s = state.copy()
    s.u_tilde = np.cross([0.0, 0.0, omega], s.positions)
    return s


def _profile(r):
    r = np.asarray(r, dtype=float)
    return {"lapse": 1.0 - 0.5 / (1.0 + r ** 2), "conformal_factor": 1.0 + 0.5 / (1.0 + r ** 2),
            "d_lapse": r / (1.0 + r ** 2) ** 2, "d_conformal_factor": -r / (1.0 + r ** 2) ** 2}


# ------------------------------------------------------------------- spherical
def test_a_star_at_rest_at_the_origin_passes_every_symmetry():
    s = hcp_ball()
    for sym in ("none", "equatorial", "spherical"):
        check_symmetry(s, sym, spherical_metric(_profile))


def test_rotation_under_spherical_names_the_particle_and_the_property():
    s = spun(hcp_ball())
    with pytest.raises(SceneError) as exc:
        check_symmetry(s, "spherical")
    msg = str(exc.value)
    assert "\n" not in msg and "symmetry = 'spherical'" in msg
    assert "non-radial u~" in msg and "no frame dragging, J = 0" in msg
    pid = int(msg.split("particle id ")[1].split()[0])
    i = int(np.flatnonzero(s.ids == pid)[0])
    r = np.linalg.norm(s.positions, axis=1)
    assert r[i] > 0.5 * r.max()  # the worst offender: on the outside, near the equator
    # the same rotating star is fine where rotation is represented
    check_symmetry(s, "equatorial")
    check_symmetry(s, "none")


def test_radial_flow_and_round_off_pass_under_spherical():
    s = hcp_ball()
    s.u_tilde = -0.05 * s.positions  # collapse: radial
    check_symmetry(s, "spherical")
    s.u_tilde = s.u_tilde + 1e-12 * np.cross([0.0, 0.0, 1.0], s.positions)  # round-off
    check_symmetry(s, "spherical")
    s.u_tilde = s.u_tilde + 1e-4 * np.cross([0.0, 0.0, 1.0], s.positions)  # slow rotation
    with pytest.raises(SceneError, match="non-radial"):
        check_symmetry(s, "spherical")


def test_off_centre_and_anisotropic_bodies_under_spherical():
    s = hcp_ball()
    moved = s.copy()
    moved.positions = moved.positions + [0.5, 0.0, 0.0]  # a tenth of the radius
    with pytest.raises(SceneError, match=r"centre of mass \(0\.5, .*off the origin") as exc:
        check_symmetry(moved, "spherical")
    assert "\n" not in str(exc.value)
    check_symmetry(moved, "equatorial")  # an off-centre star is fine in the plane
    flat = hcp_ball(stretch=(1.0, 1.0, 0.85))  # an oblate spheroid, axis ratio 0.85
    with pytest.raises(SceneError, match="anisotropic"):
        check_symmetry(flat, "spherical")
    check_symmetry(flat, "equatorial")


# ------------------------------------------------------------------- mirror
def test_a_particle_below_the_plane_is_refused_under_a_mirror():
    s = hcp_ball()
    s.positions[7, 2] = -0.25
    for sym in ("equatorial", "spherical"):
        with pytest.raises(SceneError, match=rf"particle id {int(s.ids[7])} has z = -0.25 < 0"):
            check_symmetry(s, sym)
    check_symmetry(s, "none")


def _with(metric, **changes):
    def changed(points):
        m = metric(points)
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        values = {f: np.array(getattr(m, f), copy=True) for f in
                  ("lapse", "conformal_factor", "shift", "d_lapse", "d_conformal_factor",
                   "d_shift")}
        for name, fn in changes.items():
            values[name] = values[name] + fn(p)
        return MetricAtPoints(**values)

    return changed


def test_the_initial_metric_must_be_reflection_even():
    s = spun(hcp_ball())
    exact = spherical_metric(_profile)
    # a rotating star's shift: x, y components even in z, z component odd; d_i N^j with
    # the parity of i times that of j
    def drag(p):
        return 1e-3 * np.stack([-p[:, 1], p[:, 0], 1e-2 * p[:, 2]], 1)

    def d_drag(p):
        d = np.zeros((len(p), 3, 3))
        d[:, 1, 0], d[:, 0, 1], d[:, 2, 2] = -1e-3, 1e-3, 1e-5
        return d

    good = _with(exact, shift=drag, d_shift=d_drag)
    check_symmetry(s, "equatorial", good)
    cases = {"lapse": _with(exact, lapse=lambda p: 1e-6 * p[:, 2]),
             "shift": _with(exact, shift=lambda p: 1e-6 * np.abs(p)),
             "d_lapse": _with(exact, d_lapse=lambda p: np.tile([0.0, 0.0, 1e-6], (len(p), 1))),
             "d_shift": _with(good, d_shift=lambda p: np.tile(
                 np.array([[0, 0, 1e-6], [0, 0, 0], [0, 0, 0]]), (len(p), 1, 1)))}
    for name, metric in cases.items():
        with pytest.raises(SceneError, match=rf"not mirror-symmetric at particle id \d+: "
                                             rf"{name} at \(x, y, -z\)"):
            check_symmetry(s, "equatorial", metric)


def test_under_spherical_the_metric_must_be_centred_and_radial():
    s = hcp_ball()
    check_symmetry(s, "spherical", spherical_metric(_profile))
    off = spherical_metric(_profile, center=(0.3, 0.0, 0.0))  # mirror-even, off-centre
    check_symmetry(s, "equatorial", off)
    with pytest.raises(SceneError, match="not spherical about the origin.*lapse changes"):
        check_symmetry(s, "spherical", off)
    swirl = _with(spherical_metric(_profile),
                  shift=lambda p: 1e-4 * np.stack([-p[:, 1], p[:, 0], 0 * p[:, 0]], 1))
    check_symmetry(s, "equatorial", swirl)
    with pytest.raises(SceneError, match="shift is not radial"):
        check_symmetry(s, "spherical", swirl)


# ------------------------------------------------------------------- through a run
@dataclass(frozen=True)
class BallOptions:
    omega: float = option(0.0, "angular velocity of a rigid rotation about z")
    below: bool = option(False, "move one particle below the plane z = 0")


def build_ball(options, components):
    """A uniform ball of particles (z >= 0 half), optionally rotating."""
    s = spun(hcp_ball(300), options.omega)
    if options.below:
        s.positions[3, 2] = -0.5
    s.entropy[:] = components.eos.reference_entropy
    return InitialData(state=s)


@pytest.fixture
def ball_kind():
    try:
        register("symmetry_test_ball", Options=BallOptions)(build_ball)
    except ValueError:
        pass
    return "symmetry_test_ball"


SCENE = textwrap.dedent("""\
    [scene]
    name = "ball"
    description = "symmetry check"

    [eos]
    name = "polytrope"
    gamma = 2.0
    k = 100.0

    [hydro]
    name = "sph"

    [field_solver]
    name = "flat"

    [initial_data]
    kind = "symmetry_test_ball"
    {extra}

    [run]
    t_end = 1.0
    max_steps = 1
    symmetry = "{symmetry}"
    figures = false
    """)


@pytest.mark.parametrize("symmetry, extra, message", [
    ("spherical", "omega = 0.01", "non-radial u~"),
    ("equatorial", "below = true", "has z = -0.5 < 0"),
])
def test_a_scene_breaking_its_symmetry_exits_2_with_one_line(ball_kind, tmp_path, capsys,
                                                              symmetry, extra, message):
    from cfframe.cli import main

    scene = tmp_path / "ball.toml"
    scene.write_text(SCENE.format(symmetry=symmetry, extra=extra))
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert f"initial data break [run] symmetry = '{symmetry}'" in err[0] and message in err[0]
    assert not out.exists()  # refused before anything is written


def test_the_same_rotating_ball_runs_under_equatorial_symmetry(ball_kind, tmp_path):
    from cfframe.evolve import Run
    from cfframe.scene import loads_scene

    run = Run(loads_scene(SCENE.format(symmetry="equatorial", extra="omega = 0.01")),
              tmp_path / "out", quiet=True)
    run.setup()  # passes the checks and initialises the particles
    assert len(run.hydro.positions) == len(hcp_ball(300).ids)


# ------------------------------------------------------------------- the built-in scenes
@pytest.mark.parametrize("name", ["ov1", "dc10"])
def test_builtin_scenes_pass_their_symmetry(name):
    """The HCP lattice is not exactly spherical: the quick presets' initial data (and
    their exact metrics) pass the spherical checks with the run's own symmetry."""
    from cfframe.initial_data.registry import SceneComponents, get
    from cfframe.layout import particle_layout
    from cfframe.scene import load_scene

    sc = load_scene(name, (), preset="quick")
    assert sc.run.symmetry == "spherical"
    init = get(sc.initial_data.kind).build(sc.initial_data.options, SceneComponents(
        eos=sc.eos.create(), hydro=sc.hydro.create(), symmetry=sc.run.symmetry))
    assert init.metric is not None
    check_symmetry(init.state, sc.run.symmetry, init.metric)
    st = init.state
    lay = particle_layout(st.positions, st.masses, st.smoothing_length,
                          symmetry=sc.run.symmetry, ids=st.ids)
    assert len(lay.bodies) == 1 and lay.bodies[0].weights is None
