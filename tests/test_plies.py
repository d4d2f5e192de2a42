"""Sliding ply interfaces: a two-ply block pressed and sheared (slip force, stick stiffness,
dissipation, both integrators), bonded interfaces against shared nodes, the wet-dry
switch driven by a fill-factor front, and the refusals."""

import numpy as np
import pytest
from forming_scenes import ELASTIC, NO_OUTPUT, forming

from wcm_core import Simulation, Submodel, register_submodel
from wcm_core.errors import RunError, SceneError
from wcm_core.mesh import merged_mesh, stack_mesh
from wcm_core.schema import Float, Section

F_NORMAL = 10.0      # N on the 10 × 10 mm top
AREA = 100.0


def block_scene(integrator, friction, slide=0.2, end=1.0, steps=20, interfaces="sliding",
                plies=None, shear=True):
    """Two 1 mm plies, bottom fixed; the top pressed by F (ramped over 0.1 end) and, from
    0.1 end on, moved by ``slide`` mm in x (y held)."""
    fs = {"integrator": integrator, "plies": {"friction": friction, "penalty": 10.0}}
    if integrator == "explicit":
        fs["damping"] = 2000.0
    boundary = [{"region": "bottom", "fix": True}, {"region": "top", "pin": ["y"]},
                {"region": "top", "force": [[0.0, [0, 0, 0]], [0.1 * end, [0, 0, -F_NORMAL]],
                                            [end, [0, 0, -F_NORMAL]]]}]
    if shear:
        boundary.append({"region": "top", "components": ["x"], "displacement": [
            [0.0, [0, 0, 0]], [0.1 * end, [0, 0, 0]], [end, [slide, 0, 0]]]})
    else:
        boundary.append({"region": "top", "pin": ["x"]})
    return {"time": {"end": end, "step": end / steps},
            "mesh": {"generator": "stack", "size": [10.0, 10.0], "elements": [1, 1],
                     "plies": plies or {"count": 2, "thickness": 1.0,
                                        "interfaces": interfaces}},
            "materials": {"block": {**ELASTIC, "density": 1e-5}},
            "boundary": boundary, "forming": fs, "output": NO_OUTPUT}


def record(scene):
    sim = Simulation(scene)
    rows = []
    while not sim.done:
        sim.step()
        f = forming(sim)
        d = f.diagnostics()
        pp = f.plies.pp
        r = f.x[pp.upper] - f.x[pp.lower]
        ft = pp.force - np.sum(pp.force * pp.normal, axis=1)[:, None] * pp.normal
        rows.append({"t": sim.t, "shear": d["plies.interface1.shear_force"],
                     "pair_shear": np.linalg.norm(ft, axis=1), "pair_slip": r[:, 0].copy(),
                     "normal": d["plies.interface1.normal_force"],
                     "slip": float(np.mean(r[:, 0])), "econ": d["energy_contact"],
                     "k": float(np.mean(pp.k)), "wet": float(np.mean(pp.wet))})
    return sim, rows


@pytest.mark.parametrize("integrator", ["implicit", "explicit"])
@pytest.mark.parametrize("tau_max", [None, 0.02])
def test_two_ply_block_slip_stick_and_dissipation(integrator, tau_max):
    mu = 0.3
    fr = {"law": "coulomb", "coefficient": mu}
    if tau_max:
        fr["tau_max"] = tau_max
    sim, rows = record(block_scene(integrator, fr, steps=40))
    limit = min(mu * F_NORMAL / AREA, tau_max or np.inf) * AREA     # min(μp, τ_max) A
    end = rows[-1]
    assert abs(end["normal"] - F_NORMAL) < 1e-3 * F_NORMAL
    # slip: the interface carries the limit
    assert abs(end["shear"] - limit) < 1e-4 * limit
    # stick (early in the slide): shear = k_t A × relative displacement, k_t = ratio·k
    stick = [r for r in rows if 1e-3 * limit < r["shear"] < 0.8 * limit]
    assert stick
    for r in stick:
        assert r["shear"] / (r["k"] * AREA * r["slip"]) == pytest.approx(1.0, rel=1e-2)
    # dissipation in steady slip: ΔE_contact = Σ_pairs force × slip (coupling-step
    # midpoint rule on the pairs' tangential forces and slips; the integrators sum every
    # explicit step / load step)
    i0 = len(rows) * 3 // 5
    work = sum(0.5 * np.sum((a["pair_shear"] + b["pair_shear"])
                            * np.abs(b["pair_slip"] - a["pair_slip"]))
               for a, b in zip(rows[i0:-1], rows[i0 + 1:]))
    assert rows[-1]["econ"] - rows[i0]["econ"] == pytest.approx(work, rel=1e-3)
    assert work == pytest.approx(limit * (rows[-1]["slip"] - rows[i0]["slip"]), rel=2e-2)


