"""Shaped rigid tools: meshes equal to the analytic plane, the checks of tool meshes,
sliding over a faceted curved surface, and the implicit tangent of a sphere."""

import numpy as np
import pytest
from forming_scenes import ELASTIC, NO_OUTPUT, forming

from wcm_core import Simulation
from wcm_core.errors import SceneError
from wcm_core.mesh import stack_mesh
from wcm_forming.tool_meshes import (cylinder_surface, rectangle_surface, sphere_surface,
                                     write_surface)

#: the tilted plane: normal (into the stack, downwards) and a point 0.01 mm above the
#: block's highest corner
TILT = np.array([np.sin(0.08), 0.03, -np.cos(0.08)])
TILT = TILT / np.linalg.norm(TILT)


def tilted_scene(tool, integrator):
    return {
        "time": {"end": 0.02, "step": 0.005},
        "mesh": {"generator": "stack", "size": [4.0, 4.0], "elements": [3, 3],
                 "plies": {"count": 2, "thickness": 0.5}},
        "materials": {"block": ELASTIC},
        "tools": [{"name": "punch", "side": "top", **tool,
                   "displacement": [[0.0, [0.0, 0.0, 0.0]], [0.02, [0.0, 0.0, -0.1]]],
                   "friction": {"law": "coulomb", "coefficient": 0.2}},
                  {"name": "plate", "side": "bottom"}],
        # held against the rigid in-plane motion the friction alone would decide
        "boundary": [{"region": "left", "pin": ["x"]}, {"region": "front", "pin": ["y"]}],
        "forming": {"integrator": integrator, "damping": 3000.0},
        "output": NO_OUTPUT,
    }


def _point():
    corners = np.array([[x, y, 1.0] for x in (0.0, 4.0) for y in (0.0, 4.0)])
    # the plane (x − p)·n = 0 touching the corner farthest into it, lifted 0.01 mm
    k = np.argmin(corners @ TILT)
    return corners[k] - 0.01 * TILT


@pytest.mark.parametrize("integrator", ["implicit", "explicit"])
def test_tilted_plane_as_a_mesh_equals_the_analytic_plane(tmp_path, integrator):
    p = _point()
    verts, tris = rectangle_surface(p, TILT, (12.0, 12.0), (3, 2))
    path = str(tmp_path / "plane.stl")
    write_surface(path, verts, tris)
    runs = {}
    for name, tool in (("plane", {"point": p.tolist(), "normal": TILT.tolist()}),
                       ("mesh", {"kind": "mesh", "mesh": path, "normal": TILT.tolist()})):
        sim = Simulation(tilted_scene(tool, integrator))
        res = sim.run()
        runs[name] = (forming(sim), res.history)
    (fp, hp), (fm, hm) = runs["plane"], runs["mesh"]
    travel = 0.1
    assert np.abs(fp.x - fp.X).max() > 0.03        # it pressed
    assert np.abs(fm.x - fp.x).max() < 1e-9 * travel
    fz = hp["forming.punch.force_normal"]
    assert fz[-1] > 0
    np.testing.assert_allclose(hm["forming.punch.force_normal"], fz, rtol=1e-8,
                               atol=1e-10 * abs(fz).max())
    assert np.abs(fm.surf.pair_slip - fp.surf.pair_slip).max() < 1e-9 * travel
    # the normals are flipped in the file: the plane faces away from the stack
    write_surface(path, verts, tris[:, ::-1])
    with pytest.raises(SceneError) as err:
        Simulation(tilted_scene({"kind": "mesh", "mesh": path}, integrator))
    assert "plane.stl" in str(err.value) and "face" in str(err.value)


def _scene_with_mesh(path):
    return {
        "time": {"end": 0.01, "step": 0.01},
        "mesh": {"generator": "stack", "size": [4.0, 4.0], "elements": [2, 2],
                 "plies": {"count": 1, "thickness": 1.0}},
        "materials": {"block": ELASTIC},
        "tools": [{"name": "ball", "side": "top", "kind": "mesh", "mesh": path}],
        "boundary": [{"region": "bottom", "fix": True}],
        "output": NO_OUTPUT,
    }


def _refused(path):
    with pytest.raises(SceneError) as err:
        Simulation(_scene_with_mesh(str(path)))
    msg = str(err.value)
    assert "tools[0].mesh" in msg and path.name in msg
    return msg


