"""Size estimates of a scene, checked before anything is allocated.

A scene asks for a number of coupling steps (``time.end / time.step``) and a mesh
(nodes, elements); :func:`estimate` computes both from the validated scene alone (a
generated stack: ``nx·ny·Σ elements_through`` elements, ``(nx+1)(ny+1)(nz+1)`` nodes),
and the memory the run will take from :data:`BYTES_PER_ELEMENT` — the largest increase
of the peak resident memory per element measured on the example scenes (explicit and
implicit forming, flow, strong and monolithic coupling; docs/reliability.md) — plus
:data:`BYTES_PER_NODE`. :func:`check_scene_size` refuses (:class:`SizeError`) a scene
whose steps exceed ``time.max_steps`` or whose memory exceeds what the machine has
available (``/proc/meminfo`` MemAvailable, else ``os.sysconf``), naming the estimate, the
limit and the key to change. A mesh read from a file is checked once read
(:func:`check_mesh_size`), before any submodel allocates on it.
"""

from __future__ import annotations

import math
import os
import sys

from .errors import SizeError

#: bytes of a run per element (peak RSS growth per element, largest over the examples)
BYTES_PER_ELEMENT = 40_000
#: bytes of a run per node
BYTES_PER_NODE = 2_000


def available_memory():
    """Bytes of memory available to a new allocation (MemAvailable), or None if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def stack_counts(mesh):
    """(nodes, elements) of a validated ``[mesh]`` with generator "stack"."""
    if mesh["elements"] is not None:
        nx, ny = mesh["elements"]
    else:
        nx, ny = (max(1, math.ceil(s / mesh["element_size"] - 1e-9)) for s in mesh["size"])
    plies = mesh["plies"]
    through = plies["elements_through"]
    nz = sum(through) if isinstance(through, list) else through * plies["count"]
    kinds = plies.get("interfaces", "bonded")
    sliding = (kinds.count("sliding") if isinstance(kinds, list)
               else (plies["count"] - 1) * (kinds == "sliding"))
    # a sliding interface has its node layer twice
    return (nx + 1) * (ny + 1) * (nz + 1 + sliding), nx * ny * nz


def memory_bytes(nodes, elements):
    """The estimated memory of a run on a mesh of that size (bytes)."""
    return BYTES_PER_ELEMENT * elements + BYTES_PER_NODE * nodes


def _steps(scene):
    t = scene["time"]
    ratio = t["end"] / t["step"]
    # a subnormal step overflows the ratio: as many steps as no limit allows
    return math.ceil(ratio - 1e-9) if math.isfinite(ratio) else sys.maxsize


def _mib(b):
    return f"{b / 2**20:,.0f} MiB" if b < 2**40 else f"{b / 2**40:,.1f} TiB"


def estimate(scene, nodes=None, elements=None):
    """{"coupling_steps", "nodes", "elements", "memory_bytes"} of a validated scene.

    ``nodes`` and ``elements`` default to those of the generated stack (None for a mesh
    file or an external mesh until it is known).
    """
    if nodes is None and scene.get("mesh") is not None and \
            scene["mesh"]["generator"] == "stack":
        nodes, elements = stack_counts(scene["mesh"])
    mem = None if nodes is None else memory_bytes(nodes, elements)
    return {"coupling_steps": _steps(scene), "nodes": nodes, "elements": elements,
            "memory_bytes": mem}


def _check(scene, est, memory_key):
    t = scene["time"]
    if est["coupling_steps"] > t["max_steps"]:
        raise SizeError([("time.step", f"time.end / time.step = {t['end']:g} / {t['step']:g} "
                          f"s asks for {est['coupling_steps']:,} coupling steps, more than "
                          f"time.max_steps = {t['max_steps']:,}: raise time.step (or "
                          "time.max_steps)")])
    avail = available_memory()
    if est["memory_bytes"] is not None and avail is not None and est["memory_bytes"] > avail:
        raise SizeError([(memory_key, f"the mesh has {est['nodes']:,} nodes and "
                          f"{est['elements']:,} elements; the run would need about "
                          f"{_mib(est['memory_bytes'])} ({BYTES_PER_ELEMENT:,} bytes per "
                          f"element), more than the {_mib(avail)} available: make the mesh "
                          f"coarser ({memory_key})")])
    return est


def check_scene_size(scene):
    """Refuse a scene too large to run before its mesh exists; return :func:`estimate`.

    Raises
    ------
    SizeError
        Naming the estimate, the limit and the key to change.
    """
    mesh = scene.get("mesh")
    key = "mesh.elements"
    if mesh is not None and mesh["generator"] == "stack" and mesh["elements"] is None:
        key = "mesh.element_size"
    return _check(scene, estimate(scene), key)


def check_mesh_size(scene, mesh):
    """Refuse a run whose (read or given) mesh needs more memory than available."""
    est = estimate(scene, mesh.n_nodes, mesh.n_elements)
    key = "mesh.file" if scene.get("mesh") is not None else "mesh"
    if scene.get("mesh") is not None and scene["mesh"]["generator"] == "stack":
        key = "mesh.elements" if scene["mesh"]["elements"] is not None else "mesh.element_size"
    return _check(scene, est, key)
