"""Scene validation: every bad input gives one error that names its key."""

import copy
import math

import pytest

from wcm_core import SceneError, Simulation, load_scene
from wcm_core.schema import Float, History, Section, evaluate_history, validate

BASE = {
    "scene": {"name": "t"},
    "time": {"end": 1.0, "step": 0.5},
    "mesh": {"size": [4.0, 2.0], "elements": [4, 2],
             "plies": {"count": 2, "thickness": 0.5, "angle": [0.0, 90.0]}},
    "toy": {"rate": 0.1},
}


def bad(path, value):
    """BASE with the key at dotted ``path`` set to ``value`` (``DELETE`` removes it)."""
    s = copy.deepcopy(BASE)
    *head, last = path.split(".")
    d = s
    for k in head:
        d = d.setdefault(k, {})
    if value is DELETE:
        del d[last]
    else:
        d[last] = value
    return s


DELETE = object()

CASES = [
    # (dotted path to change, new value, key named in the error, words in the message)
    ("flwo", {"viscosity": 1.0}, "flwo", "unknown key"),
    ("time.ends", 2.0, "time.ends", "unknown key"),
    ("time.end", "1.0", "time.end", "expected a finite number > 0"),
    ("time.step", -0.1, "time.step", "> 0"),
    ("time.step", DELETE, "time.step", "missing required key"),
    ("time.end", math.inf, "time.end", "got inf"),
    ("preform.fiber_volume_content", math.nan, "preform.fiber_volume_content", "got nan"),
    ("preform.fiber_volume_content", 1.2, "preform.fiber_volume_content", "< 1"),
    ("mesh.elements", [4, 2, 1], "mesh.elements", "array of 2"),
    ("mesh.elements", [4, 0], "mesh.elements[1]", ">= 1"),
    ("mesh.plies.count", True, "mesh.plies.count", "expected an integer"),
    ("mesh.plies.angle", [0.0, 45.0, 90.0], "mesh.plies.angle", "plies.count"),
    ("mesh.generator", "gmsh", "mesh.generator", "'stack', 'file'"),
    ("mesh.element_size", 1.0, "mesh.elements", "exactly one of"),
    ("coupling", {"scheme": "strnog"}, "coupling.scheme", "unknown coupling scheme 'strnog'"),
    ("toy.rate", 1.5, "toy.rate", "< 1"),
    ("output.probes", [{"name": "p", "point": [0, 0, 0], "line": [[0, 0, 0], [1, 0, 0]],
                        "fields": ["toy_scalar"]}], "output.probes[0]", "exactly one of"),
    ("output.probes", [{"name": "p", "line": [[0, 0, 0], [1, 0]], "fields": ["toy_scalar"]}],
     "output.probes[0].line[1]", "array of 3"),
    ("scene.name", "", "scene.name", "non-empty string"),
]


@pytest.mark.parametrize("path,value,key,words", CASES, ids=[c[0] + "-" + str(i) for i, c in
                                                              enumerate(CASES)])
def test_bad_input_names_the_key(path, value, key, words):
    with pytest.raises(SceneError) as err:
        load_scene(bad(path, value))
    assert key in err.value.keys, str(err.value)
    msg = str(err.value)
    assert f"scene key '{key}'" in msg and words in msg, msg


def test_valid_scene_gets_defaults():
    s = load_scene(BASE)
    assert s["coupling"]["scheme"] == "none"
    assert s["preform"]["fiber_volume_content"] == 0.5
    assert s["gravity"] is None  # absent: no gravity
    assert s["mesh"]["plies"]["elements_through"] == 1
    assert s["output"]["probes"] == []


def test_several_problems_in_one_error():
    s = bad("time.step", -1.0)
    s["time"]["end"] = "x"
    with pytest.raises(SceneError) as err:
        load_scene(s)
    assert set(err.value.keys) == {"time.step", "time.end"}


