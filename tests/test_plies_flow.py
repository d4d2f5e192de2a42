"""One pressure field through a stack with sliding plies: the flow works on the bonded node
numbering (wcm_core.node_map), so both sides of an interface carry one pressure and one
fill factor; the resin balance holds with a front crossing the interfaces; the wet-dry
friction follows the real front."""

import numpy as np
import pytest

from wcm_core import Simulation
from wcm_core.mesh import merged_mesh
from wcm_coupling.cases import terzaghi_scene

P0 = 0.002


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
