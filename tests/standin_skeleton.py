"""A stand-in skeleton written outside the package, as a research code would write one.

``[column]`` is a linear-elastic column of hexahedra in plain numpy: every node moves
along z only (the column is held laterally, as in an oedometer), the nodes of ``fixed``
are held, and each vertical edge of an element is a bar of stiffness M A_e / (4 h_e)
(M the constrained modulus, A_e the element's footprint, h_e its reference height) —
the small-strain stiffness of uniaxial compaction, exact for a uniform compaction of
each element layer. The ``load`` is a traction pressing on the faces of ``loaded``.

It implements :class:`wcm_core.protocols.ImplicitSkeleton` (so the ``monolithic``
scheme can solve it with the resin) and publishes what the flow and the coupling read:
``coordinates``, ``displacement``, ``fiber_volume_content`` (fibers conserved per
element, φ = φ0 V0/V), ``material_frame`` (the reference frame: the column does not
rotate) and ``tangent_modulus`` (M along every axis, for the pressure stabilisation).

``[bare_column]`` is the same column without the protocol methods: a skeleton the
monolithic scheme must refuse.
"""

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from wcm_core import Submodel, register_submodel
from wcm_core.schema import Float, Region, Section


def face_areas(x, faces):
    """Areas (k,) of planar quads with corners x[faces] (half the diagonals' cross)."""
    xf = x[faces]
    return 0.5 * np.linalg.norm(np.cross(xf[:, 2] - xf[:, 0], xf[:, 3] - xf[:, 1]), axis=1)


class BareColumn(Submodel):
    """The column's fields and its own quasi-static step (no coupling protocol)."""

    section = "bare_column"
    order = 10
    schema = Section({
        "modulus": Float(1.0, "Constrained modulus M.", "MPa", gt=0),
        "load": Float(0.0, "Traction pressing on the loaded faces.", "MPa", ge=0),
        "fixed": Region("bottom", "Nodes held in z."),
        "loaded": Region("top", "Faces the load presses on (against their normal)."),
    }, "Linear-elastic column (test stand-in).")

    def declare(self, registry, mesh):
        super().declare(registry, mesh)
        s = self.section
        registry.declare("coordinates", "node", (3,), "mm", s, "Current node positions")
        registry.declare("displacement", "node", (3,), "mm", s, "Displacement")
        registry.declare("fiber_volume_content", "element", (), "1", s, "φ = φ0 V0/V")
        registry.declare("material_frame", "element", (3, 3), "1", s, "Material frame")
        registry.declare("tangent_modulus", "element", (3,), "MPa", s, "Drained modulus")
        registry.require("initial_fiber_volume_content", by=s)
        registry.require("material_frame_reference", by=s)

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        p = self.params
        self.X = mesh.points.copy()
        self.x = self.X.copy()
        n = mesh.n_nodes
        self.free = np.zeros((n, 3), dtype=bool)
        self.free[:, 2] = True
        self.free[mesh.region_nodes(p["fixed"]), 2] = False
        self.free = self.free.ravel()
        self.K = self._stiffness()
        faces = mesh.region_faces(p["loaded"])
        self.fext = np.zeros((n, 3))
        np.add.at(self.fext[:, 2], faces.ravel(),
                  np.repeat(-p["load"] * face_areas(self.X, faces) / 4.0, 4))
        self.v0 = mesh.volumes(self.X)
        self.phi0 = np.asarray(registry.read("initial_fiber_volume_content"))
        self.frames = np.array(registry.read("material_frame_reference"))
        self.t = 0.0
        self.publish(self.x)

    def _stiffness(self):
        """K (3n × 3n) of the vertical edge bars, acting on the z components."""
        cells, X = self.mesh.cells, self.X
        bottom, top = cells[:, :4], cells[:, 4:]          # VTK order: 0-3 below 4-7
        h = (X[top, 2] - X[bottom, 2]).mean(axis=1)
        area = face_areas(X, bottom)
        k = np.repeat(self.params["modulus"] * area / (4.0 * h), 4)
        i, j = 3 * bottom.ravel() + 2, 3 * top.ravel() + 2
        rows = np.concatenate([i, j, i, j])
        cols = np.concatenate([i, j, j, i])
        vals = np.concatenate([k, k, -k, -k])
        n = 3 * self.mesh.n_nodes
        return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))

    def publish(self, x):
        """Publish the fields of positions x."""
        reg, s = self.registry, self.section
        reg.publish("coordinates", x.copy(), s)
        reg.publish("displacement", x - self.X, s)
        reg.publish("fiber_volume_content", self.phi0 * self.v0 / self.mesh.volumes(x), s)
        reg.publish("material_frame", self.frames, s)
        reg.publish("tangent_modulus", np.full((self.mesh.n_elements, 3),
                                               self.params["modulus"]), s)

    def advance(self, t, dt):
        """Equilibrium under the load and the coupling's ``external_force`` (if any)."""
        f = self.fext + np.asarray(self.registry.get("external_force", 0.0))
        u = np.zeros(self.K.shape[0])
        fr = np.flatnonzero(self.free)
        u[fr] = spla.spsolve(self.K[fr][:, fr].tocsc(), f.ravel()[fr])
        self.x = self.X + u.reshape(-1, 3)
        self.t = t + dt
        self.publish(self.x)

    def snapshot(self):
        return self.x.copy(), self.t

    def restore(self, state):
        x, self.t = state
        self.x = x.copy()
        self.publish(self.x)

    def diagnostics(self):
        return {"settlement": -float((self.x - self.X)[:, 2].min())}


register_submodel(BareColumn)


@register_submodel
class ElasticColumn(BareColumn):
    """The column with :class:`wcm_core.protocols.ImplicitSkeleton`."""

    section = "column"
    integrator = "implicit"

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        self.newton = {"steps": 0, "iterations": 0}

    @property
    def free_dofs(self):
        return self.free

    def begin_coupled_step(self, t, dt):
        return self.fext.copy()

    def initial_guess(self, extrapolate=True):
        return self.x.copy()

    def residual(self, x):
        self.fint = self.K @ (x - self.X).ravel()
        return self.fint - self.fext.ravel(), True

    def tangent(self, x):
        return self.K

    def reference_force(self, r):
        reaction = np.asarray(r).ravel()[~self.free]
        return float(np.linalg.norm(self.fint) + np.linalg.norm(self.fext)
                     + np.linalg.norm(reaction))

    def publish_iterate(self, x, dt):
        self.publish(x)

    # no tools: the column is loaded by a traction
    def tool_normals(self):
        return np.zeros((0, 3))

    def tool_travel(self):
        return np.zeros(0)

    def set_tool_travel(self, s):
        pass

    def set_tool_fluid_force(self, force):
        pass

    def tool_residual(self):
        return np.zeros(0)

    def tool_blocks(self):
        n = self.K.shape[0]
        return sp.csr_matrix((n, 0)), sp.csr_matrix((0, n)), sp.csr_matrix((0, 0))

    def accept_coupled_step(self, t, dt, x, load, iterations, residual):
        self.x = np.array(x, dtype=float)
        self.t = t + dt
        self.newton["steps"] += 1
        self.newton["iterations"] += iterations
        self.publish(self.x)

    def summary(self):
        return dict(self.newton)
