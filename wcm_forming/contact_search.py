"""Gap and normal of a node against a shaped rigid tool (numba kernels).

A tool's surface is fixed in its own frame: a rigid tool translates (prescribed history,
force-controlled travel), so a node at x is looked up at x − (x_T − x_T⁰) against the
surface as built at t = 0, and the spatial search is built once and never rebuilt.

Shapes (:data:`PLANE`, :data:`SPHERE`, :data:`CYLINDER`, :data:`MESH`, :data:`DIE`):

- sphere (centre c, radius R): punch g = |x − c| − R, n = (x − c)/|x − c|; a cavity
  (``inside``) g = R − |x − c|, n = −(x − c)/|x − c|;
- cylinder (axis through c along a): the same with the radial part of x − c;
- die opening (``die``: a flat die face through c with normal a, a round opening of
  radius R_d whose edge is rounded with radius r_f): in the (r, z) half-plane about the
  axis the die is the quarter {r ≥ R_d, z ≤ 0} with its corner rounded, so g = z on the
  face (r ≥ R_d + r_f), g = R_d − r on the opening's wall (z ≤ −r_f), and on the torus
  edge g = |(r, z) − (R_d + r_f, −r_f)| − r_f, n along that offset;
- triangle mesh: the closest point q of the surface to x (closest point to each
  candidate triangle, Ericson 2005, "Real-Time Collision Detection", 5.1.5), the
  smoothed normal n_s = Σ λ_i n_i/|Σ λ_i n_i| interpolated from the angle-weighted
  vertex normals n_i with the barycentric coordinates λ of q, and g = (x − q)·n_s. q
  and n_s are continuous as a node slides across facet edges (both faces share the
  edge's vertex normals), so the contact force does not jump there.

The candidates come from a uniform grid over the tool's faces (cells of about the mean
edge length h): every face is listed in each cell its bounding box, grown by the search
band d, overlaps. The closest of the faces listed in a node's cell is exact within d of
the surface and close up to about a cell beyond it; a node whose cell lists no face is
out of contact, so a node inside the tool deeper than about d + h would be lost (the
penalty keeps penetrations orders of magnitude below it, but an implicit load step's
first iterate sees the whole tool travel of the step: keep that below a cell).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

PLANE, SPHERE, CYLINDER, MESH, DIE = 0, 1, 2, 3, 4

#: per tool: shape kind, the reference point its motion is measured from (its
#: ``tool_origin`` at set-up), centre / axis point, unit axis, radius, edge radius (die),
#: +1 punch / −1 cavity, search band; packed triangle meshes of all tools (faces index the packed
#: vertices; ``tri_ptr`` the face range of each tool), vertex normals; per tool the grid
#: (lower corner, cell size, cells per axis, offset ``cell_ptr`` of its cells in
#: ``cell_start``, CSR ``cell_start``/``cell_items`` of global face ids); per contact pair
#: the current normal, gap, closest face, curvature of the normal field, accumulated slip,
#: the slip at the start of the implicit load step and the augmented-Lagrangian pressure
#: λ (implicit, ``contact.augmented_iterations``; any tool kind)
Surfaces = namedtuple("Surfaces", [
    "kind", "ref", "center", "axis", "radius", "edge_radius", "sign", "band", "tri_ptr",
    "verts", "tris", "vnormals", "grid_lo", "grid_h", "grid_dims", "cell_ptr", "cell_start",
    "cell_items",
    "pair_normal", "pair_gap", "pair_face", "pair_curvature", "pair_slip",
    "pair_slip_start", "pair_lambda"])

#: the per-pair state a snapshot saves
SURFACE_STATE = ("pair_normal", "pair_gap", "pair_face", "pair_curvature", "pair_slip",
                 "pair_slip_start", "pair_lambda")


@njit(cache=True)
def closest_on_triangle(p0, p1, p2, a, b, c):
    """Closest point of triangle abc (3-vectors) to p: (q0, q1, q2, λa, λb, λc)."""
    return _closest(p0, p1, p2, a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2])


@njit(cache=True, inline="always")
def _closest(p0, p1, p2, a0, a1, a2, b0, b1, b2, c0, c1, c2):
    """Closest point of triangle abc to p on scalars (Ericson 2005, 5.1.5; no arrays, so
    the search loop touches no reference counts)."""
    a = (a0, a1, a2)
    b = (b0, b1, b2)
    c = (c0, c1, c2)
    ab = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
    ac = (c[0] - a[0], c[1] - a[1], c[2] - a[2])
    ap = (p0 - a[0], p1 - a[1], p2 - a[2])
    d1 = ab[0] * ap[0] + ab[1] * ap[1] + ab[2] * ap[2]
    d2 = ac[0] * ap[0] + ac[1] * ap[1] + ac[2] * ap[2]
    if d1 <= 0.0 and d2 <= 0.0:
        return a[0], a[1], a[2], 1.0, 0.0, 0.0
    bp = (p0 - b[0], p1 - b[1], p2 - b[2])
    d3 = ab[0] * bp[0] + ab[1] * bp[1] + ab[2] * bp[2]
    d4 = ac[0] * bp[0] + ac[1] * bp[1] + ac[2] * bp[2]
    if d3 >= 0.0 and d4 <= d3:
        return b[0], b[1], b[2], 0.0, 1.0, 0.0
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2], 1.0 - v, v, 0.0
    cp = (p0 - c[0], p1 - c[1], p2 - c[2])
    d5 = ab[0] * cp[0] + ab[1] * cp[1] + ab[2] * cp[2]
    d6 = ac[0] * cp[0] + ac[1] * cp[1] + ac[2] * cp[2]
    if d6 >= 0.0 and d5 <= d6:
        return c[0], c[1], c[2], 0.0, 0.0, 1.0
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return a[0] + w * ac[0], a[1] + w * ac[1], a[2] + w * ac[2], 1.0 - w, 0.0, w
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (b[0] + w * (c[0] - b[0]), b[1] + w * (c[1] - b[1]), b[2] + w * (c[2] - b[2]),
                0.0, 1.0 - w, w)
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return (a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w,
            a[2] + ab[2] * v + ac[2] * w, 1.0 - v - w, v, w)


@njit(cache=True, inline="always")
def _mesh_gap(T, p0, p1, p2, grid_h, grid_lo, grid_dims, cell_ptr, cell_start, cell_items,
              band, verts, tris, vn):
    """(g, n0, n1, n2, face) of point p (tool frame) against the mesh of tool T; g = inf
    and face −1 when its grid cell lists no face."""
    h = grid_h[T]
    c0 = int(math.floor((p0 - grid_lo[T, 0]) / h))
    c1 = int(math.floor((p1 - grid_lo[T, 1]) / h))
    c2 = int(math.floor((p2 - grid_lo[T, 2]) / h))
    d0, d1, d2 = grid_dims[T, 0], grid_dims[T, 1], grid_dims[T, 2]
    if c0 < 0 or c1 < 0 or c2 < 0 or c0 >= d0 or c1 >= d1 or c2 >= d2:
        return np.inf, 0.0, 0.0, 0.0, -1
    cell = cell_ptr[T] + (c0 * d1 + c1) * d2 + c2
    best = np.inf        # any face listed in the cell: exact within the band, close beyond
    face = -1
    q0 = q1 = q2 = l0 = l1 = l2 = 0.0
    for k in range(cell_start[cell], cell_start[cell + 1]):
        f = cell_items[k]
        ia, ib, ic = tris[f, 0], tris[f, 1], tris[f, 2]
        r = _closest(p0, p1, p2, verts[ia, 0], verts[ia, 1], verts[ia, 2], verts[ib, 0],
                     verts[ib, 1], verts[ib, 2], verts[ic, 0], verts[ic, 1], verts[ic, 2])
        dd = (p0 - r[0]) ** 2 + (p1 - r[1]) ** 2 + (p2 - r[2]) ** 2
        if dd < best:
            best, face = dd, f
            q0, q1, q2, l0, l1, l2 = r
    if face < 0:
        return np.inf, 0.0, 0.0, 0.0, -1
    a, b, c = tris[face, 0], tris[face, 1], tris[face, 2]
    n0 = l0 * vn[a, 0] + l1 * vn[b, 0] + l2 * vn[c, 0]
    n1 = l0 * vn[a, 1] + l1 * vn[b, 1] + l2 * vn[c, 1]
    n2 = l0 * vn[a, 2] + l1 * vn[b, 2] + l2 * vn[c, 2]
    s = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    n0, n1, n2 = n0 * s, n1 * s, n2 * s
    return (p0 - q0) * n0 + (p1 - q1) * n1 + (p2 - q2) * n2, n0, n1, n2, face


@njit(cache=True)
def pair_normal_gap(j, i, T, x, tool_n, tool_pos, surf):
    """Gap and unit normal of contact pair j (node i, tool T): a plane's from its normal and
    position (written to ``surf``), a shaped tool's as :func:`surface_gaps` left them."""
    if surf.kind[T] == PLANE:
        n0, n1, n2 = tool_n[T, 0], tool_n[T, 1], tool_n[T, 2]
        g = ((x[i, 0] - tool_pos[T, 0]) * n0 + (x[i, 1] - tool_pos[T, 1]) * n1
             + (x[i, 2] - tool_pos[T, 2]) * n2)
        surf.pair_gap[j] = g
        surf.pair_normal[j, 0], surf.pair_normal[j, 1], surf.pair_normal[j, 2] = n0, n1, n2
        return g, n0, n1, n2
    return (surf.pair_gap[j], surf.pair_normal[j, 0], surf.pair_normal[j, 1],
            surf.pair_normal[j, 2])


