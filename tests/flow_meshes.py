"""Helpers of the flow tests: meshes the stack generator cannot make (a plate with a
hole), a flow submodel outside the driver, and the radial-injection reference."""

import json
import os

import numpy as np
from scipy.special import lambertw

from wcm_core import Mesh
from wcm_core.mesh import frames_from_angles

# radial injection from a hole into a rigid plate: closed forms and tables
with open(os.path.join(os.path.dirname(__file__), "refs", "radial.json")) as _fh:
    RADIAL = json.load(_fh)

N_POR, MU, P_IN, R0 = (RADIAL["inputs"][k] for k in ("n", "mu", "p_in", "r0"))


def front_radius(t, K, r0=R0):
    """Radial front r_f(t) for permeability K from a hole of radius ``r0`` at pressure P_IN.

    The closed form t* = (2R² ln R - R² + 1)/4, R = r_f/r0, t = t* n μ r0²/(K p_in),
    inverted with Lambert W.
    """
    z = 4.0 * t * K * P_IN / (N_POR * MU * r0**2) - 1.0
    return r0 * np.sqrt(z / np.real(lambertw(z / np.e)))


def polar_plate(r0, r_out, n_rings, n_theta, thickness=1.0, quarter=False, scale=(1.0, 1.0),
                rotate=0.0, fiber_angle=0.0):
    """One-element-thick plate around a hole, on a (scaled, rotated) polar grid.

    Rings ρ_i grow geometrically from ``r0`` to ``r_out``; points are
    R(rotate) · (sx ρ cos θ, sy ρ sin θ), so ``scale`` = (sx, sy) gives an elliptical hole
    and elliptical rings. Node set ``hole`` holds the nodes of the inner ring; the
    elements carry ``fiber_angle`` (degrees from x).
    """
    rho = r0 * (r_out / r0) ** (np.arange(n_rings + 1) / n_rings)
    span = 0.5 * np.pi if quarter else 2.0 * np.pi
    nt = n_theta + 1 if quarter else n_theta
    th = np.arange(nt) * span / n_theta
    R, T, Z = np.meshgrid(rho, th, [0.0, thickness], indexing="ij")
    x, y = scale[0] * R * np.cos(T), scale[1] * R * np.sin(T)
    c, s = np.cos(np.radians(rotate)), np.sin(np.radians(rotate))
    pts = np.stack([c * x - s * y, s * x + c * y, Z], axis=-1).reshape(-1, 3)

    def nid(i, j, k):
        return (i * nt + j % nt) * 2 + k

    ii, jj = np.meshgrid(np.arange(n_rings), np.arange(n_theta), indexing="ij")
    ii, jj = ii.ravel(), jj.ravel()
    cells = np.stack([nid(ii, jj, 0), nid(ii + 1, jj, 0), nid(ii + 1, jj + 1, 0),
                      nid(ii, jj + 1, 0), nid(ii, jj, 1), nid(ii + 1, jj, 1),
                      nid(ii + 1, jj + 1, 1), nid(ii, jj + 1, 1)], axis=1)
    m = len(cells)
    mesh = Mesh(pts, cells, frames=frames_from_angles(np.full(m, fiber_angle)))
    mesh.add_node_set("hole", np.arange(nt * 2))
    mesh.add_node_set("rim", np.arange(n_rings * nt * 2, (n_rings + 1) * nt * 2))
    mesh.check_jacobians()
    return mesh


def flow_model(mesh, flow, phi0=0.5, gravity=None, moving=False):
    """A flow submodel on ``mesh`` with the core fields published, outside the driver.

    For meshes the scene generator cannot make; ``flow`` is the ``[flow]`` table. With
    ``moving`` the registry declares ``coordinates`` (owner ``"test"``, not yet
    published) as a moving-mesh provider would: the test publishes them.
    """
    from wcm_core import FieldRegistry, declare_core_fields
    from wcm_core.schema import validate
    from wcm_flow import FlowSubmodel

    params = validate(FlowSubmodel.schema, flow)
    reg = declare_core_fields(FieldRegistry(mesh.n_nodes, mesh.n_elements), mesh,
                              fiber_volume_content=phi0, gravity=gravity)
    model = FlowSubmodel(params, None)
    problems = model.check_scene(mesh)
    if problems:
        from wcm_core.errors import SceneError

        raise SceneError(problems)
    if moving:
        reg.declare("coordinates", "node", (3,), "mm", "test")
    model.declare(reg, mesh)
    model.setup(reg, mesh)
    return model, reg
