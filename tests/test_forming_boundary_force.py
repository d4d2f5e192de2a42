"""`[[boundary]] force`: work bookkeeping, quasi-static settlement, free blocks.

Regression for a bug report: a single force-loaded hex stopped after ~55 explicit steps
as "unstable" for any damping. Causes: the work of the first half step was dropped and
the leapfrog start not accounted for (external work 28 % short at rest), the balance
error was compared with the *current* energies (all ~0 when an undamped oscillation
passes its start), and power·½(Δt^{n−½} + Δt^n) with v^n averaged is not the work when
the step changes. A 2×2×2 cube also blew up for real when undamped: the step re-divided
at every coupling step followed the oscillating tangents and pumped the excited mode.
"""

import numpy as np
import pytest
from forming_scenes import NO_OUTPUT, forming

from wcm_core import Simulation

E = 10.0          # MPa


def cube_scene(force, damping, end, step=0.005, elements=1):
    """1 mm cube, bottom pinned in z, left in x, front in y, force on the top."""
    n = elements
    return {
        "time": {"end": end, "step": step},
        "mesh": {"size": [1.0, 1.0], "elements": [n, n],
                 "plies": {"count": n, "thickness": 1.0 / n}},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"b": {"membrane": {"law": "linear-elastic", "youngs_modulus": E,
                                         "poisson_ratio": 0.0}}},
        "boundary": [{"region": "top", "force": [0.0, 0.0, force]},
                     {"region": "bottom", "pin": ["z"]},
                     {"region": "left", "pin": ["x"]},
                     {"region": "front", "pin": ["y"]}],
        "forming": {"damping": damping,
                    "mass_scaling": {"type": "uniform", "target_dt": 1e-5}},
        "output": NO_OUTPUT,
    }


def balance_ratio(f, emax):
    """|balance error| over the largest energy so far (and the updated largest energy)."""
    e = f.energies()
    emax = max(emax, abs(e["external_work"]), e["kinetic"], abs(e["internal"] + e["hourglass"]))
    return abs(f.energy_balance_error()[0]) / emax, emax


def worst_balance(sim):
    """Run to the end; the largest balance_ratio over the coupling steps."""
    worst = emax = 0.0
    while not sim.done:
        sim.step()
        ratio, emax = balance_ratio(forming(sim), emax)
        worst = max(worst, ratio)
    return worst


def svk_stretch(nominal_stress):
    """Uniaxial stretch of the St Venant–Kirchhoff law (ν = 0) under a nominal stress:
    P = λ S = E λ (λ² − 1)/2."""
    lam = 1.0 + nominal_stress / E
    for _ in range(50):
        g = 0.5 * E * lam * (lam * lam - 1.0) - nominal_stress
        lam -= g / (0.5 * E * (3.0 * lam * lam - 1.0))
    return lam


@pytest.mark.parametrize("force", [pytest.param(0.01, marks=pytest.mark.slow), 0.1])
def test_force_loaded_element_settles_with_a_closed_energy_balance(force):
    """The bug report's element: settles at F L/(E A) (at 0.1 N the large-strain law is
    1.5 % stiffer: compared with its exact stretch), the external work is F u, the
    internal energy ½ F u, and the balance error < 1 % of the work."""
    sim = Simulation(cube_scene(force, damping=1000.0, end=0.03))
    res = sim.run()
    assert res.summary["status"] == "completed"
    f = forming(sim)
    uz = (f.x - f.X)[:, 2]
    top = f.X[:, 2] > 0.5
    u = uz[top].mean()
    assert np.ptp(uz[top]) < 1e-9
    exact = svk_stretch(force) - 1.0
    assert u == pytest.approx(exact, rel=5e-3)
    if force <= 0.01:
        assert u == pytest.approx(force * 1.0 / (E * 1.0), rel=5e-3)
    else:
        assert u == pytest.approx(force / E, rel=0.02)
    e = f.energies()
    assert e["external_work"] == pytest.approx(force * u, rel=1e-3)
    assert e["internal"] == pytest.approx(0.5 * force * u, rel=0.02)
    bal, rel = f.energy_balance_error()
    assert abs(rel) < 0.01


@pytest.mark.parametrize("damping", [0.0, 10.0, 100.0, 1000.0])
def test_force_loaded_element_is_not_flagged_unstable(damping):
    """A step load excites the element's only mode at ω Δt ≈ 1.1: the trapezoidal energy
    error oscillates (≈ (ωΔt)²/4 of the mode's energy) but stays well below the
    tolerance of the largest energy; the run goes on (it stopped at 55 steps before)."""
    sim = Simulation(cube_scene(0.1, damping=damping, end=0.005, step=1e-4))
    worst = worst_balance(sim)
    assert sim.finish().summary["status"] == "completed"
    assert forming(sim).summary()["explicit_steps"] > 400
    assert worst < 0.15


