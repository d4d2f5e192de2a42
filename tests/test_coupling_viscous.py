"""Viscous against dry compaction of the same stack: the reaction of a wet stack is the
dry (effective) reaction plus the resin's force on the tools.

A 40 × 2 × 2 mm UD-NCF stack at φ0 = 0.42, pre-infiltrated (μ = 1e-7 MPa·s), vent at
the punch edge x = 40, is closed at 0.05 mm/s; in-plane motion is held so both runs
compact identically and the plate positions coincide at every time.
"""

import numpy as np
import pytest

from wcm_core import run
from wcm_coupling.cases import squeeze_strip_scene


@pytest.mark.slow
def test_viscous_reaction_is_dry_plus_fluid_pressure():
    kw = {"in_plane": "blocked", "nx": 20, "end": 1.0, "length": 40.0}
    dry = run(squeeze_strip_scene(wet=False, **kw)).history
    wet = run(squeeze_strip_scene(**kw)).history
    assert np.allclose(dry["forming.punch.displacement"],
                       wet["forming.punch.displacement"])
    for tool in ("punch", "plate"):
        d = dry[f"forming.{tool}.force_z"][1:]
        total = wet[f"coupling.{tool}.total_force_z"][1:]
        fluid = wet[f"coupling.{tool}.fluid_force_z"][1:]
        assert np.all(np.abs(total) > np.abs(d))          # the viscous reaction is higher
        rel = np.abs((total - d) - fluid) / np.abs(fluid)
        print(tool, "fluid share of the reaction at the end", fluid[-1] / total[-1],
              "max |(viscous - dry) - fluid| / fluid", rel.max())
        assert rel.max() < 1e-3          # measured 2.1e-4 for both tools
