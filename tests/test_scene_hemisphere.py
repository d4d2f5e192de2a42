"""Hemisphere draping (examples/hemisphere.toml), coarse: 12 × 12 elements per ply, the
first 0.03 s of the draw (punch stroke 9.72 mm, before the flange wrinkles).

Checks that can fail without a reference run of our own:

- the punch force is positive and grows with the stroke (the stack resists the draw);
- the blank holder, force controlled, carries its set 200 N once ramped in, and the die
  carries punch + holder (equilibrium of the slowly drawn stack);
- the shear angle is antisymmetric under the mirrors x ↔ −x and y ↔ −y of the geometry
  and the layup (the signed angle flips with the orientation);
- the tools stay out of the stack within a tenth of a ply thickness;
- the energy balance closes to 3e-4 of the external work (measured 6.7e-5);
- the ParaView tool surfaces are where the scene puts the tools: the punch's vertices
  on the sphere about its prescribed centre, the die face at its origin.
"""

import importlib.util
import json
import os

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location(
    "hemisphere", os.path.join(os.path.dirname(__file__), "..", "examples", "hemisphere.py"))
hs = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(hs)

END = 0.03                   # s: 3s² − 2s³ of 45 mm at s = 0.3 → 9.72 mm


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("hemisphere"))
    scene = hs.scene_dict(elements=12, end=END, vtu_interval=0.01)
    hs.run_scene(scene, out, progress=False)
    report, data = hs.analyse(out)
    return out, report, data, scene


@pytest.mark.slow
def test_punch_force_positive_and_growing(run):
    _, report, data, _ = run
    h = data["hist"]
    f, s = h["forming.punch.force_normal"], h["forming.punch.displacement"]
    assert report["status"] == "completed"
    assert s[-1] == pytest.approx(9.72, rel=1e-9)
    assert np.all(f[1:] > 0.0)
    assert np.all(np.diff(f[1:]) > 0.0)


@pytest.mark.slow
def test_holder_force_control_and_equilibrium(run):
    _, _, data, _ = run
    h = data["hist"]
    held = h["t"] >= 0.01
    fh = h["forming.holder.force_normal"][held]
    # the 1 kg holder rings about its set 200 N (m s̈ = F_set − F_contact, measured
    # ±10 % in the samples, 5 % in their mean)
    assert np.mean(fh) == pytest.approx(200.0, rel=0.1)
    assert np.allclose(fh, 200.0, rtol=0.2)
    # the stack is near equilibrium: the die carries punch + holder (the flange rings
    # with the holder: measured 3–10 % off in the samples, 5 % in their mean)
    fp, fd = h["forming.punch.force_normal"][held], h["forming.die.force_z"][held]
    assert np.mean(fd) == pytest.approx(np.mean(fp + fh), rel=0.15)
    assert np.allclose(fd, fp + fh, rtol=0.25)


@pytest.mark.slow
def test_shear_field_mirror_symmetric(run):
    _, report, _, _ = run
    for ply, sym in report["symmetry"].items():
        for mirror in ("x_-x", "y_-y"):
            # the explicit run's round-off differs between mirrored nodes: 6 % of the
            # field's largest value (measured 2.1 % of about 1°, rms 0.01°)
            assert sym[mirror]["max_relative"] < 0.06, (ply, mirror, sym[mirror])
    assert abs(report["shear_max_deg"]) > 1.0          # a field there is to compare


@pytest.mark.slow
def test_no_penetration_and_energy_balance(run):
    _, report, _, _ = run
    for tool, pen in report["max_penetration_mm"].items():
        assert pen < 0.04, tool                    # a tenth of the 0.4 mm ply
    assert abs(report["energy_balance_error_relative"]) < 3e-4
    e = report["energies_mJ"]
    # quasi-static: kinetic energy a small part of the work (measured 1 %)
    assert e["external_work"] > 0.0 and e["kinetic"] < 0.03 * e["external_work"]


@pytest.mark.slow
def test_tool_surfaces_in_paraview_output(run):
    import meshio

    out, _, _, scene = run
    tools = {t["name"]: t for t in scene["tools"]}
    for name in tools:
        assert os.path.exists(os.path.join(out, f"tool_{name}.pvd"))
    last = sorted(f for f in os.listdir(os.path.join(out, "tools")) if f.startswith("punch"))[-1]
    punch = meshio.read(os.path.join(out, "tools", last)).points
    # every vertex of the icosphere on the sphere about the moved centre
    centre = np.asarray(tools["punch"]["origin"]) + [0.0, 0.0, -9.72]
    r = np.linalg.norm(punch - centre, axis=1)
    assert np.allclose(r, tools["punch"]["radius"], rtol=1e-12)
    die = meshio.read(os.path.join(out, "tools", last.replace("punch", "die"))).points
    assert die[:, 2].max() == pytest.approx(tools["die"]["origin"][2], abs=1e-9)
    with open(os.path.join(out, "summary.json")) as fh:
        assert json.load(fh)["status"] == "completed"
