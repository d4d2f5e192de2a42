"""A research code replaces the skeleton: the monolithic scheme with the stand-in column
of tests/standin_skeleton.py (written outside the package, implementing
wcm_core.protocols.ImplicitSkeleton) and the real Darcy flow, on the Terzaghi column;
and a research code adds a coupling scheme (tests/standin_scheme.py, a subclass of
wcm_coupling.TwoWayCoupling) that converges to the monolithic answer.

Reference: tests/refs/terzaghi.json (Fourier series of Terzaghi's consolidation).
"""

import numpy as np
import pytest
import standin_scheme  # noqa: F401  (registers coupling.scheme = "picard")
import standin_skeleton  # noqa: F401  (registers [column] and [bare_column])

from wcm_core import SceneError, Simulation
from wcm_core.protocols import ImplicitSkeleton
from wcm_coupling.cases import run_terzaghi, terzaghi_scene

P0 = 0.002


def column_scene(section="column", end=2.0):
    """terzaghi_scene's column (H = 10 mm, M = 1 MPa, k = 1e-6 mm², μ = 1e-7 MPa·s, vent
    on top) with the stand-in skeleton instead of forming: the same load p0 on top."""
    scene = terzaghi_scene(scheme="monolithic", end=end, p0=P0)
    for key in ("forming", "materials", "boundary"):
        del scene[key]
    scene[section] = {"modulus": 1.0, "load": P0}
    return scene


@pytest.mark.slow
def test_monolithic_with_a_stand_in_skeleton_matches_the_series():
    out, res = run_terzaghi(column_scene(), tv=(0.05, 0.2))
    assert set(out) == {0.05, 0.2}
    # measured: pressure 1.41 % / 0.21 % of p0, settlement +0.135 % / +0.010 % (backward
    # Euler in the coupling step; forming's large-strain column: 1.45 % / +0.24 % at 0.05)
    bound = {0.05: (0.02, 0.003), 0.2: (0.004, 0.0005)}
    for T, (perr, s, U) in out.items():
        print(f"T_v = {T}: max |p - p_ref|/p0 = {perr:.5f}, settlement {s:.5f} vs {U:.5f} "
              f"({(s - U) / U:+.5f})")
        assert perr < bound[T][0], (T, perr)
        assert abs(s - U) / U < bound[T][1], (T, s, U)
    c = res.summary["coupling"]
    print("stand-in + flow, monolithic:", {k: c[k] for k in ("steps", "mean_iterations",
                                                              "max_iterations",
                                                              "flow_mismatch")})
    assert res.summary["status"] == "completed"
    assert res.summary["active_submodels"] == ["column", "flow"]
    assert c["steps"] == 40 and c["cutbacks"] == 0


def test_the_stand_in_implements_the_protocol():
    sim = Simulation(column_scene(end=0.05))
    column = next(m for m in sim.submodels if m.section == "column")
    assert isinstance(column, ImplicitSkeleton)


def test_a_skeleton_without_the_protocol_is_refused():
    with pytest.raises(SceneError, match=r"does not implement wcm_core\.protocols\."
                                         r"ImplicitSkeleton \(missing: .*"
                                         r"begin_coupled_step") as err:
        Simulation(column_scene("bare_column", end=0.05))
    print(err.value)
    assert err.value.keys == ["coupling.scheme"]


def pressures(scene):
    """Pressure after every step and the summary."""
    sim = Simulation(scene)
    out = []
    while not sim.done:
        sim.step()
        out.append(np.array(sim.registry.read("pressure")))
    return np.array(out), sim.finish().summary


@pytest.mark.slow
def test_a_scheme_added_from_outside_converges_to_the_monolithic_answer():
    picard = column_scene(end=0.5)
    picard["coupling"] = {"scheme": "picard", "tolerance": 1e-12}
    p, s = pressures(picard)
    pm, sm = pressures(column_scene(end=0.5))
    err = float(np.abs(p - pm).max()) / P0
    print(f"picard: {s['coupling']['mean_iterations']:.1f} sub-iterations per step, "
          f"max |p - p_monolithic| / p0 = {err:.2e}")
    assert s["coupling"]["steps"] == sm["coupling"]["steps"] == 10
    assert err < 1e-7           # measured 9e-9 over 2 s at an RMS tolerance of 1e-12 MPa
