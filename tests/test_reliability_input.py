"""User errors give one line naming the file or key and a documented exit code, never a
traceback (issue 18): unreadable scenes, unusable output paths, unsafe names, scenes too
large for time.max_steps or the machine's memory, set-ups that cannot mean what they say."""

import os
import time

import pytest
from scene_text import write_scene

from wcm_core import SceneError, Simulation, load_scene
from wcm_core.cli import EXIT_CODES, main
from wcm_core.errors import SizeError
from wcm_core.sizes import BYTES_PER_ELEMENT, estimate, stack_counts

SCENE = """
[scene]
name = "ok"
[time]
end = 1.0
step = 0.5
[mesh]
size = [2.0, 2.0]
elements = [2, 1]
plies = { count = 1, thickness = 1.0 }
[motion]
closing_velocity = 0.1
[output]
vtu = false
plots = false
"""


def one_line(capsys, *needles):
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in err, err
    return err


def write(tmp_path, text, name="s.toml"):
    return write_scene(tmp_path, text, name)


@pytest.mark.parametrize("command", ["run", "validate"])
def test_binary_scene(tmp_path, capsys, command):
    f = write(tmp_path, bytes(range(256)) * 4)
    assert main([command, f]) == 1
    one_line(capsys, f, "not UTF-8")


def test_latin1_comment(tmp_path, capsys):
    f = write(tmp_path, SCENE.replace("[motion]", "# mould at 120 \u00b0C\n[motion]")
              .encode("latin-1"))
    assert main(["validate", f]) == 1
    one_line(capsys, f, "not UTF-8", "byte 0xb0 at line 11, column 16")


def test_directory_as_scene(tmp_path, capsys):
    assert main(["validate", str(tmp_path)]) == 1
    one_line(capsys, str(tmp_path), "is a directory")


@pytest.mark.parametrize("out", ["/proc/x", "FILE/sub"])
def test_out_cannot_be_created(tmp_path, capsys, out):
    f = write(tmp_path, SCENE)
    if out.startswith("FILE"):
        (tmp_path / "afile").write_text("x")
        out = str(tmp_path / "afile" / "sub")
    assert main(["run", f, "--out", out, "--quiet"]) == 1
    one_line(capsys, out, "cannot be created")


def test_reference_output_unwritable(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    target = str(tmp_path / "afile" / "ref.md")
    assert main(["reference", "--output", target]) == 1
    one_line(capsys, target, "cannot write")


def test_usage_error_has_its_own_code(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run"])
    assert e.value.code == 64 and e.value.code not in (0, 1, 2, 3)
    with pytest.raises(SystemExit) as e:
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for code in EXIT_CODES:
        assert f"{code} " in text
    assert "0 done" in text and "2 the run failed" in text and "3 interrupted" in text


@pytest.mark.parametrize("name", ["../evil", "/tmp/evil", "a/b", "..", "a\\\\b"])
def test_unsafe_scene_name(tmp_path, capsys, name):
    f = write(tmp_path, SCENE.replace('name = "ok"', f'name = "{name}"'))
    assert main(["run", f, "--quiet"]) == 1
    one_line(capsys, "scene.name", "plain file name")
    assert not os.path.exists(tmp_path / "evil")


def test_unsafe_probe_name(tmp_path):
    text = SCENE + '[[output.probes]]\nname = "../p"\npoint = [1, 1, 0.5]\nfields = ["p"]\n'
    with pytest.raises(SceneError, match=r"output.probes\[0\].name"):
        load_scene(write(tmp_path, text))


def test_default_output_under_out(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    f = write(tmp_path, SCENE)
    assert main(["run", f, "--quiet"]) == 0
    assert os.path.exists(tmp_path / "out" / "ok" / "summary.json")


def test_too_many_steps_refused_before_running(tmp_path, capsys):
    f = write(tmp_path, SCENE.replace("step = 0.5", "step = 1e-9"))
    t0 = time.perf_counter()
    assert main(["validate", f]) == 1
    one_line(capsys, "time.step", "1,000,000,000 coupling steps", "time.max_steps = 10,000,000")
    assert main(["run", f, "--quiet", "--out", str(tmp_path / "o")]) == 1
    assert not os.path.exists(tmp_path / "o")
    assert time.perf_counter() - t0 < 30


@pytest.mark.parametrize("n", [1500, 100000])
def test_huge_mesh_refused_before_allocation(tmp_path, capsys, n):
    f = write(tmp_path, SCENE.replace("elements = [2, 1]", f"elements = [{n}, {n}]"))
    assert main(["validate", f]) == 1
    one_line(capsys, "mesh.elements", f"{n * n:,} elements", "available")


def test_estimate_of_a_stack():
    sc = load_scene({"time": {"end": 1.0, "step": 0.25},
                     "mesh": {"size": [10.0, 4.0], "element_size": 1.5,
                              "plies": {"count": 3, "thickness": 0.5,
                                        "elements_through": [1, 2, 1]}},
                     "motion": {"closing_velocity": 0.1}})
    assert stack_counts(sc["mesh"]) == (8 * 4 * 5, 7 * 3 * 4)
    e = estimate(sc)
    assert e["coupling_steps"] == 4 and e["memory_bytes"] >= BYTES_PER_ELEMENT * 84
    with pytest.raises(SizeError, match="time.max_steps = 10:"):
        Simulation({**sc.raw, "time": {"end": 1.0, "step": 1e-3, "max_steps": 10}})


def test_step_longer_than_end_and_late_probe_warn(tmp_path):
    text = (SCENE.replace("step = 0.5", "step = 2.0")
            + '[[output.probes]]\nname = "p"\npoint = [1, 1, 0.5]\n'
              'fields = ["fiber_volume_content"]\ntimes = [0.5, 3.0]\n')
    with pytest.warns(UserWarning) as rec:
        sc = load_scene(write(tmp_path, text))
    msgs = " | ".join(str(w.message) for w in rec)
    assert "time.step = 2 s is longer than time.end = 1 s" in msgs
    assert "output.probes[0].times: 3 s after time.end" in msgs
    assert len(sc.warnings) == 2
