"""The pre-infiltrated hemisphere (examples/hemisphere_wet.toml), coarse: 8 × 8 elements
per ply, the first 8 ms of the draw (2.1 mm of punch stroke), strong coupling.

What can fail here: the resin balance of the vented saturated stack; the split of each
tool's reaction into the skeleton's contact and the resin's pressure (their sum is the
total column, and the resin's part is recomputed from the pressure field); the resin
pushing the punch back while it closes; and the shaped tools' contact hold, which
without the restriction to the touched faces pulled the free top surface onto the
sphere and inverted an element after 5 explicit steps.
"""

import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "examples"))

import hemisphere_wet as hw  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from wcm_core.driver import Simulation

    out = tmp_path_factory.mktemp("hemisphere_wet")
    scene = hw.scene_dict(elements=8, end=0.008, vtu=False)
    sim = Simulation(scene, out_dir=str(out), progress=False, overwrite=True)
    sim.run()
    return sim, hw.read_history(str(out))


def test_resin_is_conserved(run):
    _, h = run
    bal, vented, v0 = hw.resin_balance(h)
    assert bal <= 1e-10
    assert vented > 1e-6 * v0          # resin did leave through the flange edges


def test_reaction_split_sums_to_the_total(run):
    _, h = run
    for name in hw.TOOLS:
        eff = h[f"forming.{name}.force_z"]
        fl = h[f"coupling.{name}.fluid_force_z"]
        tot = h[f"coupling.{name}.total_force_z"]
        scale = max(np.abs(tot).max(), np.abs(eff).max(), 1e-30)
        assert np.max(np.abs(eff + fl - tot)) <= 1e-12 * scale


def test_fluid_part_is_the_pressure_on_the_touched_faces(run):
    """The punch's fluid part at the end, recomputed from the pressure on the faces of
    its region whose four nodes touched at the last step start (Gauss-free: p at the
    face centre × the face's vector area, exact for bilinear p on a flat quad up to
    the face's warp)."""
    sim, h = run
    reg = sim.registry
    x = np.asarray(reg.read("coordinates"))
    p = np.asarray(reg.read("pressure"))
    faces = sim.scheme.contact_faces()["punch"]
    assert len(faces) > 0
    a = x[faces[:, 2]] - x[faces[:, 0]]
    b = x[faces[:, 3]] - x[faces[:, 1]]
    area = 0.5 * np.cross(a, b)                    # outward for the mesh's face order
    fz = -np.sum(p[faces].mean(axis=1) * area[:, 2])
    ref = h["coupling.punch.fluid_force_z"][-1]
    assert abs(fz - ref) <= 0.05 * abs(ref)


def test_resin_pushes_the_punch_back_while_it_closes(run):
    _, h = run
    # the resin's load goes to the faces the punch touched at the step start, so the
    # steps that count are those with contact at both ends (the punch pressing down)
    touching = h["forming.punch.force_z"] < 0.0
    held = touching[1:] & touching[:-1]
    fl = h["coupling.punch.fluid_force_z"]
    assert held.sum() >= 3
    assert np.all(fl[1:][held] < 0.0)   # downward on the stack: the resin resists the punch
    assert np.all(fl <= 0.0)            # and never pulls it in


def test_free_top_surface_is_not_pulled_to_the_tools(run):
    sim, _ = run
    x = np.asarray(sim.registry.read("coordinates"))
    x0 = np.asarray(sim.registry.read("reference_coordinates"))
    top = np.abs(x0[:, 2] - 1.6) < 1e-9
    assert x[top, 2].max() <= 1.6 + 0.05           # nothing lifted towards the punch
    from wcm_core import hexgeom
    assert hexgeom.jacobian_determinants(x, sim.mesh.cells).min() > 0.0


def test_cylinder_set_outside_is_the_complement():
    from wcm_core.mesh import select_nodes

    pts = np.random.default_rng(0).uniform(-2.0, 2.0, (200, 3))
    cyl = {"center": [0.1, -0.2], "radius": 1.3}
    inside = set(select_nodes(pts, cylinder=cyl).tolist())
    outside = set(select_nodes(pts, cylinder={**cyl, "outside": True}).tolist())
    assert inside.isdisjoint(outside) and len(inside | outside) == len(pts)
