"""What a checkpoint was written for: the resolved scene and the mesh, and the one
message that names what differs when a restart is given another scene or mesh.

A checkpoint records the resolved scene (every key with its default filled in), its
SHA-256 and the mesh's size and SHA-256 (node coordinates, connectivity, plies). A
restart compares them before any state is restored: a checkpoint of another mesh raised
a raw ``ValueError: could not broadcast …`` and one of a scene with another material was
accepted silently. Keys a continued run may change are :data:`MAY_CHANGE`.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from .errors import SceneError

#: keys (and sections) a restarted run may change: how far it runs and how many threads
MAY_CHANGE = ("time.end", "time.max_steps", "threads", "scene.description", "output.plots")


def _plain(obj):
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return repr(obj)


def flat(scene, prefix=""):
    """``{dotted key: value}`` of a (resolved) scene; list items as ``key[i]``."""
    out = {}
    if isinstance(scene, dict):
        for k, v in scene.items():
            out.update(flat(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(scene, list) and any(isinstance(v, (dict, list)) for v in scene):
        for i, v in enumerate(scene):
            out.update(flat(v, f"{prefix}[{i}]"))
        out[f"{prefix}.__len__"] = len(scene)
    else:
        out[prefix] = scene
    return out


def _kept(key):
    return not any(key == k or key.startswith(k + ".") for k in MAY_CHANGE)


def _digest(data):
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def mesh_identity(mesh):
    """Size and SHA-256 of a mesh (coordinates, connectivity, ply of each element)."""
    h = hashlib.sha256()
    for a in (mesh.points, mesh.cells, mesh.ply):
        h.update(np.ascontiguousarray(a).tobytes())
    return {"nodes": int(mesh.n_nodes), "elements": int(mesh.n_elements),
            "sha256": h.hexdigest()}


def identity(scene, mesh):
    """What :func:`check_identity` compares: the resolved scene, its hash, the mesh's."""
    # None is "absent" (a section of a plugin not loaded in this process is None)
    values = {k: v for k, v in flat(_plain(dict(scene))).items()
              if _kept(k) and v is not None}
    return {"scene": values, "scene_sha256": _digest(values), "mesh": mesh_identity(mesh)}


def _show(v):
    s = json.dumps(v)
    return s if len(s) <= 40 else s[:37] + "..."


def check_identity(path, recorded, scene, mesh):
    """Refuse a checkpoint written for another scene or mesh, naming what differs.

    Raises
    ------
    SceneError
        One message: the mesh sizes (or "coordinates or connectivity"), or up to four
        scene keys with their values in the checkpoint and in the scene.
    """
    if recorded is None:
        raise SceneError([("", f"checkpoint '{path}' records no scene or mesh (written by an "
                               f"older wcm): it cannot be checked against this scene")])
    now = identity(scene, mesh)
    m0, m1 = recorded["mesh"], now["mesh"]
    if (m0["nodes"], m0["elements"]) != (m1["nodes"], m1["elements"]):
        raise SceneError([("mesh", f"checkpoint '{path}' is of a mesh with {m0['nodes']} "
                                   f"nodes and {m0['elements']} elements; this scene's has "
                                   f"{m1['nodes']} nodes and {m1['elements']} elements")])
    if recorded["scene_sha256"] != now["scene_sha256"]:
        a, b = recorded["scene"], now["scene"]
        keys = sorted(k for k in set(a) | set(b) if a.get(k, "absent") != b.get(k, "absent"))
        shown = "; ".join(f"'{k}' is {_show(a.get(k, 'absent'))} there, "
                          f"{_show(b.get(k, 'absent'))} here" for k in keys[:4])
        more = f" and {len(keys) - 4} more keys" if len(keys) > 4 else ""
        raise SceneError([("", f"checkpoint '{path}' was written for another scene: "
                               f"{shown}{more} (only {', '.join(MAY_CHANGE)} may change on "
                               f"a restart)")])
    if m0["sha256"] != m1["sha256"]:
        raise SceneError([("mesh", f"checkpoint '{path}' is of another mesh of the same size "
                                   f"({m1['nodes']} nodes, {m1['elements']} elements): the "
                                   f"node coordinates or the connectivity differ")])
