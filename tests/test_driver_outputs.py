"""The driver, the writers and the CLI, driven by the test-only submodel 'toy'."""

import copy
import json
import os

import meshio
import numpy as np
import pytest

from wcm_core import FieldRegistry, RunError, SceneError, Simulation, load_scene, run
from wcm_core.cli import main
from wcm_core.mesh import Mesh, stack_mesh
from wcm_core.output import read_csv
from wcm_core.output.probes import Probe

SCENE = """
[scene]
name = "toy"
[time]
end = 1.0
step = 0.1
[mesh]
size = [10.0, 4.0]
elements = [5, 2]
plies = { count = 2, thickness = 0.5, angle = [0.0, 90.0], elements_through = 2 }
[toy]
rate = 0.2
gradient = [1.0, -2.0, 3.0]
c = 0.5
[[output.probes]]
name = "line"
line = [[0.0, 2.0, 0.7], [10.0, 2.0, 0.7]]
n = 11
fields = ["toy_scalar", "displacement", "toy_element"]
times = [0.25, 1.0]
[[output.probes]]
name = "point"
point = [3.3, 1.1, 0.2]
fields = ["toy_scalar"]
"""


@pytest.fixture()
def scene_file(tmp_path):
    f = tmp_path / "toy.toml"
    f.write_text(SCENE)
    return f


def exact(x, t):
    return x @ np.array([1.0, -2.0, 3.0]) + 0.5 * t


