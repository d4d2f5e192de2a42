"""Shaped rigid tools: meshes equal to the analytic plane, the checks of tool meshes,
sliding over a faceted curved surface, and the implicit tangent of a sphere."""

import numpy as np
import pytest
from forming_scenes import ELASTIC, NO_OUTPUT, forming

from wcm_core import Simulation
from wcm_core.errors import SceneError
from wcm_core.mesh import stack_mesh
from wcm_forming.tool_meshes import (
    cylinder_surface,
    rectangle_surface,
    sphere_surface,
    write_surface,
)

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


def sliding_run(tmp_path, n_around=24):
    """A 2 × 2 × 1 mm elastic block pressed by 2 N onto a faceted cylinder (R = 20 mm,
    axis y, facets of 2.5°, Coulomb μ = 0.3) and dragged 5 mm along x over it."""
    R = 20.0
    verts, tris = cylinder_surface((0.0, 0.0, -R), R, 8.0, n_around, 2,
                                   angles=(-0.5, 0.5))
    path = str(tmp_path / "drum.obj")
    write_surface(path, verts, tris)
    # the block just above the top of the faceted drum (its vertices are on the circle)
    mesh = stack_mesh((2.0, 2.0), (2, 2), [0.5, 0.5], origin=(-3.5, -1.0, 1e-3))
    ts = np.linspace(0.0, 1.0, 11)
    scene = {
        "time": {"end": 1.0, "step": 0.02},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"block": ELASTIC},
        "tools": [{"name": "drum", "side": "bottom", "kind": "mesh", "mesh": path,
                   "friction": {"law": "coulomb", "coefficient": 0.3}}],
        "boundary": [{"region": "top", "components": ["x"],
                      "displacement": [[float(t), [5.0 * max(t - 0.1, 0.0) / 0.9, 0, 0]]
                                       for t in ts]},
                     {"region": "top", "force": [[0.0, [0.0, 0.0, 0.0]],
                                                 [0.1, [0.0, 0.0, -2.0]]]},
                     {"region": "front", "pin": ["y"]}],
        "forming": {"damping": 2000.0},
        "output": NO_OUTPUT,
    }
    sim = Simulation(scene, mesh=mesh)
    res = sim.run()
    return forming(sim), res.history


def test_block_slides_smoothly_over_a_faceted_drum_at_the_coulomb_limit(tmp_path):
    f, h = sliding_run(tmp_path)
    t = h["t"]
    rx = h["forming.top.reaction_x"]
    # past the crown (the rigid block first rocks onto its new contact line) the drag
    # follows the drum's slope smoothly: no chatter at the facet edges (the block
    # crosses about five of them) above 1 % of the mean drag
    slide = t > 0.45
    fit = np.polyval(np.polyfit(t[slide], rx[slide], 3), t[slide])
    chatter = np.abs(rx[slide] - fit).max() / np.abs(rx[slide]).mean()
    assert chatter < 0.01, chatter
    # in slip every touching node carries the Coulomb limit |t_T| = μ p
    ct = f.ct
    on = ct.pair_pressure > 1e-3 * ct.pair_pressure.max()
    assert on.sum() >= 4
    tt = np.linalg.norm(ct.pair_traction[on], axis=1)
    np.testing.assert_allclose(tt, 0.3 * ct.pair_pressure[on], rtol=1e-6)
    # and on the tool: the friction force (the pair forces less their normal parts)
    # over the normal force Σ A p is μ
    fric = ct.pair_force[on] - (ct.pair_area * ct.pair_pressure)[on, None] \
        * f.surf.pair_normal[on]
    ratio = np.linalg.norm(fric.sum(axis=0)) / (ct.pair_area * ct.pair_pressure)[on].sum()
    assert abs(ratio - 0.3) < 0.01 * 0.3
    assert f.surf.pair_slip[on].min() > 4.0       # it slid about 5 mm
    assert abs(f.energy_balance_error()[1]) < 1e-3   # measured 2e-8


def _gaps(tool, points):
    """Gap and normal of points against one tool (no motion)."""
    from wcm_forming.contact_search import pair_gaps
    from wcm_forming.tool_shapes import build_surfaces

    base = {"origin": None, "axis": None, "radius": None, "edge_radius": None,
            "inside": False}
    surf = build_surfaces([{**base, **tool}], {}, np.zeros((1, 3)), len(points))
    g = np.empty(len(points))
    pair_gaps(np.asarray(points, float), np.arange(len(points)),
              np.zeros(len(points), np.int64), np.zeros((1, 3)), np.zeros((1, 3)), surf, g)
    return g, surf.pair_normal.copy()