@njit(cache=True)
def surface_gaps(x, pr_node, pr_tool, tool_pos, surf):
    """Gap, unit normal (from the tool into the stack), closest face (meshes; −1
    otherwise) and signed curvature of the normal field of every pair of a shaped tool,
    into ``surf.pair_gap``, ``pair_normal``, ``pair_face``, ``pair_curvature`` (planes
    are left to the kernels). ∂n/∂x = curvature · (P − n⊗n), P = I for a sphere,
    I − a⊗a for a cylinder; 0 for a mesh (flat facets). The arrays are unpacked once
    here so that the pair loop touches no reference counts."""
    kind, ref, center, axis, radius, sign = (surf.kind, surf.ref, surf.center, surf.axis,
                                             surf.radius, surf.sign)
    grid_h, grid_lo, grid_dims, cell_ptr = surf.grid_h, surf.grid_lo, surf.grid_dims, \
        surf.cell_ptr
    cell_start, cell_items, band = surf.cell_start, surf.cell_items, surf.band
    verts, tris, vn = surf.verts, surf.tris, surf.vnormals
    gap, nrm, face, curv = surf.pair_gap, surf.pair_normal, surf.pair_face, \
        surf.pair_curvature
    for j in range(pr_node.shape[0]):
        T = pr_tool[j]
        k = kind[T]
        if k == PLANE:
            continue
        i = pr_node[j]
        p0 = x[i, 0] - (tool_pos[T, 0] - ref[T, 0])
        p1 = x[i, 1] - (tool_pos[T, 1] - ref[T, 1])
        p2 = x[i, 2] - (tool_pos[T, 2] - ref[T, 2])
        if k == MESH:
            g, n0, n1, n2, f = _mesh_gap(T, p0, p1, p2, grid_h, grid_lo, grid_dims, cell_ptr,
                                         cell_start, cell_items, band, verts, tris, vn)
            gap[j], nrm[j, 0], nrm[j, 1], nrm[j, 2], face[j], curv[j] = g, n0, n1, n2, f, 0.0
            continue
        d0 = p0 - center[T, 0]
        d1 = p1 - center[T, 1]
        d2 = p2 - center[T, 2]
        if k == DIE:
            a0, a1, a2 = axis[T, 0], axis[T, 1], axis[T, 2]
            z = d0 * a0 + d1 * a1 + d2 * a2
            r0, r1, r2 = d0 - z * a0, d1 - z * a1, d2 - z * a2
            r = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            if r > 0.0:
                r0, r1, r2 = r0 / r, r1 / r, r2 / r
            face[j] = -1
            curv[j] = 0.0        # the tangent keeps n fixed on the die
            rf = surf.edge_radius[T]
            rc = radius[T] + rf
            if r >= rc:                          # the die face
                gap[j], nrm[j, 0], nrm[j, 1], nrm[j, 2] = z, a0, a1, a2
            elif z <= -rf:                       # the opening's wall
                gap[j], nrm[j, 0], nrm[j, 1], nrm[j, 2] = radius[T] - r, -r0, -r1, -r2
            else:                                # the rounded edge (torus)
                dr, dz = r - rc, z + rf
                dist = math.sqrt(dr * dr + dz * dz)
                if dist == 0.0:
                    gap[j], nrm[j, 0], nrm[j, 1], nrm[j, 2] = np.inf, 0.0, 0.0, 0.0
                    continue
                gap[j] = dist - rf
                nrm[j, 0] = (dr * r0 + dz * a0) / dist
                nrm[j, 1] = (dr * r1 + dz * a1) / dist
                nrm[j, 2] = (dr * r2 + dz * a2) / dist
            continue
        if k == CYLINDER:
            da = d0 * axis[T, 0] + d1 * axis[T, 1] + d2 * axis[T, 2]
            d0, d1, d2 = d0 - da * axis[T, 0], d1 - da * axis[T, 1], d2 - da * axis[T, 2]
        r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        face[j] = -1
        if r == 0.0:
            gap[j], nrm[j, 0], nrm[j, 1], nrm[j, 2], curv[j] = np.inf, 0.0, 0.0, 0.0, 0.0
            continue
        sg = sign[T]
        gap[j] = sg * (r - radius[T])
        nrm[j, 0], nrm[j, 1], nrm[j, 2] = sg * d0 / r, sg * d1 / r, sg * d2 / r
        curv[j] = sg / r


