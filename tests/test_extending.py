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
