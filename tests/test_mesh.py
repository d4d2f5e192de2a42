import meshio
import numpy as np
import pytest

from wcm_core import MeshError, hexgeom, read_mesh, stack_mesh, write_vtu
from wcm_core.mesh import Mesh


def test_stack_counts_regions_volumes_angles():
    m = stack_mesh((10.0, 4.0), (5, 2), [0.3, 0.5, 0.2], angles=[0.0, 45.0, 90.0],
                   elements_through=[1, 2, 1], origin=(1.0, 2.0, 3.0))
    nz = 4
    assert m.n_nodes == 6 * 3 * (nz + 1)
    assert m.n_elements == 5 * 2 * nz
    assert np.isclose(m.volumes().sum(), 10.0 * 4.0 * 1.0)
    assert np.all(m.volumes() > 0)
    # regions: faces on the right planes, with the right number of quads
    p = m.points
    assert np.allclose(p[m.node_sets["left"], 0], 1.0)
    assert np.allclose(p[m.node_sets["right"], 0], 11.0)
    assert np.allclose(p[m.node_sets["front"], 1], 2.0)
    assert np.allclose(p[m.node_sets["back"], 1], 6.0)
    assert np.allclose(p[m.node_sets["bottom"], 2], 3.0)
    assert np.allclose(p[m.node_sets["top"], 2], 4.0)
    assert len(m.faces["top"]) == 10 and len(m.faces["left"]) == 2 * nz
    # ply element sets and their volumes
    for k, t in enumerate([0.3, 0.5, 0.2]):
        e = m.element_sets[f"ply{k + 1}"]
        assert np.isclose(m.volumes()[e].sum(), 40.0 * t)
        assert np.all(m.ply[e] == k)
    # per-ply fiber direction a = (cos θ, sin θ, 0), normal z, right-handed frame
    for k, ang in enumerate([0.0, 45.0, 90.0]):
        e = m.element_sets[f"ply{k + 1}"][0]
        a, b, n = m.frames[e]
        th = np.radians(ang)
        assert np.allclose(a, [np.cos(th), np.sin(th), 0.0])
        assert np.allclose(n, [0, 0, 1])
        assert np.allclose(np.cross(a, b), n)


def test_faces_point_outward():
    m = stack_mesh((2.0, 1.0), (2, 1), [1.0])
    want = {"left": [-1, 0, 0], "right": [1, 0, 0], "front": [0, -1, 0], "back": [0, 1, 0],
            "bottom": [0, 0, -1], "top": [0, 0, 1]}
    for name, n in want.items():
        x = m.points[m.faces[name]]
        normal = np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 1])
        normal /= np.linalg.norm(normal, axis=1)[:, None]
        assert np.allclose(normal, n), name
    assert len(m.boundary_faces()) == 2 * 2 + 2 * 2 + 2 * 1


def test_inverted_element_detected():
    m = stack_mesh((1.0, 1.0), (1, 1), [1.0])
    bad = m.cells[:, [4, 5, 6, 7, 0, 1, 2, 3]]  # top and bottom swapped: negative Jacobian
    with pytest.raises(MeshError, match="element 0 is inverted"):
        Mesh(m.points, bad).check_jacobians()


def test_skfem_conversion_keeps_volumes():
    from skfem import Basis, ElementHex1, Functional
    from skfem.quadrature import get_quadrature

    m = stack_mesh((3.0, 2.0), (3, 2), [0.5, 0.5], elements_through=2)
    p = m.points.copy()
    p[:, 0] += 0.1 * p[:, 2] * p[:, 1]          # shear the mesh: non-affine hexes
    sk = m.to_skfem(p)
    basis = Basis(sk, ElementHex1(), intorder=3)

    @Functional
    def one(w):
        return 1.0 + 0.0 * w.x[0]

    assert np.isclose(one.assemble(basis), m.volumes(p).sum(), rtol=1e-12)
    # the VTK-order shape functions and skfem's agree on the element centroids
    assert np.allclose(sk.p[:, sk.t].mean(axis=1).T, m.centroids(p))
    del get_quadrature


