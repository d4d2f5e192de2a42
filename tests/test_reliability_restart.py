"""Restart (issue 18): a run stopped after a checkpoint (killed, or interrupted) and
continued with ``restart`` leaves the same history.csv, coupling.csv, probes, result.pvd
and VTU files, and the same fields bit for bit, as an uninterrupted run; a checkpoint of
another scene or mesh is refused with one message naming what differs."""

import filecmp
import glob
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from scene_text import example_variant, write_scene

from wcm_core import SceneError, Simulation
from wcm_core.cli import main
from wcm_core.run_control import parse_every

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: coarse variants of the examples: (file, replacements), one per scheme and integrator
CASES = {
    "explicit": ("dry_compaction.toml", {"end = 1.0 ": "end = 0.1 ",
                                         "elements = [4, 4]": "elements = [2, 2]"}),
    "strong-explicit": ("strip.toml", {"end = 1.8": "end = 0.15",
                                       "elements = [50, 2]": "elements = [8, 1]",
                                       "target_dt = 2e-5": "target_dt = 1e-4",
                                       "vtu_interval = 0.3": "vtu_interval = 0.05"}),
    "strong-implicit": ("squeeze.toml", {"end = 2.0": "end = 0.3",
                                         'scheme = "monolithic"': 'scheme = "strong"'}),
    "monolithic": ("infiltration.toml", {"end = 15.0 ": "end = 0.5 "}),
    # the reused AMG hierarchies: the forming's, the flow's, the monolithic block solver's
    "strong-implicit-amg": ("squeeze.toml", {
        "end = 2.0": "end = 0.3", 'scheme = "monolithic"': 'scheme = "strong"',
        'integrator = "implicit"': 'integrator = "implicit"\nimplicit = { solver = "amg" }',
        'solver = { kind = "direct" }': 'solver = { kind = "amg" }'}),
    "monolithic-block-amg": ("squeeze.toml", {
        "end = 2.0": "end = 0.3",
        'scheme = "monolithic"': 'scheme = "monolithic"\nnewton = { direct_max_dofs = 1 }'}),
}


def _scene(tmp_path, case):
    name, repl = CASES[case]
    return write_scene(tmp_path, example_variant(name, repl), f"{case}.toml")


def _outputs(folder):
    """The files a restarted run must reproduce (not summary.json: wall time, and not the
    plots: PNG metadata)."""
    pats = ("history.csv", "coupling.csv", "result.pvd", "vtk/*.vtu", "probes/*.csv")
    return sorted(os.path.relpath(p, folder) for pat in pats
                  for p in glob.glob(os.path.join(folder, pat)))


def _same_outputs(a, b):
    files = _outputs(a)
    assert files == _outputs(b) and "history.csv" in files
    for f in files:
        assert filecmp.cmp(os.path.join(a, f), os.path.join(b, f), shallow=False), f


@pytest.mark.parametrize("case", list(CASES))
def test_killed_after_a_checkpoint_and_restarted_is_the_uninterrupted_run(tmp_path, case):
    scene = _scene(tmp_path, case)
    full = Simulation(scene, out_dir=str(tmp_path / "full")).run()
    n = full.summary["coupling_steps"]
    out = str(tmp_path / "cut")
    sim = Simulation(scene, out_dir=out, checkpoint_every=2)
    for _ in range(3):          # a checkpoint after step 2, then a step it does not hold
        sim.step()
    sim.close()                 # killed: no summary, no plots; files as flushed
    res = Simulation(scene, out_dir=out, restart=os.path.join(out, "checkpoint.pkl")).run()
    assert res.summary["status"] == "completed" and res.summary["coupling_steps"] == n
    for k, v in full.fields.items():
        assert np.array_equal(v, res.fields[k]), k
    _same_outputs(str(tmp_path / "full"), out)
    assert len(res.history["t"]) == n + 1
    for p, cols in full.probes.items():
        for c, v in cols.items():
            assert np.array_equal(v, res.probes[p][c]), (p, c)


@pytest.mark.parametrize("case", ["explicit", "strong-implicit"])
def test_interrupted_and_restarted_is_the_uninterrupted_run(tmp_path, case):
    """Ctrl-C's path (request_stop: a checkpoint, plots and summary "interrupted"), then
    a restart in the same folder."""
    scene = _scene(tmp_path, case)
    full = Simulation(scene, out_dir=str(tmp_path / "full")).run()
    out = str(tmp_path / "cut")
    sim = Simulation(scene, out_dir=out)
    sim.step()
    sim.step()
    sim.request_stop("SIGINT")
    part = sim.run()
    assert part.summary["status"] == "interrupted"
    assert part.summary["checkpoint_at"] == {"step": 2, "t": sim.t}
    res = Simulation(scene, out_dir=out, restart=part.summary["checkpoint"]).run()
    assert res.summary["restarted_from"]["step"] == 2
    _same_outputs(str(tmp_path / "full"), out)
    for k, v in full.fields.items():
        assert np.array_equal(v, res.fields[k]), k


