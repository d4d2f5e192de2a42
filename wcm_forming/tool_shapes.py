"""Shaped rigid tools: their surfaces from the scene, the checks of tool meshes and the
packed :class:`~wcm_forming.contact_search.Surfaces` the contact kernels read.

``kind`` = "plane" (the analytic plane of :mod:`wcm_forming.contact`), "sphere",
"cylinder" (analytic, placed by ``origin``, ``axis``, ``radius``; ``inside`` for a
cavity), "die" (a flat die face through ``origin`` with normal ``axis`` and a round
opening of ``radius`` whose edge is rounded by ``edge_radius``) or "mesh": a triangle
surface read with meshio (STL, OBJ, Gmsh .msh, VTU, Abaqus .inp shell faces; quads are
split in two triangles), translated by ``origin``. A tool mesh is refused, naming the
file and the face, when it cannot be read, has no surface cells, has a degenerate face
(zero area or a repeated vertex), an edge shared by more than two faces or two
neighbours of opposite orientation, or normals pointing into the tool: a closed surface
must enclose a positive volume (outward normals), an open one must face the stack (its
touching nodes on the side the normals point to).
"""

from __future__ import annotations

import os
import warnings

import numpy as np

from .contact_search import (
    CYLINDER,
    DIE,
    MESH,
    PLANE,
    SPHERE,
    Surfaces,
    brute_gap,
    build_grid,
    pair_gaps,
)

KINDS = {"plane": PLANE, "sphere": SPHERE, "cylinder": CYLINDER, "mesh": MESH, "die": DIE}


class ToolMeshError(ValueError):
    """A tool mesh that cannot be used: ``face`` is the offending face index or None."""

    def __init__(self, message, face=None):
        super().__init__(message)
        self.face = face


def mesh_path(tool, base_dir):
    """Absolute path of a tool's ``mesh`` file (relative paths from the scene's folder)."""
    path = tool["mesh"]
    return path if os.path.isabs(path) else os.path.join(base_dir or os.getcwd(), path)


def read_surface(path):
    """Vertices (n, 3) and triangles (m, 3) of a surface mesh file (quads split).

    Raises
    ------
    ToolMeshError
        File missing or unreadable, or without triangle / quad cells.
    """
    if not os.path.exists(path):
        raise ToolMeshError("file not found")
    try:
        import meshio  # lazy: only tool meshes need it

        with warnings.catch_warnings():
            # meshio's STL reader tells ASCII from binary with a uint32 product that
            # overflows (harmlessly) on ASCII files
            warnings.simplefilter("ignore", RuntimeWarning)
            m = meshio.read(path)
    except Exception as exc:
        raise ToolMeshError(f"could not be read ({exc})") from None
    tri = [c.data for c in m.cells if c.type == "triangle"]
    quad = [c.data for c in m.cells if c.type == "quad"]
    for q in quad:
        tri.append(np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]))
    if not tri:
        types = ", ".join(sorted({c.type for c in m.cells})) or "none"
        raise ToolMeshError(f"is not a surface: no triangle or quad cells (cell types: "
                            f"{types})")
    pts = np.zeros((len(m.points), 3))
    pts[:, :m.points.shape[1]] = m.points
    return pts, np.concatenate(tri).astype(np.int64)


def vertex_normals(verts, tris):
    """Unit face normals (m, 3) and angle-weighted unit vertex normals (n, 3)."""
    v = verts[tris]
    fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    fn /= np.linalg.norm(fn, axis=1)[:, None]
    vn = np.zeros_like(verts)
    for k in range(3):
        e1 = v[:, (k + 1) % 3] - v[:, k]
        e2 = v[:, (k + 2) % 3] - v[:, k]
        cosang = np.einsum("ij,ij->i", e1, e2) / (np.linalg.norm(e1, axis=1)
                                                  * np.linalg.norm(e2, axis=1))
        ang = np.arccos(np.clip(cosang, -1.0, 1.0))
        np.add.at(vn, tris[:, k], ang[:, None] * fn)
    nrm = np.linalg.norm(vn, axis=1)
    used = nrm > 0
    vn[used] /= nrm[used, None]
    return fn, vn


