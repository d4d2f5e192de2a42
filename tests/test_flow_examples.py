"""The flow example scenes validate, and the 1D filling example runs to its reference."""

import json
import os

import numpy as np
import pytest

import wcm_core

EXAMPLES = os.path.join(os.path.dirname(__file__), "..", "examples")
REF = json.load(open(os.path.join(os.path.dirname(__file__), "refs", "fill1d.json")))


@pytest.mark.parametrize("name", ["filling_1d.toml", "radial_injection.toml"])
def test_example_scenes_validate(name):
    scene = wcm_core.load_scene(os.path.join(EXAMPLES, name))
    assert scene["flow"]["viscosity"] == 1e-7


@pytest.mark.slow
def test_filling_1d_example_matches_reference(tmp_path):
    res = wcm_core.run(os.path.join(EXAMPLES, "filling_1d.toml"), out_dir=str(tmp_path))
    h = res.history
    n, area = 0.5, 10.0 * 2.0
    xf = h["flow.resin_volume"] / (n * area)
    tab = {round(r["t_s"], 6): r["x_f_mm"] for r in REF["constant_pressure"]["table"]}
    sel = [(x, tab[round(t, 6)]) for t, x in zip(h["t"], xf) if round(t, 6) in tab and t > 0]
    assert len(sel) == 25
    err = max(abs(a / b - 1) for a, b in sel)
    assert err < 1.6e-4                                  # measured 5.3e-5
    np.testing.assert_allclose(                          # measured 2.8e-3
        [x for t, x in zip(h["t"], h["flow.front.centerline"]) if round(t, 6) in tab and t > 0],
        [b for _, b in sel], rtol=0.008)
    summary = json.load(open(tmp_path / "summary.json"))
    assert abs(summary["submodels"]["flow"]["resin_balance"]["relative_error"]) < 1e-10
    assert (tmp_path / "history.csv").exists() and (tmp_path / "result.pvd").exists()
