"""Rigid tools: friction laws, the plane of each tool and its contact surface.

Tools are analytic planes ``(x − p)·n = 0`` with the normal n pointing from the tool
into the stack; a node of the tool's contact region penetrates when (x − p)·n < 0.
A tool moves with a prescribed velocity or displacement history, or is force
controlled: a rigid body of mass M moving along n, M s̈ = F(t) − R_n, that settles
where the stack balances its force (a press in its force-controlled stage).

Normal contact is a penalty per unit area k = ``contact.penalty`` · K/L of the
element under the node: K its current tangent in the material direction closest to
the tool normal, L its length in that direction. The penalty therefore scales with
the softest material that touches and with compaction stiffening, the penetration
stays about 1/penalty of the element's strain under the same pressure, and the
contact springs (with their stiffening, see :func:`wcm_forming.explicit_contact.contact_forces`)
enter the step limit of the surface nodes. Friction laws are pluggable
(:data:`wcm_core.plugins.friction_laws`); the kernels
(:func:`wcm_forming.explicit_contact.contact_forces`,
:func:`wcm_forming.implicit_contact.contact_forces`) evaluate each tool's friction table
(:func:`wcm_forming.friction.kernel_table`: Coulomb with τ_max, the viscous film, the
wet-dry blend with the wet weight of each contact node, :func:`update_tool_wet`).
"""

from __future__ import annotations

import numpy as np

from wcm_core import hexgeom
from wcm_core.schema import evaluate_history

from .friction import (  # noqa: F401  (Coulomb, Frictionless: moved there)
    Coulomb,
    Frictionless,
    WetDry,
    make_friction,
    uses_fill,
    wet_weights,
)


def nodal_areas(points, quads, n_nodes):
    """Tributary area per node of the quads (a quarter of each quad's area per corner)."""
    p = points[quads]
    a = 0.5 * np.linalg.norm(np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]), axis=1)
    out = np.zeros(n_nodes)
    np.add.at(out, quads.ravel(), np.repeat(a / 4.0, 4))
    return out


def face_normal(points, quads):
    """Area-weighted mean outward unit normal of the quads."""
    p = points[quads]
    nrm = 0.5 * np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]).sum(axis=0)
    return nrm / np.linalg.norm(nrm)


def tool_region(tool):
    """The region (``side`` or ``region``) whose nodes may touch the tool."""
    return tool["side"] if tool["side"] is not None else tool["region"]


def tool_plane(mesh, tool):
    """Point and unit normal of a tool's plane at t = 0 (before any pre-load offset).

    The normal defaults to the opposite of the surface's mean outward normal, the point
    to the surface node farthest into the tool; a displacement history adds d(0). A
    shaped tool (:mod:`wcm_forming.tool_shapes`) has the point 0 (+ d(0)): its surface
    is placed by its own keys, the point only carries the motion, and n is its press
    direction.
    """
    region = tool_region(tool)
    quads = mesh.region_faces(region)
    nodes = mesh.region_nodes(region)
    if tool["normal"] is not None:
        n = np.asarray(tool["normal"], float)
        n = n / np.linalg.norm(n)
    else:
        n = -face_normal(mesh.points, quads)
    if tool.get("kind", "plane") != "plane":
        p = np.zeros(3)
    elif tool["point"] is not None:
        p = np.asarray(tool["point"], float)
    else:
        g = mesh.points[nodes] @ n
        p = mesh.points[nodes[np.argmin(g)]]
    if tool["displacement"] is not None:
        p = p + evaluate_history(tool["displacement"], 0.0)
    return p, n


def quad_owners(mesh, quads):
    """Element of each boundary quad (matched on its sorted node ids)."""
    faces = np.sort(mesh.cells[:, hexgeom.FACES].reshape(-1, 4), axis=1)
    keys = np.concatenate([np.sort(quads, axis=1), faces])
    _, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.ravel()
    owner_of = np.empty(inv.max() + 1, dtype=np.int64)
    owner_of[inv[len(quads):]] = np.repeat(np.arange(mesh.n_elements), 6)
    return owner_of[inv[:len(quads)]]


