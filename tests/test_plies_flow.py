"""One pressure field through a stack with sliding plies: the flow works on the bonded node
numbering (wcm_core.node_map), so both sides of an interface carry one pressure and one
fill factor; the resin balance holds with a front crossing the interfaces; the wet-dry
friction follows the real front (a block, and the injected strip of
examples/strip_plies_wetdry.toml with its plies pulled out against each other)."""

import os

import numpy as np
import pytest

from wcm_core import Simulation
from wcm_core.mesh import merged_mesh
from wcm_coupling.cases import terzaghi_scene

P0 = 0.002
EXAMPLES = os.path.join(os.path.dirname(__file__), "..", "examples")


def _models(sim):
    return (next(m for m in sim.submodels if m.section == "forming"),
            next(m for m in sim.submodels if m.section == "flow"))


def test_saturated_stack_pressure_continuous_across_sliding_interfaces():
    """Terzaghi's column as five sliding plies (strong coupling): no pressure jump across
    an interface, the resin balance closes, and the pressure stays near the bonded
    column's (the interfaces' penalty compliance, ~5 % of the plies', shifts it a little)."""
    p = {}
    for kind in ("bonded", "sliding"):
        scene = terzaghi_scene(end=0.5)
        scene["mesh"]["plies"] = {"count": 5, "thickness": 2.0, "elements_through": 2,
                                  "interfaces": kind}
        sim = Simulation(scene)
        res = sim.run()
        assert res.summary["coupling"]["unconverged_steps"] == 0
        forming, flow = _models(sim)
        pk = np.asarray(sim.registry.read("pressure"))
        assert abs(flow.resin.balance_error()) < 1e-10
        if kind == "sliding":
            pp = forming.plies.pp
            assert len(pp.lower) == 16 and np.all(pp.pressure > 0)   # in contact
            assert np.abs(pk[pp.upper] - pk[pp.lower]).max() <= 1e-12 * P0
            first = np.unique(merged_mesh(sim.mesh).split_of, return_index=True)[1]
            pk = pk[first]
        p[kind] = pk
    assert p["bonded"].max() > 0.5 * P0
    assert np.abs(p["sliding"] - p["bonded"]).max() < 0.05 * P0


def infiltration_scene(friction=None, slide=None, end=0.3, dt=0.01, p_in=0.05,
                       integrator="explicit", interfaces="sliding"):
    """Three 0.5 mm plies (sliding interfaces) on a 10 × 10 mm base, one element in plane,
    resin pushed in at the bottom (p_in, MPa), vent on top (weak coupling): the front
    rises through both interfaces; with ``slide`` [(t, d), ...] the top moves by d(t)
    in x."""
    top = [{"region": "top", "force": [0.0, 0.0, -10.0]}]
    if slide:
        top += [{"region": "top", "pin": ["y"]},
                {"region": "top", "components": ["x"],
                 "displacement": [[t, [d, 0, 0]] for t, d in slide]}]
    forming = ({"integrator": "implicit"} if integrator == "implicit" else
               {"damping": 2000.0, "mass_scaling": {"type": "uniform", "target_dt": 1e-5}})
    if friction is not None:
        forming["plies"] = {"friction": friction}
    return {"time": {"end": end, "step": dt},
            "mesh": {"size": [10.0, 10.0], "elements": [1, 1],
                     "plies": {"count": 3, "thickness": 0.5, "elements_through": 2,
                               "interfaces": interfaces}},
            "preform": {"fiber_volume_content": 0.5},
            "materials": {"ply": {"membrane": {"law": "linear-elastic",
                                               "youngs_modulus": 10.0,
                                               "poisson_ratio": 0.0}}},
            "boundary": [{"region": "bottom", "fix": True}] + top,
            "forming": forming,
            "flow": {"viscosity": 1e-7, "permeability": {"law": "constant", "K1": 1e-5},
                     "inlets": [{"region": "bottom", "pressure": p_in}], "vents": ["top"],
                     "solver": {"kind": "direct"}},
            "coupling": {"scheme": "weak"}, "output": {"vtu": False, "plots": False}}


@pytest.mark.filterwarnings("ignore::wcm_coupling.base.RegimeWarning")
def test_front_crosses_sliding_interfaces_with_resin_conserved():
    sim = Simulation(infiltration_scene())
    forming, flow = _models(sim)
    pp = forming.plies.pp
    upper_itf = forming.plies.index == 2
    fills = []
    while not sim.done:
        sim.step()
        f = np.asarray(sim.registry.read("fill_factor"))
        p = np.asarray(sim.registry.read("pressure"))
        assert np.array_equal(f[pp.upper], f[pp.lower])        # one control volume
        assert np.array_equal(p[pp.upper], p[pp.lower])
        assert abs(flow.resin.balance_error()) < 1e-10
        fills.append(f[pp.lower[upper_itf]].mean())
    assert fills[0] == 0.0 and fills[-1] > 1.0 - 1e-9                # the front crossed it


