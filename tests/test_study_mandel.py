"""`wcm study` against Mandel's series (``[study] reference = "mandel"``) and the refusals.

A coarse copy of examples/mandel.toml (10 × 5 elements, end c t/a² = 0.3): the monolithic
scheme at Δt = 0.01 and 0.005 s, and the strong split, which refuses the force-controlled
plate. The pressure error (max over the nodes, in units of p0 = σ/2) is dominated by the
load step (the first steps after it), first order in Δt: measured 0.111 → 0.0585 (order
0.93) and 0.0313 at 0.0025 s (order 0.90), so the band 0.8–1.1 holds for this pair.
"""

import csv
import os

import pytest
from scene_text import example_variant, write_scene

from wcm_core.cli import main
from wcm_core.errors import SceneError
from wcm_core.scene import load_scene
from wcm_core.study import run_study


def coarse_text(**replace):
    return example_variant("mandel.toml", {
        "end = 0.05": "end = 0.03", "elements = [20, 1]": "elements = [10, 1]",
        "count = 10, thickness = 0.1": "count = 5, thickness = 0.2", **replace})


def write(tmp, text, name="mandel_coarse.toml"):
    return write_scene(tmp, text, name)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mandel")
    out = str(tmp / "out")
    code = main(["study", write(tmp, coarse_text()), "--out", out, "--schemes", "monolithic",
                 "strong-iqn-ils+fs", "--steps", "0.01", "0.005", "--workers", "2",
                 "--quiet"])
    with open(os.path.join(out, "study.csv")) as fh:
        rows = list(csv.DictReader(fh))
    return code, out, rows


def test_mandel_study_is_first_order_in_the_step(study):
    code, out, rows = study
    assert code == 0 and len(rows) == 4
    mono = sorted((r for r in rows if r["scheme"] == "monolithic"),
                  key=lambda r: -float(r["step"]))
    assert [r["status"] for r in mono] == ["converged", "converged"]
    e = [float(r["error"]) for r in mono]
    assert e[1] < e[0]
    assert 0.02 < e[1] < 0.09          # measured 0.0585 (of p0) at Δt = 0.005 s
    with open(os.path.join(out, "orders.csv")) as fh:
        order = [float(o["order"]) for o in csv.DictReader(fh) if o["scheme"] == "monolithic"]
    assert len(order) == 1 and 0.8 < order[0] < 1.1      # measured 0.93
    md = open(os.path.join(out, "study.md")).read()
    assert "Mandel's series" in md and "pressure / p0 = σ/2" in md


def test_the_strong_split_is_a_refused_row(study):
    _, _, rows = study
    strong = [r for r in rows if r["scheme"] == "strong-iqn-ils+fs"]
    assert len(strong) == 2 and {r["status"] for r in strong} == {"refused"}
    assert all(r["diagnostic"] for r in strong)


def test_a_scene_that_is_not_mandel_is_refused_naming_the_key(tmp_path, capsys):
    path = write(tmp_path, coarse_text(**{'vents = ["right"]': 'vents = ["left"]'}))
    assert main(["study", path, "--out", str(tmp_path / "o"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "study.reference" in err and 'drained only at "right"' in err
    scene = load_scene(write(tmp_path, coarse_text(**{'reference = "mandel"':
                                                      'reference = "squeeze"'})))
    with pytest.raises(SceneError, match="closing at a constant velocity|blocked strip") as exc:
        run_study(scene, str(tmp_path / "o2"), progress=False)
    assert exc.value.keys == ["study.reference"]