@pytest.mark.slow
def test_cli_run_writes_all_outputs(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["validate", str(scene_file)]) == 0
    assert "valid; submodels: toy" in capsys.readouterr().out
    assert main(["run", str(scene_file), "--out", str(out), "--quiet"]) == 0
    names = set(os.listdir(out))
    assert {"summary.json", "history.csv", "history.png", "result.pvd", "vtk", "probes"} <= names
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and s["active_submodels"] == ["toy"]
    assert s["coupling_steps"] == 11  # 10 steps of 0.1 plus the split at the probe time 0.25
    assert s["inputs"]["toy"]["rate"] == 0.2 and s["versions"]["numpy"]
    assert s["fields"]["toy_scalar"]["owner"] == "toy"
    h = read_csv(out / "history.csv")
    assert np.allclose(h["t"], [0, 0.1, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
    assert np.allclose(h["toy.thickness_ratio"], 1 - 0.2 * h["t"])
    # probes: linear field reproduced exactly at the deformed positions of material points
    p = read_csv(out / "probes" / "line.csv")
    assert np.allclose(np.unique(p["t"]), [0.25, 1.0])
    xyz = np.column_stack([p["x"], p["y"], p["z"]])
    assert np.allclose(p["z"], 0.7 * (1 - 0.2 * p["t"]))
    assert np.allclose(p["toy_scalar"], exact(xyz, p["t"]), rtol=0, atol=1e-9)
    assert np.allclose(p["displacement_z"], -0.7 * 0.2 * p["t"])
    assert set(p["toy_element"]) <= set(range(40))
    assert {"line.csv", "point.csv", "line.png", "point.png"} <= set(os.listdir(out / "probes"))
    pt = read_csv(out / "probes" / "point.csv")
    assert len(pt["t"]) == 12  # every coupling step when no times are given
    # ParaView output: one VTU per step on the deformed mesh, collected in result.pvd
    pvd = (out / "result.pvd").read_text()
    assert pvd.count("<DataSet") == 12 and 'timestep="0.25"' in pvd
    last = meshio.read(out / "vtk" / "step_00011.vtu")
    assert np.isclose(last.points[:, 2].max(), 0.8)
    assert np.allclose(last.point_data["toy_scalar"], exact(last.points, 1.0))
    assert "toy_element" in last.cell_data


def perturbed_mesh(seed):
    """A 4 × 3 × 2 stack with its inner nodes moved by up to 0.2 mm, and the generator."""
    rng = np.random.default_rng(seed)
    m0 = stack_mesh((4.0, 3.0), (4, 3), [1.0, 1.0], elements_through=1)
    p = m0.points.copy()
    inner = np.all((p > 1e-9) & (p < [4 - 1e-9, 3 - 1e-9, 2 - 1e-9]), axis=1)
    p[inner] += rng.uniform(-0.2, 0.2, size=(inner.sum(), 3))
    return Mesh(p, m0.cells), rng


def test_probe_reproduces_linear_field_on_distorted_mesh():
    m, rng = perturbed_mesh(0)
    p = m.points
    m.check_jacobians()
    reg = FieldRegistry(m.n_nodes, m.n_elements)
    reg.declare("f", "node", (), "1", "test")
    reg.declare("v", "node", (3,), "1", "test")
    G = np.array([[0.3, -1.0, 2.0], [1.0, 0.0, 0.5], [-2.0, 1.0, 1.0]])
    reg.publish("f", p @ G[0] + 1.5, "test")
    reg.publish("v", p @ G.T, "test")
    pts = rng.uniform([0.1, 0.1, 0.1], [3.9, 2.9, 1.9], size=(50, 3))
    for frame in ("reference", "current"):
        probe = Probe({"name": "r", "point": None, "line": [pts[0].tolist(), pts[1].tolist()],
                       "n": 25, "fields": ["f", "v"], "times": [], "frame": frame}, m)
        a = probe.sample(0.0, reg, m.points)
        xyz = a[:, 1:4]
        assert np.allclose(xyz, probe.xyz, atol=1e-12)
        assert np.allclose(a[:, 4], xyz @ G[0] + 1.5, atol=1e-11)
        assert np.allclose(a[:, 5:8], xyz @ G.T, atol=1e-11)


def test_stepwise_api_read_write_continue(scene_file):
    sim = Simulation(scene_file)
    sim.step()
    assert np.isclose(sim.t, 0.1)
    before = np.array(sim.registry.read("toy_scalar"))
    x = sim.registry.read("coordinates")
    assert np.allclose(before, exact(x, 0.1))
    sim.registry.write("toy_element", np.full(sim.mesh.n_elements, 7.0))
    assert np.all(sim.registry.read("toy_element") == 7.0)
    while not sim.done:
        sim.step()
    res = sim.finish()
    assert res.summary["status"] == "completed" and np.isclose(res.history["t"][-1], 1.0)
    assert np.allclose(res.fields["toy_scalar"], exact(res.fields["coordinates"], 1.0))
    assert set(res.probes) == {"line", "point"} and len(res.probes["line"]["t"]) == 22
    with pytest.raises(RunError, match="finished"):
        sim.step()


def test_failure_stops_with_diagnostic_and_keeps_outputs(scene_file, tmp_path, capsys):
    text = SCENE.replace("c = 0.5", "c = 0.5\nblow_up_at = 0.35")
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "field 'toy_scalar' of 'toy' has 90 non-finite value(s) at t = 0.4 s" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["diagnostic"]["field"] == "toy_scalar"
    h = read_csv(out / "history.csv")
    assert np.allclose(h["t"], [0, 0.1, 0.2, 0.25, 0.3])  # up to the last good step
    assert meshio.read(out / "vtk" / "step_00004.vtu").points.shape == (90, 3)


def test_deterministic(scene_file):
    a = run(scene_file)
    b = run(scene_file)
    for k in a.fields:
        assert np.array_equal(a.fields[k], b.fields[k])
    assert np.array_equal(a.probes["line"]["toy_scalar"], b.probes["line"]["toy_scalar"])


def test_validate_reports_bad_scene(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(SCENE.replace("rate = 0.2", "rate = -0.2"))
    assert main(["validate", str(f)]) == 1
    assert "scene key 'toy.rate'" in capsys.readouterr().err


def test_help_and_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    assert "wcm" in capsys.readouterr().out
    assert main(["--version"]) == 0


def test_dict_scene_and_no_output_dir():
    import tomllib

    res = run(copy.deepcopy(tomllib.loads(SCENE)))
    assert res.out_dir is None and res.summary["coupling_steps"] == 11


def test_checkpoint_restart_gives_the_same_result(scene_file, tmp_path):
    full = run(scene_file)
    sim = Simulation(scene_file)
    while sim.t < 0.5 - 1e-12:
        sim.step()
    ck = tmp_path / "ck.pkl"
    sim.checkpoint(ck)
    sim.close()
    cont = Simulation(scene_file, restart=ck)
    assert np.isclose(cont.t, 0.5)
    res = cont.run()
    for k in full.fields:
        assert np.array_equal(full.fields[k], res.fields[k]), k
    assert res.summary["coupling_steps"] == full.summary["coupling_steps"]


def test_bad_scene_writes_nothing(tmp_path):
    import tomllib

    from wcm_core import SceneError

    s = tomllib.loads(SCENE)
    s["output"]["probes"][0]["fields"] = ["pressure"]
    out = tmp_path / "out"
    with pytest.raises(SceneError, match="field 'pressure' is not provided"):
        Simulation(s, out_dir=str(out))
    assert not out.exists()


def test_a_limited_step_reaches_the_next_output_time_in_equal_steps():
    """A step limit that does not divide the way to the next output time gives equal steps,
    not a sliver at its end (0.07 + 0.03 instead of 2 × 0.05 before the grid at 0.1)."""
    import tomllib

    s = tomllib.loads(SCENE)
    s["output"] = {"vtu": False, "plots": False}
    sim = Simulation(s)
    sim.scheme.max_time_step = lambda t: 0.07
    taken = []
    while sim.t < 0.5 - 1e-12:
        t0 = sim.t
        sim.step()
        taken.append(sim.t - t0)
    assert np.allclose(taken, 0.05)               # ceil(0.1/0.07) = 2 steps per 0.1
    sim.scheme.max_time_step = lambda t: 0.1 / 3
    t0 = sim.t
    sim.step()
    assert sim.t - t0 == pytest.approx(0.1 / 3)   # divides evenly: kept


def toy_scene(**toy):
    return {"time": {"end": 1.0, "step": 0.25},
            "toy": {"rate": 0.2, "gradient": [1.0, -2.0, 3.0], **toy},
            "output": {"vtu": False, "plots": False}}


def distorted_mesh():
    m, _ = perturbed_mesh(1)
    m.add_node_set("corner", [0])
    return m


def test_simulation_takes_a_mesh_built_in_python():
    m = distorted_mesh()
    sim = Simulation(toy_scene(regions=["corner"]), mesh=m)
    assert sim.mesh is m
    assert np.array_equal(sim.registry.read("reference_coordinates"), m.points)
    res = sim.run()
    assert np.allclose(res.fields["toy_scalar"], exact(res.fields["coordinates"], 1.0),
                       rtol=0, atol=1e-12)
    # the same stack as a [mesh] section or as mesh=: the same run
    stack = {"size": [4.0, 3.0], "elements": [4, 3], "plies": {"count": 2, "thickness": 1.0}}
    a = run({**toy_scene(), "mesh": stack})
    b = Simulation(toy_scene(), mesh=stack_mesh((4.0, 3.0), (4, 3), [1.0, 1.0])).run()
    assert np.array_equal(a.fields["coordinates"], b.fields["coordinates"])
    assert np.array_equal(a.history["toy.thickness_ratio"], b.history["toy.thickness_ratio"])


def test_a_given_mesh_and_a_mesh_section_are_refused():
    m = distorted_mesh()
    stack = {"size": [4.0, 3.0], "elements": [4, 3], "plies": {"count": 2, "thickness": 1.0}}
    with pytest.raises(SceneError) as err:
        Simulation({**toy_scene(), "mesh": stack}, mesh=m)
    assert err.value.keys == ["mesh"] and "must not have a [mesh] section" in str(err.value)
    with pytest.raises(SceneError, match="must not have a \\[mesh\\] section"):
        Simulation(load_scene({**toy_scene(), "mesh": stack}), mesh=m)
    with pytest.raises(SceneError, match="pass its mesh as Simulation"):
        Simulation(load_scene(toy_scene(), external_mesh=True))
    with pytest.raises(SceneError, match="expects a wcm_core.Mesh, got ndarray"):
        Simulation(toy_scene(), mesh=m.points)
    with pytest.raises(SceneError, match="scene key 'toy.regions\\[0\\]': region 'nowhere'"):
        Simulation(toy_scene(regions=["nowhere"]), mesh=m)
    with pytest.raises(SceneError, match="scene key 'mesh.size': required"):
        Simulation(toy_scene())                      # no mesh anywhere


def test_submodel_by_section_name():
    sim = Simulation(toy_scene(), mesh=distorted_mesh())
    assert sim.submodel("toy") is sim.submodels[0] and sim.submodel("toy").section == "toy"
    with pytest.raises(KeyError, match="no active submodel 'flow' in this scene; active: toy"):
        sim.submodel("flow")
