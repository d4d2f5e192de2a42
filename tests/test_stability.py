"""Stability matrix cells on a coarse Terzaghi column: their classification, no non-finite
number, and the timeout path (wcm_core.stability)."""

import math

import pytest

from wcm_core.stability import run_stability
from wcm_core.stability_cases import cell_scene
from wcm_coupling.cases import terzaghi_scene


def column(implicit=True):
    sc = terzaghi_scene(end=0.1, dt=0.05, nz=4)
    if implicit:
        sc["forming"] = {"integrator": "implicit"}
    return sc


def finite_numbers(cells):
    for c in cells:
        for k in ("error", "time_s", "iterations"):
            if c[k] is not None:
                assert math.isfinite(c[k]), (c["case"], c["scheme"], k, c[k])


def test_three_cells_converged_diverged_refused(tmp_path):
    cells = run_stability(column(), tmp_path, schemes=["constant", "iqn-ils+fs", "monolithic"],
                          cases=["base"], workers=2, progress=False, timeout=120)
    by = {c["scheme"].removeprefix("strong-"): c for c in cells}
    # IQN-ILS with fixed stress converges and matches the monolithic run (same step) well
    # within the 1 % a coarse column's splitting error could reach
    ok = by["iqn-ils+fs"]
    assert ok["status"] == "converged", ok["message"]
    assert ok["error"] is not None and ok["error"] < 1e-2
    assert ok["iterations"] >= 2
    assert by["monolithic"]["status"] == "converged"
    # constant relaxation ω = 1 without fixed stress on the undrained column: the split's
    # gain exceeds 1 (the skeleton is softer than the resin it holds), so it must diverge
    bad = by["constant"]
    assert bad["status"] == "diverged"
    assert "diverged" in bad["message"] or "convergence" in bad["message"]
    finite_numbers(cells)
    assert all(c["load_avg"] >= 0 for c in cells)          # recorded for every run cell
    md = (tmp_path / "stability.md").read_text()
    assert "load average" in md
    assert "strong IQN-ILS + FS" in md and "diverged" in md
    assert (tmp_path / "stability.png").stat().st_size > 1000


def test_refused_and_not_applicable(tmp_path):
    # the monolithic scheme on the column's explicit integrator: a scene error, not a run
    cells = run_stability(column(implicit=False), None, schemes=["monolithic"],
                          cases=["base", "tau_0"], progress=False, timeout=120)
    by = {c["case"]: c for c in cells}
    assert by["base"]["status"] == "refused"
    assert "forming.integrator" in by["base"]["message"]
    assert by["tau_0"]["status"] == "n/a" and "friction" in by["tau_0"]["message"]
    assert all(c["scheme"] != "reference" for c in cells)
    finite_numbers(cells)


def test_timeout_is_a_status_not_a_hang():
    cells = run_stability(column(), None, schemes=["iqn-ils"], cases=["base"],
                          progress=False, timeout=0.2)
    assert cells[0]["status"] == "timeout"
    assert "0.2 s" in cells[0]["message"]


def test_cases_edit_a_copy():
    sc = column()
    k0 = sc["flow"]["permeability"]["K1"]
    edited = cell_scene(sc, "aniso_1e4", "weak")
    k = edited["flow"]["permeability"]
    assert k["K1"] / k["K3"] == pytest.approx(1e4)
    assert sc["flow"]["permeability"]["K1"] == k0 and "K3" not in sc["flow"]["permeability"]
    assert cell_scene(sc, "dt_1e-4", "weak")["time"] == {"end": pytest.approx(2e-3),
                                                         "step": 1e-4}
