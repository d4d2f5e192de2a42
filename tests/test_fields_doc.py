"""docs/fields.md is generated from the registry declarations; it must be current."""

import os

import numpy as np
import pytest

from wcm_core import Submodel, register_submodel
from wcm_core.cli import main
from wcm_core.fields_doc import collect_fields, fields_markdown, motion_scene

DOC = os.path.join(os.path.dirname(__file__), "..", "docs", "fields.md")


@register_submodel
class FieldsProbe(Submodel):
    """A submodel from outside the package that declares one field in each pass."""

    section = "fields_probe"
    order = 90

    def declare(self, registry, mesh):
        super().declare(registry, mesh)
        registry.declare("probe_declared", "node", (), "1", self.section, "Declared early")

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        registry.declare("probe_set_up", "element", (3,), "mm", self.section, "Declared late")
        registry.publish("probe_declared", np.zeros(mesh.n_nodes), self.section)
        registry.publish("probe_set_up", np.zeros((mesh.n_elements, 3)), self.section)

    def advance(self, t, dt):
        pass


@pytest.fixture(scope="module")
def page():
    return fields_markdown()


def test_field_page_is_current(page):
    with open(DOC) as fh:
        on_disk = fh.read()
    assert on_disk == page, ("docs/fields.md is stale: regenerate with "
                             "`wcm reference --fields --output docs/fields.md`")


def test_cli_prints_the_field_page(page, capsys):
    assert main(["reference", "--fields"]) == 0
    assert capsys.readouterr().out == page


def test_fields_declared_in_either_pass_are_listed():
    def with_probe(n_tools):
        scene = motion_scene(n_tools)
        scene["fields_probe"] = {}
        return scene

    rows = {r.name: r for r in collect_fields([with_probe])}
    assert (rows["probe_declared"].location, rows["probe_declared"].shape) == ("node", "()")
    assert (rows["probe_set_up"].shape, rows["probe_set_up"].units) == ("(3,)", "mm")
    assert rows["probe_set_up"].owners == ["fields_probe"]
    assert rows["coordinates"].owners == ["motion"]


def test_page_lists_the_fields_of_every_package(page):
    owner_of = {cells[1].strip("` "): cells[5].strip()
                for cells in (line.split("|") for line in page.splitlines())
                if len(cells) == 8 and cells[1].startswith(" `")}
    for name, owner in (("reference_coordinates", "core"), ("gravity", "core"),
                        ("coordinates", "forming or motion"), ("tangent_modulus", "forming"),
                        ("pressure", "flow"), ("external_force", "coupling"),
                        ("fixed_stress_storage", "coupling"),
                        ("pressure_stabilisation", "coupling")):
        assert owner_of[name] == owner, name
    assert "| `tool_fluid_force` | global | (n_tools, 3) | N | coupling |" in page
