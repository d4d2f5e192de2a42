"""`wcm study` with the fine reference (``[study] reference = "fine"``) on a column whose
exact answer is known, so that the study's own error estimate can be checked.

The coarse Terzaghi column (end 1 s, implicit forming) with strong IQN-ILS + fixed stress
and monolithic at Δt = 0.1 and 0.05 s: the study makes its own monolithic reference at
Δt = 0.025 s (Newton rtol 1e-10) and a second one at 0.05 s, and estimates the
reference's error by Richardson, e_ref ≈ |F(0.05) − F(0.025)| (first order). Measured:
estimate 0.00351 against the reference's true error 0.00410 (max |p − p_Terzaghi| / p0
at t = 1 s); errors against the reference 0.0105 → 0.0035 (against the series 0.0137 →
0.0071): error against the reference + the estimate = the true error to 3 %.
"""

import os

import pytest

from wcm_core.scene import load_scene
from wcm_core.study import run_study
from wcm_core.study_error import error_terzaghi, terzaghi_parameters

HERE = os.path.dirname(__file__)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fine")
    text = open(os.path.join(HERE, "..", "examples", "terzaghi.toml")).read()
    for a, b in (("end = 5.0", "end = 1.0"),
                 ("[forming]\n", '[forming]\nintegrator = "implicit"\n'),
                 ('reference = "terzaghi"', 'reference = "fine"')):
        assert a in text
        text = text.replace(a, b)
    (tmp / "column.toml").write_text(text)
    scene = load_scene(str(tmp / "column.toml"))
    res = run_study(scene, str(tmp / "out"), schemes=["strong-iqn-ils+fs", "monolithic"],
                    steps=[0.1, 0.05], workers=2, fields=["pressure"], progress=False)
    return scene, res, open(os.path.join(str(tmp / "out"), "study.md")).read()


def test_the_report_records_the_fine_run_and_its_own_error(study):
    _, res, md = study
    fine = md.split("## Fine reference run", 1)[1]
    assert "monolithic u–p Newton, Newton rtol 1e-10" in fine
    assert "coupling step 0.025 s, refinement 1" in fine
    own = res["reference"]["own_error"]
    assert f"assuming first order: {own:.3g}" in fine
    assert res["reference"]["row"]["step"] == 0.025


def test_the_richardson_estimate_is_the_reference_s_true_error(study):
    scene, res, _ = study
    par = terzaghi_parameters(scene)
    true = error_terzaghi(res["reference"]["row"], par, ["pressure"], "max")
    own = res["reference"]["own_error"]
    print("Richardson estimate", own, "true error of the reference", true)
    assert 0.6 < own / true < 1.4                 # measured 0.86
    for r in res["rows"]:
        exact = error_terzaghi(r, par, ["pressure"], "max")
        print(r["scheme"], r["step"], "against the reference", r["error"], "exact", exact)
        assert r["error"] + own == pytest.approx(exact, rel=0.1)   # measured ≤ 3 %


def test_the_errors_against_the_reference_decrease_first_order(study):
    _, res, _ = study
    for scheme in ("strong-iqn-ils+fs", "monolithic"):
        e = {r["step"]: r["error"] for r in res["rows"] if r["scheme"] == scheme}
        assert e[0.05] < e[0.1] and e[0.1] < 0.02            # measured 0.0105, 0.0035
    # one level above the reference the order is biased up: (0.1 − 0.025)/(0.05 − 0.025)
    # = 3 for a first-order error, order log 3/log 2 = 1.58 (measured 1.58)
    for o in res["orders"]:
        assert o["order"] == pytest.approx(1.58, abs=0.15)
