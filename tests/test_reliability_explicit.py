"""A forming-only scene's answer does not depend on the coupling step (issue 18): the
explicit integrator updates the stiffnesses that follow the compaction (contact penalty,
hourglass K_3) inside the coupling step, every ~1000 explicit steps."""

import os

import pytest
import tomllib

from wcm_core import run

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def punch_force(step):
    with open(os.path.join(ROOT, "examples", "dry_compaction.toml"), "rb") as fh:
        sc = tomllib.load(fh)
    sc["mesh"]["elements"] = [2, 2]                 # coarse: the same lag, faster
    sc["time"]["step"] = step
    sc["output"] = {"vtu": False, "plots": False}
    return run(sc).history["forming.punch.force_normal"][-1]


def test_punch_force_independent_of_coupling_step():
    fine, coarse = punch_force(0.02), punch_force(1.0)     # 50× apart
    # before: 381.95 N and 46.6 N (the hourglass stiffness of the loose stack, one
    # coupling step behind); the law at φ = 0.60 gives ≈ 0.96 MPa × 400 mm² ≈ 384 N
    assert coarse == pytest.approx(fine, rel=5e-3)
    assert 340.0 < fine < 420.0