@njit(cache=True)
def pair_gaps(x, pr_node, pr_tool, tool_n, tool_pos, surf, out):
    """Gap of every pair at positions x with the tools' points at tool_pos (planes as
    (x − x_T)·n); out (n_pairs,). Overwrites the pairs' state in ``surf``."""
    surface_gaps(x, pr_node, pr_tool, tool_pos, surf)
    for j in range(pr_node.shape[0]):
        i, T = pr_node[j], pr_tool[j]
        if surf.kind[T] == PLANE:
            out[j] = ((x[i, 0] - tool_pos[T, 0]) * tool_n[T, 0]
                      + (x[i, 1] - tool_pos[T, 1]) * tool_n[T, 1]
                      + (x[i, 2] - tool_pos[T, 2]) * tool_n[T, 2])
        else:
            out[j] = surf.pair_gap[j]


@njit(cache=True)
def brute_gap(p0, p1, p2, verts, tris, vnormals):
    """(g, face) of a point against every face of a mesh (no band; for the checks)."""
    best, face = np.inf, -1
    q0 = q1 = q2 = l0 = l1 = l2 = 0.0
    for f in range(tris.shape[0]):
        r = closest_on_triangle(p0, p1, p2, verts[tris[f, 0]], verts[tris[f, 1]],
                                verts[tris[f, 2]])
        d2 = (p0 - r[0]) ** 2 + (p1 - r[1]) ** 2 + (p2 - r[2]) ** 2
        if d2 < best:
            best, face = d2, f
            q0, q1, q2, l0, l1, l2 = r
    a, b, c = tris[face, 0], tris[face, 1], tris[face, 2]
    g = 0.0
    for k in range(3):
        nk = l0 * vnormals[a, k] + l1 * vnormals[b, k] + l2 * vnormals[c, k]
        g += ((p0, p1, p2)[k] - (q0, q1, q2)[k]) * nk
    return g, face


