import numpy as np
import pytest

from wcm_core import FieldRegistry, RegistryError
from wcm_core.plugins import Registry


def make():
    return FieldRegistry(n_nodes=5, n_elements=2)


def test_declare_publish_read_roundtrip():
    r = make()
    r.declare("pressure", "node", (), "MPa", owner="flow")
    r.publish("pressure", np.arange(5.0), by="flow")
    v = r.read("pressure")
    assert np.array_equal(v, np.arange(5.0))
    with pytest.raises(ValueError):
        v[0] = 1.0  # read-only view


def test_two_owners_claiming_a_field():
    r = make()
    r.declare("coordinates", "node", (3,), "mm", owner="forming")
    with pytest.raises(RegistryError, match="claimed by two submodels: 'forming' and 'motion'"):
        r.declare("coordinates", "node", (3,), "mm", owner="motion")


def test_required_field_without_provider():
    r = make()
    r.declare("pressure", "node", (), "MPa", owner="flow")
    r.require("coordinates", by="flow")
    with pytest.raises(RegistryError, match="field 'coordinates' required by flow has no provider"):
        r.check()
    r.declare("coordinates", "node", (3,), "mm", owner="forming")
    r.check()


def test_wrong_shape_and_owner():
    r = make()
    r.declare("darcy_velocity", "element", (3,), "mm/s", owner="flow")
    with pytest.raises(RegistryError, match=r"shape \(2, 3\)"):
        r.publish("darcy_velocity", np.zeros((5, 3)), by="flow")
    with pytest.raises(RegistryError, match="owned by 'flow', not 'forming'"):
        r.publish("darcy_velocity", np.zeros((2, 3)), by="forming")
    r.write("darcy_velocity", np.ones((2, 3)))  # research codes write between steps
    assert r.read("darcy_velocity").sum() == 6


def test_unknown_location_and_unpublished_read():
    r = make()
    with pytest.raises(RegistryError, match="location 'cell'"):
        r.declare("x", "cell", (), "1", owner="a")
    r.declare("y", "qp", (), "1", owner="a", n_qp=8)
    assert r.spec("y").expected_shape(5, 2) == (2, 8)
    with pytest.raises(RegistryError, match="not been published"):
        r.read("y")
    with pytest.raises(RegistryError, match="'z' is not declared"):
        r.read("z")


def test_plugin_registry_errors():
    reg = Registry("permeability law")

    @reg.register("a")
    class A:
        pass

    assert reg.get("a") is A
    with pytest.raises(KeyError, match="unknown permeability law 'b'; known: a"):
        reg.get("b")

    class Other:
        pass

    with pytest.raises(KeyError, match="already registered"):
        reg.register("a", Other)
    reg.register("a", Other, replace=True)
    assert reg.get("a") is Other


def test_a_registry_contract_refuses_at_the_scene_key():
    from wcm_core import SceneError
    from wcm_core.schema import Float, Named, Section, validate

    laws = Registry("test law")

    @laws.register("half")
    class Half:
        parameters = Section({"value": Float(1.0, "a value")})

    def contract(name, cls, params, path):
        return [] if params["value"] < 2 else [(f"{path}.value", f"'{name}' needs value < 2")]

    laws.set_contract(contract)
    schema = Section({"law": Named(laws, "half", "a law")})
    assert validate(schema, {"law": {"law": "half", "value": 1.5}})["law"]["value"] == 1.5
    with pytest.raises(SceneError) as err:
        validate(schema, {"law": {"law": "half", "value": 3.0}})
    assert err.value.problems == [("law.value", "'half' needs value < 2")]
