"""Bad input gives one clear error naming the key; run-time failures name the element."""

import copy

import pytest
from forming_scenes import compaction_scene, run_steps

from wcm_core import RunError, SceneError, Simulation

BASE = compaction_scene({"law": "kit-exponential"}, end=0.01, step=0.01)


def scene_with(edit):
    s = copy.deepcopy(BASE)
    edit(s)
    return s


def expect(edit, key, text):
    with pytest.raises(SceneError) as err:
        Simulation(scene_with(edit))
    assert key in err.value.keys, (err.value.keys, str(err.value))
    assert text in str(err.value), str(err.value)
    return err.value


def test_valid_base_scene_runs():
    sim, res = run_steps(copy.deepcopy(BASE))
    assert res.summary["status"] == "completed"
    assert res.summary["active_submodels"] == ["forming"]


def test_non_positive_density():
    expect(lambda s: s["materials"]["ply"].update(density=0.0), "materials.ply.density",
           "> 0")
    expect(lambda s: s["materials"]["ply"].update(density=-1.8e-9), "materials.ply.density",
           "> 0")


def test_non_positive_modulus():
    expect(lambda s: s["materials"]["ply"].update(
        membrane={"law": "linear-elastic", "youngs_modulus": -5.0}),
        "materials.ply.membrane.youngs_modulus", "> 0")
    expect(lambda s: s["materials"]["ply"].update(membrane={"law": "udncf", "E2": 0.0}),
           "materials.ply.membrane.E2", "> 0")
    expect(lambda s: s["materials"]["ply"].update(
        membrane={"law": "orthotropic-elastic", "E1": 10.0, "E2": 1000.0, "nu12": 0.9}),
        "materials.ply.membrane", "positive definite")


def test_compaction_table_not_monotone():
    err = expect(lambda s: s["materials"]["ply"].update(compaction={
        "law": "table", "points": [[0.4, 0.01], [0.5, 0.2], [0.55, 0.15], [0.6, 1.0]]}),
        "materials.ply.compaction.points", "monotone")
    assert "[0.01, 0.2, 0.15, 1.0]" in str(err)
    expect(lambda s: s["materials"]["ply"].update(compaction={
        "law": "table", "points": [[0.4, 0.01], [0.4, 0.2]]}),
        "materials.ply.compaction.points", "increase strictly")


def test_tool_inside_the_stack_at_t0():
    # the punch plane given below the top surface (z = 2.4)
    expect(lambda s: s["tools"][0].update(point=[0.0, 0.0, 2.0], normal=[0.0, 0.0, -1.0]),
           "tools[0]", "inside the stack at t = 0")
    # or moved into it by a displacement history that does not start at zero
    expect(lambda s: s["tools"][0].update(displacement=[[0.0, [0.0, 0.0, -0.3]],
                                                        [1.0, [0.0, 0.0, -0.5]]]),
           "tools[0]", "inside the stack at t = 0")


def test_tool_on_a_region_without_a_direction():
    expect(lambda s: s["tools"][0].update(side="all"), "tools[0].normal", "not a flat side")


def test_region_missing():
    expect(lambda s: s["tools"][0].update(side="roof"), "tools[0].side",
           "region 'roof' is not in the mesh")
    expect(lambda s: s["boundary"].append({"region": "edge", "pin": ["x"]}),
           "boundary[4].region", "region 'edge' is not in the mesh")
    expect(lambda s: s["materials"]["ply"].update(region="ply9"), "materials.ply.region",
           "region 'ply9' is not in the mesh")


def test_other_inconsistencies():
    expect(lambda s: s["materials"]["ply"].update(region="ply1"), "materials",
           "have no material")
    expect(lambda s: s["boundary"].append({"region": "left", "displacement": [0.1, 0, 0],
                                           "components": ["x"]}),
           "boundary[4]", "contradictory")
    def force_without_mass(s):
        del s["tools"][0]["displacement"]
        s["tools"][0]["force"] = 5.0

    expect(force_without_mass, "tools[0].mass", "required for a force-controlled tool")
    expect(lambda s: s["forming"].update(mass_scaling={"type": "uniform"}),
           "forming.mass_scaling.target_dt", "required")
    expect(lambda s: s["materials"]["ply"].update(compaction={"law": "toll"}),
           "materials.ply.compaction.law", "unknown compaction law 'toll'")
    expect(lambda s: s["tools"][0].update(friction={"law": "coulomb", "cofficient": 0.2}),
           "tools[0].friction.cofficient", "unknown key")


def test_inverted_element_is_named():
    """Crushing the stack through itself stops the run, naming the element."""
    def crush(s):
        s["tools"] = []
        s["time"]["end"] = 0.01
        s["boundary"] += [{"region": "bottom", "fix": True},
                          {"region": "top", "displacement": [[0.0, [0, 0, 0]],
                                                             [0.01, [0, 0, -3.0]]],
                           "components": ["z"]}]
    with pytest.raises(RunError, match=r"element \d+ inverted") as err:
        run_steps(scene_with(crush))
    assert "element" in err.value.diagnostic