def test_cli_sigkill_then_restart_gives_the_uninterrupted_files(tmp_path):
    scene = _scene(tmp_path, "explicit")
    assert main(["run", scene, "--out", str(tmp_path / "full"), "--quiet"]) == 0
    out = tmp_path / "cut"
    env = {**os.environ, "PYTHONPATH": ROOT}
    proc = subprocess.Popen([sys.executable, "-m", "wcm_core.cli", "run", scene, "--out",
                             str(out), "--quiet", "--checkpoint-every", "3"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    deadline = time.monotonic() + 180
    while not (out / "checkpoint.pkl").exists() and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert (out / "checkpoint.pkl").exists()
    assert main(["run", scene, "--restart", str(out), "--quiet"]) == 0
    _same_outputs(str(tmp_path / "full"), str(out))


def test_cli_restart_refusals(tmp_path, capsys):
    scene = _scene(tmp_path, "explicit")
    assert main(["run", scene, "--restart", str(tmp_path), "--quiet"]) == 1
    assert "no checkpoint.pkl in" in capsys.readouterr().err
    assert main(["run", scene, "--checkpoint-every", "often", "--quiet",
                 "--out", str(tmp_path / "o")]) == 1
    assert "--checkpoint-every 'often'" in capsys.readouterr().err


def test_parse_every():
    assert parse_every("4") == ("steps", 4) and parse_every("1.5h") == ("wall", 5400.0)
    for bad in ("0", "-3", "2 days", "0s", ""):
        with pytest.raises(SceneError):
            parse_every(bad)


def _checkpoint(tmp_path, text):
    scene = write_scene(tmp_path, text, "a.toml")
    sim = Simulation(scene)
    sim.step()
    path = str(tmp_path / "ck.pkl")
    sim.checkpoint(path)
    sim.close()
    return path


def test_checkpoint_of_another_mesh_or_material_is_refused(tmp_path):
    base = example_variant(*CASES["explicit"])
    path = _checkpoint(tmp_path, base)
    other = write_scene(tmp_path, base.replace("elements = [2, 2]", "elements = [3, 2]"))
    with pytest.raises(SceneError, match=r"mesh with 63 nodes and 24 elements; this "
                                         r"scene's has 84 nodes and 36 elements"):
        Simulation(other, restart=path)
    text = base.replace("density = 1.8e-9", "density = 2e-9", 1)
    assert text != base
    with pytest.raises(SceneError, match=r"another scene: 'materials.ncf.density' is "):
        Simulation(write_scene(tmp_path, text, "m.toml"), restart=path)
    # how far it runs may change
    longer = write_scene(tmp_path, base.replace("end = 0.1 ", "end = 0.2 "), "l.toml")
    assert Simulation(longer, restart=path).run().summary["status"] == "completed"


def test_probe_samples_and_subiteration_logs_leave_memory(tmp_path):
    """A long run's probes and coupling log do not grow its memory: written samples are
    read back from probes/NAME.csv, exactly (17 digits), and the log keeps a tail."""
    text = example_variant(*CASES["strong-implicit"]).replace("times = [", "every = [")
    text = "\n".join(line for line in text.splitlines() if not line.startswith("every = ["))
    scene = write_scene(tmp_path, text, "probe.toml")
    sim = Simulation(scene, out_dir=str(tmp_path / "o"))
    sim.scheme.log.rows = sim.scheme.log.rows.__class__(maxlen=5)
    res = sim.run()
    assert all(not p.rows for p in sim.probes.probes)          # every step sampled, none kept
    mem = Simulation(scene).run()                              # in memory: the same values
    for name, cols in mem.probes.items():
        assert len(np.unique(cols["t"])) == res.summary["coupling_steps"] + 1
        for c, v in cols.items():
            assert np.array_equal(v, res.probes[name][c]), (name, c)
    assert len(sim.scheme.log.rows) == 5


def test_checkpoint_every_wall_time(tmp_path):
    scene = _scene(tmp_path, "explicit")
    sim = Simulation(scene, out_dir=str(tmp_path / "o"), checkpoint_every="0.001s")
    sim.step()
    time.sleep(0.01)
    sim.step()
    sim.close()
    assert sim.checkpoint_at == {"step": 2, "t": sim.t}
    assert (tmp_path / "o" / "checkpoint.pkl").exists()
