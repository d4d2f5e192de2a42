"""A coupling scheme written outside the package, as docs/coupling.md ("Adding a coupling
scheme") shows it: ``picard``, fixed-stress sub-iterations without an accelerator.

Per coupling step the skeleton takes the resin's force of the latest pressure iterate
and the flow a fixed-stress term (S/Δt)(p − p_k), S = Σ_e V_e / (8 K_e), until the
pressure changes less than ``tolerance`` (RMS, MPa); both sides go back to the step
start before each iterate. At convergence it solves the discrete equations of the
``monolithic`` scheme.
"""

import numpy as np

from wcm_core import RunError
from wcm_core.plugins import coupling_schemes
from wcm_core.schema import Float, Int, Regions, Section
from wcm_coupling import TwoWayCoupling


@coupling_schemes.register("picard")
class PicardCoupling(TwoWayCoupling):
    """Fixed-stress Picard iteration of skeleton and flow (no force-controlled tools)."""

    parameters = Section({
        "tolerance": Float(1e-12, "RMS pressure change that ends the iteration.", "MPa",
                           gt=0),
        "max_iterations": Int(50, "Sub-iterations per coupling step.", ge=1),
        "pressure_stabilisation": Float(1.0, "Factor of the flow's pressure stabilisation.",
                                        ge=0),
        "immersed": Regions([], "Faces where the stack is immersed in resin."),
    })

    def setup(self):
        super().setup()                  # skeleton, flow, others, tool faces, split fields
        self.setup_force_controlled_tools(supported=False)
        self.setup_two_way()             # external_force (and the stabilisation tensor)
        reg = self.registry
        for name, units in (("fixed_stress_storage", "mm^3/MPa"),
                            ("fixed_stress_pressure", "MPa")):
            reg.declare(name, "node", (), units, "coupling", "fixed-stress term of the flow")
            reg.publish(name, np.zeros(self.mesh.n_nodes), "coupling")
        self.iterations = []

    def advance(self, t, dt):
        reg, stab = self.registry, self.params["pressure_stabilisation"]
        start = (self.skeleton.snapshot(), self.flow.snapshot())
        p = np.array(reg.read("pressure"))
        x = np.array(reg.read("coordinates"))
        k = 0
        while True:
            k += 1
            self.skeleton.restore(start[0])
            self.flow.restore(start[1])
            reg.publish("external_force", self.fluid_force(p, x), "coupling")
            if stab > 0:
                self.publish_stabilisation(stab)
            modulus = np.asarray(reg.read("tangent_modulus")).min(axis=1)
            v = self.mesh.volumes(np.asarray(reg.read("coordinates"))) / (8.0 * modulus)
            reg.publish("fixed_stress_storage", np.bincount(
                self.mesh.cells.ravel(), np.repeat(v, 8), self.mesh.n_nodes), "coupling")
            reg.publish("fixed_stress_pressure", p.copy(), "coupling")
            self.skeleton.advance(t, dt)
            self.flow.advance(t, dt)
            p_new = np.array(reg.read("pressure"))
            x = np.array(reg.read("coordinates"))
            change = float(np.linalg.norm(p_new - p)) / np.sqrt(p.size)
            p = p_new
            if change <= self.params["tolerance"]:
                break
            if k == self.params["max_iterations"]:
                raise RunError(f"picard coupling: no convergence in {k} sub-iterations at "
                               f"t = {t + dt:g} s", {"scheme": "picard", "t": t + dt})
        self.iterations.append(k)
        for m in self.others:
            m.advance(t, dt)
        self.publish_split()

    def summary(self):
        return {"steps": len(self.iterations),
                "mean_iterations": float(np.mean(self.iterations or [0]))}