def test_die_opening_gap_is_continuous_over_face_edge_and_wall():
    """Die face z = 0 with an opening of radius 10 mm rounded by 2 mm: exact gaps on the
    face, the wall and the torus edge, continuous (with their normals) along a path that
    follows the die's surface 0.1 mm away."""
    die = {"kind": "die", "origin": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0],
           "radius": 10.0, "edge_radius": 2.0}
    g, n = _gaps(die, [[15.0, 0.0, 0.3], [0.0, 9.5, -5.0], [12.0, 0.0, 0.0],
                       [10.0 + 2 - np.sqrt(0.5) * 2.5, 0.0, -2 + np.sqrt(0.5) * 2.5]])
    np.testing.assert_allclose(g, [0.3, 0.5, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(n[0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(n[1], [0, -1, 0], atol=1e-12)     # towards the axis
    np.testing.assert_allclose(n[3], [-np.sqrt(0.5), 0, np.sqrt(0.5)], atol=1e-12)
    # a path 0.1 mm off the surface: face → quarter torus → wall
    th = np.linspace(0.0, np.pi / 2, 50)
    path = np.concatenate([
        np.stack([np.linspace(16, 12, 20), np.zeros(20), np.full(20, 0.1)], 1),
        np.stack([12 - 2.1 * np.sin(th), np.zeros(50), -2 + 2.1 * np.cos(th)], 1),
        np.stack([np.full(20, 9.9), np.zeros(20), np.linspace(-2, -6, 20)], 1)])
    g, n = _gaps(die, path)
    np.testing.assert_allclose(g, 0.1, atol=1e-12)
    assert np.abs(np.diff(n, axis=0)).max() < 0.04       # turns gradually (π/2 in 50)


def test_sphere_and_cylinder_gaps_punch_and_cavity():
    g, n = _gaps({"kind": "sphere", "origin": [0, 0, 0], "radius": 2.0},
                 [[0, 0, 3.0], [1.0, 0, 0]])
    np.testing.assert_allclose(g, [1.0, -1.0])
    g, n = _gaps({"kind": "sphere", "origin": [0, 0, 0], "radius": 2.0, "inside": True},
                 [[0, 0, 1.5]])
    np.testing.assert_allclose(g, [0.5])
    np.testing.assert_allclose(n[0], [0, 0, -1])
    g, n = _gaps({"kind": "cylinder", "origin": [0, 0, 0], "axis": [0, 1, 0],
                  "radius": 2.0}, [[0, 7.0, 2.5]])
    np.testing.assert_allclose(g, [0.5])
    np.testing.assert_allclose(n[0], [0, 0, 1])


def test_force_controlled_sphere_balances_its_press_and_reports_its_compliance():
    """Implicit, a sphere under 0.5 N (force control along its normal): the contact
    force equals the press force, and with penalty 1000 (the default stays 10) the
    sphere sinks into the stack by less than 0.1 % of its travel (summary.json)."""
    mesh = stack_mesh((10.0, 10.0), (10, 10), [0.5] * 4)
    scene = {
        "time": {"end": 1.0, "step": 0.5},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"b": {"density": 1e-6, "membrane": {
            "law": "linear-elastic", "youngs_modulus": 10.0, "poisson_ratio": 0.3}}},
        "tools": [{"name": "ball", "kind": "sphere", "origin": [5.0, 5.0, 7.0], "radius": 5.0,
                   "side": "top", "force": [[0.0, 0.0], [1.0, 0.5]], "mass": 1e-3,
                   "normal": [0.0, 0.0, -1.0]}],
        "boundary": [{"region": "bottom", "fix": True}],
        "forming": {"integrator": "implicit", "contact": {"penalty": 1000.0}},
        "output": NO_OUTPUT,
    }
    res = Simulation(scene, mesh=mesh).run()
    h = res.history
    assert h["forming.ball.force_normal"][-1] == pytest.approx(0.5, rel=1e-6)   # Newton tol.
    travel = h["forming.ball.displacement"][-1]
    assert travel > 0.05
    comp = res.summary["submodels"]["forming"]["contact_compliance"]["ball"]
    assert 0.0 < comp["max_penetration"] == pytest.approx(h["forming.ball.penetration"].max())
    assert comp["max_penetration_over_travel"] < 1e-3


def test_sheet_drawn_into_a_die_opening_by_a_spherical_punch():
    """Explicit: a 1 mm sheet pushed 4 mm into a die opening (radius 9 mm, edge radius
    2 mm, Coulomb 0.2) by a sphere of radius 8 mm: it wraps the punch (the bottom under
    the pole follows the punch to 0.05 mm), the die's rounded edge carries it, and the
    energy balances to 1 %."""
    mesh = stack_mesh((40.0, 40.0), (16, 16), [0.5, 0.5], origin=(-20.0, -20.0, 0.0))
    scene = {
        "time": {"end": 0.02, "step": 0.005},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"b": {"density": 1.8e-9, "membrane": {
            "law": "linear-elastic", "youngs_modulus": 1000.0, "poisson_ratio": 0.3}}},
        "tools": [{"name": "punch", "kind": "sphere", "origin": [0.0, 0.0, 9.001],
                   "radius": 8.0, "side": "top",
                   "displacement": [[0.0, [0.0, 0.0, 0.0]], [0.02, [0.0, 0.0, -4.0]]]},
                  {"name": "die", "kind": "die", "origin": [0.0, 0.0, -1e-3],
                   "axis": [0.0, 0.0, 1.0], "radius": 9.0, "edge_radius": 2.0,
                   "side": "bottom", "friction": {"law": "coulomb", "coefficient": 0.2}}],
        "forming": {"mass_scaling": {"type": "selective", "target_dt": 2e-6}},
        "output": NO_OUTPUT,
    }
    sim = Simulation(scene, mesh=mesh)
    res = sim.run()
    f = forming(sim)
    centre = np.flatnonzero(np.linalg.norm(f.X[:, :2], axis=1) < 1e-9)
    bottom = centre[np.argmin(f.X[centre, 2])]
    assert f.x[bottom, 2] == pytest.approx(1.001 - 4.0 - 1.0, abs=0.05)
    ct = f.ct
    r = np.linalg.norm(f.x[ct.pair_node, :2], axis=1)
    die = ct.pair_tool == 1
    edge = die & (ct.pair_pressure > 0) & (r > 9.0) & (r < 11.0)
    assert edge.any()                             # pressed on the rounded edge
    assert res.history["forming.die.force_normal"][-1] > 0
    assert abs(f.energy_balance_error()[1]) < 0.01   # measured 1e-3 on 20 x 20
