"""Build the mesh a scene describes and check the regions the scene names."""

from __future__ import annotations

import math
import os

import numpy as np

from .errors import MeshError, SceneError
from .mesh import frames_from_angles, select_nodes, stack_mesh
from .meshfile import read_mesh


def mesh_from_scene(scene):
    """The :class:`~wcm_core.mesh.Mesh` of ``scene['mesh']``, with its extra sets."""
    m = scene["mesh"]
    if m["generator"] == "stack":
        plies = m["plies"]
        n = plies["count"]
        size = m["size"]
        if m["elements"] is not None:
            elements = m["elements"]
        else:
            elements = [max(1, math.ceil(s / m["element_size"] - 1e-9)) for s in size]
        mesh = stack_mesh(size, elements, np.broadcast_to(plies["thickness"], (n,)),
                          angles=plies["angle"], elements_through=plies["elements_through"],
                          origin=m["origin"], interfaces=plies["interfaces"])
    else:
        path = m["file"]
        if not os.path.isabs(path):
            path = os.path.join(scene.base_dir, path)
        try:
            mesh = read_mesh(path)
        except MeshError as exc:
            raise SceneError([("mesh.file", str(exc))]) from None
    for i, o in enumerate(m["orientations"]):
        if o["region"] not in mesh.element_sets:
            raise SceneError([(f"mesh.orientations[{i}].region",
                               f"element set '{o['region']}' is not in the mesh; element sets: "
                               f"{', '.join(sorted(mesh.element_sets))}")])
        e = mesh.element_sets[o["region"]]
        mesh.frames[e] = frames_from_angles(np.full(len(e), o["angle"]), o["normal"])
    for name, s in m["sets"].items():
        box = None if s["box"] is None else (s["box"][:3], s["box"][3:])
        pts = mesh.points if s["kind"] == "nodes" else mesh.centroids()
        ids = select_nodes(pts, box=box, cylinder=s["cylinder"], sphere=s["sphere"])
        if ids.size == 0:
            raise SceneError([(f"mesh.sets.{name}", f"the set '{name}' selects no "
                               f"{'nodes' if s['kind'] == 'nodes' else 'elements'}")])
        (mesh.add_node_set if s["kind"] == "nodes" else mesh.add_element_set)(name, ids)
    return mesh


def check_regions(scene, mesh):
    """Raise one SceneError for every key that names a region the mesh does not have."""
    problems = [(path, f"region '{name}' is not in the mesh; regions: "
                       f"{', '.join(mesh.regions())}")
                for path, name in scene.regions if not mesh.has_region(name)]
    if problems:
        raise SceneError(problems)
