"""docs/scene-reference.md is generated from the schema; it must be current."""

import os

from wcm_core import reference_markdown

DOC = os.path.join(os.path.dirname(__file__), "..", "docs", "scene-reference.md")


def test_reference_page_is_current():
    with open(DOC) as fh:
        on_disk = fh.read()
    assert on_disk == reference_markdown(), (
        "docs/scene-reference.md is stale: regenerate with "
        "`wcm reference --output docs/scene-reference.md`")


def test_reference_lists_every_core_key():
    text = reference_markdown()
    for key in ("time.end", "time.step", "mesh.plies.thickness", "preform.fiber_volume_content",
                "output.probes", "mesh.sets.NAME.cylinder", "gravity.acceleration"):
        assert f"`{key}" in text, key
