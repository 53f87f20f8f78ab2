"""Scene analyses found by entry point (group ``cfframe.analyses``), like the four seams."""

from __future__ import annotations

import pytest
from conftest import STANDIN_SCENE, make_distribution

from cfframe import registry
from cfframe.analyses import DustCollapseAnalysis, TOVStarAnalysis
from cfframe.analyses import base as analysis
from cfframe.analyses.binary_orbit import BinaryOrbitAnalysis
from cfframe.errors import PluginNotFoundError, SceneError
from cfframe.scene import loads_scene

BUILTINS = {"tov_star": TOVStarAnalysis, "dust_collapse": DustCollapseAnalysis,
            "binary_orbit": BinaryOrbitAnalysis}


def test_builtins_come_through_entry_points():
    infos = {i.name: i for i in registry.plugin_info("analysis")}
    for name, cls in BUILTINS.items():
        assert infos[name].group == "cfframe.analyses"
        assert infos[name].distribution == "cfframe"
        assert analysis.get_analysis(name) is cls
    assert not set(BUILTINS) & set(analysis._REGISTRY)
    assert set(BUILTINS) <= set(analysis.analysis_kinds())
    assert analysis.analyses()["tov_star"] is TOVStarAnalysis


def test_unknown_kind_is_one_line_naming_the_valid_kinds(standin):
    with pytest.raises(PluginNotFoundError,
                       match=r"^\[analysis\] kind = 'tov_sta': unknown; "
                             r"valid kinds: binary_orbit, dust_collapse, tov_star"):
        analysis.get_analysis("tov_sta")
    with pytest.raises(SceneError, match=r"^\[analysis\] kind = 'nope': unknown; valid "
                                         r"kinds: .*dust_collapse.*tov_star"):
        loads_scene(STANDIN_SCENE + '\n[analysis]\nkind = "nope"\n')


def test_third_party_analysis_by_entry_point(tmp_path, monkeypatch, standin):
    site = tmp_path / "an-site"
    site.mkdir()
    (site / "an_plugin.py").write_text(
        "from cfframe.analyses import Analysis\n\n"
        "class Counting(Analysis):\n"
        "    def finish(self, run):\n"
        "        return {'counted': 1.0}\n\n"
        "class NotOne:\n    pass\n")
    make_distribution(site, "cfframe-an", {"cfframe.analyses": {
        "counting": "an_plugin:Counting", "bad": "an_plugin:NotOne"}})
    monkeypatch.syspath_prepend(str(site))
    registry.reset_caches()
    try:
        sc = loads_scene(STANDIN_SCENE + '\n[analysis]\nkind = "counting"\n')
        assert sc.analysis.kind == "counting"
        assert analysis.get_analysis("counting").__name__ == "Counting"
        with pytest.raises(TypeError, match="an_plugin:NotOne is not an"):
            analysis.get_analysis("bad")
    finally:
        registry.reset_caches()
