"""Force-controlled tools and Coulomb friction with τ_max."""

import numpy as np
import pytest
from forming_scenes import AREA, ELASTIC, NO_OUTPUT, block, forming, run_steps
from forming_scenes import BLOCK_E as E
from forming_scenes import BLOCK_H as H
from scipy.optimize import brentq


def test_force_controlled_tool_settles_at_the_block_stiffness():
    """A press holding 10 N on an elastic block settles where the block balances it.

    Saint Venant–Kirchhoff with ν = 0 in uniaxial strain: nominal stress
    P = E λ (λ² − 1)/2, so F/A = E λ (1 − λ²)/2 gives the stretch λ; the tool sits at
    H (1 − λ) plus the documented penalty penetration (F/A) L3 / (penalty E λ²)."""
    force = 10.0
    penalty = 10.0
    scene = {
        "time": {"end": 0.06, "step": 0.01},
        "mesh": block(),
        "materials": {"block": ELASTIC},
        "tools": [{"name": "press", "side": "top", "force": [[0.0, 0.0], [0.01, force]],
                   "mass": 2.0e-4}],
        "boundary": [{"region": "bottom", "fix": True}],
        "forming": {"damping": 1500.0, "contact": {"penalty": penalty}},
        "output": NO_OUTPUT,
    }
    sim, res = run_steps(scene)
    f = forming(sim)
    lam = brentq(lambda lam: E * lam * (1 - lam**2) / 2 - force / AREA, 0.9, 1.0)
    u_block = H * (1 - lam)
    top = sim.mesh.node_sets["top"]
    u_top = -(f.x[top, 2] - f.X[top, 2]).mean()
    assert u_top == pytest.approx(u_block, rel=5e-3)
    pen = force / AREA * (H / 4) / (penalty * E * lam**2)
    d = f.diagnostics()
    assert d["press.displacement"] == pytest.approx(u_block + pen, rel=5e-3)
    assert d["press.force_normal"] == pytest.approx(force, rel=5e-3)
    assert abs(f.tools_arr.tool_travel_rate[0]) < 1e-6         # the tool has stopped
    s = res.summary["submodels"]["forming"]
    assert abs(s["energy_balance_error"]) < 0.01 * s["energies"]["external_work"]


def friction_run(mu, tau_max, pull, press=10.0):
    """A block pressed on a frictional plate by ``press`` N, then pulled by ``pull`` N."""
    scene = {
        "time": {"end": 0.08, "step": 0.01},
        "mesh": block(n_through=1),
        "materials": {"block": ELASTIC},
        "tools": [{"name": "plate", "side": "bottom",
                   "friction": {"law": "coulomb", "coefficient": mu, "tau_max": tau_max}}],
        "boundary": [{"region": "top", "force": [[0.0, [0.0, 0.0, 0.0]],
                                                [0.005, [0.0, 0.0, -press]],
                                                [0.01, [0.0, 0.0, -press]],
                                                [0.015, [pull, 0.0, -press]]]}],
        "forming": {"damping": 300.0},
        "output": NO_OUTPUT,
    }
    ux = []

    def record(sim):
        f = forming(sim)
        ux.append(float((f.x[:, 0] - f.X[:, 0]).mean()))

    sim, res = run_steps(scene, record)
    return forming(sim), np.array(ux)


@pytest.mark.parametrize("mu,tau_max,limit", [
    (0.3, 1.0, 0.3 * 10.0),          # Coulomb active: μ p A = 3 N < τ_max A = 100 N
    (0.3, 0.01, 0.01 * AREA),        # τ_max active: τ_max A = 1 N < μ p A = 3 N
])
def test_block_sticks_below_and_slides_above_the_limit(mu, tau_max, limit):
    # below: stuck, the plate holds the pull (equilibrium), the block stops
    f, ux = friction_run(mu, tau_max, 0.9 * limit)
    d = f.diagnostics()
    assert d["plate.force_x"] == pytest.approx(-0.9 * limit, rel=5e-3)
    assert abs(ux[-1] - ux[-2]) < 1e-5          # at rest (sliding drifts > 1e-3 mm here)
    assert abs(ux[-1]) < 0.05
    # the traction stays inside the cone: |t_T| < min(μ p, τ_max)
    shear = np.linalg.norm(f.registry.read("contact_shear"), axis=1)
    pres = f.registry.read("contact_pressure")
    bottom = f.mesh.node_sets["bottom"]
    assert np.all(shear[bottom] < np.minimum(mu * pres[bottom], tau_max))
    # above: slides, and the friction force is the limit min(μ p, τ_max) A
    f, ux = friction_run(mu, tau_max, 1.1 * limit)
    d = f.diagnostics()
    assert d["plate.force_x"] == pytest.approx(-limit, rel=5e-3)
    assert ux[-1] - ux[-2] > 1e-3
    assert np.all(np.diff(ux[-3:]) > 0)