def build_grid(verts, tris, band, max_cells=2_000_000):
    """Uniform grid over one mesh: (lower corner, cell size, dims, cell_start, items).

    Cell size: the mean edge length, grown until the grid has at most ``max_cells``
    cells; the grid spans the faces' bounding box grown by the band."""
    v = verts[tris]
    edges = np.linalg.norm(v - np.roll(v, 1, axis=1), axis=2)
    h = max(float(edges.mean()), band)
    lo = v.reshape(-1, 3).min(axis=0) - band
    hi = v.reshape(-1, 3).max(axis=0) + band
    while True:
        dims = np.maximum(np.ceil((hi - lo) / h).astype(np.int64), 1)
        if np.prod(dims) <= max_cells:
            break
        h *= 1.25
    flo = np.floor((v.min(axis=1) - band - lo) / h).astype(np.int64)
    fhi = np.floor((v.max(axis=1) + band - lo) / h).astype(np.int64)
    flo = np.clip(flo, 0, dims - 1)
    fhi = np.clip(fhi, 0, dims - 1)
    cells, items = [], []
    for f in range(len(tris)):
        r = [np.arange(flo[f, k], fhi[f, k] + 1) for k in range(3)]
        c = ((r[0][:, None, None] * dims[1] + r[1][None, :, None]) * dims[2]
             + r[2][None, None, :]).ravel()
        cells.append(c)
        items.append(np.full(c.size, f, dtype=np.int64))
    cells = np.concatenate(cells)
    items = np.concatenate(items)
    order = np.argsort(cells, kind="stable")
    start = np.zeros(int(np.prod(dims)) + 1, dtype=np.int64)
    np.add.at(start, cells + 1, 1)
    return lo, h, dims, np.cumsum(start), items[order]


__all__ = ["CYLINDER", "DIE", "MESH", "PLANE", "SPHERE", "SURFACE_STATE", "Surfaces", "brute_gap",
           "build_grid", "closest_on_triangle", "pair_gaps", "surface_gaps"]
