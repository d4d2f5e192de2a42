"""Hostile input, generated from the shipped scenes (hypothesis): one key of an example
scene replaced by a random, mistyped, extreme or malicious value (huge arrays, deep
nesting, NaN, path traversal) is either set up or refused with a ``WcmError`` — never
another exception. Set-up is what ``wcm validate`` does (mesh, submodels, size estimate);
nothing is run."""

import os
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wcm_core import load_scene
from wcm_core.errors import WcmError
from wcm_core.scene import tomllib

EXAMPLES = os.path.join(os.path.dirname(__file__), os.pardir, "examples")
SCENES = ["dry_compaction.toml", "terzaghi.toml", "strip.toml", "infiltration.toml",
          "squeeze.toml", "strip_plies.toml", "wcm_pool.toml"]


def _leaves(node, path=()):
    """Every leaf of a TOML tree as (path, value); arrays of tables by index."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(node, list) and node and all(isinstance(v, dict) for v in node):
        for i, v in enumerate(node):
            yield from _leaves(v, path + (i,))
    else:
        yield path, node


def _replaced(tree, path, value):
    import copy

    out = copy.deepcopy(tree)
    node = out
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return out


def _deep(depth):
    v = 1.0
    for _ in range(depth):
        v = [v]
    return v


TREES = {name: tomllib.load(open(os.path.join(EXAMPLES, name), "rb")) for name in SCENES}
PATHS = [(name, p) for name, t in TREES.items() for p, _ in _leaves(t)]

hostile = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(min_value=10**9),
    st.floats(), st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e308, -1e308,
                                  5e-324, -0.0]),
    st.text(max_size=20),
    st.sampled_from(["../../../../etc/passwd", "/dev/zero", "..", "", " ", "\x00",
                     "C:\\Windows\\system32", "~/x", "$HOME", "a" * 5000]),
    st.lists(st.floats(), max_size=6), st.lists(st.integers(), max_size=6),
    st.dictionaries(st.text(max_size=6), st.integers(), max_size=3),
    st.sampled_from([[0.0] * 200_000, _deep(400), [[1.0, 2.0]] * 3, {"a": {"b": {"c": 1}}}]))


def _set_up(tree):
    """What ``wcm validate`` does, without printing."""
    from wcm_core.driver import Simulation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = load_scene(tree)
        Simulation(scene).close()


@pytest.mark.slow
@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(st.sampled_from(PATHS), hostile)
def test_any_value_at_any_key_of_a_shipped_scene_is_set_up_or_refused(where, value):
    name, path = where
    tree = _replaced(TREES[name], path, value)
    try:
        _set_up(tree)
    except WcmError as exc:
        assert str(exc).strip(), (name, path)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(["../../../../etc/passwd", "/dev/zero", "/", ".", "..", "\x00",
                        "missing.stl", "a" * 5000, "/proc/self/mem", "x.stl\nname"]))
def test_any_tool_mesh_path_is_refused_naming_the_key(path):
    tree = _replaced(TREES["dry_compaction.toml"], ("tools",),
                     [{**TREES["dry_compaction.toml"]["tools"][0], "kind": "mesh",
                       "mesh": path}])
    with pytest.raises(WcmError) as info:
        _set_up(tree)
    assert "tools[0]" in str(info.value)
