"""Gravity, external nodal forces from the registry, mass scaling, snapshot/restore."""

import copy

import numpy as np
import pytest
from forming_scenes import NO_OUTPUT, compaction_scene, forming, run_steps

from wcm_core import Simulation

RHO = 1.0e-6
ELASTIC = {"density": RHO, "membrane": {"law": "linear-elastic", "youngs_modulus": 10.0,
                                        "poisson_ratio": 0.0}}


def resting_block(extra=None):
    scene = {
        "time": {"end": 0.05, "step": 0.01},
        "mesh": {"generator": "stack", "size": [10.0, 10.0], "elements": [2, 2],
                 "plies": {"count": 2, "thickness": 1.0}},
        "materials": {"block": ELASTIC},
        "tools": [{"name": "plate", "side": "bottom"}],
        "boundary": [{"region": "left", "pin": ["x"]}, {"region": "front", "pin": ["y"]}],
        "forming": {"damping": 1500.0},
        "output": NO_OUTPUT,
    }
    scene.update(extra or {})
    return scene


def test_gravity_is_carried_by_the_plate():
    """The plate carries the physical weight m g, also with mass scaling (gravity acts on
    the physical mass, never on the added one)."""
    g = 9810.0
    for forming_opts in ({"damping": 1500.0},
                         {"damping": 1500.0, "mass_scaling": {"type": "uniform",
                                                              "target_dt": 2e-4}}):
        scene = resting_block({"gravity": {"acceleration": [0.0, 0.0, -g]},
                               "forming": forming_opts})
        sim, res = run_steps(scene)
        f = forming(sim)
        weight = RHO * 10.0 * 10.0 * 2.0 * g
        assert f.diagnostics()["plate.force_z"] == pytest.approx(weight, rel=5e-3)
        if "mass_scaling" in forming_opts:
            assert res.summary["submodels"]["forming"]["added_mass"] > 0


def test_without_gravity_nothing_moves():
    sim, res = run_steps(resting_block())
    f = forming(sim)
    assert not sim.registry.has("gravity")
    assert np.abs(f.x - f.X).max() < 1e-13       # round-off of F = I only


def test_external_force_from_the_registry_is_applied():
    """A research code (or the coupling) publishes ``external_force``; forming adds it."""
    sim = Simulation(resting_block())
    reg = sim.registry
    reg.declare("external_force", "node", (3,), "N", "coupling", "fluid force")
    fext = np.zeros((sim.mesh.n_nodes, 3))
    top = sim.mesh.node_sets["top"]
    fext[top, 2] = -5.0 / len(top)
    reg.publish("external_force", fext, "coupling")
    while not sim.done:
        sim.step()
    f = forming(sim)
    assert f.diagnostics()["plate.force_z"] == pytest.approx(5.0, rel=5e-3)


def test_uniform_and_selective_mass_scaling():
    spec = {"law": "kit-exponential"}
    out = {}
    for kind in ("uniform", "selective"):
        scene = compaction_scene(spec, travel=0.1, end=0.05, step=0.05)
        scene["forming"]["mass_scaling"] = {"type": kind, "target_dt": 2e-5}
        sim, res = run_steps(scene)
        f = forming(sim)
        s = res.summary["submodels"]["forming"]
        # the target is reached (with contact, springs and elements share the ω² budget)
        assert 2e-5 <= s["dt_max"] < 1.5 * 2e-5
        assert s["added_mass"] == pytest.approx(f.m_node.sum() - f.m_phys.sum())
        out[kind] = f.rho / f.rho_phys
    u = out["uniform"]
    assert np.allclose(u, u[0])                       # one factor for all
    assert out["selective"].max() <= u.max() * (1 + 1e-12)


def test_snapshot_restore_repeats_the_same_step():
    """The strong coupling sub-iterates: restoring a snapshot and stepping again gives
    the same state bit for bit (deterministic), including tools and friction."""
    scene = compaction_scene({"law": "kit-exponential"}, travel=0.3, end=0.2, step=0.05)
    scene["tools"][1]["friction"] = {"law": "coulomb", "coefficient": 0.2, "tau_max": 1e-3}
    sim = Simulation(copy.deepcopy(scene))
    f = forming(sim)
    sim.step()
    state = f.snapshot()
    f.advance(sim.t, 0.05)
    x1, d1 = f.x.copy(), f.diagnostics()
    f.restore(state)
    assert np.array_equal(sim.registry.read("coordinates"), state["arrays"][0])
    f.advance(sim.t, 0.05)
    assert np.array_equal(f.x, x1)
    assert f.diagnostics() == d1


def test_restart_from_a_checkpoint_gives_the_same_result(tmp_path):
    scene = compaction_scene({"law": "kit-exponential"}, travel=0.3, end=0.2, step=0.05)
    scene["tools"][1]["friction"] = {"law": "coulomb", "coefficient": 0.2, "tau_max": 1e-3}
    a = Simulation(copy.deepcopy(scene))
    while not a.done:
        a.step()
    b = Simulation(copy.deepcopy(scene))
    b.step()
    b.step()
    path = str(tmp_path / "checkpoint.pkl")
    b.checkpoint(path)
    c = Simulation(copy.deepcopy(scene), restart=path)
    while not c.done:
        c.step()
    assert np.array_equal(forming(a).x, forming(c).x)
    assert forming(a).diagnostics() == forming(c).diagnostics()
