"""Hexahedral meshes of ply stacks with named regions and material frames.

A :class:`Mesh` is immutable in spirit (as scikit-fem's): submodels never move its
``points``; the current geometry is the registry field ``coordinates``.

Regions are looked up by name: faces (quads, outward oriented), node sets and element
sets. The stack generator names the faces ``left`` (x = x0), ``right`` (x = x0 + Lx),
``front`` (y = y0), ``back`` (y = y0 + Ly), ``bottom`` (z = z0), ``top`` (z = z0 + H),
the node set of each face by the same name, the element sets ``ply1`` … ``plyN`` and
``all`` (nodes and elements).

Plies as separate bodies: an interface between plies k and k+1 given as ``sliding``
gets two coincident node layers, the top of ply k and the bottom of ply k+1
(:class:`PlyInterface`); ``merged_node`` maps every node to the node it would be in the
bonded stack, so a model that needs one field through the stack (the flow) can work on
:func:`merged_mesh`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import hexgeom
from .errors import MeshError


@dataclass
class Mesh:
    """A hexahedral mesh with regions and per-element material frames.

    Attributes
    ----------
    points : ndarray (n, 3)
        Reference node coordinates (mm).
    cells : ndarray (m, 8)
        Hexahedra in VTK/Abaqus node order (see :mod:`wcm_core.hexgeom`).
    node_sets, element_sets : dict of str -> ndarray of int
        Named sets.
    faces : dict of str -> ndarray (k, 4)
        Named boundary faces as node quads, outward normals by the right-hand rule.
    frames : ndarray (m, 3, 3)
        Reference material frame per element; rows: fiber a, in-plane perpendicular b,
        stacking normal n.
    ply : ndarray (m,)
        Ply index per element (0-based; -1 when unknown).
    ply_angles : ndarray
        Fiber angle of each ply in degrees (about the stacking normal, from x).
    interfaces : list of PlyInterface
        The sliding ply interfaces (coincident node pairs); empty for a bonded stack.
    merged_node : ndarray (n,) of int or None
        Node id of each node in the bonded numbering (both nodes of a sliding pair map to
        one); None when every interface is bonded.
    """

    points: np.ndarray
    cells: np.ndarray
    node_sets: dict = field(default_factory=dict)
    element_sets: dict = field(default_factory=dict)
    faces: dict = field(default_factory=dict)
    frames: np.ndarray | None = None
    ply: np.ndarray | None = None
    ply_angles: np.ndarray = field(default_factory=lambda: np.zeros(0))
    interfaces: list = field(default_factory=list)
    merged_node: np.ndarray | None = None

    def __post_init__(self):
        self.points = np.ascontiguousarray(self.points, dtype=float)
        self.cells = np.ascontiguousarray(self.cells, dtype=np.int64)
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            raise MeshError(f"points must have shape (n, 3), got {self.points.shape}")
        if self.cells.ndim != 2 or self.cells.shape[1] != 8:
            raise MeshError(f"cells must be 8-node hexahedra, shape (m, 8), got {self.cells.shape}")
        if self.cells.size and (self.cells.min() < 0 or self.cells.max() >= len(self.points)):
            raise MeshError("cells refer to nodes that do not exist")
        if self.frames is None:
            self.frames = np.broadcast_to(np.eye(3), (self.n_elements, 3, 3)).copy()
        if self.ply is None:
            self.ply = -np.ones(self.n_elements, dtype=np.int64)
        self.node_sets.setdefault("all", np.arange(self.n_nodes))
        self.element_sets.setdefault("all", np.arange(self.n_elements))

    @property
    def n_nodes(self):
        return len(self.points)

    @property
    def n_elements(self):
        return len(self.cells)

    # -- regions ------------------------------------------------------------------
    def regions(self):
        """All region names (faces, node sets, element sets)."""
        return sorted(set(self.faces) | set(self.node_sets) | set(self.element_sets))

    def has_region(self, name):
        return name in self.faces or name in self.node_sets or name in self.element_sets

    def _missing(self, name):
        regions = ", ".join(self.regions())
        return MeshError(f"region '{name}' is not in the mesh; regions: {regions}")

    def region_nodes(self, name):
        """Sorted node ids of a face, node set or element set."""
        if name in self.node_sets:
            return np.asarray(self.node_sets[name])
        if name in self.faces:
            return np.unique(self.faces[name])
        if name in self.element_sets:
            return np.unique(self.cells[self.element_sets[name]])
        raise self._missing(name)

    def region_elements(self, name):
        """Element ids of an element set, or of the elements touching a face / node set."""
        if name in self.element_sets:
            return np.asarray(self.element_sets[name])
        nodes = self.region_nodes(name)
        mask = np.isin(self.cells, nodes)
        need = 4 if name in self.faces else 1
        return np.flatnonzero(mask.sum(axis=1) >= need)

    def region_faces(self, name):
        """Quads (k, 4) of a named face; a node set gives the boundary quads it covers."""
        if name in self.faces:
            return np.asarray(self.faces[name])
        nodes = self.region_nodes(name)
        b = self.boundary_faces()
        return b[np.all(np.isin(b, nodes), axis=1)]

    def boundary_faces(self):
        """All boundary quads (faces used by one element only), outward oriented."""
        quads = self.cells[:, hexgeom.FACES].reshape(-1, 4)
        key = np.sort(quads, axis=1)
        _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        return quads[counts[inv.ravel()] == 1]

    # -- geometry -----------------------------------------------------------------
    def volumes(self, points=None):
        """Element volumes (mm³) on ``points`` (default: the reference geometry)."""
        return hexgeom.volumes(self.points if points is None else points, self.cells)

    def centroids(self, points=None):
        p = self.points if points is None else points
        return p[self.cells].mean(axis=1)

    def check_jacobians(self, points=None, what="mesh"):
        """Raise a MeshError naming the first inverted element (corner Jacobian ≤ 0)."""
        det = hexgeom.jacobian_determinants(self.points if points is None else points, self.cells)
        bad = np.flatnonzero(det.min(axis=1) <= 0.0)
        if bad.size:
            e = int(bad[0])
            raise MeshError(f"{what}: element {e} is inverted or degenerate (corner Jacobian "
                            f"{det[e].min():.3g}); {bad.size} such element(s); check the node "
                            f"order (VTK/Abaqus C3D8) and the geometry")

    def to_skfem(self, points=None):
        """The same mesh as a scikit-fem ``MeshHex1`` (node order converted)."""
        from skfem import MeshHex1

        p = self.points if points is None else points
        return MeshHex1(np.ascontiguousarray(p.T), np.ascontiguousarray(
            self.cells[:, hexgeom.SKFEM_FROM_VTK].T), sort_t=False)

    def add_node_set(self, name, nodes):
        self.node_sets[name] = np.unique(np.asarray(nodes, dtype=np.int64))

    def add_element_set(self, name, elements):
        self.element_sets[name] = np.unique(np.asarray(elements, dtype=np.int64))


@dataclass
class PlyInterface:
    """A sliding interface between two plies of a stack: coincident node pairs.

    Attributes
    ----------
    index : int
        1-based: the interface between ply ``index`` and ply ``index + 1``.
    lower, upper : ndarray (k,) of int
        Node of the lower ply's top and the coincident node of the upper ply's bottom.
    lower_quads, upper_quads : ndarray (q, 4)
        The faces of both sides (the lower's oriented out of the lower ply, +normal).
    """

    index: int
    lower: np.ndarray
    upper: np.ndarray
    lower_quads: np.ndarray
    upper_quads: np.ndarray


def merged_mesh(mesh):
    """The bonded view of a stack with sliding interfaces: the same elements, every
    coincident pair of nodes one node (``mesh.merged_node``), regions mapped; its
    ``split_of`` maps the nodes of ``mesh`` to it. A mesh without sliding interfaces is
    returned as is. Positions: the mean of the coincident nodes (equal at t = 0)."""
    if mesh.merged_node is None:
        return mesh
    cached = getattr(mesh, "_merged", None)
    if cached is not None:
        return cached
    m = mesh.merged_node
    n = int(m.max()) + 1
    count = np.bincount(m, minlength=n).astype(float)
    pts = np.stack([np.bincount(m, mesh.points[:, c], n) for c in range(3)], axis=1)
    out = Mesh(pts / count[:, None], m[mesh.cells],
               node_sets={k: np.unique(m[v]) for k, v in mesh.node_sets.items() if k != "all"},
               element_sets=dict(mesh.element_sets),
               faces={k: m[v] for k, v in mesh.faces.items()}, frames=mesh.frames,
               ply=mesh.ply, ply_angles=mesh.ply_angles)
    out.split_of = m
    mesh._merged = out
    return out


def frames_from_angles(angles_deg, normal=(0.0, 0.0, 1.0)):
    """Material frames (m, 3, 3) for in-plane fiber angles about ``normal`` (from x)."""
    th = np.radians(np.asarray(angles_deg, dtype=float))
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    # reference in-plane direction: x projected on the ply plane (y when n is along x)
    e1 = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = e1 - n * (e1 @ n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    a = np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2
    b = np.cross(n, a)
    return np.stack([a, b, np.broadcast_to(n, a.shape)], axis=1)


def _spacing(n, length):
    return np.linspace(0.0, length, n + 1)


def stack_mesh(size, elements, thickness, angles=0.0, elements_through=1, origin=(0, 0, 0),
               interfaces="bonded"):
    """Rectangular ply stack of hexahedra.

    Parameters
    ----------
    size : (float, float)
        In-plane size Lx, Ly (mm).
    elements : (int, int)
        In-plane element counts nx, ny.
    thickness : sequence of float
        Thickness of each ply (mm), bottom to top; its length is the ply count.
    angles : float or sequence of float
        Fiber angle of each ply (degrees from x about z).
    elements_through : int or sequence of int
        Elements per ply through the thickness.
    origin : (float, float, float)
        Corner with the smallest coordinates.
    interfaces : str or sequence of str
        ``"bonded"`` (shared nodes) or ``"sliding"`` (two coincident node layers, a
        :class:`PlyInterface`) for each of the n − 1 ply interfaces, bottom to top.

    Returns
    -------
    Mesh

    Examples
    --------
    >>> m = stack_mesh((10.0, 5.0), (4, 2), [0.5, 0.5], angles=[0.0, 90.0])
    >>> m.n_nodes, m.n_elements, sorted(m.element_sets)[:3]
    (45, 16, ['all', 'ply1', 'ply2'])
    """
    thickness = np.atleast_1d(np.asarray(thickness, dtype=float))
    n_plies = len(thickness)
    angles = np.broadcast_to(np.asarray(angles, dtype=float), (n_plies,)).copy()
    through = np.broadcast_to(np.asarray(elements_through, dtype=np.int64), (n_plies,)).copy()
    nx, ny = (int(e) for e in elements)
    lx, ly = (float(s) for s in size)
    if nx < 1 or ny < 1 or np.any(through < 1) or lx <= 0 or ly <= 0 or np.any(thickness <= 0):
        raise MeshError("stack mesh needs positive sizes, thicknesses and element counts")
    kinds = list(np.broadcast_to(np.asarray(interfaces, dtype=object), (max(n_plies - 1, 0),)))
    if any(k not in ("bonded", "sliding") for k in kinds):
        raise MeshError(f"ply interfaces must be 'bonded' or 'sliding', got {kinds}")
    z = [0.0]
    ply_of_layer = []
    for k in range(n_plies):
        dz = thickness[k] / through[k]
        z += [z[-1] + dz * (j + 1) for j in range(through[k])]
        ply_of_layer += [k] * int(through[k])
    z = np.array(z)
    z[-1] = thickness.sum()
    nz = len(z) - 1
    # node layers: a sliding interface has its plane twice (top of the ply below, bottom
    # of the ply above); element layer K spans node layers bot[K] .. bot[K] + 1
    layer_z, merged_layer, bot = [z[0]], [0], []
    for K in range(nz):
        bot.append(len(layer_z) - 1)
        layer_z.append(z[K + 1])
        merged_layer.append(K + 1)
        ply_k = ply_of_layer[K]
        if K + 1 < nz and ply_of_layer[K + 1] != ply_k and kinds[ply_k] == "sliding":
            layer_z.append(z[K + 1])
            merged_layer.append(K + 1)
    layer_z, merged_layer, bot = np.array(layer_z), np.array(merged_layer), np.array(bot)
    nl = len(layer_z)
    x, y = _spacing(nx, lx), _spacing(ny, ly)
    X, Y, Z = np.meshgrid(x, y, layer_z, indexing="ij")
    points = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1) + np.asarray(origin, float)

    def nid(i, j, k):
        return (i * (ny + 1) + j) * nl + k

    I, J, K = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    I, J, K = I.ravel(), J.ravel(), K.ravel()
    B = bot[K]
    cells = np.stack([nid(I, J, B), nid(I + 1, J, B), nid(I + 1, J + 1, B), nid(I, J + 1, B),
                      nid(I, J, B + 1), nid(I + 1, J, B + 1), nid(I + 1, J + 1, B + 1),
                      nid(I, J + 1, B + 1)], axis=1)
    ply = np.asarray(ply_of_layer)[K]
    mesh = Mesh(points, cells, frames=frames_from_angles(angles[ply]), ply=ply,
                ply_angles=angles)
    # faces: local hex faces of boundary elements, outward oriented
    f = hexgeom.FACES
    sel = {
        "bottom": (K == 0, f[0]), "top": (K == nz - 1, f[1]),
        "front": (J == 0, f[2]), "back": (J == ny - 1, f[3]),
        "left": (I == 0, f[4]), "right": (I == nx - 1, f[5]),
    }
    for name, (mask, local) in sel.items():
        quads = cells[mask][:, local]
        mesh.faces[name] = quads
        mesh.node_sets[name] = np.unique(quads)
    for k in range(n_plies):
        mesh.element_sets[f"ply{k + 1}"] = np.flatnonzero(ply == k)
    if nl > nz + 1:
        IJ = np.arange((nx + 1) * (ny + 1))
        mesh.merged_node = (IJ[:, None] * (nz + 1) + merged_layer[None, :]).ravel()
        for K_top in np.flatnonzero(np.diff(bot) == 2):   # element layer below a split
            lower_k = int(ply_of_layer[K_top])
            lo_layer = bot[K_top] + 1
            sel_lo = K == K_top
            sel_up = K == K_top + 1
            mesh.interfaces.append(PlyInterface(
                lower_k + 1, IJ * nl + lo_layer, IJ * nl + lo_layer + 1,
                cells[sel_lo][:, f[1]], cells[sel_up][:, f[0]]))
    return mesh


def select_nodes(points, box=None, cylinder=None, sphere=None, tol=1e-9):
    """Node ids inside a box ``[[lo], [hi]]``, a z-axis cylinder (outside it with
    ``outside`` true) or a sphere."""
    p = np.asarray(points)
    mask = np.ones(len(p), dtype=bool)
    if box is not None:
        lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
        mask &= np.all((p >= lo - tol) & (p <= hi + tol), axis=1)
    if cylinder is not None:
        c = np.asarray(cylinder["center"], float)
        r = np.hypot(p[:, 0] - c[0], p[:, 1] - c[1])
        inside = r <= cylinder["radius"] + tol
        mask &= ~inside if cylinder.get("outside") else inside
    if sphere is not None:
        c = np.asarray(sphere["center"], float)
        mask &= np.linalg.norm(p - c, axis=1) <= sphere["radius"] + tol
    return np.flatnonzero(mask)
