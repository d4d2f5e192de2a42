"""Augmented-Lagrangian (Uzawa) contact of the implicit integrator: the penetration of
the penalty goes, the answer becomes the stiff-penalty one, the friction stays as soft."""

import numpy as np
import pytest

from wcm_core import Simulation
from wcm_core.mesh import stack_mesh


def press(tool, penalty, updates):
    """A 10 × 10 × 2 mm elastic block under a 0.5 N force-controlled tool (implicit)."""
    mesh = stack_mesh((10.0, 10.0), (10, 10), [0.5] * 4)
    scene = {
        "time": {"end": 1.0, "step": 0.5},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"b": {"density": 1e-6, "membrane": {
            "law": "linear-elastic", "youngs_modulus": 10.0, "poisson_ratio": 0.3}}},
        "tools": [{"name": "press", "side": "top", **tool, "mass": 1e-3,
                   "force": [[0.0, 0.0], [1.0, 0.5]], "normal": [0.0, 0.0, -1.0]}],
        "boundary": [{"region": "bottom", "fix": True}],
        "forming": {"integrator": "implicit",
                    "contact": {"penalty": penalty, "augmented_iterations": updates}},
        "output": {"vtu": False, "plots": False},
    }
    res = Simulation(scene, mesh=mesh).run()
    s = res.summary["submodels"]["forming"]
    return (res.history["forming.press.displacement"][-1],
            s["contact_compliance"]["press"]["max_penetration_over_travel"],
            s.get("augmented_updates", 0))


@pytest.mark.parametrize("tool", [{}, {"kind": "sphere", "origin": [5.0, 5.0, 7.0],
                                       "radius": 5.0}], ids=["plane", "sphere"])
def test_uzawa_updates_remove_the_penalty_compliance(tool):
    soft, c_soft, _ = press(tool, 10.0, 0)
    aug, c_aug, n = press(tool, 10.0, 10)
    stiff, _, _ = press(tool, 1e4, 0)
    # plain penalty 10: the tool sinks by 1-2 % of its travel (measured 1.1 % sphere,
    # 2.3 % plane); the updates leave < 1e-4 (measured 6e-6, 2.4e-5) in 3 updates
    assert c_soft > 5e-3
    assert c_aug < 1e-4 and 1 <= n <= 8
    # and the travel is the stiff penalty's (penalty 1e4: its own 1e-4 compliance)
    assert abs(soft - stiff) > 3e-3 * stiff        # measured 5.2e-3, 2.2e-2
    assert aug == pytest.approx(stiff, rel=5e-5)
    assert np.isfinite(aug)
