"""Mesh files through meshio: import of Gmsh / Abaqus meshes, VTU + PVD output.

Import keeps the named sets: Abaqus ``*NSET`` / ``*ELSET`` and Gmsh physical groups.
Sets of hexahedra become element sets; sets of quads (boundary surfaces) become faces;
node sets stay node sets. Nodes not used by any hexahedron are dropped.
"""

from __future__ import annotations

import os
import xml.sax.saxutils

import numpy as np

from . import hexgeom
from .errors import MeshError
from .mesh import Mesh

_HEX = ("hexahedron",)
_QUAD = ("quad",)


def read_mesh(path):
    """Read a hexahedral mesh with its named sets.

    Parameters
    ----------
    path : str or path-like
        Any format meshio reads (``.msh``, ``.inp``, ``.vtu``, …).

    Returns
    -------
    Mesh
        With ``faces`` from quad sets, ``element_sets`` from hexahedron sets and
        ``node_sets`` from point sets. Material frames default to the identity; the
        scene sets per-set fiber angles.
    """
    try:
        import meshio  # lazy: only reading/writing mesh files needs it

        m = meshio.read(path)
    except Exception as exc:
        raise MeshError(f"mesh file '{path}' could not be read: {exc}") from exc
    hex_blocks = [i for i, c in enumerate(m.cells) if c.type in _HEX]
    if not hex_blocks:
        types = ", ".join(sorted({c.type for c in m.cells})) or "none"
        raise MeshError(f"mesh file '{path}' has no 8-node hexahedra (cell types: {types})")
    cells = np.concatenate([m.cells[i].data for i in hex_blocks])
    offsets = np.cumsum([0] + [len(m.cells[i].data) for i in hex_blocks])
    used = np.unique(cells)
    renumber = -np.ones(len(m.points), dtype=np.int64)
    renumber[used] = np.arange(len(used))
    points = np.zeros((len(used), 3))
    points[:, : m.points.shape[1]] = m.points[used]
    mesh = Mesh(points, renumber[cells])

    for name, per_block in {**_gmsh_physical_sets(m), **m.cell_sets}.items():
        if name.startswith("gmsh:"):
            continue
        elems, quads = [], []
        for bi, idx in enumerate(per_block):
            if idx is None or len(idx) == 0:
                continue
            block = m.cells[bi]
            if block.type in _HEX:
                k = hex_blocks.index(bi)
                elems.append(offsets[k] + np.asarray(idx, dtype=np.int64))
            elif block.type in _QUAD:
                quads.append(renumber[block.data[np.asarray(idx, dtype=np.int64)]])
        if elems:
            mesh.add_element_set(name, np.concatenate(elems))
        if quads:
            q = np.concatenate(quads)
            if np.any(q < 0):
                raise MeshError(f"face set '{name}' uses nodes of no hexahedron")
            mesh.faces[name] = _orient_outward(mesh, q)
            mesh.add_node_set(name, q.ravel())
    for name, idx in m.point_sets.items():
        ids = renumber[np.asarray(idx, dtype=np.int64)]
        mesh.add_node_set(name, ids[ids >= 0])
    mesh.check_jacobians(what=f"mesh file '{path}'")
    return mesh


_DIM = {"hexahedron": 3, "quad": 2, "triangle": 2, "tetra": 3, "line": 1, "vertex": 0}


def _gmsh_physical_sets(m):
    """Gmsh physical groups as cell sets: name -> per-block index arrays."""
    tags = m.cell_data.get("gmsh:physical")
    if not tags or not m.field_data:
        return {}
    sets = {}
    for name, (tag, dim) in ((k, v[:2]) for k, v in m.field_data.items() if len(v) >= 2):
        per_block = [np.flatnonzero(np.asarray(t) == tag) if _DIM.get(c.type) == dim else None
                     for c, t in zip(m.cells, tags)]
        if any(b is not None and len(b) for b in per_block):
            sets[name] = per_block
    return sets


def _orient_outward(mesh, quads):
    """Replace each quad by the matching element face, which is outward by construction."""
    elem_faces = mesh.cells[:, hexgeom.FACES].reshape(-1, 4)
    lookup = {tuple(k): i for i, k in enumerate(np.sort(elem_faces, axis=1))}
    out = np.empty_like(quads)
    for i, q in enumerate(quads):
        j = lookup.get(tuple(np.sort(q)))
        if j is None:
            raise MeshError(f"quad {q.tolist()} of a face set is not a face of any hexahedron")
        out[i] = elem_faces[j]
    return out


def write_vtu(path, mesh, points=None, point_data=None, cell_data=None):
    """Write one VTU file atomically (temporary file, then rename).

    Parameters
    ----------
    path : str
        Target file.
    mesh : Mesh
    points : ndarray (n, 3), optional
        Current coordinates (the deformed mesh); defaults to the reference.
    point_data, cell_data : dict of str -> ndarray
        Nodal fields (n, …) and element fields (m, …).
    """
    pts = mesh.points if points is None else np.asarray(points)
    cd = {k: [_columns(v, mesh.n_elements)] for k, v in (cell_data or {}).items()}
    pd = {k: _columns(v, mesh.n_nodes) for k, v in (point_data or {}).items()}
    import meshio

    m = meshio.Mesh(pts, [("hexahedron", mesh.cells)], point_data=pd, cell_data=cd)
    tmp = f"{path}.tmp.vtu"
    meshio.write(tmp, m, file_format="vtu")
    os.replace(tmp, path)


def _columns(v, n):
    """(n,) for a scalar field, (n, k) otherwise — also for n = 1 (squeeze() made a
    one-element mesh's scalar a 0-d array, which meshio refused)."""
    a = np.asarray(v).reshape(n, -1)
    return a[:, 0] if a.shape[1] == 1 else a


def write_pvd(path, entries):
    """Write a ParaView collection of ``(time, relative_file)`` entries atomically."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, f in entries:
        lines.append(f'    <DataSet timestep="{t:.12g}" group="" part="0" '
                     f'file={xml.sax.saxutils.quoteattr(f)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write("\n".join(lines))
    os.replace(tmp, path)