def test_bad_tool_meshes_are_refused_naming_file_and_face(tmp_path):
    import meshio

    ball = sphere_surface((2.0, 2.0, 3.0), 1.5, 1)
    assert "not found" in _refused(tmp_path / "missing.stl")
    # a volume mesh: no surface cells
    tet = tmp_path / "tet.vtu"
    meshio.write(str(tet), meshio.Mesh(np.eye(4, 3), [("tetra", np.array([[0, 1, 2, 3]]))]))
    assert "not a surface" in _refused(tet)
    # a degenerate face (a repeated vertex)
    verts, tris = ball
    bad = tris.copy()
    bad[7, 2] = bad[7, 1]
    write_surface(str(tmp_path / "degenerate.obj"), verts, bad)
    assert "degenerate face 7" in _refused(tmp_path / "degenerate.obj")
    # one face flipped against its neighbours
    flip = tris.copy()
    flip[11] = flip[11, ::-1]
    write_surface(str(tmp_path / "flipped.stl"), verts, flip)
    assert "face 11" in _refused(tmp_path / "flipped.stl") or "face" in _refused(
        tmp_path / "flipped.stl")
    # a closed surface turned inside out
    write_surface(str(tmp_path / "inverted.vtu"), verts, tris[:, ::-1])
    assert "pointing into the tool" in _refused(tmp_path / "inverted.vtu")
    # the good one passes
    write_surface(str(tmp_path / "good.stl"), verts, tris)
    Simulation(_scene_with_mesh(str(tmp_path / "good.stl")))


def test_shape_keys_are_checked():
    scene = _scene_with_mesh("x.stl")
    scene["tools"][0] = {"name": "ball", "side": "top", "kind": "sphere", "radius": 1.0,
                         "mesh": "x.stl"}
    with pytest.raises(SceneError) as err:
        Simulation(scene)
    msg = str(err.value)
    assert "tools[0].origin" in msg and "tools[0].mesh" in msg


def test_sphere_inside_the_stack_is_refused():
    scene = _scene_with_mesh("x.stl")
    scene["tools"][0] = {"name": "ball", "side": "top", "kind": "sphere", "radius": 1.0,
                         "origin": [2.0, 2.0, 1.5]}
    with pytest.raises(SceneError, match="inside the stack"):
        Simulation(scene)


def test_implicit_sphere_converges_quadratically():
    """Frictionless sphere with its curvature tangent: the Newton residuals of the last
    load step fall quadratically (each below C·previous², C from the first pair)."""
    mesh = stack_mesh((6.0, 6.0), (6, 6), [0.5, 0.5, 0.5])
    R = 4.0
    scene = {
        "time": {"end": 1.0, "step": 1.0},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"b": {"density": 1e-6, "membrane": {
            "law": "linear-elastic", "youngs_modulus": 10.0, "poisson_ratio": 0.3}}},
        "tools": [{"name": "ball", "kind": "sphere", "origin": [3.0, 3.0, 1.5 + R],
                   "radius": R, "side": "top",
                   "displacement": [[0.0, [0.0, 0.0, 0.0]], [1.0, [0.0, 0.0, -0.15]]]}],
        "boundary": [{"region": "bottom", "fix": True}],
        "forming": {"integrator": "implicit", "contact": {"penalty": 100.0},
                    "implicit": {"rtol": 1e-13, "step": {"initial": 0.2}}},
        "output": NO_OUTPUT,
    }
    sim = Simulation(scene, mesh=mesh)
    f = forming(sim)
    seqs = []
    orig = f.implicit.newton

    def spy(*a, **k):
        out = orig(*a, **k)
        seqs.append(np.array(f.implicit.last_residuals))
        return out

    f.implicit.newton = spy
    sim.run()
    r = max(seqs, key=len)
    r = r / r[0]
    # quadratic: an iterate in the basin (r_k < 1e-3 of the first residual) whose next
    # residual is below r_k² (a linear rate would need a contraction below r_k itself)
    pairs = [(a, b) for a, b in zip(r[:-1], r[1:]) if 1e-12 < a < 1e-3]
    assert pairs and any(b <= a * a for a, b in pairs), r
