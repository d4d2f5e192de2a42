"""Bad input and run-time failures of the flow submodel: one clear error naming the key."""

import numpy as np
import pytest
from flow_meshes import flow_model

import wcm_core
from wcm_core import RunError, SceneError, stack_mesh


def scene(**flow):
    base = {"viscosity": 1e-7, "permeability": {"law": "constant", "K1": 1e-5},
            "vents": ["right"], "inlets": [{"region": "left", "pressure": 0.1}],
            "solver": {"kind": "direct"}}
    base.update(flow)
    return {"time": {"end": 1.0, "step": 1.0},
            "mesh": {"size": [10.0, 2.0], "elements": [5, 1],
                     "plies": {"count": 1, "thickness": 1.0}},
            "flow": base, "output": {"vtu": False, "plots": False}}


def error_keys(sc):
    with pytest.raises(SceneError) as exc:
        wcm_core.Simulation(sc)
    return exc.value.keys, str(exc.value)


@pytest.mark.parametrize("mu", [0.0, -1e-7, float("nan")])
def test_viscosity_must_be_positive(mu):
    keys, msg = error_keys(scene(viscosity=mu))
    assert keys == ["flow.viscosity"]
    assert "MPa·s" in msg


def test_viscosity_is_required():
    sc = scene()
    del sc["flow"]["viscosity"]
    assert error_keys(sc)[0] == ["flow.viscosity"]


@pytest.mark.parametrize("law,key", [
    ({"law": "constant", "K1": 0.0}, "flow.permeability.K1"),
    ({"law": "constant", "K1": 1e-5, "K3": -1e-6}, "flow.permeability.K3"),
    ({"law": "exponential", "A2": -0.008}, "flow.permeability.A2"),
    ({"law": "kozeny-carman", "fiber_radius": 0.0}, "flow.permeability.fiber_radius"),
    ({"law": "darcy-weisbach"}, "flow.permeability.law"),
])
def test_permeability_must_be_positive(law, key):
    keys, _ = error_keys(scene(permeability=law))
    assert keys == [key]


def test_vent_region_empty():
    mesh = stack_mesh((10.0, 2.0), (5, 1), [1.0])
    mesh.add_node_set("nothing", [])
    with pytest.raises(SceneError) as exc:
        flow_model(mesh, {"viscosity": 1e-7, "vents": ["nothing"],
                          "inlets": [{"region": "left", "pressure": 0.1}]})
    assert exc.value.keys == ["flow.vents[0]"]
    assert "no nodes" in str(exc.value)


def test_inlet_region_not_in_mesh():
    keys, msg = error_keys(scene(inlets=[{"region": "hole", "pressure": 0.1}]))
    assert keys == ["flow.inlets[0].region"]
    assert "'hole' is not in the mesh" in msg


def test_inlet_set_outside_the_mesh():
    sc = scene(inlets=[{"region": "hole", "pressure": 0.1}])
    sc["mesh"]["sets"] = {"hole": {"cylinder": {"center": [50.0, 50.0], "radius": 1.0}}}
    keys, msg = error_keys(sc)
    assert keys == ["mesh.sets.hole"]
    assert "selects no nodes" in msg


def test_inlet_needs_exactly_one_of_pressure_or_flow_rate():
    assert error_keys(scene(inlets=[{"region": "left"}]))[0] == ["flow.inlets[0]"]
    both = [{"region": "left", "pressure": 0.1, "flow_rate": 1.0}]
    assert error_keys(scene(inlets=both))[0] == ["flow.inlets[0]"]


def test_saturated_without_vent_and_inlet_is_singular():
    keys, msg = error_keys(scene(vents=[], inlets=[], initial_fill=["all"]))
    assert keys == ["flow.vents"]
    assert "singular" in msg
    # a flow-rate inlet alone cannot push into a full incompressible part either
    keys, _ = error_keys(scene(vents=[], inlets=[{"region": "left", "flow_rate": 1.0}],
                               initial_fill=["all"]))
    assert keys == ["flow.vents"]


def test_filling_without_vent_stops_when_full():
    sc = scene(vents=[], inlets=[{"region": "left", "flow_rate": 1.0}])
    sc["time"] = {"end": 100.0, "step": 1.0}
    with pytest.raises(RunError, match="no vent"):
        wcm_core.run(sc)


