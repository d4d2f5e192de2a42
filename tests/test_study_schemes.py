"""One map from scheme labels to [coupling] tables (wcm_core.study_schemes), shared by
`wcm study` and the stability matrix, and one worker runner (wcm_core.study_pool)."""

import math
import os

import pytest

from wcm_core.stability_cases import cell_scene
from wcm_core.study_pool import run_cases
from wcm_core.study_runs import failed_row, variant
from wcm_core.study_schemes import ALL_SCHEMES, canonical, coupling_for, expand_schemes
from wcm_coupling.cases import terzaghi_scene

STRONG = {"scheme": "strong", "pressure_stabilisation": 0.5, "on_divergence": "continue",
          "subiterations": {"max": 60, "rtol": 1e-5, "fixed_stress": 0.5,
                            "relaxation": {"name": "iqn-ils", "reuse": 2}}}
MONO = {"scheme": "monolithic", "newton": {"rtol": 1e-8}, "immersed": ["top"],
        "time_scheme": "bdf2"}


def test_labels_only_set_what_they_name():
    # a monolithic scene: no sub-iteration setting is invented (library defaults apply)
    assert coupling_for("strong-iqn-ils", MONO) == {
        "scheme": "strong", "immersed": ["top"],
        "subiterations": {"relaxation": {"name": "iqn-ils"}}}
    assert coupling_for("strong-aitken+fs", MONO)["subiterations"] == {
        "relaxation": {"name": "aitken"}, "fixed_stress": 1.0}
    # a strong scene keeps its tolerances; the label sets accelerator and fixed stress
    t = coupling_for("strong-iqn-ils", STRONG)
    assert t["subiterations"] == {"max": 60, "rtol": 1e-5,
                                  "relaxation": {"name": "iqn-ils", "reuse": 2}}
    assert t["on_divergence"] == "continue" and t["pressure_stabilisation"] == 0.5
    assert coupling_for("strong-aitken", STRONG)["subiterations"]["relaxation"] == {
        "name": "aitken"}                      # the scene's IQN-ILS parameters do not carry
    # the time scheme is the label's; solver keys only from the same scheme
    assert coupling_for("monolithic", MONO) == {"scheme": "monolithic", "immersed": ["top"],
                                                "newton": {"rtol": 1e-8}}
    assert coupling_for("monolithic-bdf2", STRONG) == {
        "scheme": "monolithic", "pressure_stabilisation": 0.5, "time_scheme": "bdf2"}
    assert coupling_for("weak", STRONG) == {"scheme": "weak"}
    assert STRONG["subiterations"]["fixed_stress"] == 0.5      # the input is not changed


def test_short_keys_and_unknown_names():
    assert canonical("aitken+fs") == "strong-aitken+fs" and canonical("weak") == "weak"
    assert expand_schemes(["all"]) == list(ALL_SCHEMES)
    with pytest.raises(ValueError, match="unknown scheme 'strong-newton'"):
        canonical("strong-newton")


@pytest.mark.parametrize("label", ["weak", "strong-aitken", "strong-iqn-ils+fs",
                                   "monolithic"])
def test_study_and_stability_run_the_same_coupling(label):
    sc = terzaghi_scene(end=0.1, dt=0.05, nz=4)
    sc["forming"] = {"integrator": "implicit"}
    study = variant(sc, label, "implicit", 0.05, 1)["coupling"]
    assert cell_scene(sc, "base", label)["coupling"] == study


def _work(task):
    if task == "crash":
        os._exit(3)
    if task == "raise":
        raise RuntimeError("a bug")
    if task == "sleep":
        import time

        time.sleep(30)
    return {"status": "converged", "task": task}


def _fail(task, status, message, wall_s):
    return {"status": status, "message": message, "wall_s": wall_s}


def test_runner_turns_crash_raise_and_timeout_into_rows():
    seen = []
    rows = run_cases(_work, ["ok", "crash", "raise", "sleep"], _fail, workers=2, timeout=5,
                     on_done=lambda k, i, r: seen.append(i))
    assert rows[0]["status"] == "converged" and rows[0]["task"] == "ok"
    assert rows[1]["status"] == "error" and "exit code 3" in rows[1]["message"]
    assert rows[2]["status"] == "error" and "RuntimeError: a bug" in rows[2]["message"]
    assert rows[3]["status"] == "timeout" and "5 s limit" in rows[3]["message"]
    assert 5 <= rows[3]["wall_s"] < 30
    assert sorted(seen) == [0, 1, 2, 3]
    assert all(math.isfinite(r["load_avg"]) for r in rows)


def test_study_failure_row_is_readable():
    task = {"scheme": "weak", "integrator": "implicit", "step": 0.1, "refinement": 1}
    row = failed_row(task, "timeout", "killed after the 5 s limit", 5.2)
    assert row["status"] == "timeout" and row["role"] == "study" and math.isnan(row["error"])
