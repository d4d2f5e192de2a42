"""The geometry derivative of the saturated resin balance against central differences."""

import numpy as np
import pytest

from wcm_core import FieldRegistry, declare_core_fields, hexgeom, stack_mesh
from wcm_core.schema import validate
from wcm_flow import FlowSubmodel

PHI0 = 0.45


def _model(law, gravity, tau):
    mesh = stack_mesh((3.0, 2.0), (3, 2), [0.4, 0.6], angles=[0.0, 30.0],
                      elements_through=[1, 2])
    rng = np.random.default_rng(1)
    mesh.points[:] += 0.04 * rng.standard_normal(mesh.points.shape)   # a distorted mesh
    reg = declare_core_fields(FieldRegistry(mesh.n_nodes, mesh.n_elements), mesh,
                              fiber_volume_content=PHI0, gravity=gravity)
    reg.declare("coordinates", "node", (3,), "mm", "test")
    reg.declare("fiber_volume_content", "element", (), "1", "test")
    reg.declare("material_frame", "element", (3, 3), "1", "test")
    reg.declare("pressure_stabilisation", "element", (3, 3), "mm^2/MPa", "test")
    flow = {"viscosity": 1e-7, "permeability": law, "initial_fill": ["all"],
            "vents": ["right"], "solver": {"kind": "direct"}}
    model = FlowSubmodel(validate(FlowSubmodel.schema, flow), None)
    model.declare(reg, mesh)
    v0 = hexgeom.volumes(mesh.points, mesh.cells)

    def publish(x):
        reg.publish("coordinates", x, "test")
        reg.publish("fiber_volume_content", PHI0 * v0 / hexgeom.volumes(x, mesh.cells), "test")
        reg.publish("material_frame", mesh.frames, "test")

    publish(mesh.points.copy())
    t = np.zeros((mesh.n_elements, 3, 3))
    if tau:
        t[:] = np.diag([2e-3, 1e-3, 5e-4])
    reg.publish("pressure_stabilisation", t, "test")
    model.setup(reg, mesh)
    return mesh, model, publish


def _residual(model, publish, x, p, dt):
    publish(x)
    A, b, _, _, _ = model.saturated_system(0.0, dt)
    return A @ p - b


@pytest.mark.parametrize("law, gravity, tau", [
    ({"law": "constant", "K1": 2e-6, "K2": 1e-6, "K3": 5e-7}, None, False),
    ({"law": "exponential"}, [0.0, 0.0, -9810.0], True),
])
def test_geometry_jacobian_matches_central_differences(law, gravity, tau):
    mesh, model, publish = _model(law, gravity, tau)
    rng = np.random.default_rng(2)
    x0 = mesh.points.copy()
    p = 1e-3 * rng.random(mesh.n_nodes)
    dt = 0.1
    publish(x0)
    H = model.geometry_jacobian(0.0, dt, p)
    dx = rng.standard_normal(x0.shape)
    h = 1e-6
    fd = (_residual(model, publish, x0 + h * dx, p, dt)
          - _residual(model, publish, x0 - h * dx, p, dt)) / (2 * h)
    publish(x0)
    lin = H @ dx.ravel()
    err = np.linalg.norm(lin - fd) / np.linalg.norm(fd)
    # measured 1.7e-10 (constant law) and 4.4e-10 (exponential law, gravity, τ): the
    # round-off of the differences; a missing term gives O(1e-2) or more
    assert err < 2e-9, err
