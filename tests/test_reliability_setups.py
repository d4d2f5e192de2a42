"""Set-ups that validate but cannot mean what they say, and refusals that agree with the
docs (issue 18): one rule, one message each."""

import copy
import os
import subprocess
import sys

import pytest
import tomllib
from forming_scenes import compaction_scene

from wcm_core import SceneError, Simulation

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
KIT = {"law": "kit-exponential", "phi_ref": 0.12, "strain": "nominal"}


def test_two_tools_same_side_nothing_under():
    sc = compaction_scene(KIT)
    sc["tools"][1]["side"] = "top"
    sc["tools"][1]["point"] = [0.0, 0.0, 3.0]     # above the punch: no penetration
    with pytest.raises(SceneError, match="all press from the same side") as e:
        Simulation(sc)
    assert e.value.keys == ["tools"]
    sc["boundary"].append({"region": "bottom", "pin": ["z"]})    # now held below: runs
    Simulation(sc).close()


def test_tool_travel_through_the_stack():
    with pytest.raises(SceneError, match=r"travel 3 mm into the stack .* only 2.4 mm") as e:
        Simulation(compaction_scene(KIT, travel=3.0))
    assert e.value.keys == ["tools[0].displacement"]
    Simulation(compaction_scene(KIT, travel=2.0)).close()      # less than 2.4 mm: runs


def test_velocity_tools_closing_from_both_sides():
    sc = compaction_scene(KIT)
    sc["tools"][0].pop("displacement")
    sc["tools"][0]["velocity"] = [0.0, 0.0, -1.0]          # 1 mm down in 1 s
    sc["tools"][1]["velocity"] = [[0.0, [0.0, 0.0, 0.0]], [1.0, [0.0, 0.0, 3.0]]]  # 1.5 mm up
    with pytest.raises(SceneError, match=r"'punch' and 'plate' travel 2.5 mm"):
        Simulation(sc)


def test_phi_ref_above_start_content_warns():
    sc = compaction_scene({**KIT, "phi_ref": 0.5}, phi0=0.42)
    with pytest.warns(UserWarning, match=r"materials.ply.compaction.phi_ref = 0.5 is above "
                                         r"the start fiber volume content"):
        sim = Simulation(sc)
    assert any("phi_ref" in w for w in sim.summary()["warnings"])
    sim.close()


def force_column(scheme, integrator="explicit"):
    """The Terzaghi column upside down: vent at the bottom, a press on top."""
    with open(os.path.join(ROOT, "examples", "terzaghi.toml"), "rb") as fh:
        sc = tomllib.load(fh)
    sc["boundary"] = [b for b in sc["boundary"] if b["region"] != "top"]
    sc["tools"] = [{"name": "press", "side": "top", "force": 0.002, "mass": 1e-6}]
    sc["flow"]["vents"] = ["bottom"]
    sc["forming"]["integrator"] = integrator
    if integrator == "implicit":
        sc["forming"] = {"integrator": "implicit"}
    sc["coupling"] = {"scheme": scheme}
    sc["output"] = {"vtu": False, "plots": False}
    sc.pop("study")
    return sc


MONO = 'use coupling.scheme = "monolithic" with forming.integrator = "implicit"'


@pytest.mark.parametrize("scheme", ["weak", "strong"])
def test_force_tool_refused_outside_monolithic(scheme):
    with pytest.raises(SceneError, match="force-controlled tool") as e:
        Simulation(force_column(scheme))
    assert e.value.keys == ["tools[0].force"] and MONO in str(e.value)


def test_monolithic_explicit_force_tool_names_the_integrator():
    with pytest.raises(SceneError) as e:
        Simulation(force_column("monolithic"))
    msg = str(e.value)
    assert e.value.keys == ["tools[0].force"]
    assert 'use forming.integrator = "implicit"' in msg and "coupling.scheme" not in msg


def test_none_with_both_submodels_lists_every_coupling():
    sc = copy.deepcopy(force_column("none"))
    sc.pop("tools")
    with pytest.raises(SceneError, match="'weak', 'strong' or 'monolithic'"):
        Simulation(sc)


def test_cold_numba_cache_detected(tmp_path):
    code = ("import wcm_core.plugins as p; p.load_plugins(); "
            "from wcm_core.plugins import submodels; from wcm_core.jitcache import "
            "cold_packages; print(cold_packages([submodels.get('forming'), "
            "submodels.get('flow')]))")
    env = {**os.environ, "PYTHONPATH": ROOT, "NUMBA_CACHE_DIR": str(tmp_path / "empty")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.stdout.strip() == "['wcm_flow', 'wcm_forming']", out.stderr
    from wcm_core.jitcache import cold_packages
    from wcm_core.plugins import submodels

    Simulation(compaction_scene(KIT)).close()     # has compiled (or loaded) forming's
    assert cold_packages([submodels.get("forming")]) == []


def test_cli_says_it_compiles(tmp_path, capsys, monkeypatch):
    import wcm_core.jitcache as jc
    from wcm_core.cli import main

    monkeypatch.setattr(jc, "cold_packages", lambda classes: ["wcm_forming"])
    f = tmp_path / "s.toml"
    f.write_text('[time]\nend = 1.0\nstep = 0.5\n[mesh]\nsize = [1.0, 1.0]\n'
                 'elements = [1, 1]\nplies = { count = 1, thickness = 1.0 }\n'
                 '[motion]\nclosing_velocity = 0.1\n')
    assert main(["validate", str(f)]) == 0
    assert "compiling kernels (first run only)… (wcm_forming)" in capsys.readouterr().err
