"""Initial-data builders found by entry point (group ``cfframe.initial_data``): built-ins
through cfframe's own entry points, third-party ones through theirs, listed with their
distribution, the scene's components handed to the builder, one-line unknown-kind errors."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest
from conftest import STANDIN_SCENE, make_distribution

from cfframe import registry
from cfframe.errors import PluginNotFoundError, SceneError
from cfframe.initial_data import registry as idreg
from cfframe.scene import loads_scene

BUILTINS = {"snapshot", "tov", "dust_ball"}

RECORDING_PLUGIN = textwrap.dedent('''\
    """A third-party initial-data plugin that records what its builder is given."""
    from dataclasses import dataclass

    import numpy as np

    from cfframe.initial_data.registry import InitialData, initial_data_builder
    from cfframe.interfaces import ParticleState
    from cfframe.options import option

    SEEN = []


    @dataclass(frozen=True)
    class RecordingOptions:
        particles: int = option(20, "number of particles", min=1)


    @initial_data_builder(Options=RecordingOptions)
    def build_recording(options, components):
        """Particles on a line, at rest (records its arguments)."""
        SEEN.append((options, components))
        n = options.particles
        x = np.zeros((n, 3))
        x[:, 0] = np.linspace(-1.0, 1.0, n)
        x[:, 2] = 0.1
        state = ParticleState(np.arange(n), x, np.zeros((n, 3)), np.full(n, 1.0 / n),
                              np.full(n, 0.3), np.full(n, components.eos.reference_entropy))
        return InitialData(state=state, info={"particles": n})


    def not_a_builder():
        return None
    not_a_builder.Options = 42
    ''')


@pytest.fixture
def recording(tmp_path, monkeypatch, standin):
    site = tmp_path / "rec-site"
    site.mkdir()
    (site / "idata_recording.py").write_text(RECORDING_PLUGIN)
    make_distribution(site, "cfframe-recording", {"cfframe.initial_data": {
        "recording": "idata_recording:build_recording",
        "broken": "idata_recording:not_a_builder"}}, version="2.3.4")
    monkeypatch.syspath_prepend(str(site))
    registry.reset_caches()
    import idata_recording

    idata_recording.SEEN.clear()
    env = dict(standin["env"])
    env["PYTHONPATH"] = f"{site}:{env['PYTHONPATH']}"
    yield {"module": idata_recording, "env": env}
    registry.reset_caches()
    sys.modules.pop("idata_recording", None)


def test_builtins_come_through_entry_points():
    infos = {i.name: i for i in registry.plugin_info("initial_data")}
    assert BUILTINS <= set(infos)
    for name in BUILTINS:
        assert infos[name].group == "cfframe.initial_data"
        assert infos[name].distribution == "cfframe"
        assert infos[name].value.startswith("cfframe.initial_data.builders:")
        b = idreg.get(name)
        assert b.origin == f"cfframe.initial_data:{name} -> {infos[name].value}"
        assert b.doc and b.Options.__name__.endswith("Options")
    # nothing built in is registered in-process: the only way in is the entry point
    assert not BUILTINS & set(idreg._REGISTRY)
    assert BUILTINS <= set(registry.available("initial_data"))


def test_unknown_kind_is_one_line_naming_the_valid_kinds(standin):
    with pytest.raises(PluginNotFoundError) as exc:
        idreg.get("tvo")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith("[initial_data] kind = 'tvo': unknown; valid kinds: ")
    assert all(k in msg for k in BUILTINS)
    with pytest.raises(SceneError, match=r"^\[initial_data\] kind = 'tvo': unknown; valid "
                                         r"kinds: .*dust_ball.*snapshot.*tov"):
        loads_scene(STANDIN_SCENE.replace('kind = "cloud"', 'kind = "tvo"'))


def test_third_party_builder_is_found_listed_and_given_the_components(recording, tmp_path):
    from cfframe.evolve import Run

    info = {i.name: i for i in registry.plugin_info("initial_data")}
    assert info["recording"].distribution == "cfframe-recording"
    assert info["recording"].version == "2.3.4"
    sc = loads_scene(STANDIN_SCENE.replace('kind = "cloud"\nparticles = 40',
                                           'kind = "recording"\nparticles = 12')
                     .replace('t_end = 2.0', 't_end = 2.0\nsymmetry = "equatorial"'))
    assert sc.initial_data.kind == "recording" and sc.initial_data.options.particles == 12
    run = Run(sc, tmp_path / "out", quiet=True)
    run.setup()
    (options, comps), = recording["module"].SEEN
    assert options.particles == 12
    assert isinstance(comps, idreg.SceneComponents)
    assert comps.eos is run.eos and comps.hydro is run.hydro
    assert comps.field_solver is run.solver and comps.backreaction is run.backreaction
    assert comps.symmetry == "equatorial"
    assert comps.hydro.entry_point_name == "standin"
    assert len(run.hydro.positions) == 12


def test_entry_point_that_is_not_a_builder_is_refused(recording):
    with pytest.raises(TypeError, match=r"entry point cfframe.initial_data:broken -> "
                                        r"idata_recording:not_a_builder is not an "
                                        r"initial-data builder"):
        idreg.get("broken")


def test_in_process_registration_shadows_and_lists(standin):
    assert "cloud" in idreg.kinds()          # conftest's register_cloud()
    assert idreg.get("cloud").origin == "in-process"


def test_cli_plugins_lists_initial_data_and_analyses(recording):
    proc = subprocess.run([sys.executable, "-m", "cfframe.cli", "plugins", "--json"],
                          capture_output=True, text=True, env=recording["env"], timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = {(r["group"], r["name"]): r for r in json.loads(proc.stdout)}
    for name in BUILTINS:
        assert rows[("cfframe.initial_data", name)]["distribution"] == "cfframe"
    for name in ("tov_star", "dust_collapse"):
        assert rows[("cfframe.analyses", name)]["distribution"] == "cfframe"
    assert rows[("cfframe.initial_data", "recording")]["version"] == "2.3.4"
    proc = subprocess.run([sys.executable, "-m", "cfframe.cli", "plugins"],
                          capture_output=True, text=True, env=recording["env"], timeout=120)
    assert "cfframe.initial_data" in proc.stdout and "cfframe.analyses" in proc.stdout
