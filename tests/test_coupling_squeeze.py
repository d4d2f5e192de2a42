"""Squeeze of a deformable saturated strip (tests/refs/squeeze.json), strong coupling."""

import numpy as np
import pytest

from wcm_core import Simulation
from wcm_coupling.cases import bottom_line, ref, squeeze_strip_scene


def run(in_plane):
    r = ref("squeeze")
    sim = Simulation(squeeze_strip_scene(in_plane))
    line = bottom_line(sim.mesh)
    x = sim.mesh.points[line, 0]
    out = {}
    while not sim.done:
        sim.step()
        for t in (1.0, 2.0):
            if abs(sim.t - t) < 1e-9:
                p = np.array(sim.registry.read("pressure"))[line]
                pref = np.interp(x, r["profiles_x_mm"], r["profiles_p_MPa"][f"t={t}"])
                out[t] = (p, pref, np.array(sim.registry.read("displacement")))
    return out, sim.finish()


@pytest.fixture(scope="module")
def blocked():
    return run("blocked")


@pytest.mark.slow
def test_blocked_strip_recovers_the_squeeze_profile(blocked):
    out, res = blocked
    for t, (p, pref, _) in out.items():
        err = np.max(np.abs(p - pref)) / pref[0]
        print(f"t = {t} s: p(0) = {p[0]:.5f} MPa (reference {pref[0]:.5f}), max |p - p_ref| / "
              f"p_ref(0) = {err:.4f}")
        assert err < 0.006          # measured 0.24 % at 1 s, 0.28 % at 2 s
    assert res.summary["coupling"]["unconverged_steps"] == 0


@pytest.mark.slow
def test_coupled_run_conserves_resin_and_energy(blocked):
    _, res = blocked
    bal = res.summary["submodels"]["flow"]["resin_balance"]
    print("resin balance relative error", bal["relative_error"], "vented", bal["vented_mm3"])
    assert abs(bal["relative_error"]) < 1e-10
    assert bal["vented_mm3"] > 0
    form = res.summary["submodels"]["forming"]
    print("energy balance error / external work", form["energy_balance_error_relative"])
    assert abs(form["energy_balance_error_relative"]) < 0.01


@pytest.mark.slow
def test_free_strip_moves_towards_the_vent_and_relieves_the_pressure(blocked):
    """The numbers docs/coupling.md quotes ("Flow-induced fiber displacement"). No exact
    solution exists for the free strip; the explicit integrator's damping (200/s) holds
    the in-plane spreading back (the monolithic implicit run: 0.076 MPa, 4.4 mm at 2 s),
    so these are this scene's values, to 1 %; the signs and the resin balance are exact."""
    out_b, _ = blocked
    out_f, res = run("free")
    quoted = {1.0: (0.1598, 1.844), 2.0: (0.1951, 3.667)}    # peak p (MPa), max u_x (mm)
    for t in (1.0, 2.0):
        p_free, _, u = out_f[t]
        p_blocked = out_b[t][0]
        print(f"t = {t} s: peak pressure free {p_free[0]:.4f} vs blocked {p_blocked[0]:.4f} "
              f"MPa; largest in-plane displacement {u[:, 0].max():.3f} mm")
        assert np.all(u[:, 0] >= -1e-6)            # fibers pushed towards the vent (+x)
        assert p_free[0] < p_blocked[0]            # the peak pressure drops
        assert p_free[0] == pytest.approx(quoted[t][0], rel=0.01)
        assert u[:, 0].max() == pytest.approx(quoted[t][1], rel=0.01)
    bal = res.summary["submodels"]["flow"]["resin_balance"]
    assert abs(bal["relative_error"]) < 1e-10
    assert res.summary["coupling"]["unconverged_steps"] == 0
