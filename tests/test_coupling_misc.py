"""Strong coupling: uniform pressure, residual log, continuing after divergence, adaptive step."""

import numpy as np
import pytest

from wcm_core import RunError, Simulation
from wcm_core.output import read_csv
from wcm_coupling.cases import terzaghi_scene

FACES = ["left", "right", "front", "back", "top", "bottom"]


def block(immersed, pressure=0.1):
    """A free, distortion-free block whose every node is held at the resin pressure."""
    return {
        "time": {"end": 0.1, "step": 0.05},
        "mesh": {"size": [2.0, 2.0], "elements": [2, 2], "plies": {"count": 2,
                                                                   "thickness": 0.5}},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"b": {"membrane": {"law": "linear-elastic", "youngs_modulus": 10.0,
                                         "poisson_ratio": 0.3}}},
        "forming": {"damping": 1000.0, "mass_scaling": {"type": "uniform",
                                                        "target_dt": 1e-5}},
        "flow": {"viscosity": 1e-7, "permeability": {"law": "constant", "K1": 1e-5},
                 "inlets": [{"region": "all", "pressure": pressure}],
                 "initial_fill": ["all"], "solver": {"kind": "direct"}},
        "coupling": {"scheme": "strong", "immersed": immersed,
                     "subiterations": {"rtol": 1e-8}},
        "output": {"vtu": False, "plots": False},
    }


def test_uniform_pore_pressure_on_an_immersed_block_gives_no_strain():
    res = Simulation(block(FACES)).run()
    assert np.allclose(res.fields["pressure"], 0.1)
    assert np.max(np.abs(res.fields["displacement"])) < 1e-10      # mm
    for s in ("strain_fiber", "strain_perpendicular", "strain_thickness"):
        assert np.max(np.abs(res.fields[s])) < 1e-12, s
    assert np.max(np.abs(res.fields["stress"])) < 1e-10             # MPa, vs p = 0.1
    # the buoyancy/drag split of a uniform pressure is zero too (output fields)
    assert np.max(np.abs(res.fields["fluid_force_buoyancy"])) < 1e-12
    assert np.max(np.abs(res.fields["fluid_force_drag"])) < 1e-12


def test_coupling_log_is_parseable(tmp_path):
    sim = Simulation(terzaghi_scene(end=0.2), out_dir=str(tmp_path))
    res = sim.run()
    log = read_csv(tmp_path / "coupling.csv")
    assert set(log) >= {"step", "t", "iteration", "residual_abs", "residual_rel", "relaxation",
                        "converged"}
    last = [np.flatnonzero(log["step"] == s).max() for s in np.unique(log["step"])]
    assert np.all(log["converged"][last] == 1)
    assert len(log["step"]) == res.summary["coupling"]["iterations"]
    assert np.allclose(np.unique(log["t"]), [0.05, 0.1, 0.15, 0.2])


def test_divergence_can_be_allowed_and_is_flagged():
    scene = terzaghi_scene("iqn-ils", end=0.1, max_it=5, rtol=1e-13, fixed_stress=0.5)
    with pytest.raises(RunError, match="no convergence in 5 sub-iterations"):
        Simulation(scene).run()
    scene["coupling"]["on_divergence"] = "continue"
    res = Simulation(scene).run()
    c = res.summary["coupling"]
    assert res.summary["status"] == "completed"
    assert c["continued_after_divergence"] and c["unconverged_steps"] == 2


@pytest.mark.slow
def test_adaptive_step_grows_when_sub_iterations_are_few():
    scene = terzaghi_scene("iqn-ils", end=1.0, dt=0.2, fixed_stress=0.5)
    scene["coupling"]["step"] = {"adaptive": True, "initial": 0.01, "target_iterations": 6}
    res = Simulation(scene).run()
    dt = np.diff(res.history["t"])
    print("coupling steps", dt.round(4).tolist())
    assert np.isclose(dt[0], 0.01) and dt.max() > 5 * dt[0] and np.all(dt <= 0.2 + 1e-12)
    assert res.summary["coupling"]["unconverged_steps"] == 0


def test_adaptive_step_repeats_an_unconverged_step_with_cut_back():
    """Three sub-iterations are too few for the sudden load of the first step; the step is
    repeated with halved steps down to the minimum and the error reports the cut step
    (and, as the schema documents, shorter steps do not help this kind of stiffness)."""
    scene = terzaghi_scene("iqn-ils", end=0.2, fixed_stress=0.5)
    scene["coupling"]["step"] = {"adaptive": True, "min": 1e-3}
    scene["coupling"]["subiterations"]["max"] = 3
    with pytest.raises(RunError, match="no convergence in 3 sub-iterations") as err:
        Simulation(scene).run()
    assert err.value.diagnostic["t"] < 0.05 * 0.5 ** 4   # cut at least five times


def test_fixed_stress_factor_outside_the_advised_range_warns():
    scene = terzaghi_scene("iqn-ils", end=0.05, fixed_stress=2.0)
    with pytest.warns(UserWarning, match=r"fixed_stress = 2.0 is outside \[1/6, 1\]"):
        Simulation(scene)


def test_coupled_scheme_needs_both_sides():
    from wcm_core import SceneError

    scene = terzaghi_scene("iqn-ils", end=0.05)
    del scene["flow"]
    with pytest.raises(SceneError, match="'strong' couples a skeleton and a flow submodel; "
                                         "active: forming"):
        Simulation(scene)
    scene = terzaghi_scene(end=0.05)
    scene["coupling"] = {"scheme": "none"}
    with pytest.raises(SceneError, match="'none' runs forming or flow alone"):
        Simulation(scene)