def test_sliding_interface_under_pure_compaction_is_the_bonded_stack_plus_penetration():
    """No shear: each ply carries σ = F/A as in the bonded stack, the sliding top sinks by
    the interface penetration p/k more (linear elastic, ν = 0, implicit)."""
    fr = {"law": "coulomb", "coefficient": 0.3}
    tops = {}
    for kind in ("bonded", "sliding"):
        sim = Simulation(block_scene("implicit", fr, interfaces=kind, shear=False, steps=4))
        sim.run()
        f = forming(sim)
        tops[kind] = f.x[sim.mesh.node_sets["top"], 2] - sim.mesh.points[
            sim.mesh.node_sets["top"], 2]
        if kind == "sliding":
            pen = F_NORMAL / AREA / f.plies.pp.k1
    assert np.allclose(tops["sliding"] - tops["bonded"], -pen.mean(), rtol=1e-8, atol=1e-12)


def test_bonded_interfaces_reproduce_shared_nodes():
    """interfaces = "bonded" (given) is today's shared-node stack, to 1e-8."""
    fr = {"law": "coulomb", "coefficient": 0.3}
    out = []
    for plies in ({"count": 3, "thickness": 0.7},
                  {"count": 3, "thickness": 0.7, "interfaces": ["bonded", "bonded"]}):
        sim = Simulation(block_scene("explicit", fr, plies=plies, steps=10, end=0.2))
        sim.run()
        out.append(forming(sim).x.copy())
    assert out[0].shape == out[1].shape
    assert np.abs(out[0] - out[1]).max() <= 1e-8 * np.abs(out[0]).max()


def test_stack_mesh_split_and_merged_view():
    bonded = stack_mesh((10, 5), (4, 2), [0.5, 0.5, 0.5], elements_through=[2, 1, 1])
    split = stack_mesh((10, 5), (4, 2), [0.5, 0.5, 0.5], elements_through=[2, 1, 1],
                       interfaces=["sliding", "bonded"])
    assert split.n_nodes == bonded.n_nodes + 15 and len(split.interfaces) == 1
    itf = split.interfaces[0]
    assert itf.index == 1
    assert np.array_equal(split.points[itf.lower], split.points[itf.upper])
    assert np.allclose(split.points[itf.lower, 2], 1.0 / 3.0 * 1.5)     # top of ply 1
    # ply 1 and ply 2 share no node; ply 2 and 3 do
    nodes = [set(split.cells[split.element_sets[f"ply{k}"]].ravel()) for k in (1, 2, 3)]
    assert not nodes[0] & nodes[1] and nodes[1] & nodes[2]
    m = merged_mesh(split)
    assert np.array_equal(m.cells, bonded.cells) and np.allclose(m.points, bonded.points)
    assert all(np.array_equal(m.faces[k], bonded.faces[k]) for k in bonded.faces)


# -- the wet-dry switch ------------------------------------------------------------------

@register_submodel
class FrontStandIn(Submodel):
    """Test-only: publishes ``fill_factor`` of a front rising in z at ``speed`` (the fill of
    a node's control volume: the front's height over the node's, within ± dz/2)."""

    section = "front_standin"
    order = 5
    schema = Section({"speed": Float(1.0, "Front speed.", "mm/s", gt=0),
                      "dz": Float(0.5, "Control-volume height.", "mm", gt=0)}, "Test only.")

    def declare(self, registry, mesh):
        super().declare(registry, mesh)
        registry.declare("fill_factor", "node", (), "1", self.section, "stand-in front")

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        self._publish(0.0)

    def _publish(self, t):
        p = self.params
        z = self.mesh.points[:, 2]
        f = np.clip((p["speed"] * t - z) / p["dz"] + 0.5, 0.0, 1.0)
        self.registry.publish("fill_factor", f, self.section)

    def advance(self, t, dt):
        self._publish(t + dt)


