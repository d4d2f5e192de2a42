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
