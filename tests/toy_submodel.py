"""Test-only submodels that drive the core without forming or flow.

``toy`` compresses the mesh uniformly in z (``coordinates`` = X with z scaled by 1 - rate·t)
and publishes a nodal field linear in the current coordinates, ``toy_scalar = g·x + c·t``,
and an element field, so that writers and probes can be checked against exact values.
``late_motion`` is the [motion] submodel with an order after flow's.
"""

import numpy as np

from wcm_core import Submodel, register_submodel
from wcm_core.motion import PrescribedMotion
from wcm_core.schema import Float, Regions, Section, Vector


@register_submodel
class ToySubmodel(Submodel):
    section = "toy"
    order = 10
    schema = Section({
        "rate": Float(0.1, "Compression rate of z.", "1/s", ge=0, lt=1),
        "gradient": Vector(3, [1.0, 2.0, 3.0], "Gradient g of toy_scalar."),
        "c": Float(0.5, "Time coefficient of toy_scalar."),
        "regions": Regions([], "Regions (only checked against the mesh)."),
        "blow_up_at": Float(None, "Publish NaN from this time on (failure tests).", "s"),
    }, "Test-only submodel.")

    def declare(self, registry, mesh):
        super().declare(registry, mesh)
        registry.declare("coordinates", "node", (3,), "mm", self.section, "current coordinates")
        registry.declare("displacement", "node", (3,), "mm", self.section, "displacement")
        registry.declare("toy_scalar", "node", (), "1", self.section, "g·x + c·t")
        registry.declare("toy_element", "element", (), "1", self.section, "element index")
        registry.require("initial_fiber_volume_content", by=self.section)

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        self.t = 0.0
        self._publish()

    def _publish(self):
        X = self.mesh.points
        x = X.copy()
        x[:, 2] *= 1.0 - self.params["rate"] * self.t
        r = self.registry
        r.publish("coordinates", x, self.section)
        r.publish("displacement", x - X, self.section)
        val = x @ np.asarray(self.params["gradient"]) + self.params["c"] * self.t
        if self.params["blow_up_at"] is not None and self.t >= self.params["blow_up_at"]:
            val = val * np.nan
        r.publish("toy_scalar", val, self.section)
        r.publish("toy_element", np.arange(self.mesh.n_elements, dtype=float), self.section)

    def advance(self, t, dt):
        self.t = t + dt
        self._publish()

    def snapshot(self):
        return self.t

    def restore(self, state):
        self.t = state
        self._publish()

    def diagnostics(self):
        return {"thickness_ratio": 1.0 - self.params["rate"] * self.t}

    def summary(self):
        return {"final_t": self.t}


@register_submodel
class LateMotion(PrescribedMotion):
    """The [motion] kinematics run after flow (order 30 > flow's 20): its declaration of
    ``coordinates`` must reach flow's set-up all the same."""

    section = "late_motion"
    order = 30
