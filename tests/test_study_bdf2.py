"""`wcm study` with the second-order option: ``monolithic-bdf2`` against ``monolithic``
(backward Euler) on Terzaghi's column, exact reference.

The coarse column of tests/test_study.py (end 1 s, probe T_v = 0.05) refined 4× (40
elements through the height, so that the space error, 5e-5 of p0, stays below the time
error) at Δt = 0.1 and 0.05 s. Measured: backward Euler 0.0274 → 0.0138 (order 0.99),
BDF2 6.13e-3 → 1.14e-3 (order 2.43; benchmarks/time_order.py gives the same errors).
"""

import csv
import os

import pytest

from wcm_core.cli import main
from wcm_core.study_runs import coupling_for, variant

HERE = os.path.dirname(__file__)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bdf2")
    text = open(os.path.join(HERE, "..", "examples", "terzaghi.toml")).read()
    text = text.replace("end = 5.0", "end = 1.0")
    text = text.replace("[forming]\n", '[forming]\nintegrator = "implicit"\n')
    path = tmp / "column.toml"
    path.write_text(text)
    out = str(tmp / "out")
    code = main(["study", str(path), "--out", out, "--schemes", "monolithic",
                 "monolithic-bdf2", "--steps", "0.1", "0.05", "--refine", "4",
                 "--target", "5e-3", "--workers", "2", "--quiet"])
    with open(os.path.join(out, "study.csv")) as fh:
        rows = list(csv.DictReader(fh))
    with open(os.path.join(out, "orders.csv")) as fh:
        orders = {o["scheme"]: float(o["order"]) for o in csv.DictReader(fh)}
    return code, out, rows, orders


def test_bdf2_is_second_order_and_backward_euler_first(study):
    code, _, rows, orders = study
    assert code == 0 and {r["status"] for r in rows} == {"converged"}
    print(orders)
    assert orders["monolithic-bdf2"] >= 1.8            # measured 2.43
    assert 0.85 < orders["monolithic"] < 1.15          # measured 0.99
    e = {(r["scheme"], float(r["step"])): float(r["error"]) for r in rows}
    assert e[("monolithic-bdf2", 0.05)] < 3e-3          # measured 1.14e-3
    assert e[("monolithic-bdf2", 0.05)] < e[("monolithic", 0.05)] / 5   # measured 12×


def test_the_cheapest_run_under_5e_3_is_bdf2(study):
    _, out, _, _ = study
    md = open(os.path.join(out, "study.md")).read()
    line = next(x for x in md.splitlines() if x.startswith("**Cheapest run"))
    assert "monolithic-bdf2 (implicit), coupling step 0.05 s" in line


def test_the_label_sets_the_time_scheme_and_needs_the_implicit_integrator():
    assert coupling_for("monolithic-bdf2", {"scheme": "strong"}) == {
        "scheme": "monolithic", "time_scheme": "bdf2"}
    assert "time_scheme" not in coupling_for("monolithic", {"scheme": "monolithic",
                                                            "time_scheme": "bdf2"})
    scene = {"time": {"end": 1.0, "step": 0.1}, "mesh": {"elements": [1, 1]},
             "coupling": {"scheme": "weak"}, "forming": {"integrator": "explicit"}}
    with pytest.raises(ValueError, match="implicit"):
        variant(scene, "monolithic-bdf2", "explicit", 0.1, 1)
