"""Terzaghi consolidation with the explicit forming integrator and the Darcy flow.

Reference: tests/refs/terzaghi.json (Fourier series, cross-checked to 1e-13).
"""

import numpy as np
import pytest

from wcm_core import RunError, Simulation
from wcm_coupling.cases import run_terzaghi, terzaghi_scene

# measured (nz = 10, Δt = 0.05 s): pressure 1.45 / 0.25 / 0.35 % of p0, settlement
# +0.24 / +0.12 / +0.01 %; bounds about twice that (the error is the backward-Euler step's)
BOUND = {0.05: (0.02, 0.005), 0.2: (0.005, 0.003), 0.5: (0.007, 0.0005)}


@pytest.fixture(scope="module")
def iqn():
    return run_terzaghi(terzaghi_scene("iqn-ils"))


@pytest.mark.slow
def test_strong_coupling_reproduces_terzaghi(iqn):
    out, res = iqn
    assert set(out) == {0.05, 0.2, 0.5}
    for T, (perr, s, U) in out.items():
        print(f"T_v = {T}: max |p - p_ref|/p0 = {perr:.4f}, settlement error {(s - U) / U:+.4f}")
        assert perr < BOUND[T][0], (T, perr)          # |p − p_ref| / p0
        assert abs(s - U) / U < BOUND[T][1], (T, s, U)  # settlement
    c = res.summary["coupling"]
    assert c["unconverged_steps"] == 0 and c["steps"] == 100
    print("iqn-ils sub-iterations: mean", c["mean_iterations"], "max", c["max_iterations"])


@pytest.mark.slow
def test_accelerators_reach_the_same_answer(iqn):
    out_i, res_i = iqn
    out_a, res_a = run_terzaghi(terzaghi_scene("aitken", omega=0.1, end=2.0), tv=(0.05, 0.2))
    for T in out_a:
        assert abs(out_a[T][1] - out_i[T][1]) < 1e-3 * out_i[T][1]
    print("mean sub-iterations: iqn-ils", res_i.summary["coupling"]["mean_iterations"],
          "aitken", res_a.summary["coupling"]["mean_iterations"])


def test_weak_coupling_does_not_consolidate():
    """Weak coupling: the skeleton never feels the pressure, so it settles at once to the
    drained value p0 H/M (U = 1) instead of U(T_v = 0.05) = 0.25; the pressure is only the
    small transient Darcy pressure of that settlement rate."""
    out, res = run_terzaghi(terzaghi_scene(scheme="weak", end=0.6), tv=(0.05,))
    perr, s, U = out[0.05]
    assert s > 0.95 and U < 0.3
    assert np.max(np.abs(res.fields["pressure"])) < 0.05 * 0.002


def test_constant_relaxation_diverges_and_is_reported():
    with pytest.raises(RunError, match=r"strong coupling \(constant\) diverged at coupling "
                                       r"step 1 .*last RMS pressure changes") as err:
        Simulation(terzaghi_scene("constant", omega=1.0, end=0.2)).run()
    d = err.value.diagnostic
    assert d["scheme"] == "strong" and d["step"] == 1 and len(d["residuals_abs"]) >= 2
