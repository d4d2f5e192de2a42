"""1D Darcy flow: steady flux, filling at constant pressure and at constant flow rate.

References: tests/refs/fill1d.json (closed forms, checked there against an ODE
quadrature). K = 2e-5 mm², n = 0.5, μ = 1e-7 MPa·s, L = 100 mm, p_in = 0.1 MPa
(x_f = √(80 t) mm, fill time 125 s) or q = 0.4 mm/s (x_f = q t/n, p_in = μ q x_f/K).
"""

import json
import os

import numpy as np
import pytest

import wcm_core

REF = json.load(open(os.path.join(os.path.dirname(__file__), "refs", "fill1d.json")))
INP = REF["inputs"]
K, N_POR, MU, P_IN, L = INP["K"], INP["n"], INP["mu"], INP["p_in"], INP["L"]
AREA = 1.0  # cross-section of the strip (mm²)


def strip_scene(cells, flow, end, step, phi=None):
    """A 1D strip L × 1 × 1 mm with ``cells`` hexes along x, porosity n = 1 - φ."""
    flow = {"viscosity": MU, "permeability": {"law": "constant", "K1": K},
            "solver": {"kind": "direct"}, **flow}
    return {
        "time": {"end": end, "step": step},
        "mesh": {"size": [L, 1.0], "elements": [cells, 1],
                 "plies": {"count": 1, "thickness": 1.0}},
        "preform": {"fiber_volume_content": 1.0 - N_POR if phi is None else phi},
        "flow": flow,
        "output": {"vtu": False, "plots": False},
    }


@pytest.mark.parametrize("solver", [{"kind": "direct"}, {"kind": "amg", "rtol": 1e-12}])
def test_steady_1d_linear_pressure_exact_flux(solver):
    scene = strip_scene(20, {"initial_fill": ["all"], "vents": ["right"], "solver": solver,
                             "inlets": [{"region": "left", "pressure": P_IN}]}, 2.0, 1.0)
    res = wcm_core.run(scene)
    x = res.mesh.points[:, 0]
    p = res.fields["pressure"]
    rtol = 1e-12 if solver["kind"] == "direct" else 1e-9
    np.testing.assert_allclose(p, P_IN * (1.0 - x / L), rtol=0, atol=rtol * P_IN)
    q = K * P_IN / (MU * L)                    # Darcy flux (mm/s), uniform
    np.testing.assert_allclose(res.fields["darcy_velocity"][:, 0], q, rtol=rtol)
    np.testing.assert_allclose(res.fields["darcy_velocity"][:, 1:], 0.0, atol=rtol * q)
    t = res.history["t"][-1]
    assert res.fields["resin_volume_injected"] == pytest.approx(q * AREA * t, rel=rtol * 10)
    assert res.fields["resin_volume_vented"] == pytest.approx(q * AREA * t, rel=rtol * 10)


def fill_run(cells, step=5.0, end=125.0, probe=True):
    probes = [{"name": "x", "start": [0.0, 0.5, 0.5], "end": [L, 0.5, 0.5], "n": 1001}]
    scene = strip_scene(cells, {"inlets": [{"region": "left", "pressure": P_IN}],
                                "vents": ["right"], "front_probes": probes if probe else []},
                        end, step)
    return wcm_core.run(scene)


def front_errors(res, t_min=5.0):
    """Relative front error x_f = resin volume/(n A) against the table, t >= t_min."""
    h = res.history
    xf = h["flow.resin_volume"] / (N_POR * AREA)
    tab = {round(r["t_s"], 6): r["x_f_mm"] for r in REF["constant_pressure"]["table"]}
    e = [abs(x / tab[round(t, 6)] - 1) for t, x in zip(h["t"], xf)
         if round(t, 6) in tab and t >= t_min]
    return np.array(e), h


def test_fill_1d_constant_pressure_front():
    err, h = front_errors(fill_run(100))
    assert len(err) == 25
    assert err.max() < 1.6e-4, err.max()                   # measured 5.3e-5
    # the flow-front probe (fill factor = 1/2) agrees to the interpolation of f between
    # nodes (measured 2.8e-3)
    tab = np.array([r["x_f_mm"] for r in REF["constant_pressure"]["table"]])[1:]
    np.testing.assert_allclose(h["flow.front.x"][1:], tab, rtol=0.008)
    # nodal FE/CV fills the strip at exactly the analytic fill time 125 s
    assert h["flow.resin_volume"][-1] == pytest.approx(N_POR * AREA * L, rel=1e-12)
    assert abs(h["flow.balance_error"]).max() < 1e-10


def test_fill_1d_pressure_profile():
    res = fill_run(100, end=60.0)
    x = res.mesh.points[:, 0]
    xf = res.history["flow.resin_volume"][-1] / (N_POR * AREA)
    assert xf == pytest.approx(np.sqrt(80 * 60.0), rel=2.5e-5)     # measured 8.3e-6
    exact = np.where(x < xf, P_IN * (1 - x / xf), 0.0)
    # measured 4.1e-3 P_IN: p = 0 on the front node, which is up to dx behind x_f
    np.testing.assert_allclose(res.fields["pressure"], exact, atol=0.01 * P_IN)


@pytest.mark.slow
def test_fill_1d_observed_convergence_order():
    """Max front error over t in [20, 125] s (sampled every 0.25 s) under refinement.

    Between fill events x_f(t) is linear in t; its distance to √(c t) is at most
    dx²/(8 x) (interpolation of a concave function), so the order is 2.
    """
    errs = []
    for n in (25, 50, 100):
        h = fill_run(n, step=0.25, probe=False).history
        m = h["t"] >= 20.0
        xf = h["flow.resin_volume"][m] / (N_POR * AREA)
        errs.append(np.max(np.abs(xf / np.sqrt(2 * K * P_IN * h["t"][m] / (MU * N_POR)) - 1)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 1.8), (errs, orders)   # measured 1.93, 1.97
    assert errs[-1] < 1e-4                         # measured 7.6e-5


def test_fill_1d_constant_flow_rate_inlet_pressure():
    q = REF["inputs"]["q_variantB"]
    cells = 100
    dx = L / cells
    scene = strip_scene(cells, {"inlets": [{"region": "left", "flow_rate": q * AREA}],
                                "vents": ["right"]}, 130.0, 1.0)
    res = wcm_core.run(scene)
    h = res.history
    t = h["t"]
    xf = h["flow.resin_volume"] / (N_POR * AREA)
    np.testing.assert_allclose(xf, np.minimum(q * t / N_POR, L), rtol=1e-12, atol=1e-12)
    p_in = h["flow.inlet0_pressure"]
    filling = (t > 5.0) & (t < 125.0)
    exact = MU * q * xf / K
    # the pressure inlet sees the hydraulic length of the front node: within dx/2
    assert np.all(np.abs(p_in - exact)[filling] <= MU * q * (dx / 2) / K * (1 + 1e-9))
    # and exactly when the front control volume is half full (x_f on a node)
    on_node = filling & (np.abs(xf / dx - np.round(xf / dx)) < 1e-9)
    assert on_node.sum() >= 10
    np.testing.assert_allclose(p_in[on_node], exact[on_node], rtol=1e-9)
    tabB = {round(r["t_s"], 6): r["p_in_MPa"] for r in REF["constant_flux"]["table"]}
    assert p_in[-1] == pytest.approx(tabB[125.0], rel=1e-9)   # full: steady, exact
    assert abs(h["flow.balance_error"]).max() < 1e-10