def check_surface(verts, tris):
    """Topology and face checks of a surface; returns True when it is closed.

    Raises
    ------
    ToolMeshError
        Degenerate face, non-manifold edge or inconsistent orientation (naming the face).
    """
    size = float(np.ptp(verts[np.unique(tris)], axis=0).max())
    v = verts[tris]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    repeated = (tris[:, 0] == tris[:, 1]) | (tris[:, 1] == tris[:, 2]) \
        | (tris[:, 0] == tris[:, 2])
    bad = np.flatnonzero(repeated | ~(area > 1e-12 * size * size))
    if bad.size:
        raise ToolMeshError(f"has a degenerate face {bad[0]} (area {area[bad[0]]:.3g} "
                            f"mm²; {bad.size} such face(s))", int(bad[0]))
    directed = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    face_of = np.tile(np.arange(len(tris)), 3)
    _, first, count = np.unique(directed, axis=0, return_index=True, return_counts=True)
    if np.any(count > 1):
        dup = np.ones(len(directed), dtype=bool)
        dup[first] = False
        f = int(face_of[np.flatnonzero(dup)[0]])
        raise ToolMeshError(f"face {f} is oriented against its neighbour (or shares an "
                            "edge with more than two faces): make the face normals "
                            "consistent", f)
    undirected = np.sort(directed, axis=1)
    _, inv, cnt = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    many = np.flatnonzero(cnt[inv.ravel()] > 2)
    if many.size:
        f = int(face_of[many[0]])
        raise ToolMeshError(f"face {f} has an edge shared by more than two faces "
                            "(not a manifold surface)", f)
    closed = bool(np.all(cnt == 2))
    if closed:
        vol = float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum()) / 6.0
        if vol < 0.0:
            raise ToolMeshError(f"is a closed surface with its normals pointing into the "
                                f"tool (enclosed volume {vol:.4g} mm³ < 0; face 0 and all "
                                "others are inside out): reverse the face orientation", 0)
    return closed


def tool_surface(tool, base_dir):
    """Vertices and triangles of a mesh tool (translated by ``origin``), checked.

    Raises
    ------
    ToolMeshError
        See :func:`read_surface` and :func:`check_surface`.
    """
    verts, tris = read_surface(mesh_path(tool, base_dir))
    if tool["origin"] is not None:
        verts = verts + np.asarray(tool["origin"], float)
    check_surface(verts, tris)
    return verts, tris


def build_surfaces(tools, meshes, tool_origin, n_pairs):
    """The packed :class:`Surfaces` of the scene's tools.

    Parameters
    ----------
    tools : list of dict
        The validated ``[[tools]]``.
    meshes : dict
        Tool index → (verts, tris) of the mesh tools (:func:`tool_surface`).
    tool_origin : ndarray (n_tools, 3)
        The tools' reference points at set-up (their motion is measured from them).
    n_pairs : int
        Number of contact pairs.
    """
    nt = len(tools)
    kind = np.array([KINDS[t.get("kind", "plane")] for t in tools], dtype=np.int64)
    center, axis = np.zeros((nt, 3)), np.tile([0.0, 0.0, 1.0], (nt, 1))
    radius, sign, band = np.ones(nt), np.ones(nt), np.zeros(nt)
    edge = np.zeros(nt)
    vs, ts, vns, tri_ptr = [np.zeros((0, 3))], [np.zeros((0, 3), np.int64)], \
        [np.zeros((0, 3))], [0]
    lo, hh, dims, cptr = np.zeros((nt, 3)), np.ones(nt), np.ones((nt, 3), np.int64), [0]
    starts, items = [np.zeros(1, np.int64)], [np.zeros(0, np.int64)]
    nv = nf = 0
    for T, tool in enumerate(tools):
        if tool.get("origin") is not None and kind[T] != MESH:
            center[T] = tool["origin"]
        if tool.get("axis") is not None:
            axis[T] = np.asarray(tool["axis"], float) / np.linalg.norm(tool["axis"])
        if tool.get("radius") is not None:
            radius[T] = tool["radius"]
        sign[T] = -1.0 if tool.get("inside") else 1.0
        if tool.get("edge_radius") is not None:
            edge[T] = tool["edge_radius"]
        if kind[T] == MESH:
            verts, tris = meshes[T]
            _, vn = vertex_normals(verts, tris)
            mean_edge = float(np.linalg.norm(verts[tris[:, 1]] - verts[tris[:, 0]],
                                             axis=1).mean())
            band[T] = tool.get("search_distance") or 0.5 * mean_edge
            lo[T], hh[T], dims[T], start, it = build_grid(verts, tris, band[T])
            vs.append(verts)
            ts.append(tris + nv)
            vns.append(vn)
            starts.append(start[1:] + sum(len(i) for i in items))
            items.append(it + nf)
            nv += len(verts)
            nf += len(tris)
            cptr.append(cptr[-1] + int(np.prod(dims[T])))
        else:
            cptr.append(cptr[-1])
        tri_ptr.append(nf)
    return Surfaces(kind, tool_origin.copy(), center, axis, radius, edge, sign, band,
                    np.asarray(tri_ptr, np.int64), np.concatenate(vs), np.concatenate(ts),
                    np.concatenate(vns), lo, hh, dims, np.asarray(cptr, np.int64),
                    np.concatenate(starts), np.concatenate(items),
                    np.zeros((n_pairs, 3)), np.full(n_pairs, np.inf),
                    -np.ones(n_pairs, np.int64), np.zeros(n_pairs), np.zeros(n_pairs),
                    np.zeros(n_pairs), np.zeros(n_pairs))


