"""A research code's load: a ramped pressure on a face of the stack (e.g. a bladder).

The route for a user load (docs/extending.md): a submodel declares and publishes the
field ``applied_force`` (node, (3,), N); forming adds it to its external force in every
coupling scheme, next to gravity and the fluid force of a two-way coupling. The field
has one owner, so a scene has at most one such load submodel; it may sum several loads.

The pressure acts on the reference geometry (a dead load, not a follower load): the
nodal forces are f_a = −p(t) ∫ N_a n dA over the region's faces (n the outward normal,
2×2 Gauss per bilinear quad), so Σ_a f_a = −p(t) A n on a flat face.
"""

import numpy as np

from wcm_core import Submodel, register_submodel
from wcm_core.schema import History, Region, Section, evaluate_history

# 2×2 Gauss points of the bilinear quad [-1, 1]², weight 1 each
_G = 1.0 / np.sqrt(3.0)
_QP = [(-_G, -_G), (_G, -_G), (_G, _G), (-_G, _G)]


def face_load_vectors(points, quads):
    """∫ N_a n dA per node of each quad, shape (n_quads, 4, 3) (n outward, unit)."""
    x = points[quads]                                   # (q, 4, 3)
    out = np.zeros_like(x)
    for xi, eta in _QP:
        n = 0.25 * np.array([(1 - xi) * (1 - eta), (1 + xi) * (1 - eta),
                             (1 + xi) * (1 + eta), (1 - xi) * (1 + eta)])
        dxi = 0.25 * np.array([-(1 - eta), 1 - eta, 1 + eta, -(1 + eta)])
        deta = 0.25 * np.array([-(1 - xi), -(1 + xi), 1 + xi, 1 - xi])
        ndA = np.cross(np.einsum("a,qai->qi", dxi, x), np.einsum("a,qai->qi", deta, x))
        out += n[None, :, None] * ndA[:, None, :]
    return out


@register_submodel
class SurfacePressure(Submodel):
    """Pressure p(t) on a face region, published as ``applied_force``."""

    section = "surface_pressure"
    order = 5   # before forming (10): the load of a coupling step is known when it starts
    schema = Section({
        "region": Region(doc="Face region the pressure acts on."),
        "pressure": History(1, doc="Pressure p(t), positive pushing into the stack "
                            "(constant or [[t, p], ...]).", units="MPa"),
    }, "Ramped surface pressure (plug-in example).")

    def declare(self, registry, mesh):
        super().declare(registry, mesh)
        registry.declare("applied_force", "node", (3,), "N", self.section,
                         "User load added to the skeleton's external force")

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        quads = mesh.region_faces(self.params["region"])
        per_node = face_load_vectors(mesh.points, quads)
        self.unit = np.zeros((mesh.n_nodes, 3))           # force per unit pressure
        np.add.at(self.unit, quads.ravel(), -per_node.reshape(-1, 3))
        self._publish(0.0)

    def _publish(self, t):
        self.t = t
        p = float(evaluate_history(self.params["pressure"], t))
        self.registry.publish("applied_force", p * self.unit, self.section)

    def advance(self, t, dt):
        self._publish(t + dt)   # the load at the end of the step, held over the step

    def snapshot(self):
        return self.t

    def restore(self, state):
        self._publish(state)

    def diagnostics(self):
        return {"total_force_z": float(self.registry.read("applied_force")[:, 2].sum())}
