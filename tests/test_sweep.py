"""Sweeps (issue 18): variants of a scene run in parallel local processes or on a Dask
cluster, one folder each, a table and a plot; a refused variant is reported and the
others finish; a sweep run again keeps what completed; local and Dask agree."""

import csv
import os

import numpy as np
import pytest
from scene_text import example_variant, write_scene

from wcm_core import SceneError
from wcm_core.cli import main
from wcm_core.sweep import parse_set, set_key, variants
from wcm_core.sweep_run import key_unit, run_sweep

SCENE = ("dry_compaction.toml", {"end = 1.0 ": "end = 0.1 ",
                                 "elements = [4, 4]": "elements = [1, 1]",
                                 "vtu_interval = 0.1": "vtu_interval = 0.0"})
SETS = [("preform.fiber_volume_content", [0.45, 0.5, 2.0])]     # 2.0: refused (φ > 1)
FORCE = "forming.punch.force_normal"


def _table(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_parse_and_variants():
    assert parse_set("tools[1].friction.coefficient=0.1, 0.2") == (
        "tools[1].friction.coefficient", [0.1, 0.2])
    with pytest.raises(SceneError, match="expected KEY=VALUE"):
        parse_set("flow.viscosity")
    with pytest.raises(SceneError, match="--zip pairs the values"):
        variants([("a", [1, 2]), ("b", [1])], zip_=True)
    s = {"tools": [{"name": "p"}]}
    assert set_key(s, "tools[0].friction.tau_max", 1e-4)["tools"][0]["friction"] == {
        "tau_max": 1e-4}
    with pytest.raises(SceneError, match="index 3 is beyond the list"):
        set_key(s, "tools[3].name", "x")
    # the plot's axis unit from the schema (a law's parameter: where the laws agree)
    assert key_unit("tools[0].friction.tau_max") == "MPa"
    assert key_unit("flow.viscosity") == "MPa·s" and key_unit("no.such.key") == ""


def test_local_sweep_reports_a_refused_variant_and_resumes(tmp_path, capsys):
    scene = write_scene(tmp_path, example_variant(*SCENE))
    out = str(tmp_path / "sw")
    spec = "preform.fiber_volume_content=0.45,0.5,2.0"
    assert main(["sweep", scene, "--set", spec, "--out", out, "--workers", "2",
                 "--quiet"]) == 2                       # a variant was refused
    rows = _table(os.path.join(out, "sweep.csv"))
    assert [r["status"] for r in rows] == ["completed", "completed", "refused"]
    assert "fiber_volume_content" in rows[2]["message"]
    assert all(os.path.exists(os.path.join(out, f"case_00{i}", "history.csv"))
               for i in (0, 1))
    assert os.path.exists(os.path.join(out, "sweep.png"))
    # a denser stack needs a larger punch force for the same travel
    assert float(rows[1][FORCE]) > float(rows[0][FORCE]) > 0
    # run again: the completed variants are kept, not run anew
    again = run_sweep(scene, SETS, out, workers=1, progress=False)
    assert [r.get("resumed") for r in again[:2]] == ["kept", "kept"]
    assert [float(r[FORCE]) for r in again[:2]] == [float(r[FORCE]) for r in rows[:2]]
    capsys.readouterr()


def test_every_variant_refused_runs_nothing(tmp_path):
    scene = write_scene(tmp_path, example_variant(*SCENE))
    with pytest.raises(SceneError, match="every variant is refused"):
        run_sweep(scene, [("preform.fiber_volume_content", [2.0, 3.0])],
                  str(tmp_path / "x"), workers=1, progress=False)


def test_dask_local_cluster_gives_the_local_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    scene = write_scene(tmp_path, example_variant(*SCENE))
    sets = [("preform.fiber_volume_content", [0.45, 0.5, 0.55])]
    local = run_sweep(scene, sets, str(tmp_path / "local"), workers=1, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = run_sweep(scene, sets, str(tmp_path / "dask"), dask=client, progress=False)
    assert [r["status"] for r in remote] == ["completed"] * 3
    for a, b in zip(local, remote):
        assert a[FORCE] == b[FORCE] and a["coupling_steps"] == b["coupling_steps"]
    h = [np.loadtxt(tmp_path / d / "case_002" / "history.csv", delimiter=",", skiprows=1)
         for d in ("local", "dask")]
    assert np.array_equal(h[0], h[1])


def test_a_folder_of_another_variant_is_not_taken_for_this_one(tmp_path):
    scene = write_scene(tmp_path, example_variant(*SCENE))
    out = str(tmp_path / "sw")
    first = run_sweep(scene, [("preform.fiber_volume_content", [0.45])], out, workers=1,
                      progress=False)
    other = run_sweep(scene, [("preform.fiber_volume_content", [0.5])], out, workers=1,
                      progress=False)
    assert other[0].get("resumed") == ""            # case_000 held 0.45: run anew
    assert float(other[0][FORCE]) > float(first[0][FORCE])


def test_a_scene_dict_and_case_names(tmp_path):
    import tomllib

    scene = tomllib.loads(example_variant(*SCENE))
    rows = run_sweep(scene, [("preform.fiber_volume_content", [0.45])], str(tmp_path),
                     workers=1, progress=False, names=["phi0.45"])
    assert rows[0]["status"] == "completed"
    assert (tmp_path / "phi0.45" / "history.csv").exists()
    with pytest.raises(SceneError, match="1 case names for 2 variants"):
        run_sweep(scene, [("preform.fiber_volume_content", [0.45, 0.5])], str(tmp_path),
                  names=["x"], progress=False)
