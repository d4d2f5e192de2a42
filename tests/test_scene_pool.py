"""The WCM pool scene (examples/wcm_pool.toml), coarse and short (examples/wcm_pool.py
--quick): a resin pool under a closing punch becomes a film that runs to the cavity wall
and infiltrates the dry stack, the film pressure pushing on the punch and the stack."""

import importlib.util
import os

import numpy as np
import pytest

import wcm_core

HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location(
    "wcm_pool", os.path.join(HERE, "..", "examples", "wcm_pool.py"))
wcm_pool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(wcm_pool)


@pytest.fixture(scope="module")
def pool_run():
    sc = wcm_pool.load(quick=True)
    sc["output"] = {"vtu": False, "plots": False}
    sim = wcm_core.Simulation(sc)
    flow = next(s for s in sim.submodels if s.section == "flow")
    rows = []
    while not sim.done:
        sim.step()
        d = flow.diagnostics()
        d["stack_fill"] = wcm_pool.stack_fill(sim)
        d["coupling"] = sim.scheme.diagnostics()
        d["t"] = sim.t
        d["plane_z"] = float(flow.film.gap.point(sim.t)[2])
        rows.append(d)
    hist = sim.history.arrays()
    sim.close()
    return rows, hist


def test_pool_scene_conserves_resin_and_the_film_front_leads(pool_run):
    rows, _ = pool_run
    assert max(abs(r["balance_error"]) for r in rows) < 1e-10
    total = [r["resin_volume"] + r["resin_volume_vented"] for r in rows]
    assert np.allclose(total, 25.0, rtol=1e-12, atol=0)
    front = np.array([r["film.front0"] for r in rows])
    fill = np.array([r["stack_fill"] for r in rows])
    assert np.all(np.diff(front) > -1e-3) and front[0] < 6.0   # (nodes move in plane)
    wall = int(np.argmax(front >= 24.9))                    # the film reaches the wall
    assert front[wall] >= 24.9 and fill[wall] < 0.5         # long before the stack is full
    assert np.all(np.diff(fill) > -1e-12) and fill[-1] > 2 * fill[wall]
    # by the end the punch touches the stack: the film is at its minimum thickness
    assert rows[-1]["film.thickness_min"] == pytest.approx(0.005)


def test_film_pressure_is_the_punch_resin_force(pool_run):
    rows, hist = pool_run
    force = np.array([r["film.force"] for r in rows])
    tool = hist["coupling.punch.fluid_force_z"][1:]        # row 0: t = 0
    assert force.max() > 0
    # the coupling's resin part of the punch reaction is −∫ p da of the film (its z part on
    # the slightly tilted faces: measured 3.2e-6 of the peak apart)
    assert np.abs(tool + force).max() < 1e-5 * force.max()


def test_film_sees_the_punch_where_the_forming_moves_it(pool_run):
    rows, hist = pool_run
    z = np.array([r["plane_z"] for r in rows])
    assert np.allclose(z, 8.3 - hist["forming.punch.displacement"][1:], rtol=0, atol=1e-9)


def test_udncf_fiber_switch_blend_is_c1_and_exact_outside():
    """``E1_transition`` = δ (what the pool scene sets): S11 = E1c e below 0, E1t e above
    δ, and in between a cubic whose value and slope meet both branches."""
    from wcm_core.schema import validate
    from wcm_forming.law_kernels import membrane_stress
    from wcm_forming.materials import UDNCF

    law = UDNCF(validate(UDNCF.parameters, {"E1_transition": 1e-4}))
    kind, row = law.kernel_row()
    E1t, E1c, d = law.params["E1_tension"], law.params["E1_compression"], 1e-4
    rows = row[None, :]

    def s11(e):   # the kernel's Python source (the compiled one is the same code)
        return membrane_stress.py_func(kind, rows, 0, e, 0.0, 0.0, 0.0, 0.0, 0.0)[0]

    for e in (-1e-3, -1e-6, 0.0, d, 1.5 * d, 1e-2):      # the law itself outside (0, δ)
        assert s11(e) == pytest.approx((E1t if e >= d else E1c) * e, rel=1e-12, abs=1e-18)
    eps = 1e-9 * d
    for e0, left, right in ((0.0, E1c, E1c), (d, E1t, E1t)):  # C¹ at both ends
        assert (s11(e0) - s11(e0 - eps)) / eps == pytest.approx(left, rel=1e-4)
        assert (s11(e0 + eps) - s11(e0)) / eps == pytest.approx(right, rel=1e-4)
    e = np.linspace(0, d, 101)
    s = np.array([s11(v) for v in e])
    assert np.all(np.diff(s) > 0)                            # monotone in the band
    # the blend stays between the two branches
    assert np.all(s <= E1t * e + 1e-15) and np.all(s >= E1c * e - 1e-15)


@pytest.mark.slow
def test_disc_pool_runs_past_the_former_stall():
    """The 3D quarter model with a disc pool (examples/wcm_pool.py --shape disc, 6 × 6 × 6)
    stalled the monolithic Newton at t = 1.39 s (linear convergence at 1.5 %/iteration:
    the film's metric term missing from the Jacobian and the fibers' tension/compression
    switch inside the tangent's difference step); it now runs to t = 2.4 s in few
    iterations, conserving resin."""
    sc = wcm_pool.load(quick=True, shape="disc")
    sc["output"] = {"vtu": False, "plots": False}
    sc["time"]["end"] = 2.4
    sim = wcm_core.Simulation(sc)
    flow = next(s for s in sim.submodels if s.section == "flow")
    worst = 0.0
    while not sim.done:
        sim.step()
        worst = max(worst, abs(flow.diagnostics()["balance_error"]))
    s = sim.scheme.summary()
    sim.close()
    assert sim.t == pytest.approx(2.4)
    assert worst < 1e-10
    assert s["cutbacks"] == 0 and s["max_iterations"] <= 8
