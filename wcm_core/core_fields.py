"""The fields the core publishes before any submodel is built: the reference geometry,
the initial fiber volume content, the material frames and gravity."""

from __future__ import annotations

import numpy as np


def declare_core_fields(registry, mesh, fiber_volume_content=0.5, gravity=None):
    """Declare and publish the fields the core provides before any submodel is built.

    ``reference_coordinates`` (node), ``initial_fiber_volume_content`` (element),
    ``material_frame_reference`` (element) and, when ``gravity`` is given, ``gravity``
    (global). The driver calls it with the scene's ``[preform]`` and ``[gravity]``; a
    research code or test that builds a submodel outside the driver calls it the same way.

    Parameters
    ----------
    registry : FieldRegistry
        A registry of ``mesh``'s size.
    mesh : Mesh
    fiber_volume_content : float or array_like
        φ0, one value or one per element.
    gravity : array_like of 3 floats, optional
        Gravitational acceleration (mm/s²); None: no gravity field.

    Returns
    -------
    FieldRegistry
        ``registry``, for chaining.

    Examples
    --------
    >>> from wcm_core import FieldRegistry, stack_mesh
    >>> mesh = stack_mesh((1.0, 1.0), (1, 1), [1.0])
    >>> reg = declare_core_fields(FieldRegistry(mesh.n_nodes, mesh.n_elements), mesh, 0.55)
    >>> float(reg.read("initial_fiber_volume_content")[0])
    0.55
    """
    reg = registry
    reg.declare("reference_coordinates", "node", (3,), "mm", "core",
                "Node coordinates of the reference (undeformed) mesh")
    reg.publish("reference_coordinates", mesh.points, "core")
    reg.declare("initial_fiber_volume_content", "element", (), "1", "core",
                "Fiber volume content φ0 at t = 0 ([preform])")
    phi0 = np.broadcast_to(np.asarray(fiber_volume_content, dtype=float),
                           (mesh.n_elements,)).copy()
    reg.publish("initial_fiber_volume_content", phi0, "core")
    reg.declare("material_frame_reference", "element", (3, 3), "1", "core",
                "Reference material frame per element: rows fiber a, perpendicular b, "
                "normal n")
    reg.publish("material_frame_reference", mesh.frames, "core")
    if gravity is not None:
        reg.declare("gravity", "global", (3,), "mm/s^2", "core", "Gravity acceleration")
        reg.publish("gravity", np.asarray(gravity, dtype=float), "core")
    return reg
