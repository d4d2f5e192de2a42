"""Squeeze flow out of a saturated strip between closing plates (tests/refs/squeeze.json).

The ``[motion]`` submodel closes the 2 mm thick strip uniformly at v = 0.05 mm/s (bottom
fixed); fibers at 90°, so the flow along x sees K⊥ = 0.008 exp(-14.28 φ). Closed end at
x = 0, vent at x = L: p(x) = μ v (L² - x²)/(2 K h), force per unit width
F = μ v L³/(3 K h).
"""

import json
import os

import numpy as np
import pytest

import wcm_core
from wcm_flow.inlets import face_weights

REF = json.load(open(os.path.join(os.path.dirname(__file__), "refs", "squeeze.json")))
INP = REF["inputs"]
WIDTH = 1.0


def squeeze_scene(law, solver=None, source="pore_volume_change"):
    return {
        "time": {"end": 2.0, "step": 0.1},
        "mesh": {"size": [INP["L"], WIDTH], "elements": [100, 1],
                 "plies": {"count": 1, "thickness": INP["h0"], "angle": 90.0,
                           "elements_through": 2}},
        "preform": {"fiber_volume_content": INP["phi0"]},
        "motion": {"closing_velocity": INP["v"]},
        "flow": {"viscosity": INP["mu"], "permeability": law, "initial_fill": ["all"],
                 "vents": ["right"], "source": source,
                 "solver": solver or {"kind": "direct"}},
        "output": {"vtu": False, "plots": False,
                   "probes": [{"name": "p", "line": [[0.0, 0.0, 0.0], [INP["L"], 0.0, 0.0]],
                               "n": 11, "fields": ["pressure"], "times": [1.0, 2.0]}]},
    }


#: the plate force integrates the nodal (exact) parabola interpolated linearly, which
#: underestimates ∫ p by h²/(4 L²) = 1/(4 n²) on n elements along x (here 2.5e-5)
FORCE_FACTOR = 1.0 - 0.25 / 100**2


def plate_force(res, registry_p, x):
    """∫ p ds over the top face per unit width (N/mm)."""
    ids, w = face_weights(x, res.mesh.region_faces("top"))
    return float(np.sum(w * registry_p[ids])) / WIDTH


@pytest.mark.parametrize("source", ["pore_volume_change", "volume_rate"])
def test_squeeze_deformable_permeability(source):
    sim = wcm_core.Simulation(squeeze_scene({"law": "exponential"}, source=source))
    rows = {round(r["t_s"], 6): r for r in REF["table"]}
    checked = 0
    while not sim.done:
        sim.step()
        t = round(sim.t, 6)
        p = sim.registry.read("pressure")
        x = sim.registry.read("coordinates")
        ref = rows[t]
        # uniform φ: the nodal pressure is the parabola itself (measured 2e-12)
        assert p.max() == pytest.approx(ref["p_x0_MPa"], rel=1e-9)
        assert plate_force(sim, p, x) == pytest.approx(FORCE_FACTOR * ref["F_N_per_mm"],
                                                       rel=1e-9)
        assert sim.registry.read("fiber_volume_content")[0] == pytest.approx(ref["phi"],
                                                                             rel=1e-12)
        checked += 1
    res = sim.finish()
    assert checked == 20
    # profiles at t = 1 and 2 s, along the closed-end-to-vent line
    probe = res.probes["p"]
    for t in (1.0, 2.0):
        sel = np.isclose(probe["t"], t)
        exact = np.array(REF["profiles_p_MPa"][f"t={t}"])
        scale = exact.max()
        np.testing.assert_allclose(probe["pressure"][sel], exact, atol=1e-9 * scale)
    # expelled resin = lost pore volume (fibers conserved)
    bal = res.summary["submodels"]["flow"]["resin_balance"]
    assert abs(bal["relative_error"]) < 1e-10
    lost = INP["v"] * 2.0 * INP["L"] * WIDTH
    assert bal["vented_mm3"] == pytest.approx(lost, rel=1e-9)


def test_squeeze_rigid_permeability():
    K = INP["K_rigid"]
    sim = wcm_core.Simulation(squeeze_scene({"law": "constant", "K1": 1e-3, "K2": K}))
    rows = {round(r["t_s"], 6): r for r in REF["table"]}
    while not sim.done:
        sim.step()
        ref = rows[round(sim.t, 6)]
        p = sim.registry.read("pressure")
        assert p.max() == pytest.approx(ref["rigidK_p_x0_MPa"], rel=1e-9)   # measured 2e-11
        assert plate_force(sim, p, sim.registry.read("coordinates")) == pytest.approx(
            FORCE_FACTOR * ref["rigidK_F_N_per_mm"], rel=1e-9)
    # nodal exactness of linear elements in 1D: p at the nodes is the parabola itself
    x = sim.registry.read("coordinates")[:, 0]
    h = INP["h0"] - INP["v"] * 2.0
    exact = INP["mu"] * INP["v"] * (INP["L"] ** 2 - x**2) / (2 * K * h)
    np.testing.assert_allclose(sim.registry.read("pressure"), exact, rtol=1e-9,
                               atol=1e-12)


def test_squeeze_with_amg_matches_direct():
    ps = []
    for solver in ({"kind": "direct"}, {"kind": "amg", "rtol": 1e-10}):
        res = wcm_core.run(squeeze_scene({"law": "exponential"}, solver=solver))
        ps.append(res.fields["pressure"])
        assert abs(res.summary["submodels"]["flow"]["resin_balance"]["relative_error"]) < 1e-10
    np.testing.assert_allclose(ps[1], ps[0], rtol=0, atol=1e-12 * ps[0].max())  # 1.9e-13