def preload_tools(ct, tools, X, fint, kinds=None):
    """Move each tool whose plane touches the stack into it by the penetration at which
    its penalty force balances the internal force ``fint`` of its nodes (the median over
    the nodes); a pre-strained stack then starts in equilibrium.

    Parameters
    ----------
    ct, tools : ContactPairs, Tools
        The contact pairs (with the penalty of the coming step) and the tools; the
        tools' ``tool_origin`` is moved in place.
    X, fint : ndarray (n, 3)
        Reference positions and the internal force there.
    kinds : ndarray (n_tools,), optional
        Shape kind of each tool; only planes (0) are pre-loaded.

    Returns
    -------
    ndarray (n_tools,)
        The penetration given to each tool (0: not touching).
    """
    size = np.ptp(X, axis=0).max()
    preload = np.zeros(len(tools.tool_origin))
    for T in range(len(preload)):
        sel = ct.pair_tool == T
        if not np.any(sel) or (kinds is not None and kinds[T] != 0):
            continue
        nodes = ct.pair_node[sel]
        gap = (X[nodes] - tools.tool_origin[T]) @ tools.tool_normal[T]
        if gap.min() > 1e-9 * size:
            continue
        fn = fint[nodes] @ tools.tool_normal[T]      # internal force the tool must balance
        pen = fn / (ct.pair_penalty_end[sel] * ct.pair_area[sel])
        pen = pen[np.isfinite(pen)]
        if pen.size and np.median(pen) > 0:
            preload[T] = float(np.median(pen))
            tools.tool_origin[T] += preload[T] * tools.tool_normal[T]
    return preload


def penetrations(model):
    """Largest penetration (mm) of each tool into the stack now: max −g over its
    pressed pairs (the penalty's compliance; 0 where nothing presses)."""
    ct, surf = model.ct, model.surf
    pen = np.where(ct.pair_pressure > 0.0, -surf.pair_gap, 0.0)
    pen = np.where(np.isfinite(pen), np.maximum(pen, 0.0), 0.0)
    out = np.zeros(len(model.tools))
    np.maximum.at(out, ct.pair_tool, pen)
    return out


def track_compliance(model):
    """Update and return the run's largest penetration of each tool (mm) and its
    largest ratio to the tool's travel along its normal (the contact compliance a
    rigid tool would not have; 0 before the tool has moved)."""
    pen = penetrations(model)
    tl = model.tools_arr
    travel = np.abs(np.einsum("ij,ij->i", model.tool_pos - tl.tool_origin, tl.tool_normal)
                    + model.preload)
    rel = np.where(travel > 0.0, pen / np.where(travel > 0.0, travel, 1.0), 0.0)
    old = getattr(model, "compliance", None)
    if old is None or len(old[0]) != len(pen):
        old = (np.zeros(len(pen)), np.zeros(len(pen)))
    model.compliance = (np.maximum(old[0], pen), np.maximum(old[1], rel))
    return pen


def tool_bands(tools):
    """``[(tool index, band)]`` of the tools whose friction law is wet-dry."""
    out = []
    for T, tool in enumerate(tools):
        if uses_fill(tool["friction"]):
            law = make_friction(tool["friction"], f"tools[{T}].friction")
            if isinstance(law, WetDry):
                out.append((T, law.band))
    return out


def update_tool_wet(registry, bands, ct):
    """Wet weights ``ct.pair_wet`` of the wet-dry tools' pairs from the registry's
    ``fill_factor`` at each contact node, once per coupling step (as the ply pairs,
    :meth:`wcm_forming.ply_contact.PlyContact.update_wet`)."""
    for T, band in bands:
        sel = ct.pair_tool == T
        ct.pair_wet[sel] = wet_weights(registry, band, ct.pair_node[sel])
