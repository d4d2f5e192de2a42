"""Resin conservation: part + vented - injected - initial = 0 to round-off.

The FE/CV update moves resin by the nodal net fluxes, so the balance holds whatever the
linear solver's tolerance; these runs check it over a whole filling and while the mesh
compacts under a partially filled stack.
"""

import numpy as np
import pytest

import wcm_core


def plate_scene(solver, motion=None, end=40.0, step=2.0):
    scene = {
        "time": {"end": end, "step": step},
        "mesh": {"size": [40.0, 10.0], "elements": [20, 5],
                 "plies": {"count": 2, "thickness": 1.0, "angle": [0.0, 90.0]},
                 "sets": {"resin_layer": {"box": [0.0, 0.0, 0.0, 10.0, 10.0, 2.0]}}},
        "preform": {"fiber_volume_content": 0.45},
        "flow": {"viscosity": 1e-7, "permeability": {"law": "exponential"},
                 "initial_fill": ["resin_layer"], "vents": ["right"],
                 "inlets": [{"region": "left", "pressure": [[0.0, 0.0], [10.0, 0.2]]}],
                 "solver": solver},
        "output": {"vtu": False, "plots": False},
    }
    if motion is not None:
        scene["motion"] = motion
    return scene


def balance(res):
    f = res.fields
    part, vent = float(f["resin_volume"]), float(f["resin_volume_vented"])
    inj, init = float(f["resin_volume_injected"]), float(f["resin_volume_initial"])
    return part, vent, inj, init


@pytest.mark.parametrize("solver", [{"kind": "direct"}, {"kind": "amg", "rtol": 1e-6}])
def test_conservation_full_filling_run(solver):
    res = wcm_core.run(plate_scene(solver, end=400.0, step=10.0))
    h = res.history
    assert np.abs(h["flow.balance_error"]).max() < 1e-10
    part, vent, inj, init = balance(res)
    assert (part + vent - inj - init) / inj == pytest.approx(0.0, abs=1e-10)
    assert h["flow.filled_fraction"][-1] == pytest.approx(1.0, abs=1e-6)   # filled up
    assert vent > 0.0                                                       # and venting
    assert np.all(np.diff(h["flow.resin_volume_injected"]) >= 0)


@pytest.mark.parametrize("solver", [{"kind": "direct"}, {"kind": "amg", "rtol": 1e-6}])
def test_conservation_while_compacting(solver):
    res = wcm_core.run(plate_scene(solver, motion={"closing_velocity": [[0.0, 0.0],
                                                                        [20.0, 0.02]]}))
    h = res.history
    assert np.abs(h["flow.balance_error"]).max() < 1e-10
    part, vent, inj, init = balance(res)
    assert abs(part + vent - inj - init) / init < 1e-10
    # the pore volume really changed: the thickness went from 2 mm to 1.6 mm
    assert h["motion.thickness"][-1] == pytest.approx(2.0 - 0.5 * 0.02 * 20 - 0.02 * 20)
    fill = res.fields["fill_factor"]
    assert fill.min() >= 0.0 and fill.max() <= 1.0


def test_snapshot_restore_repeats_the_step():
    sim = wcm_core.Simulation(plate_scene({"kind": "direct"},
                                          motion={"closing_velocity": 0.01}))
    for _ in range(3):
        sim.step()
    flow = next(m for m in sim.submodels if m.section == "flow")
    states = [m.snapshot() for m in sim.submodels]
    t = sim.t
    sim.step()
    p1, f1 = sim.registry.read("pressure").copy(), sim.registry.read("fill_factor").copy()
    for m, s in zip(sim.submodels, states):
        m.restore(s)
    sim.t = t
    sim.step()
    np.testing.assert_array_equal(sim.registry.read("pressure"), p1)
    np.testing.assert_array_equal(sim.registry.read("fill_factor"), f1)
    assert abs(flow.resin.balance_error()) < 1e-12
