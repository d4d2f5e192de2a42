"""A user load from outside the package: a plugin submodel publishes ``applied_force``.

The plugin below declares the registry field ``applied_force`` (node, (3,), N) and
publishes a press of ``total`` N shared by the top nodes of an elastic block; forming
adds it to its external force with either integrator. Exact answer (Saint Venant–
Kirchhoff, ν = 0, uniaxial strain): F/A = E λ (1 − λ²)/2 for the stretch λ.
"""

import numpy as np
import pytest
from forming_scenes import AREA, BLOCK_E, BLOCK_H, ELASTIC, NO_OUTPUT, block, forming, run_steps
from scipy.optimize import brentq

from wcm_core import Submodel, register_submodel
from wcm_core.schema import Float, Section

FORCE = 10.0


@register_submodel
class TopPress(Submodel):
    """Publishes ``applied_force``: ``total`` N along −z, shared by the top nodes."""

    section = "test_top_press"
    order = 5
    schema = Section({"total": Float(FORCE, "Total force on the top.", "N")},
                     "Test-only load plugin.")

    def declare(self, registry, mesh):
        super().declare(registry, mesh)
        registry.declare("applied_force", "node", (3,), "N", self.section,
                         "User load on the skeleton")

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        top = mesh.node_sets["top"]
        f = np.zeros((mesh.n_nodes, 3))
        f[top, 2] = -self.params["total"] / len(top)
        registry.publish("applied_force", f, self.section)

    def advance(self, t, dt):
        pass


def press_scene(integrator):
    scene = {
        "time": {"end": 0.06, "step": 0.01},
        "mesh": block(),
        "materials": {"block": ELASTIC},
        "boundary": [{"region": "bottom", "fix": True}],
        "test_top_press": {"total": FORCE},
        "forming": {"integrator": integrator},
        "output": NO_OUTPUT,
    }
    if integrator == "explicit":      # settle dynamically (as test_forming_tools' press)
        scene["forming"]["damping"] = 1500.0
    return scene


@pytest.mark.parametrize("integrator", ["implicit", "explicit"])
def test_applied_force_from_a_plugin_loads_the_skeleton(integrator):
    """Measured: both at the exact stretch to 6e-12, the work F·u to 1e-13."""
    sim, res = run_steps(press_scene(integrator))
    assert res.summary["status"] == "completed"
    f = forming(sim)
    lam = brentq(lambda lam: BLOCK_E * lam * (1 - lam**2) / 2 - FORCE / AREA, 0.9, 1.0)
    top = sim.mesh.node_sets["top"]
    u_top = -(f.x[top, 2] - f.X[top, 2]).mean()
    print(f"{integrator}: top {u_top:.8f} mm, exact {BLOCK_H * (1 - lam):.8f} mm, relative "
          f"error {u_top / (BLOCK_H * (1 - lam)) - 1:.2e}")
    assert u_top == pytest.approx(BLOCK_H * (1 - lam), rel=3e-11)
    # a constant load works F·u (the fixed bottom does none): it is in the balance
    s = res.summary["submodels"]["forming"]
    print(f"external work / F u - 1 = {s['energies']['external_work'] / (FORCE * u_top) - 1:.2e}")
    assert s["energies"]["external_work"] == pytest.approx(FORCE * u_top, rel=1e-11)
