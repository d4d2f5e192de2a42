"""Every example scene validates and builds (keys, regions, fields): examples never rot."""

import glob
import os

import pytest

from wcm_core.cli import main

EXAMPLES = sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "examples", "*.toml")))


def test_there_are_examples():
    names = {os.path.basename(e) for e in EXAMPLES}
    assert {"dry_compaction.toml", "strip.toml", "terzaghi.toml"} <= names


@pytest.mark.parametrize("path", EXAMPLES, ids=os.path.basename)
def test_example_validates(path, capsys):
    assert main(["validate", path]) == 0
    assert "valid; submodels:" in capsys.readouterr().out
