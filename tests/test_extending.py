"""What docs/extending.md shows: submodels, laws, a load and a coupling scheme registered
from outside the library (examples/plugins), and the page's own examples."""

import doctest
import importlib.util
import os

import numpy as np
import pytest

from wcm_core import SceneError, Simulation, membrane_laws, run
from wcm_forming.materials import MembraneLaw

ROOT = os.path.join(os.path.dirname(__file__), "..")
PLUGINS = os.path.join(ROOT, "examples", "plugins")


def load_plugin(name):
    """Import examples/plugins/NAME.py as a research code would (it is no package)."""
    spec = importlib.util.spec_from_file_location(name, os.path.join(PLUGINS, f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


for _name in ("cure_plugin", "laws_plugin", "load_plugin", "scheme_plugin"):
    load_plugin(_name)
NO_OUTPUT = {"vtu": False, "plots": False}

CURE_SCENE = {
    "time": {"end": 100.0, "step": 10.0},
    "mesh": {"size": [2.0, 2.0], "elements": [1, 1], "plies": {"count": 1, "thickness": 1.0}},
    "cure": {"k1": 0.02, "k2": 0.0, "n": 1.0},
}


def test_custom_submodel_runs_and_matches_its_exact_solution():
    res = run(CURE_SCENE)
    t = res.history["t"]
    assert np.allclose(res.history["cure.mean_degree_of_cure"], 1 - np.exp(-0.02 * t),
                       rtol=0, atol=1e-8)
    assert res.summary["active_submodels"] == ["cure"]
    assert np.allclose(res.fields["degree_of_cure"], 1 - np.exp(-2.0), atol=1e-8)


def test_custom_submodel_schema_is_validated():
    bad = {**CURE_SCENE, "cure": {"k1": -1.0}}
    with pytest.raises(SceneError, match="scene key 'cure.k1'"):
        run(bad)


def filling(permeability, phi=0.5):
    return {
        "time": {"end": 2.5, "step": 0.5},   # the front reaches ~14 mm of 20
        "mesh": {"size": [20.0, 2.0], "elements": [20, 1],
                 "plies": {"count": 1, "thickness": 1.0}},
        "preform": {"fiber_volume_content": phi},
        "flow": {"viscosity": 1e-7, "permeability": permeability,
                 "inlets": [{"region": "left", "pressure": 0.1}], "vents": ["right"],
                 "solver": {"kind": "direct"}},
        "output": {"vtu": False, "plots": False},
    }


def test_custom_permeability_law_is_used_by_the_flow():
    # at φ = φ_ref the power law equals the constant law: the same filling, to round-off
    custom = run(filling({"law": "power-law", "K1_ref": 2e-5, "K2_ref": 2e-5,
                          "K3_ref": 2e-5, "phi_ref": 0.5}))
    const = run(filling({"law": "constant", "K1": 2e-5}))
    assert np.allclose(custom.fields["pressure"], const.fields["pressure"], rtol=1e-12)
    assert np.allclose(custom.fields["fill_factor"], const.fields["fill_factor"], rtol=1e-12)
    # at φ = 0.6 the law gives K·(5/6)^4: the front advances slower (x_f ∝ √K)
    slow = run(filling({"law": "power-law", "K1_ref": 2e-5, "K2_ref": 2e-5,
                        "K3_ref": 2e-5, "phi_ref": 0.5}, phi=0.6))
    assert slow.fields["fill_factor"].sum() < const.fields["fill_factor"].sum()


def test_custom_law_parameters_are_validated():
    with pytest.raises(SceneError, match=r"scene key 'flow.permeability.K1_ref': missing"):
        run(filling({"law": "power-law", "K2_ref": 1e-5, "K3_ref": 1e-5}))


# -- membrane laws ---------------------------------------------------------------------
def pressed_block(membrane, top_force=-10.0, friction=None, pull=0.0, end=0.06):
    """A 10 × 10 × 2 mm block on a plate, pushed down (and pulled in x) on its top."""
    plate = {"name": "plate", "side": "bottom"}
    if friction is not None:
        plate["friction"] = friction
    return {
        "time": {"end": end, "step": 0.01},
        "mesh": {"size": [10.0, 10.0], "elements": [1, 1],
                 "plies": {"count": 2, "thickness": 1.0}},
        "materials": {"ply": {"density": 1.0e-6, "membrane": membrane}},
        "tools": [plate],
        "boundary": [{"region": "top", "force": [[0.0, [0.0, 0.0, 0.0]],
                                                [0.005, [0.0, 0.0, top_force]],
                                                [0.01, [0.0, 0.0, top_force]],
                                                [0.015, [pull, 0.0, top_force]]]}],
        "forming": {"damping": 300.0},
        "output": NO_OUTPUT,
    }


def test_plugin_membrane_law_runs_on_the_kernel_kind_it_maps_to():
    """transversely-isotropic is orthotropic-elastic with E3 = E2, ν13 = ν12, G13 = G12,
    G23 = E2/(2(1 + ν23)): the same kernel row, so the same run to the last bit."""
    ti = {"law": "transversely-isotropic", "E_fiber": 40.0, "E_transverse": 10.0,
          "nu_fiber": 0.2, "nu_transverse": 0.25, "G_fiber": 4.0}
    ortho = {"law": "orthotropic-elastic", "E1": 40.0, "E2": 10.0, "E3": 10.0, "nu12": 0.2,
             "nu13": 0.2, "nu23": 0.25, "G12": 4.0, "G13": 4.0, "G23": 10.0 / 2.5}
    a, b = run(pressed_block(ti)), run(pressed_block(ortho))
    assert np.array_equal(a.fields["coordinates"], b.fields["coordinates"])
    u = a.fields["displacement"][:, 2]
    assert u.min() < -1e-3        # it did compress (10 N on 100 mm² of a 10 MPa block)


@membrane_laws.register("needs-its-own-kernel")
class OwnKernelLaw(MembraneLaw):
    """A law whose stress the element kernel has no branch for."""

    kind = 7

    def kernel_row(self):
        return self.kind, np.zeros(12)

    def small_strain_stiffness(self):
        return np.eye(6)


def test_membrane_law_with_an_unknown_kernel_kind_is_refused():
    with pytest.raises(SceneError, match=r"scene key 'materials\.ply\.membrane\.law': "
                                         r"membrane law 'needs-its-own-kernel' asks for kernel "
                                         r"kind 7.*kernel kinds: 0: isotropic"):
        Simulation(pressed_block({"law": "needs-its-own-kernel"}))


# -- friction laws ---------------------------------------------------------------------
def friction_force(friction, press, pull):
    """Plate force in x and the mean x speed of the last step of a pressed, pulled block."""
    sim = Simulation(pressed_block({"law": "linear-elastic", "youngs_modulus": 10.0},
                                   top_force=-press, friction=friction, pull=pull, end=0.08))
    ux = []
    while not sim.done:
        sim.step()
        ux.append(float(sim.registry.read("displacement")[:, 0].mean()))
    d = sim.submodel("forming").diagnostics()
    return d["plate.force_x"], (ux[-1] - ux[-2]) / 0.01


AREA = 100.0


@pytest.mark.parametrize("friction,press,limit", [
    # pressure-independent Tresca: the same τ0 A = 1 N at 10 N and at 30 N of press force
    ({"law": "tresca", "shear_strength": 0.01}, 10.0, 0.01 * AREA),
    ({"law": "tresca", "shear_strength": 0.01}, 30.0, 0.01 * AREA),
    # with a coefficient: min(μ p, τ0) A = min(0.05 · 10 N, 1 N) = 0.5 N, the Coulomb branch
    ({"law": "tresca", "shear_strength": 0.01, "coefficient": 0.05}, 10.0, 0.05 * 10.0),
])
def test_plugin_friction_law_limits_the_shear_to_min_mu_p_tau(friction, press, limit):
    held, v_stuck = friction_force(friction, press, 0.9 * limit)
    assert held == pytest.approx(-0.9 * limit, rel=5e-3) and abs(v_stuck) < 1e-3
    slid, v_slide = friction_force(friction, press, 1.1 * limit)
    assert slid == pytest.approx(-limit, rel=5e-3) and v_slide > 0.1


class NotInTheFamily:
    """Gives a coefficient but no shear limit nor stick stiffness."""

    def __init__(self, params):
        self.coefficient = 0.3


class GluedForever:
    """μ and τ_max both infinite: no limit at all."""

    def __init__(self, params):
        self.coefficient, self.tau_max, self.stiffness_ratio = np.inf, np.inf, 1.0


@pytest.mark.parametrize("cls,why", [(NotInTheFamily, "must give 'tau_max' as a number"),
                                     (GluedForever, "both μ and tau_max infinite")])
def test_friction_law_outside_the_kernel_contract_is_refused(cls, why):
    from wcm_core import friction_laws

    name = cls.__name__.lower()
    friction_laws.register(name, cls)
    with pytest.raises(SceneError) as err:
        Simulation(pressed_block({"law": "linear-elastic"}, friction={"law": name}))
    assert err.value.keys == ["tools[0].friction.law"]
    assert why in str(err.value) and "min(μ p, τ_max)" in str(err.value)


# -- a user load -----------------------------------------------------------------------
def test_plugin_load_is_added_to_the_external_force():
    """surface_pressure publishes applied_force; forming adds it: the plate carries p A.

    (Needs forming to read ``applied_force``; the forming branch adds that.)"""
    scene = pressed_block({"law": "linear-elastic", "youngs_modulus": 10.0}, top_force=0.0,
                          end=0.06)
    scene["forming"]["damping"] = 1500.0
    scene["surface_pressure"] = {"region": "top", "pressure": [[0.0, 0.0], [0.02, 0.05]]}
    res = run(scene)
    assert res.summary["active_submodels"] == ["surface_pressure", "forming"]
    assert res.history["surface_pressure.total_force_z"][-1] == pytest.approx(-5.0, rel=1e-12)
    assert res.history["forming.plate.force_z"][-1] == pytest.approx(5.0, rel=5e-3)


# -- a coupling scheme -----------------------------------------------------------------
def motion_and_cure(coupling):
    return {"time": {"end": 1.0, "step": 0.25},
            "mesh": {"size": [2.0, 2.0], "elements": [1, 1],
                     "plies": {"count": 1, "thickness": 1.0}},
            "motion": {"closing_velocity": 0.1}, "cure": {"k1": 0.02, "n": 1.0},
            "coupling": coupling, "output": NO_OUTPUT}


def test_plugin_coupling_scheme_is_selected_by_the_scene_and_runs():
    res = run(motion_and_cure({"scheme": "ordered", "sequence": ["cure", "motion"],
                               "max_step": 0.1}))
    assert res.summary["coupling_scheme"] == "ordered"
    # max_step = 0.1 s splits each 0.25 s step into three equal ones (the driver's rule)
    assert res.summary["coupling"] == {"sequence": ["cure", "motion"], "steps": 12}
    assert list(res.history["coupling.steps"]) == list(range(13))
    assert np.allclose(np.diff(res.history["t"]), 0.25 / 3, rtol=1e-12)
    # one-way data flow: the same answers as the built-in sequential scheme
    ref = run(motion_and_cure("none") | {"time": {"end": 1.0, "step": 0.25 / 3}})
    for name in ("coordinates", "degree_of_cure"):
        assert np.allclose(res.fields[name], ref.fields[name], rtol=1e-12, atol=0)
    with pytest.raises(SceneError, match="scene key 'coupling.sequence': expected each "
                                         "active submodel once"):
        run(motion_and_cure({"scheme": "ordered", "sequence": ["cure"]}))


# -- declare, then set up --------------------------------------------------------------
def squeezed_filling(mover, step):
    scene = filling({"law": "constant", "K1": 2e-5})
    scene["time"] = {"end": 4.0, "step": step}
    if mover is not None:
        scene[mover] = {"closing_velocity": 0.05}
    return scene


def test_a_later_submodel_publishing_coordinates_is_seen_by_flow_set_up():
    """late_motion (order 30, after flow's 20) declares the geometry before flow's set-up
    runs, so flow does not take the preform for rigid: it follows the same closing as with
    [motion] (order 10), one coupling step behind (the data flow of the order), so the
    difference halves with the step. Flow that missed it would give the rigid answer."""
    rigid = float(run(squeezed_filling(None, 0.5)).fields["resin_volume"])
    diff = []
    for step in (0.5, 0.25):
        early = float(run(squeezed_filling("motion", step)).fields["resin_volume"])
        late = float(run(squeezed_filling("late_motion", step)).fields["resin_volume"])
        diff.append(late - early)
        assert abs(late - early) < 0.2 * abs(rigid - early)
    assert diff[1] == pytest.approx(diff[0] / 2, rel=0.05)


# -- the page's own examples -----------------------------------------------------------
def test_docs_extending_examples_run():
    """The >>> examples of docs/extending.md (plain-dict scenes, Simulation(mesh=...))."""
    failed, tried = doctest.testfile(os.path.join(ROOT, "docs", "extending.md"),
                                     module_relative=False, optionflags=doctest.ELLIPSIS)
    assert tried > 0 and failed == 0