def test_regions_checked_against_mesh():
    s = copy.deepcopy(BASE)
    s["mesh"]["orientations"] = [{"region": "ply9", "angle": 0.0}]
    with pytest.raises(SceneError, match=r"mesh.orientations\[0\].region': element set 'ply9' "
                                         r"is not in the mesh; element sets: all, ply1, ply2"):
        Simulation(s)
    s = copy.deepcopy(BASE)
    s["toy"]["regions"] = ["top", "rigth"]
    with pytest.raises(SceneError, match=r"toy.regions\[1\]': region 'rigth' is not in the "
                                         r"mesh; regions: all, back, bottom"):
        Simulation(s)


def test_geometric_set_that_selects_nothing():
    s = copy.deepcopy(BASE)
    s["mesh"]["sets"] = {"hole": {"cylinder": {"center": [50.0, 50.0], "radius": 1.0}}}
    with pytest.raises(SceneError, match="mesh.sets.hole': the set 'hole' selects no nodes"):
        Simulation(s)
    s["mesh"]["sets"] = {"hole": {"cylinder": {"center": [0.0, 0.0], "radius": 1.01}}}
    sim = Simulation(s)
    assert len(sim.mesh.node_sets["hole"]) == 3 * 3  # (0,0),(1,0),(0,1) x 3 z-levels


def test_probe_field_not_provided():
    s = copy.deepcopy(BASE)
    s["output"] = {"probes": [{"name": "p", "point": [1.0, 1.0, 0.5], "fields": ["pressure"]}]}
    with pytest.raises(SceneError, match=r"output.probes\[0\].fields\[0\]': field 'pressure' "
                                         r"is not provided"):
        Simulation(s)


def test_probe_outside_mesh():
    s = copy.deepcopy(BASE)
    s["output"] = {"probes": [{"name": "p", "point": [9.0, 1.0, 0.5], "fields": ["toy_scalar"]}]}
    with pytest.raises(SceneError, match="outside the mesh"):
        Simulation(s)


def test_toml_errors(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[time]\nend = 1.0\nstep = \n")
    with pytest.raises(SceneError, match="is not valid TOML"):
        load_scene(f)
    with pytest.raises(SceneError, match="does not exist"):
        load_scene(tmp_path / "nope.toml")
    f.write_text("[time]\nend = nan\nstep = 0.1\n[mesh]\nsize=[1.0,1.0]\nelements=[1,1]\n"
                 "plies={count=1, thickness=1.0}\n")
    with pytest.raises(SceneError, match="scene key 'time.end'"):
        load_scene(f)


def test_history_key():
    s = Section({"v": History(3, doc="velocity history")})
    with pytest.raises(SceneError, match="history times must increase strictly"):
        validate(s, {"v": [[0.0, [0, 0, 1]], [0.0, [0, 0, 2]]]})
    with pytest.raises(SceneError, match="scene key 'v'"):
        validate(s, {"v": [0, 0]})
    h = validate(s, {"v": [[0.0, [0, 0, 0]], [2.0, [0, 0, -2]]]})["v"]
    assert list(evaluate_history(h, 0.5)) == [0, 0, -0.5]
    assert list(evaluate_history(h, 5.0)) == [0, 0, -2]  # held after the table
    assert evaluate_history(validate(Section({"v": History(1)}), {"v": 3.0})["v"], 1.0) == 3.0


def test_float_ranges_documented():
    f = Float(doc="viscosity", units="MPa·s", gt=0)
    assert f.describe() == "number > 0"


def test_a_scene_for_a_given_mesh_has_no_mesh_section():
    base = {"time": {"end": 1.0, "step": 1.0}, "motion": {"closing_velocity": 0.1}}
    assert load_scene(base, external_mesh=True)["mesh"] is None
    with pytest.raises(SceneError, match="scene key 'mesh.size': required"):
        load_scene(base)
    with pytest.raises(SceneError) as err:
        load_scene({**base, "mesh": {"generator": "file", "file": "x.msh"}},
                   external_mesh=True)
    assert err.value.keys == ["mesh"]
