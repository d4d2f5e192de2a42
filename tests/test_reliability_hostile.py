"""Hostile input, generated (hypothesis): any bytes as a scene file, any names, any values
of the core's keys are read or refused with a SceneError, never another exception."""

import os
import tempfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wcm_core import SceneError, load_scene
from wcm_core.cli import main

BASE = {"scene": {"name": "ok"}, "time": {"end": 1.0, "step": 0.5},
        "mesh": {"size": [2.0, 2.0], "elements": [2, 1], "plies": {"count": 1,
                                                                     "thickness": 1.0}},
        "motion": {"closing_velocity": 0.1}}

values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats()
                      | st.text(max_size=20), lambda c: st.lists(c, max_size=4)
                      | st.dictionaries(st.text(max_size=8), c, max_size=4), max_leaves=12)
FAST = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@FAST
@given(st.binary(max_size=400))
def test_any_bytes_read_or_refused(data):
    with tempfile.NamedTemporaryFile("wb", suffix=".toml", delete=False) as fh:
        fh.write(data)
    try:
        load_scene(fh.name)
    except SceneError as exc:
        assert exc.problems
        if exc.keys == [""]:            # the file itself: one line naming it
            assert fh.name in str(exc) and "\n" not in str(exc)
    finally:
        os.unlink(fh.name)


@FAST
@given(st.text(max_size=30))
def test_any_scene_name_is_safe_or_refused(name):
    try:
        sc = load_scene({**BASE, "scene": {"name": name}})
    except SceneError as exc:
        assert exc.keys == ["scene.name"]
        return
    n = sc["scene"]["name"]
    assert os.path.basename(n) == n and not n.startswith(".") and not os.path.isabs(n)
    assert os.path.normpath(os.path.join("out", n)).startswith("out" + os.sep)


@FAST
@given(st.sampled_from([("time", "end"), ("time", "step"), ("time", "max_steps"),
                        ("mesh", "elements"), ("mesh", "size"), ("motion",
                                                                 "closing_velocity")]),
       values)
def test_any_value_of_a_core_key_read_or_refused(key, value):
    sec, k = key
    sc = {**BASE, sec: {**BASE[sec], k: value}}
    try:
        load_scene(sc)
    except SceneError as exc:
        assert exc.problems


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=200))
def test_cli_validate_never_tracebacks(capsys, data):
    with tempfile.NamedTemporaryFile("wb", suffix=".toml", delete=False) as fh:
        fh.write(data)
    try:
        code = main(["validate", fh.name])
    finally:
        os.unlink(fh.name)
    err = capsys.readouterr().err
    assert code in (0, 1) and "Traceback" not in err


# -- checkpoints and sweep specifications (restart, wcm sweep) ----------------------------
_pickles = st.one_of(
    st.binary(max_size=300),
    values.map(lambda v: __import__("pickle").dumps(v)),      # a pickle of something else
    st.binary(min_size=1, max_size=200).map(
        lambda b: __import__("pickle").dumps({"t": 0.0})[:len(b) % 12 + 1]))    # truncated


@FAST
@given(_pickles)
def test_any_checkpoint_file_read_or_refused(data):
    from wcm_core.run_control import _read_checkpoint

    with tempfile.NamedTemporaryFile("wb", suffix=".pkl", delete=False) as fh:
        fh.write(data)
    try:
        _read_checkpoint(fh.name)
        raise AssertionError("garbage accepted as a checkpoint")
    except SceneError as exc:
        assert fh.name in str(exc) and "\n" not in str(exc)
    finally:
        os.unlink(fh.name)


@FAST
@given(st.text(max_size=60))
def test_any_sweep_set_parsed_or_refused(spec):
    from wcm_core.sweep import parse_set, set_key

    try:
        key, vals = parse_set(spec)
    except SceneError as exc:
        assert "--set" in str(exc)
        return
    assert vals and key
    for v in vals:
        try:
            set_key({"tools": [{}]}, key, v)
        except SceneError as exc:
            assert exc.keys == [key]


def test_a_pickle_whose_error_message_wraps_is_refused_in_one_line(tmp_path):
    from wcm_core.run_control import _read_checkpoint

    f = tmp_path / "c.pkl"
    f.write_bytes(b"P0\n.")          # pickle's persistent-id error message has a newline
    with pytest.raises(SceneError) as info:
        _read_checkpoint(str(f))
    assert "\n" not in str(info.value) and str(f) in str(info.value)