def test_amg_failure_reports_residual_history():
    sc = scene(initial_fill=["all"], solver={"kind": "amg", "maxiter": 1, "rtol": 1e-14})
    sc["mesh"]["elements"] = [60, 12]        # more nodes than AMG's coarsest level
    with pytest.raises(RunError) as exc:
        wcm_core.run(sc)
    res = exc.value.diagnostic["residuals"]
    assert len(res) >= 2 and all(np.isfinite(res))
    assert "did not converge" in str(exc.value)


def test_gebart_beyond_packing_limit_is_an_error():
    sc = scene(permeability={"law": "gebart", "packing": "quadratic"})
    sc["preform"] = {"fiber_volume_content": 0.8}
    with pytest.raises(RunError, match="packing limit"):
        wcm_core.run(sc)


def test_inverted_geometry_is_an_error():
    mesh = stack_mesh((10.0, 2.0), (5, 1), [1.0])
    model, reg = flow_model(mesh, {"viscosity": 1e-7, "vents": ["right"],
                                   "initial_fill": ["all"]}, moving=True)
    x = mesh.points.copy()
    x[mesh.region_nodes("top"), 2] = -1.0
    reg.publish("coordinates", x, "test")
    with pytest.raises(RunError, match="inverted"):
        model.advance(0.0, 1.0)


def test_anisotropy_on_square_elements_runs():
    """K1 = 4 K2 on square elements: the trilinear matrix couples positively across the
    fibers, so the FE flux would draw resin out of empty nodes next to the inlet. The fill
    update drops those edge fluxes (conservatively); this used to stop with an error."""
    sc = scene(vents=[], inlets=[{"region": "hole", "pressure": 0.1}],
               permeability={"law": "constant", "K1": 2e-5, "K2": 5e-6})
    sc["mesh"] = {"size": [20.0, 20.0], "elements": [20, 20],
                  "plies": {"count": 1, "thickness": 1.0},
                  "sets": {"hole": {"cylinder": {"center": [0.0, 0.0], "radius": 2.0}}}}
    for elements in ([20, 20], [10, 20]):      # square; stretched by √(K1/K2) = 2
        sc["mesh"]["elements"] = elements
        res = wcm_core.run(sc)
        flow = res.summary["submodels"]["flow"]
        assert abs(flow["resin_balance"]["relative_error"]) < 1e-10
        assert 0.0 < res.history["flow.filled_fraction"][-1] < 1.0
        assert np.all(res.fields["fill_factor"] >= 0.0)
    # the default exponential law (K1/K2 ≈ 3.5) on square elements: stopped before, too
    sc["mesh"]["elements"] = [20, 20]
    sc["flow"]["permeability"] = {"law": "exponential"}
    sc["time"] = {"end": 2.0, "step": 1.0}
    res = wcm_core.run(sc)
    assert abs(res.summary["submodels"]["flow"]["resin_balance"]["relative_error"]) < 1e-10
    assert res.history["flow.filled_fraction"][-1] > res.history["flow.filled_fraction"][0]


def test_resin_drawn_out_by_negative_pressure_is_an_error():
    """A partially filled stack whose pores open (no inlet): the pressure goes negative
    and the empty control volumes at the front would have to give resin (cavitation is
    not modelled) — a genuine error, not the positive-coupling artefact."""
    mesh = stack_mesh((10.0, 2.0), (10, 2), [1.0])
    mesh.add_node_set("wet", np.flatnonzero(mesh.points[:, 0] <= 4.0 + 1e-9))
    model, reg = flow_model(mesh, {"viscosity": 1e-7, "vents": ["right"],
                                   "permeability": {"law": "constant", "K1": 1e-5},
                                   "initial_fill": ["wet"], "solver": {"kind": "direct"}},
                            moving=True)
    x = mesh.points.copy()
    x[:, 2] *= 1.2                 # the mold opens: pore volumes grow by 20 %
    reg.publish("coordinates", x, "test")
    with pytest.raises(RunError, match="negative") as exc:
        model.advance(0.0, 1.0)
    assert exc.value.diagnostic["inflow"] < 0