def test_vtu_roundtrip_hex_order(tmp_path):
    m = stack_mesh((4.0, 2.0), (4, 2), [0.5, 0.5])
    f = tmp_path / "m.vtu"
    write_vtu(str(f), m, point_data={"p": m.points[:, 0]},
              cell_data={"phi": np.full(m.n_elements, 0.5)})
    back = meshio.read(f)
    cells = back.cells_dict["hexahedron"]
    assert np.array_equal(cells, m.cells)
    # positive Jacobians in ParaView's (VTK) ordering at every corner
    det = hexgeom.jacobian_determinants(back.points, cells)
    assert np.all(det > 0)
    assert np.allclose(back.point_data["p"], m.points[:, 0])
    m2 = read_mesh(str(f))
    assert np.isclose(m2.volumes().sum(), 8.0)


def _inp_text(m, nset, elset):
    lines = ["*NODE"] + [f"{i + 1}, {x:.6f}, {y:.6f}, {z:.6f}" for i, (x, y, z) in
                         enumerate(m.points)]
    lines += ["*ELEMENT, TYPE=C3D8, ELSET=ALLEL"]
    lines += [f"{e + 1}, " + ", ".join(str(n + 1) for n in c) for e, c in enumerate(m.cells)]
    lines += ["*NSET, NSET=LEFTN"] + [", ".join(str(n + 1) for n in nset)]
    lines += ["*ELSET, ELSET=TOPPLY"] + [", ".join(str(e + 1) for e in elset)]
    return "\n".join(lines) + "\n"


def test_abaqus_inp_import_with_sets(tmp_path):
    m = stack_mesh((4.0, 2.0), (4, 2), [0.5, 0.5])
    f = tmp_path / "m.inp"
    f.write_text(_inp_text(m, m.node_sets["left"], m.element_sets["ply2"]))
    got = read_mesh(str(f))
    assert got.n_elements == m.n_elements and got.n_nodes == m.n_nodes
    assert np.array_equal(np.sort(got.node_sets["LEFTN"]), np.sort(m.node_sets["left"]))
    assert np.array_equal(np.sort(got.element_sets["TOPPLY"]), m.element_sets["ply2"])
    assert np.all(hexgeom.jacobian_determinants(got.points, got.cells) > 0)


def test_gmsh_import_with_physical_groups(tmp_path):
    m = stack_mesh((4.0, 2.0), (2, 1), [1.0])
    top = m.faces["top"]
    cells = [("hexahedron", m.cells), ("quad", top[:, ::-1])]  # quads written inward-facing
    mm = meshio.Mesh(m.points, cells,
                     cell_data={"gmsh:physical": [np.full(len(m.cells), 1),
                                                  np.full(len(top), 2)],
                                "gmsh:geometrical": [np.full(len(m.cells), 1),
                                                     np.full(len(top), 2)]},
                     field_data={"stack": np.array([1, 3]), "punch": np.array([2, 2])})
    f = tmp_path / "m.msh"
    meshio.write(f, mm, file_format="gmsh22", binary=False)
    got = read_mesh(str(f))
    assert "stack" in got.element_sets and len(got.element_sets["stack"]) == 2
    assert len(got.faces["punch"]) == 2
    x = got.points[got.faces["punch"]]
    normal = np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 1])
    assert np.all(normal[:, 2] > 0)  # re-oriented outward
    assert np.allclose(got.points[got.region_nodes("punch"), 2], 1.0)


def test_unreadable_and_hexless_files(tmp_path):
    with pytest.raises(MeshError, match="could not be read"):
        read_mesh(str(tmp_path / "missing.vtu"))
    f = tmp_path / "tet.vtu"
    meshio.write(f, meshio.Mesh(np.eye(4, 3), [("tetra", np.array([[0, 1, 2, 3]]))]))
    with pytest.raises(MeshError, match="no 8-node hexahedra"):
        read_mesh(str(f))