def test_undamped_free_mesh_does_not_pump_energy():
    """2×2×2 elements of the same cube, undamped, coupling steps of ten explicit steps:
    the step re-divided at every coupling step from the current tangents pumped the
    excited hourglass-dominated mode until an element inverted (t ≈ 0.02 s); now the
    step only shrinks within a coupling step and grows by 2 % at most between them."""
    sim = Simulation(cube_scene(0.1, damping=0.0, end=0.05, step=1e-4, elements=2))
    worst = worst_balance(sim)
    assert sim.finish().summary["status"] == "completed"
    assert worst < 0.1


# -- a free block pulled by opposite forces on top and bottom ------------------------------

LX, LZ, NU = 2.0, 1.0, 0.3


def free_block_scene(boundary, end=0.1):
    return {
        "time": {"end": end, "step": 0.05},
        "mesh": {"size": [LX, LX], "elements": [2, 2], "plies": {"count": 2, "thickness": 0.5},
                 "sets": SETS},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"b": {"membrane": {"law": "linear-elastic", "youngs_modulus": E,
                                         "poisson_ratio": NU}}},
        "boundary": boundary,
        "forming": {"damping": 1000.0, "mass_scaling": {"type": "uniform", "target_dt": 1e-5}},
        "output": NO_OUTPUT,
    }


# one node set per surface node of the top and bottom faces (3 × 3 nodes each)
SETS = {f"n{i}{j}{k}": {"kind": "nodes", "box": [i - 0.1, j - 0.1, k * LZ - 0.1,
                                                  i + 0.1, j + 0.1, k * LZ + 0.1]}
        for i in range(3) for j in range(3) for k in range(2)}


def consistent_loads(total):
    """Consistent nodal loads of a uniform traction (∫ N_a dA / A): 1/16 at the corners,
    1/8 at the edge midpoints, 1/4 at the centre of the 2 × 2 quads."""
    out = []
    for i in range(3):
        for j in range(3):
            w = (0.5 if i == 1 else 0.25) * (0.5 if j == 1 else 0.25)
            for k, sign in ((1, 1.0), (0, -1.0)):
                out.append({"region": f"n{i}{j}{k}", "force": [0.0, 0.0, sign * w * total]})
    return out


def test_free_block_with_consistent_loads_is_in_uniaxial_tension():
    """Consistent nodal loads of ±0.1 N on 4 mm²: a homogeneous state (patch test), the
    uniaxial answer σ = 0.025 MPa, ε_z = 0.0025, ε_x = −ν ε_z, no hourglass energy."""
    sim = Simulation(free_block_scene(consistent_loads(0.1)))
    res = sim.run()
    assert res.summary["status"] == "completed"
    f = forming(sim)
    u = f.x - f.X
    c = f.X - f.X.mean(axis=0)
    eps = 0.1 / LX**2 / E
    # large-strain law: within 0.5 % at this strain
    assert np.polyfit(c[:, 2], u[:, 2], 1)[0] == pytest.approx(eps, rel=5e-3)
    assert np.polyfit(c[:, 0], u[:, 0], 1)[0] == pytest.approx(-NU * eps, rel=1e-2)
    assert np.abs(u[:, 2]).max() == pytest.approx(0.5 * LZ * eps, rel=5e-3)
    assert np.allclose(f.sig[:, 2, 2], 0.1 / LX**2, rtol=1e-2)
    e = f.energies()
    assert e["hourglass"] < 1e-6 * e["internal"]
    assert abs(f.energy_balance_error()[1]) < 0.01


def test_free_block_with_equal_shares_excites_hourglass_modes():
    """`force` on a face shares the total equally by its nodes: 1/9 at every node of the
    2 × 2 face instead of 1/16, 1/8, 1/4. That is not a uniform traction; its
    non-uniform part loads the hourglass modes of the one-point elements, and the
    displacement (0.058 mm in the bug report) is 46× the uniaxial 0.00125 mm, mostly
    hourglass energy. Real for this load (not a bug of the integrator): use consistent
    loads (per node set) or more elements for a traction."""
    sim = Simulation(free_block_scene([{"region": "top", "force": [0.0, 0.0, 0.1]},
                                       {"region": "bottom", "force": [0.0, 0.0, -0.1]}]))
    res = sim.run()
    assert res.summary["status"] == "completed"
    f = forming(sim)
    u = f.x - f.X
    e = f.energies()
    assert np.abs(u).max() > 20 * 0.5 * LZ * 0.1 / LX**2 / E
    assert e["hourglass"] > 5 * e["internal"]
    # the centre node of the top face moves against its load: the dishing mode
    centre = np.flatnonzero((np.abs(f.X[:, 0] - 1) < 1e-9) & (np.abs(f.X[:, 1] - 1) < 1e-9)
                            & (f.X[:, 2] > LZ - 1e-9))
    assert u[centre, 2] < 0
    assert abs(f.energy_balance_error()[1]) < 0.01
