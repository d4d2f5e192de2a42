"""The named state of the forming model: what the numba kernels read and write.

Five groups of arrays travel together into the compiled kernels. Each is a
module-level :func:`collections.namedtuple` (numba types them as named tuples and
caches functions that take them; inside a kernel they unpack like tuples or by
attribute):

- :class:`Elements`: per-element geometry, material tables and element state;
- :class:`ContactPairs`: one entry per (surface node, tool) pair;
- :class:`Tools`: one entry per rigid tool;
- :class:`Boundary`: prescribed components and boundary forces;
- :class:`Histories`: all piecewise-linear histories of the scene, packed.

The builders here turn a validated scene on a mesh into these arrays. The arrays of
the step state are shared with the submodel (``model.x``, ``model.fint``, ...), so a
kernel writing into a named tuple's array updates the submodel's view.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from wcm_core.schema import evaluate_history

from .contact import nodal_areas, quad_owners, tool_plane, tool_region
from .friction import kernel_table, make_friction

#: element arrays: reference geometry (uniform gradients B̃ in the material frame,
#: volumes, Flanagan–Belytschko vectors γ, the step-bound factors g_i, Σ|B̄|², frames),
#: the material of each element with the packed law tables
#: (:func:`wcm_forming.law_kernels.pack_laws`), and the element state: corner forces,
#: Cauchy stress, hourglass energy, tangents along a, b, n, det F, the hourglass
#: amplitudes q (m, 4 modes, 3 directions), their generalized forces Q and the
#: hourglass stiffnesses k (m, 3) frozen over a coupling step; the CSR node → corner map
#: for the nodal gather.
Elements = namedtuple("Elements", [
    "cells", "grad", "volume", "hourglass_vectors", "grad_norms", "grad_sq", "frames",
    "material", "phi0", "membrane_kind", "membrane_params", "compaction_kind",
    "compaction_params", "table_ptr", "table_phi", "table_p", "table_slope",
    "hourglass_coef", "density", "corner_force", "stress", "hourglass_energy", "tangent",
    "jacobian", "hg_amplitude", "hg_force", "hg_stiffness", "node_ptr", "node_entries"])

#: contact pairs: node, tool, tributary area, the element under the node and its material
#: direction closest to the tool normal, the penalty factor, then the state: penalty per
#: area now, tangential traction, normal pressure, force on the node, the penalty at the
#: start and end of the coupling step, and that step's span (t0, t1); 1 where the contact
#: holds in tension too (the resin seals the face: ``contact_held``), else 0; the wet
#: weight w of the tool's friction table at the node (wet-dry law, else 0)
ContactPairs = namedtuple("ContactPairs", [
    "pair_node", "pair_tool", "pair_area", "pair_elem", "pair_dir", "pair_penalty_factor",
    "pair_penalty", "pair_traction", "pair_pressure", "pair_force", "pair_penalty_start",
    "pair_penalty_end", "penalty_span", "pair_held", "pair_wet"])

#: the contact state a snapshot saves (everything a step changes)
CONTACT_STATE = ("pair_penalty", "pair_traction", "pair_pressure", "pair_force",
                 "pair_penalty_start", "pair_penalty_end", "penalty_span", "pair_held",
                 "pair_wet")

#: rigid planes: point at t = 0 (before its displacement history), unit normal into the
#: stack, mode (0 motion history, 1 force controlled), motion history id (−1: fixed) and
#: kind (0 displacement, 1 velocity), mass, travel s along the normal and its rate (force
#: control), the friction table (n_tools, 2, 4) of :func:`wcm_forming.friction.kernel_table`
#: (rows dry / wet; μ, τ_max, stiffness ratio, film viscosity η/h), press force history
#: id, and the force the tool exerts on the stack
Tools = namedtuple("Tools", [
    "tool_origin", "tool_normal", "tool_mode", "tool_history", "tool_history_kind",
    "tool_mass", "tool_travel", "tool_travel_rate", "tool_law", "tool_press_history",
    "tool_force"])

#: the tool state a snapshot saves
TOOL_STATE = ("tool_travel", "tool_travel_rate", "tool_force")

#: prescribed components (node, component, history id or −1 for held, history kind 0
#: displacement / 1 velocity) and boundary forces (node, history id, share of the total)
Boundary = namedtuple("Boundary", [
    "presc_node", "presc_comp", "presc_history", "presc_kind", "load_node", "load_history",
    "load_share"])

#: packed histories: offsets (n + 1,) into the breakpoint times and 3-vector values
Histories = namedtuple("Histories", ["offsets", "times", "values"])

_COMPONENTS = {"x": 0, "y": 1, "z": 2}
_I64 = np.int64


def build_boundary(mesh, boundary, table):
    """:class:`Boundary` of the ``[[boundary]]`` entries; histories go into ``table``."""
    node, comp, hist, kind = [], [], [], []
    load_node, load_hist, share = [], [], []
    for b in boundary:
        nodes = list(mesh.region_nodes(b["region"]))
        held = set(b["pin"]) | ({"x", "y", "z"} if b["fix"] else set())
        for c in sorted(held):
            node += nodes
            comp += [_COMPONENTS[c]] * len(nodes)
            hist += [-1] * len(nodes)
            kind += [0] * len(nodes)
        for key, k in (("displacement", 0), ("velocity", 1)):
            if b[key] is not None:
                h = table.add(b[key])
                for c in b["components"]:
                    node += nodes
                    comp += [_COMPONENTS[c]] * len(nodes)
                    hist += [h] * len(nodes)
                    kind += [k] * len(nodes)
        if b["force"] is not None:
            h = table.add(b["force"])
            load_node += nodes
            load_hist += [h] * len(nodes)
            share += [1.0 / len(nodes)] * len(nodes)
    return Boundary(np.asarray(node, _I64), np.asarray(comp, _I64), np.asarray(hist, _I64),
                    np.asarray(kind, _I64), np.asarray(load_node, _I64),
                    np.asarray(load_hist, _I64), np.asarray(share, float))


def build_tools(mesh, tools, table, penalty):
    """:class:`Tools` and their :class:`ContactPairs` (every node of each tool's region
    with a tributary area); histories go into ``table``."""
    nt = len(tools)
    origin, normal = np.zeros((nt, 3)), np.zeros((nt, 3))
    mode = np.zeros(nt, dtype=_I64)
    hist, hkind = -np.ones(nt, dtype=_I64), np.zeros(nt, dtype=_I64)
    mass = np.ones(nt)
    press = np.zeros(nt, dtype=_I64)
    law = np.zeros((nt, 2, 4))
    pr_node, pr_tool, pr_area, pr_elem, pr_dir = [], [], [], [], []
    for T, tool in enumerate(tools):
        p, n = tool_plane(mesh, tool)
        if tool["displacement"] is not None:
            p = p - evaluate_history(tool["displacement"], 0.0)   # d(0) added in the kernel
        origin[T], normal[T] = p, n
        if tool["force"] is not None:
            mode[T] = 1
            mass[T] = tool["mass"]
            press[T] = table.add(tool["force"])
        elif tool["velocity"] is not None:
            hist[T], hkind[T] = table.add(tool["velocity"]), 1
        elif tool["displacement"] is not None:
            hist[T], hkind[T] = table.add(tool["displacement"]), 0
        law[T] = kernel_table(make_friction(tool["friction"]))
        quads = mesh.region_faces(tool_region(tool))
        area = nodal_areas(mesh.points, quads, mesh.n_nodes)
        # the element under each node: the element owning one of its quads
        owner = np.zeros(mesh.n_nodes, dtype=_I64)
        owner[quads.ravel()] = np.repeat(quad_owners(mesh, quads), 4)
        for i in np.flatnonzero(area > 0):
            e = owner[i]
            pr_node.append(i)
            pr_tool.append(T)
            pr_area.append(area[i])
            pr_elem.append(e)
            pr_dir.append(int(np.argmax(np.abs(mesh.frames[e] @ n))))
    npairs = len(pr_node)
    pairs = ContactPairs(
        np.asarray(pr_node, _I64), np.asarray(pr_tool, _I64), np.asarray(pr_area, float),
        np.asarray(pr_elem, _I64), np.asarray(pr_dir, _I64), np.full(npairs, float(penalty)),
        np.zeros(npairs), np.zeros((npairs, 3)), np.zeros(npairs), np.zeros((npairs, 3)),
        np.zeros(npairs), np.zeros(npairs), np.zeros(2), np.zeros(npairs), np.zeros(npairs))
    tools_arr = Tools(origin, normal, mode, hist, hkind, mass, np.zeros(nt), np.zeros(nt), law,
                      press, np.zeros((nt, 3)))
    return tools_arr, pairs


def build_elements(mesh, geometry, frames, phi0, laws, material, hourglass_coef, density):
    """:class:`Elements` with zeroed element state.

    Parameters
    ----------
    mesh : wcm_core.Mesh
    geometry : tuple
        ``(bbar, vol, gamma, gdir, bsq)`` of :func:`wcm_forming.element.element_geometry`.
    frames : ndarray (m, 3, 3)
        Reference material frames (rows a, b, n).
    phi0 : ndarray (m,)
        Initial fiber volume content.
    laws : tuple
        The eight law tables of :func:`wcm_forming.law_kernels.pack_laws`.
    material : ndarray (m,)
        Material index of each element.
    hourglass_coef : float
        c_hg.
    density : ndarray (m,)
        Current (possibly mass-scaled) density; the array is shared, not copied.
    """
    from .element import node_element_map

    bbar, vol, gamma, gdir, bsq = geometry
    ne = mesh.n_elements
    # the kernel works in the material frame: B̃_a = R0 B̄_a
    grad = np.ascontiguousarray(np.einsum("mai,mdi->mad", bbar, frames))
    node_ptr, node_entries = node_element_map(mesh.cells, mesh.n_nodes)
    return Elements(mesh.cells, grad, vol, gamma, gdir, bsq, frames, material, phi0, *laws,
                    float(hourglass_coef), density, np.zeros((ne, 8, 3)),
                    np.zeros((ne, 3, 3)), np.zeros(ne), np.zeros((ne, 3)), np.ones(ne),
                    np.zeros((ne, 4, 3)), np.zeros((ne, 4, 3)), np.zeros((ne, 3)), node_ptr,
                    node_entries)


__all__ = ["Boundary", "CONTACT_STATE", "ContactPairs", "Elements", "Histories", "TOOL_STATE",
           "Tools", "build_boundary", "build_elements", "build_tools"]