def test_wet_dry_friction_follows_the_front_within_the_band():
    """The front (stand-in fill factor, through the registry) passes the interface at
    z = 1 mm at t ≈ 1 s: the slip force goes from μ_dry F to the wet value while the fill
    factor crosses the band, each step's change bounded by the band's slope."""
    mu_dry, mu_wet, band = 0.3, 0.1, (0.3, 0.7)
    wet = {"law": "viscous", "coefficient": mu_wet, "viscosity": 1e-7,
           "film_thickness": 0.01}
    fr = {"law": "wet-dry", "dry": {"law": "coulomb", "coefficient": mu_dry}, "wet": wet,
          "band": list(band)}
    scene = block_scene("implicit", fr, slide=1.0, end=2.0, steps=80)
    scene["front_standin"] = {"speed": 1.0, "dz": 0.5}
    sim, rows = record(scene)
    t = np.array([r["t"] for r in rows])
    shear = np.array([r["shear"] for r in rows])
    dry, wet_val = mu_dry * F_NORMAL, mu_wet * F_NORMAL   # film shear 1e-5·v ≪ μ_wet p here
    slipping = t > 0.6
    before = slipping & (t < 1.0 + (band[0] - 0.5) * 0.5 - 1e-9)
    assert before.sum() >= 5
    after = t > 1.0 + (band[1] - 0.5) * 0.5 + 0.1
    assert np.allclose(shear[before], dry, rtol=1e-3)
    assert np.allclose(shear[after], wet_val, rtol=2e-3)
    # no jump larger than the smooth step allows: |dw/df| ≤ 1.5/band width, f rises by
    # speed·Δt/dz per step
    df = 1.0 * (t[1] - t[0]) / 0.5
    bound = 1.5 / (band[1] - band[0]) * df * (dry - wet_val)
    jumps = np.abs(np.diff(shear[slipping]))
    assert jumps.max() <= 1.05 * bound
    assert jumps.max() > 0.5 * bound      # the switch happens within the band, not spread out


# -- refusals ----------------------------------------------------------------------------

def test_slip_beyond_the_small_sliding_limit_is_refused():
    fr = {"law": "coulomb", "coefficient": 0.1}
    scene = block_scene("implicit", fr, slide=8.0, steps=10)
    scene["forming"]["plies"]["slip_limit"] = 0.2
    with pytest.raises(RunError, match="slip_limit"):
        Simulation(scene).run()


def test_wet_dry_without_a_fill_factor_and_ply_splits_are_refused():
    fr = {"law": "wet-dry"}
    scene = block_scene("implicit", fr)
    with pytest.raises(Exception, match="fill_factor"):
        Simulation(scene)
    scene = block_scene("implicit", {"law": "coulomb"})
    scene["mesh"]["plies"]["interfaces"] = ["sliding", "bonded"]
    with pytest.raises(SceneError, match="interfaces"):
        Simulation(scene)


def test_monolithic_coupling_refuses_sliding_interfaces(tmp_path, capsys):
    """The monolithic u–p Newton assumes one node numbering for skeleton and resin: a
    scene with sliding interfaces is refused with one problem that names both keys, and
    ``wcm validate`` says so in one line (exit code 1, no traceback)."""
    from scene_text import example_variant, write_scene

    from wcm_core.cli import main
    from wcm_coupling.cases import terzaghi_scene

    scene = terzaghi_scene(scheme="monolithic", end=0.1)
    scene["forming"] = {"integrator": "implicit"}
    scene["mesh"]["plies"] = {"count": 2, "thickness": 5.0, "elements_through": 2,
                              "interfaces": "sliding"}
    with pytest.raises(SceneError) as err:
        Simulation(scene)
    assert err.value.keys == ["coupling.scheme"]
    msg = str(err.value)
    assert "monolithic" in msg and "mesh.plies.interfaces" in msg and "\n" not in msg
    scene["mesh"]["plies"]["interfaces"] = "bonded"          # the same scene bonded: runs
    Simulation(scene)
    text = example_variant("strip_plies_wetdry.toml",
                           {'scheme = "weak"': 'scheme = "monolithic"'})
    capsys.readouterr()
    assert main(["validate", write_scene(tmp_path, text)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "coupling.scheme" in err and "mesh.plies.interfaces" in err


def test_merged_registry_means_intensive_and_sums_extensive_node_fields():
    from wcm_core.node_map import MergedRegistry
    from wcm_core.registry import FieldRegistry

    mesh = stack_mesh((1.0, 1.0), (1, 1), [1.0, 1.0], interfaces="sliding")
    reg = FieldRegistry(mesh.n_nodes, mesh.n_elements)
    reg.declare("coordinates", "node", (3,), "mm", "a")
    reg.declare("volume_rate", "node", (), "mm^3/s", "a")
    reg.declare("pressure", "node", (), "MPa", "b")
    x = mesh.points.copy()
    itf = mesh.interfaces[0]
    x[itf.upper, 2] += 0.2                       # the plies separate by 0.2 mm
    reg.publish("coordinates", x, "a")
    reg.publish("volume_rate", np.ones(mesh.n_nodes), "a")
    view = MergedRegistry(reg, merged_mesh(mesh).split_of)
    m = merged_mesh(mesh).split_of
    xm = view.read("coordinates")
    assert np.allclose(xm[m[itf.lower], 2], 1.1)          # the mean of the two sides
    vr = view.read("volume_rate")
    assert vr.sum() == mesh.n_nodes and np.all(vr[m[itf.lower]] == 2.0)
    view.publish("pressure", np.arange(view.n_nodes, dtype=float), "b")
    p = reg.read("pressure")
    assert np.array_equal(p[itf.lower], p[itf.upper])
