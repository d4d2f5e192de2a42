"""Triangle surfaces of simple tools, for mesh tools in tests, studies and examples.

Each returns ``(verts (n, 3), tris (m, 3))`` with the faces oriented so that their
normals point out of the tool (into the stack); :func:`write_surface` writes one with
meshio (the format from the file's extension: .stl, .obj, .vtu, .msh, ...).
"""

from __future__ import annotations

import numpy as np


def sphere_surface(center, radius, subdivisions=3):
    """Icosphere: an icosahedron subdivided ``subdivisions`` times, projected on the
    sphere (20·4^k faces), outward normals."""
    t = (1.0 + 5 ** 0.5) / 2.0
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(subdivisions):
        mid = {}

        def middle(a, b, mid=mid):
            key = (min(a, b), max(a, b))
            if key not in mid:
                p = verts[a] + verts[b]
                verts.append(p / np.linalg.norm(p))
                mid[key] = len(verts) - 1
            return mid[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = middle(a, b), middle(b, c), middle(c, a)
            new += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        faces = new
    verts = np.asarray(center, float) + radius * np.array(verts)
    return verts, np.array(faces, dtype=np.int64)


def cylinder_surface(center, radius, length, n_around, n_along=1, axis=1, angles=None):
    """Open cylindrical surface about the line through ``center`` along coordinate
    ``axis`` (0, 1, 2), ``n_around`` facets over the angle range ``angles`` (radians,
    measured from coordinate (axis + 1) % 3 towards (axis + 2) % 3: from +z towards +x
    for axis 1; default the full circle), outward normals."""
    a0, a1 = (0.0, 2 * np.pi) if angles is None else angles
    full = angles is None
    n_ang = n_around if full else n_around + 1
    th = a0 + (a1 - a0) * np.arange(n_ang) / n_around
    s = np.linspace(-0.5 * length, 0.5 * length, n_along + 1)
    u, w = (axis + 1) % 3, (axis + 2) % 3       # (u, w) plane, right-handed with axis
    pts = np.zeros((len(s), n_ang, 3))
    pts[..., axis] = s[:, None]
    pts[..., u] = radius * np.cos(th)[None, :]
    pts[..., w] = radius * np.sin(th)[None, :]
    verts = pts.reshape(-1, 3) + np.asarray(center, float)
    idx = np.arange(len(s) * n_ang).reshape(len(s), n_ang)
    tris = []
    for i in range(n_along):
        for j in range(n_around):
            jn = (j + 1) % n_ang
            a, b, c, d = idx[i, j], idx[i, jn], idx[i + 1, jn], idx[i + 1, j]
            tris += [[a, b, c], [a, c, d]]
    tris = np.array(tris, dtype=np.int64)
    # orient outward: the normal of the first face against its radial direction
    v = verts[tris[0]]
    nrm = np.cross(v[1] - v[0], v[2] - v[0])
    r = v.mean(axis=0) - np.asarray(center, float)
    r[axis] = 0.0
    if nrm @ r < 0:
        tris = tris[:, ::-1].copy()
    return verts, tris


def rectangle_surface(point, normal, size, n=(1, 1)):
    """A flat rectangle of ``size`` (two side lengths) centred at ``point``, normal
    ``normal`` (the face normals), ``n`` quads per side each split in two triangles."""
    nrm = np.asarray(normal, float) / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = helper - (helper @ nrm) * nrm
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)
    s = np.linspace(-0.5, 0.5, n[0] + 1) * size[0]
    r = np.linspace(-0.5, 0.5, n[1] + 1) * size[1]
    verts = (np.asarray(point, float) + s[:, None, None] * e1 + r[None, :, None] * e2)
    verts = verts.reshape(-1, 3)
    idx = np.arange(verts.shape[0]).reshape(n[0] + 1, n[1] + 1)
    tris = []
    for i in range(n[0]):
        for j in range(n[1]):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            tris += [[a, b, c], [a, c, d]]     # e1 × e2 = n: counter-clockwise about n
    return verts, np.array(tris, dtype=np.int64)


def write_surface(path, verts, tris):
    """Write a triangle surface with meshio (format from the extension)."""
    import meshio

    meshio.write(path, meshio.Mesh(np.asarray(verts, float), [("triangle", np.asarray(tris))]))


__all__ = ["cylinder_surface", "rectangle_surface", "sphere_surface", "write_surface"]
