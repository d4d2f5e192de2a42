"""Output folders and interrupted runs (issue 18): summary.json from the first step on,
SIGINT/SIGTERM end a CLI run cleanly (status "interrupted", a checkpoint, one line, exit
3), a SIGKILL leaves "running", and a run never mixes with an older one in its folder."""

import json
import os
import signal
import subprocess
import sys
import time
import tracemalloc

import numpy as np
import pytest

from wcm_core import Simulation
from wcm_core.cli import main
from wcm_core.errors import OutputError
from wcm_core.output import HistoryWriter, read_csv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# [motion] only: cheap steps, many of them (a run that lasts until it is stopped)
LONG = """
[scene]
name = "long"
[time]
end = 1000.0
step = 0.001
[mesh]
size = [2.0, 2.0]
elements = [1, 1]
plies = { count = 1, thickness = 1.0 }
[motion]
closing_velocity = 1e-6
[output]
vtu = false
plots = false
"""

TOY = """
[scene]
name = "toy"
[time]
end = END
step = 0.1
[mesh]
size = [2.0, 2.0]
elements = [2, 1]
plies = { count = 1, thickness = 1.0 }
[toy]
rate = 0.2
[[output.probes]]
name = "mid"
point = [1.0, 1.0, 0.5]
fields = ["toy_scalar"]
"""


def _start(tmp_path):
    f = tmp_path / "long.toml"
    f.write_text(LONG)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": ROOT}
    proc = subprocess.Popen([sys.executable, "-m", "wcm_core.cli", "run", str(f), "--out",
                             str(out), "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    summary = out / "summary.json"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        if summary.exists():
            s = json.loads(summary.read_text())
            if s["coupling_steps"] > 0:
                return proc, f, out, s
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    proc.kill()
    pytest.fail("the run wrote no summary.json with a completed step")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_ends_cli_run_cleanly(tmp_path, sig):
    proc, scene, out, first = _start(tmp_path)
    assert first["status"] == "running"      # the summary exists while the run goes
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 3
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert f"interrupted ({sig.name})" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["diagnostic"]["reason"] == sig.name
    h = read_csv(out / "history.csv")
    assert s["coupling_steps"] == len(h["t"]) - 1 and np.isclose(s["t"], h["t"][-1])
    # the checkpoint continues the run from where it stopped
    sim = Simulation(str(scene), restart=str(out / "checkpoint.pkl"))
    assert sim.t == s["t"] and sim.n_steps == s["coupling_steps"]
    sim.step()
    assert np.isclose(sim.t, s["t"] + 0.001)


def test_sigkill_leaves_running_with_last_step(tmp_path):
    proc, _, out, _ = _start(tmp_path)
    time.sleep(1.5)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    s = json.loads((out / "summary.json").read_text())
    h = read_csv(out / "history.csv")
    assert s["status"] == "running" and s["updated"]
    assert 0 < s["coupling_steps"] <= len(h["t"]) - 1      # a step that was completed
    assert np.isclose(h["t"][s["coupling_steps"]], s["t"])


def test_summary_running_from_the_first_step(tmp_path):
    f = tmp_path / "toy.toml"
    f.write_text(TOY.replace("END", "1.0"))
    sim = Simulation(str(f), out_dir=str(tmp_path / "o"))
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "running" and s["coupling_steps"] == 0
    sim.run()
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "completed" and s["coupling_steps"] == 10


def test_request_stop_writes_checkpoint_and_interrupted(tmp_path):
    f = tmp_path / "toy.toml"
    f.write_text(TOY.replace("END", "1.0"))
    sim = Simulation(str(f), out_dir=str(tmp_path / "o"))
    sim.step()
    sim.request_stop("test")
    res = sim.run()
    assert res.summary["status"] == "interrupted" and res.summary["coupling_steps"] == 1
    assert os.path.exists(res.summary["checkpoint"])


def test_used_folder_refused_without_overwrite(tmp_path, capsys):
    f = tmp_path / "toy.toml"
    f.write_text(TOY.replace("END", "1.0"))
    out = tmp_path / "o"
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 0
    before = (out / "summary.json").read_text()
    capsys.readouterr()
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "--overwrite" in err and str(out) in err and len(err.strip().splitlines()) == 1
    assert (out / "summary.json").read_text() == before        # nothing touched
    with pytest.raises(OutputError, match="overwrite"):
        Simulation(str(f), out_dir=str(out), overwrite=False)


def test_overwrite_never_mixes_two_runs(tmp_path):
    long, short = tmp_path / "long.toml", tmp_path / "short.toml"
    long.write_text(TOY.replace("END", "1.0"))
    short.write_text(TOY.replace("END", "0.3"))
    out = tmp_path / "o"
    assert main(["run", str(long), "--out", str(out), "--quiet"]) == 0
    (out / "notes.txt").write_text("mine")
    assert len(os.listdir(out / "vtk")) == 11
    assert main(["run", str(short), "--out", str(out), "--quiet", "--overwrite"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["t"] == pytest.approx(0.3) and s["status"] == "completed"
    assert sorted(os.listdir(out / "vtk")) == [f"step_{i:05d}.vtu" for i in range(4)]
    assert len(read_csv(out / "history.csv")["t"]) == 4
    assert len(read_csv(out / "probes" / "mid.csv")["t"]) == 4
    assert (out / "notes.txt").read_text() == "mine"           # not wcm's: left alone


def test_history_memory_bounded(tmp_path):
    cols = [f"c{i}" for i in range(30)]
    w = HistoryWriter(str(tmp_path / "h.csv"), tail=100)
    for k in range(3000):
        w.append({"step": k, **{c: k + 0.5 for c in cols}})
    assert len(w.rows) == 100 and w.rows[-1]["step"] == 2999
    a = w.arrays()
    assert len(a["step"]) == 3000 and a["c7"][1234] == 1234.5
    w.append({"step": 3000, "late": 1.0})                       # a new column widens the file
    a = w.arrays()
    assert np.isnan(a["late"][0]) and a["late"][-1] == 1.0 and a["c0"][2999] == 2999.5
    w.close()
    tracemalloc.start()
    m = HistoryWriter(None)
    for k in range(20000):
        m.append({"step": k, **{c: float(k) for c in cols}})
    used = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert used < 12e6          # packed: 8 bytes a value (4.8 MB), not a dict per row
    assert m.arrays()["c3"][19999] == 19999.0


def test_one_element_mesh_writes_vtu(tmp_path):
    """A one-element mesh's scalar fields were 0-d arrays meshio refused (a traceback)."""
    f = tmp_path / "one.toml"
    f.write_text(LONG.replace("end = 1000.0", "end = 0.002").replace("vtu = false",
                                                                      "vtu = true"))
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert sorted(os.listdir(tmp_path / "o" / "vtk")) == ["step_00000.vtu", "step_00001.vtu",
                                                         "step_00002.vtu"]
