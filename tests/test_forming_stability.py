"""1D wave speed, the stable time step, and instability caught with a clear error."""

import numpy as np
import pytest
from forming_scenes import NO_OUTPUT, compaction_scene, forming, run_steps

from wcm_core import RunError, Simulation

E, RHO, L, N = 1000.0, 1.0e-9, 100.0, 100          # MPa, t/mm³, mm, elements
C = np.sqrt(E / RHO)                              # 1e6 mm/s
V0 = 1.0                                          # mm/s, small: linear response


def bar_scene(end, safety=None, step=None):
    forming = {}
    if safety is not None:
        forming["safety_factor"] = safety
    return {
        "time": {"end": end, "step": step or end},
        "mesh": {"generator": "stack", "size": [L, 1.0], "elements": [N, 1],
                 "plies": {"count": 1, "thickness": 1.0}},
        "materials": {"bar": {"density": RHO, "membrane": {
            "law": "linear-elastic", "youngs_modulus": E, "poisson_ratio": 0.0}}},
        "boundary": [{"region": "all", "pin": ["y", "z"]},
                     {"region": "left", "velocity": [V0, 0.0, 0.0], "components": ["x"]}],
        "forming": forming,
        "output": NO_OUTPUT,
    }


def test_stable_step_of_the_bar_is_the_courant_limit():
    sim = Simulation(bar_scene(1e-6))
    f = forming(sim)
    dt_crit = 2.0 / np.sqrt(f.omega2.max())
    assert dt_crit == pytest.approx((L / N) / C, rel=1e-12)


def test_wave_speed_in_a_bar():
    """A velocity step at x = 0 travels at c = √(E/ρ): the time at which stations reach
    half the driving velocity gives c within 2 %."""
    stations = [20.0, 40.0, 60.0, 80.0]
    arrivals = {}
    sim = Simulation(bar_scene(9.0e-5, step=2.0e-7))
    f = forming(sim)
    nodes = [int(np.argmin(np.hypot(sim.mesh.points[:, 0] - s, sim.mesh.points[:, 1])
                           + sim.mesh.points[:, 2])) for s in stations]
    prev = np.zeros(len(stations))
    t_prev = 0.0
    while not sim.done:
        sim.step()
        v = f.vhalf[nodes, 0]
        for i, s in enumerate(stations):
            if s not in arrivals and v[i] >= 0.5 * V0:
                # linear interpolation between the two coupling steps
                w = (0.5 * V0 - prev[i]) / (v[i] - prev[i])
                arrivals[s] = t_prev + w * (sim.t - t_prev)
        prev, t_prev = v.copy(), sim.t
    t = np.array([arrivals[s] for s in stations])
    c_num = np.polyfit(t, stations, 1)[0]
    assert abs(c_num / C - 1.0) < 0.02, c_num / C
    # and the stress behind the front is the impedance value ρ c v0
    sim.finish()
    s_xx = -f.sig[sim.mesh.centroids()[:, 0] < 30.0, 0, 0]
    assert np.median(s_xx) == pytest.approx(RHO * C * V0, rel=0.02)


def test_step_above_the_limit_blows_up_with_a_clear_error():
    """1.1 × the computed limit (no safety factor) is unstable: the run stops with a
    RunError that says so; the default safety factor runs stably."""
    with pytest.raises(RunError, match=r"unstable|blew up|inverted") as err:
        run_steps(bar_scene(1e-4, safety=1.1))
    msg = str(err.value)
    assert "forming" in msg
    sim, res = run_steps(bar_scene(1e-4))
    s = res.summary["submodels"]["forming"]
    assert res.summary["status"] == "completed"
    # the velocity jump at t = 0 costs a start-up error of ~6e-4 of the work; stays bounded
    assert abs(s["energy_balance_error"]) < 0.01 * s["energies"]["external_work"]
    assert np.abs(forming(sim).vhalf).max() < 3 * V0
    assert s["dt_max"] <= 0.8 * (L / N) / C * (1 + 1e-9)


def test_stable_step_follows_compaction_stiffening():
    """Soft membrane, compaction-dominated step: the stable step from the element bound
    equals 2/√(8 g3 K3/ρ) with K3 = dp/dλ3 of the law, and shrinks as the stack
    stiffens; the run stays stable and the pressure follows the law."""
    spec = {"law": "kit-exponential", "phi_ref": 0.12}
    scene = compaction_scene(spec, membrane={"law": "orthotropic-elastic", "E1": 1e-3,
                                             "E2": 1e-3, "E3": 1e-6, "G12": 1e-3,
                                             "G13": 1e-3, "G23": 1e-3},
                             target_dt=None, damping=100.0, end=2.0, step=0.05)
    scene["forming"].pop("mass_scaling")
    scene["materials"]["ply"]["density"] = 1.8e-6
    rows = []
    from wcm_forming.compaction import make_compaction_law

    law = make_compaction_law({"law": "kit-exponential", "phi_ref": 0.12, "strain": "nominal",
                               "stiffness": "tangent", "E0": 0.001, "eps0": 0.113, "a0": 1.0,
                               "eps_I": 36.758, "eps_II": 0.709, "eps_III": 0.214})

    def record(sim):
        f = forming(sim)
        phi = sim.registry.read("fiber_volume_content")
        lam3 = 0.42 / phi
        k3 = law.tangent(phi) * phi / lam3 + 1e-6 * lam3**2
        dt_ref = 2.0 / np.sqrt(8 * (1 / (2 * 0.4**2)) * k3 / 1.8e-6)
        dt_el = 2.0 / np.sqrt(f.omega2)
        m = sim.mesh
        h = f.x[m.node_sets["top"], 2].mean() - f.x[m.node_sets["bottom"], 2].mean()
        p_law = float(law.pressure(0.42 * 2.4 / h))
        rows.append((float(phi.mean()), float(dt_el.min()), float(dt_ref.min()),
                     f.diagnostics()["punch.force_normal"] / 100.0 / p_law - 1.0))

    sim, res = run_steps(scene, record)
    phis = np.array([r[0] for r in rows])
    dt_el = np.array([r[1] for r in rows])
    dt_ref = np.array([r[2] for r in rows])
    assert phis[-1] > 0.59
    np.testing.assert_allclose(dt_el, dt_ref, rtol=1e-3)
    assert dt_el[-1] < 0.3 * dt_el[0]         # the exponential law stiffens > 10×
    # and the stiff end is still resolved: tool pressure = law within 0.5 %
    assert max(abs(r[3]) for r in rows) < 5e-3
    s = res.summary["submodels"]["forming"]
    assert abs(s["energy_balance_error"]) < 0.01 * s["energies"]["external_work"]
