"""What docs/extending.md shows: a submodel and a law registered from outside the library."""

import importlib.util
import os

import numpy as np
import pytest

from wcm_core import SceneError, run

PLUGIN = os.path.join(os.path.dirname(__file__), "..", "examples", "plugins", "cure_plugin.py")


def load_plugin():
    spec = importlib.util.spec_from_file_location("cure_plugin", PLUGIN)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


load_plugin()

CURE_SCENE = {
    "time": {"end": 100.0, "step": 10.0},
    "mesh": {"size": [2.0, 2.0], "elements": [1, 1], "plies": {"count": 1, "thickness": 1.0}},
    "cure": {"k1": 0.02, "k2": 0.0, "n": 1.0},
}


def test_custom_submodel_runs_and_matches_its_exact_solution():
    res = run(CURE_SCENE)
    t = res.history["t"]
    assert np.allclose(res.history["cure.mean_degree_of_cure"], 1 - np.exp(-0.02 * t),
                       rtol=0, atol=1e-8)
    assert res.summary["active_submodels"] == ["cure"]
    assert np.allclose(res.fields["degree_of_cure"], 1 - np.exp(-2.0), atol=1e-8)


def test_custom_submodel_schema_is_validated():
    bad = {**CURE_SCENE, "cure": {"k1": -1.0}}
    with pytest.raises(SceneError, match="scene key 'cure.k1'"):
        run(bad)


def filling(permeability, phi=0.5):
    return {
        "time": {"end": 2.5, "step": 0.5},   # the front reaches ~14 mm of 20
        "mesh": {"size": [20.0, 2.0], "elements": [20, 1],
                 "plies": {"count": 1, "thickness": 1.0}},
        "preform": {"fiber_volume_content": phi},
        "flow": {"viscosity": 1e-7, "permeability": permeability,
                 "inlets": [{"region": "left", "pressure": 0.1}], "vents": ["right"],
                 "solver": {"kind": "direct"}},
        "output": {"vtu": False, "plots": False},
    }


def test_custom_permeability_law_is_used_by_the_flow():
    # at φ = φ_ref the power law equals the constant law: the same filling, to round-off
    custom = run(filling({"law": "power-law", "K1_ref": 2e-5, "K2_ref": 2e-5,
                          "K3_ref": 2e-5, "phi_ref": 0.5}))
    const = run(filling({"law": "constant", "K1": 2e-5}))
    assert np.allclose(custom.fields["pressure"], const.fields["pressure"], rtol=1e-12)
    assert np.allclose(custom.fields["fill_factor"], const.fields["fill_factor"], rtol=1e-12)
    # at φ = 0.6 the law gives K·(5/6)^4: the front advances slower (x_f ∝ √K)
    slow = run(filling({"law": "power-law", "K1_ref": 2e-5, "K2_ref": 2e-5,
                        "K3_ref": 2e-5, "phi_ref": 0.5}, phi=0.6))
    assert slow.fields["fill_factor"].sum() < const.fields["fill_factor"].sum()


def test_custom_law_parameters_are_validated():
    with pytest.raises(SceneError, match=r"scene key 'flow.permeability.K1_ref': missing"):
        run(filling({"law": "power-law", "K2_ref": 1e-5, "K3_ref": 1e-5}))
