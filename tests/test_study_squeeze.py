"""`wcm study` against the squeeze strip's exact profile (``[study] reference = "squeeze"``).

A coarse copy of examples/squeeze.toml (10 elements along the strip, end 0.4 s, probes at
0.2 and 0.4 s, contact penalty 1000): monolithic and strong IQN-ILS + fixed stress at
Δt = 0.1 and 0.05 s. The plates' motion is prescribed, so the exact profile
p = μ v (L² − x²)/(2 K(φ) h) holds from the first instant on; the discrete pressure starts
from zero and reaches it through a start-up transient that backward Euler damps by a
factor ≈ 1 + λΔt per step (λ ≈ 60–80 /s), so the error at t = 0.2 s falls faster than
first order until the space error of the 10 elements (≈ 1.2e-3 of the peak, second order
in the element size) is reached: measured monolithic 4.71e-3 → 1.29e-3 (order 1.87),
strong 4.59e-3 → 1.08e-3 (order 2.09).
"""

import csv
import os

import numpy as np
import pytest
from scene_text import example_variant, write_scene

from wcm_core.cli import main
from wcm_core.errors import SceneError
from wcm_core.scene import load_scene
from wcm_core.study import run_study
from wcm_core.study_exact import squeeze_parameters, squeeze_pressure
from wcm_coupling.cases import ref

HERE = os.path.dirname(__file__)


def coarse_text(**replace):
    return example_variant("squeeze.toml", {
        "end = 2.0": "end = 0.4", "elements = [50, 1]": "elements = [10, 1]",
        'reference = "squeeze"': 'reference = "squeeze"\ntimes = [0.2, 0.4]', **replace})


def write(tmp, text, name="squeeze_coarse.toml"):
    return write_scene(tmp, text, name)


def test_the_formula_matches_the_reference_data():
    r = ref("squeeze")
    par = squeeze_parameters(load_scene(os.path.join(HERE, "..", "examples", "squeeze.toml")))
    for t in (0.0, 1.0, 2.0):
        p = squeeze_pressure(np.asarray(r["profiles_x_mm"]), t, par)
        assert np.allclose(p, r["profiles_p_MPa"][f"t={t}"], rtol=1e-12, atol=1e-14)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("squeeze")
    out = str(tmp / "out")
    code = main(["study", write(tmp, coarse_text()), "--out", out, "--schemes", "monolithic",
                 "strong-iqn-ils+fs", "--steps", "0.1", "0.05", "--workers", "2", "--quiet"])
    with open(os.path.join(out, "study.csv")) as fh:
        rows = list(csv.DictReader(fh))
    with open(os.path.join(out, "orders.csv")) as fh:
        orders = list(csv.DictReader(fh))
    return code, out, rows, orders


def test_squeeze_study_converges_with_the_step(study):
    code, out, rows, orders = study
    assert code == 0 and len(rows) == 4 and {r["status"] for r in rows} == {"converged"}
    for scheme in ("monolithic", "strong-iqn-ils+fs"):
        e = {float(r["step"]): float(r["error"]) for r in rows if r["scheme"] == scheme}
        print(scheme, e)
        assert e[0.05] < e[0.1] < 0.015         # measured 4.7e-3 → 1.3e-3 (monolithic)
        assert e[0.05] < 4e-3
    for o in orders:                            # faster than first order (the transient)
        assert 1.5 < float(o["order"]) < 2.6, o   # measured 1.87 and 2.09
    md = open(os.path.join(out, "study.md")).read()
    assert "pressure / p_exact(0, t)" in md and "squeeze strip" in md


def test_a_strip_free_in_plane_is_refused(tmp_path, capsys):
    free = coarse_text(**{'region = "all"\npin = ["x", "y"]': 'region = "left"\npin = ["x"]'})
    assert main(["study", write(tmp_path, free), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "study.reference" in err and "blocked strip" in err
    scene = load_scene(write(tmp_path, coarse_text(**{'reference = "squeeze"':
                                                      'reference = "mandel"'})))
    with pytest.raises(SceneError, match="linear-elastic|quarter model|plate") as exc:
        run_study(scene, str(tmp_path / "o2"), progress=False)
    assert exc.value.keys == ["study.reference"]
