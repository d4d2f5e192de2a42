"""A rigid sphere pressed into a thick linear-elastic block: the Hertz law within 3 %.

The set-up of examples/hertz_sphere.py with a/h0 = 8 under the contact on a block of
30 a (docs/forming.md, "Shaped tools"), for the analytic sphere and for a faceted cap
given as an STL mesh (measured +0.1 % and −0.1 %; 6859 elements, implicit, one load step
each). Of that, about +1.4 % is the finite block's stiffening (doubling the block at
a/h0 = 5 moved the error from −2.2 % to −3.6 %): the element's own error is about −1.4 %.
"""

import importlib.util
import os

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location(
    "hertz_sphere", os.path.join(os.path.dirname(__file__), "..", "examples", "hertz_sphere.py"))
hertz = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(hertz)


@pytest.mark.slow
@pytest.mark.parametrize("tool", ["sphere", "mesh"])
def test_sphere_indentation_follows_hertz(tool):
    err, d, _, _ = hertz.run_hertz(0.02, tool, steps=1, per_radius=8.0)
    assert d[-1] == pytest.approx(0.02)
    assert abs(err[-1]) < 0.03, err
    assert np.isfinite(err[-1])