@pytest.mark.filterwarnings("ignore::wcm_coupling.base.RegimeWarning")
def test_wet_dry_friction_follows_the_flow_front():
    """The sliding stack sheared while the front rises: the lower interface's slip force
    goes from the dry to the wet value as its fill factor crosses the band, with no step
    larger than the smooth step's slope × the fill factor's change allows."""
    band = (0.3, 0.7)
    fr = {"law": "wet-dry", "dry": {"law": "coulomb", "coefficient": 0.3},
          "wet": {"law": "viscous", "coefficient": 0.1}, "band": list(band)}
    slide = [(0.0, 0.0), (0.24, 0.5)]
    sim = Simulation(infiltration_scene(fr, slide=slide, end=0.24, dt=0.004, p_in=0.005,
                                        integrator="implicit",
                                        interfaces=["sliding", "bonded"]))
    forming, _ = _models(sim)
    pp = forming.plies.pp
    lower = forming.plies.index == 1
    rows = []
    while not sim.done:
        sim.step()
        d = forming.diagnostics()
        f = np.asarray(sim.registry.read("fill_factor"))[pp.lower[lower]].mean()
        rows.append((sim.t, f, d["plies.interface1.shear_force"],
                     d["plies.interface1.normal_force"]))
    t, fill, shear, normal = (np.array(c) for c in zip(*rows))
    mu = shear / normal
    dry = (t > 0.03) & (fill < band[0])
    wet = fill > 1.0 - 1e-9
    assert dry.sum() >= 2 and wet.sum() >= 2
    assert np.allclose(mu[dry], 0.3, rtol=1e-2)
    assert np.allclose(mu[wet], 0.1, rtol=1e-2)
    # the largest change between steps: ≤ 1.5/(band width) × Δf × (μ_dry − μ_wet)
    slipping = t > 0.03
    dmu = np.abs(np.diff(mu[slipping]))
    df = np.abs(np.diff(fill[slipping]))
    # (the forming reads the fill factor of the step start: w lags one step behind f)
    assert dmu.max() <= 1.5 / (band[1] - band[0]) * df.max() * (0.3 - 0.1)
    assert dmu.max() > 0.25 * 1.5 / (band[1] - band[0]) * df.max() * (0.3 - 0.1)


def _wetdry_strip():
    """examples/strip_plies_wetdry.toml coarse: 6 × 1 elements in plane (5 mm), 0.5 s
    steps to 10 s: the front (1 mm/s) fills the CVs of the nodes at x = 0 and 5 mm."""
    from wcm_core.scene import load_scene

    sc = load_scene(os.path.join(EXAMPLES, "strip_plies_wetdry.toml"))
    sc["mesh"]["elements"] = [6, 1]
    sc["time"].update(end=10.0, step=0.5)
    sc["output"].update(vtu_interval=0.0, plots=False)
    sc["flow"]["front_probes"][0]["n"] = 61
    return sc


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::wcm_coupling.base.RegimeWarning")
def test_wet_dry_strip_friction_switches_within_the_band_as_the_front_passes(tmp_path):
    """The wet-dry strip (injection, plies pulled out against each other, every interface
    slipping at 0.02 mm/s): at every pair the tangential traction is the limit of the
    law at the fill factor f of the step start, |t| = (1 − w) μ_dry p + w μ_wet p with
    w = 3s² − 2s³, s = (f − 0.3)/0.4 computed here from the registry's fill factor: μ_dry
    = 0.3 before the band, 0.1 after it, the switch within it; the interfaces' slip is
    the prescribed 0.02 t; the resin balance closes to 1e-10 every step; the ParaView
    file carries the interface fields."""
    import meshio

    sim = Simulation(_wetdry_strip(), out_dir=str(tmp_path))
    forming, flow = _models(sim)
    pl = forming.plies
    pp = pl.pp
    f_start = np.zeros(sim.mesh.n_nodes)          # the fill factor the step starts from
    seen = {"dry": 0, "band": 0, "wet": 0}
    err = 0.0
    while not sim.done:
        sim.step()
        assert abs(flow.resin.balance_error()) <= 1e-10
        f = 0.5 * (f_start[pp.lower] + f_start[pp.upper])
        s = np.clip((f - 0.3) / 0.4, 0.0, 1.0)
        w = 3 * s**2 - 2 * s**3
        mu = (1 - w) * 0.3 + w * 0.1         # the film term 1e-6 × 0.02 MPa is ≪ 0.1 p
        tn = np.linalg.norm(pp.traction, axis=1)
        assert np.all(pp.pressure > 0.02)
        if sim.t > 0.75:                      # past the first step's elastic stick
            err = max(err, float(np.max(np.abs(tn / pp.pressure - mu))))
            seen["dry"] += int(np.sum(f < 0.3))
            seen["band"] += int(np.sum((f > 0.3) & (f < 0.7)))
            seen["wet"] += int(np.sum(f > 0.7))
        slip = pl.slip(forming.x)
        assert np.allclose(slip, 0.02 * sim.t, rtol=1e-6)
        f_start = np.asarray(sim.registry.read("fill_factor")).copy()
    sim.finish()
    assert err < 1e-12, err                             # measured 1e-16: slip is exact
    assert min(seen.values()) >= 5, seen                 # before, in and after the band
    for k in pl.interfaces:                  # every interface: both dry and wet pairs
        on = pl.index == k
        fk = f_start[pp.lower[on]]
        assert fk.min() < 0.3 and fk.max() > 0.7
    # the front where the injected volume fills the pores: Q t/((1 − φ0) A) = 10.06 mm
    # (the closure squeezes a little more forward), within half an element (measured 10.7)
    assert abs(flow.diagnostics()["front.midplane"] - 14.0 * 10.0 / (0.58 * 24.0)) < 2.5
    vtu = sorted((tmp_path / "vtk").glob("step_*.vtu"))[-1]
    pd = meshio.read(vtu).point_data
    assert np.allclose(pd["ply_wet_weight"][pp.lower], pp.wet)
    assert np.allclose(pd["ply_shear"][pp.upper], pp.traction)
    assert np.allclose(pd["ply_shear"][pp.lower], -pp.traction)
    assert np.allclose(pd["ply_slip"][pp.upper], 0.02 * sim.t, rtol=1e-6)
    assert np.allclose(pd["ply_pressure"][pp.lower], pp.pressure)
    inner = np.setdiff1d(np.arange(sim.mesh.n_nodes), np.r_[pp.lower, pp.upper])
    assert np.all(pd["ply_pressure"][inner] == 0.0)