def tool_surfaces(tools, mesh, base_dir, tools_arr, n_pairs):
    """:class:`Surfaces` of the scene's tools on the set-up's :class:`Tools`
    (the mesh files read again; :func:`shape_problems` has refused bad ones)."""
    meshes = {T: tool_surface(t, base_dir) for T, t in enumerate(tools)
              if t.get("kind", "plane") == "mesh"}
    return build_surfaces(tools, meshes, tools_arr.tool_origin, n_pairs)


def shape_problems(tools, mesh, base_dir, size):
    """Checks of the shaped tools that need the stack mesh: ``[(key, message)]``.

    A mesh tool whose file fails :func:`tool_surface` is named with its file and face;
    a shaped tool inside the stack at t = 0 (a node of its side with gap < 0), and an
    open tool surface whose normals point away from the stack, are refused.
    """
    from .contact import tool_region

    problems, meshes = [], {}
    for i, tool in enumerate(tools):
        if tool.get("kind", "plane") == "mesh":
            try:
                meshes[i] = tool_surface(tool, base_dir)
            except ToolMeshError as exc:
                problems.append((f"tools[{i}].mesh", f"tool mesh '{mesh_path(tool, base_dir)}' "
                                                     f"{exc}"))
    for i, tool in enumerate(tools):
        if tool.get("kind", "plane") == "plane" or (tool["kind"] == "mesh"
                                                    and i not in meshes):
            continue
        region = tool_region(tool)
        if not mesh.has_region(region):
            continue
        nodes = np.asarray(mesh.region_nodes(region), dtype=np.int64)
        one = [tool]
        origin = np.zeros((1, 3))
        if tool["displacement"] is not None:
            from wcm_core.schema import evaluate_history
            origin[0] = evaluate_history(tool["displacement"], 0.0)
        surf = build_surfaces(one, {0: meshes[i]} if i in meshes else {}, np.zeros((1, 3)),
                              len(nodes))
        gap = np.empty(len(nodes))
        pair_gaps(mesh.points, nodes, np.zeros(len(nodes), np.int64), np.zeros((1, 3)),
                  origin, surf, gap)
        found = np.isfinite(gap)
        inside = found & (gap < -1e-9 * size)
        if tool["kind"] == "mesh":
            # orientation against the stack: the sign of the gap of a sample of the
            # side's nodes to the whole surface (the band may not reach them)
            verts, tris = meshes[i]
            sample = nodes[::max(1, len(nodes) // 50)]
            sg = [brute_gap(*(mesh.points[n] - origin[0]), verts, tris, surf.vnormals)
                  for n in sample]
            neg = [f for g, f in sg if g < 0.0]
            if len(neg) > 0.5 * len(sg):
                problems.append((f"tools[{i}].mesh", f"tool mesh "
                                 f"'{mesh_path(tool, base_dir)}': face {neg[0]} and its "
                                 "neighbours have normals pointing into the tool (away "
                                 f"from the stack side '{region}'): reverse the face "
                                 "orientation"))
                continue
        if inside.any():
            k = int(np.argmin(np.where(found, gap, np.inf)))
            problems.append((f"tools[{i}]", f"tool '{tool['name']}' is inside the stack at "
                             f"t = 0 (penetration {-gap[k]:.4g} mm at node {int(nodes[k])}); "
                             "place it on or outside the stack surface"))
    return problems, meshes


__all__ = ["KINDS", "ToolMeshError", "build_surfaces", "check_surface", "mesh_path",
           "read_surface", "shape_problems", "tool_surface", "tool_surfaces",
           "vertex_normals"]
