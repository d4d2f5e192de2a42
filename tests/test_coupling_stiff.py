"""Stiff coupling: Terzaghi column with the permeability lowered by 10⁴ (k = 1e-10 mm²).

Over 0.25 s the column is undrained (c_v t = 2.5e-4 mm² ≪ H²): the load p0 is carried
by the resin, p ≈ p0 and the settlement ≈ 0. Plain staggering is unstable here (the
fixed-point map's gain on the long modes is ~1e6: the first iterate gives 1.5e3 MPa for
a 2e-3 MPa load). Fixed-stress stabilisation makes the accelerators converge.
"""

import numpy as np
import pytest

from wcm_core import RunError, Simulation
from wcm_coupling.cases import column_nodes, run_terzaghi, terzaghi_scene

P0 = 0.002


def stiff(relaxation, omega=None, fixed_stress=None, max_it=100):
    return terzaghi_scene(relaxation, omega=omega, fixed_stress=fixed_stress, k=1e-10,
                          end=0.25, max_it=max_it)


def test_constant_relaxation_diverges_on_the_stiff_case():
    with pytest.raises(RunError, match=r"strong coupling \(constant\) diverged at coupling "
                                       r"step 1") as err:
        Simulation(stiff("constant", omega=1.0)).run()
    assert np.isinf(err.value.diagnostic["residuals_abs"][-1]) or \
        err.value.diagnostic["residuals_abs"][-1] > 10 * P0


@pytest.mark.parametrize("relaxation,omega", [("iqn-ils", None), ("aitken", 1.0)])
def test_accelerators_with_fixed_stress_converge_to_the_undrained_state(relaxation, omega):
    sim = Simulation(stiff(relaxation, omega=omega, fixed_stress=1.0))
    res = sim.run()
    c = res.summary["coupling"]
    assert c["unconverged_steps"] == 0
    print(relaxation, "mean sub-iterations", c["mean_iterations"], "max", c["max_iterations"])
    col, _ = column_nodes(sim.mesh)
    p = res.fields["pressure"][col] / P0
    # below the drained top node the resin carries the load (undrained, Skempton B = 1)
    assert np.allclose(p[1:], 1.0, atol=0.01), p
    # the true drained layer is sqrt(c_v t) = 0.016 mm thick; the stabilisation smears it
    # over the top element (h = 1 mm): settlement ≈ h p0 / (2M) = 1e-3 mm, 5 % of the
    # drained 0.02 mm. Assert the undrained character with that resolution limit.
    settlement = -res.fields["displacement"][col[0], 2]
    assert settlement < 0.1 * P0 * 10.0 / 1.0
    assert abs(res.summary["submodels"]["flow"]["resin_balance"]["relative_error"]) < 1e-10


def test_without_pressure_stabilisation_the_undrained_pressure_checkerboards():
    """Why coupling.pressure_stabilisation defaults to 1: equal-order trilinear pressure
    with one-point hexahedra is not inf-sup stable in the undrained limit. Without the
    stabilisation the nodal pressure alternates around p0 (the mechanics does not see it:
    element means stay at p0)."""
    scene = stiff("iqn-ils", fixed_stress=1.0)
    scene["coupling"]["pressure_stabilisation"] = 0.0
    sim = Simulation(scene)
    res = sim.run()
    col, _ = column_nodes(sim.mesh)
    p = res.fields["pressure"][col] / P0
    assert np.allclose(0.5 * (p[2:] + p[1:-1]), 1.0, atol=0.03)
    assert np.max(np.abs(p[1:] - 1.0)) > 0.5


@pytest.mark.slow
def test_fixed_stress_makes_plain_relaxation_converge_on_terzaghi():
    out, res = run_terzaghi(terzaghi_scene("constant", omega=1.0, fixed_stress=1.0, end=2.0),
                            tv=(0.05, 0.2))
    # the same discrete answer as IQN-ILS: measured 1.45 / 0.25 % of p0, settlement
    # +0.23 / +0.12 % at T_v = 0.05 / 0.2; bounds about twice that
    bound = {0.05: (0.02, 0.005), 0.2: (0.005, 0.003)}
    for T, (perr, s, U) in out.items():
        print(f"T_v = {T}: max |p - p_ref|/p0 = {perr:.4f}, settlement error {(s - U) / U:+.4f}")
        assert perr < bound[T][0] and abs(s - U) / U < bound[T][1], (T, perr, s, U)
    c = res.summary["coupling"]
    assert c["unconverged_steps"] == 0
    print("constant + fixed stress: mean sub-iterations", c["mean_iterations"])
