"""Consolidation numbers of a coupled scene and the warnings where a scheme cannot be right
(:mod:`wcm_coupling.regime`)."""

import json
import math
import warnings

import numpy as np
import pytest
from test_coupling_mandel import mandel

from wcm_core import Simulation
from wcm_coupling import regime
from wcm_coupling.base import RegimeWarning
from wcm_coupling.cases import terzaghi_scene


def build(scene, out_dir=None):
    """Set the scene up (no step); return the simulation and its regime warnings."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = Simulation(scene, out_dir=out_dir)
    return sim, [str(w.message) for w in caught if issubclass(w.category, RegimeWarning)]


def test_the_numbers_follow_their_formulas():
    # Terzaghi's column by hand: c = k M/μ = 1e-6 · 1 / 1e-7 = 10 mm²/s, L = H = 10 mm
    r = regime.consolidation_numbers([math.inf, math.inf, 10.0], [10.0] * 3, [1.0] * 3,
                                     [1.0, 1.0, 1.0], 0.05, 5.0)
    assert r["T_c"][2] == pytest.approx(10.0) and r["T_c_min"] == pytest.approx(10.0)
    assert r["N"][2] == pytest.approx(10 * 0.05 / 1.0)
    # slowest mode sin(π z / 2H): gain 1/(Δt c (π/2H)²) = 1/(0.05 · 10 · 0.02467) = 81.06
    assert r["staggered_gain"] == pytest.approx(1 / (0.05 * 10 * (math.pi / 20) ** 2))
    assert math.isinf(r["T_c"][0])


def test_strip_monolithic_numbers_match_a_hand_computation():
    sim, warned = build("examples/strip_monolithic.toml")
    n = sim.scheme.regime
    # fibers at 90°: the resin flows along x across them, K2 = A2 exp(−B2 φ0) (the
    # exponential law's defaults), C = E2 = 1 MPa (udncf, perpendicular), vent at x = 100
    mob = 0.008 * math.exp(-14.28 * 0.42) / 1e-7
    assert n["L"][0] == pytest.approx(100.0)
    assert n["mobility"][0] == pytest.approx(mob, rel=1e-12)
    assert n["stiffness"][0] == pytest.approx(1.0, rel=1e-9)
    assert n["T_c"][0] == pytest.approx(100.0 ** 2 / mob, rel=1e-9)      # 50.3 s
    assert n["N"][0] == pytest.approx(mob * 0.05 / 2.0 ** 2, rel=1e-9)   # h = 100/50 mm
    assert n["L"][1] is None and n["L"][2] is None    # no vent drains along y or z
    assert warned == []
    block = regime.format_block(n)
    assert "T_c = 50.3 s" in block and "z: no drainage" in block


def test_weak_coupling_on_mandel_warns_and_says_so_in_the_summary(tmp_path, capsys):
    s = mandel(nx=10, nz=5)
    s["coupling"] = {"scheme": "weak"}
    # weak refuses a force-controlled tool (docs/reliability.md): the plate is held instead;
    # the consolidation numbers do not depend on the load
    for k in ("force", "mass"):
        s["tools"][0].pop(k)
    s["time"]["end"] = 0.005
    sim, warned = build(s, str(tmp_path))
    assert len(warned) == 1 and "weak" in warned[0] and "undrained" in warned[0]
    # T_c = a² μ/(k E) = 1 · 1e-7 / 1e-6 = 0.1 s ≫ Δt = 0.005 s
    assert sim.scheme.regime["T_c_min"] == pytest.approx(0.1)
    assert "x: L = 1 mm, c = 10 mm²/s, T_c = 0.1 s" in capsys.readouterr().err
    sim.run()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["warnings"] == warned
    assert summary["coupling"]["regime"]["T_c"][0] == pytest.approx(0.1)


def test_plain_staggering_warns_where_it_diverges_and_a_drained_scene_is_quiet():
    # constant ω = 1 without fixed stress on Terzaghi: gain 81 → diverges (it does:
    # tests/test_coupling_terzaghi.py)
    _, warned = build(terzaghi_scene("constant", omega=1.0, end=0.2))
    assert len(warned) == 1 and "diverges" in warned[0]
    # fixed stress removes the warning
    _, warned = build(terzaghi_scene("constant", omega=1.0, end=0.2, fixed_stress=1.0))
    assert warned == []
    # drained: k × 1e4, T_c = 1e-3 s ≪ Δt: no warning for weak, nor for plain staggering
    for scheme in ("weak", "strong"):
        sim, warned = build(terzaghi_scene("constant", omega=1.0, end=0.2, k=1e-2,
                                           scheme=scheme))
        assert warned == [], (scheme, warned)
        assert sim.scheme.regime["T_c_min"] == pytest.approx(1e-3)


def test_the_contraction_estimate_matches_the_measured_rate():
    """k × 100: gain g = 1/(Δt c (π/2H)²) = 0.81, so constant ω = 1 contracts by ~0.81 per
    sub-iteration on the slowest mode; the measured ratio of successive residuals."""
    scene = terzaghi_scene("constant", omega=1.0, end=0.05, k=1e-4, rtol=1e-8, max_it=200)
    sim, warned = build(scene)
    assert warned == []
    rho = sim.scheme.regime["contraction"]
    sim.step()
    hist = sim.scheme.last_history
    rates = np.array(hist[1:]) / np.array(hist[:-1])
    print("estimate", rho, "measured", rates[-5:])
    assert rates[-3:].mean() == pytest.approx(rho, rel=0.03)     # measured 0.804 vs 0.811
