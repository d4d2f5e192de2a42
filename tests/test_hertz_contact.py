"""A rigid sphere pressed into a thick linear-elastic block: the Hertz law within 3 %.

The set-up of examples/hertz_sphere.py with a/h0 = 8 under the contact on a block of
30 a (docs/forming.md, "Shaped tools"), for the analytic sphere and for a faceted cap
given as an STL mesh (measured +0.1 % and −0.1 %; 6859 elements, implicit, one load step
each). Of that, about +1.4 % is the finite block's stiffening (doubling the block at
a/h0 = 5 moved the error from −2.2 % to −3.6 %): the element's own error is about −1.4 %.
The bound is therefore 1 % (the issue asks 3 %), not a few times the 0.1 % measured,
which is partly a cancellation. The suite runs the faceted cap (it exercises the mesh
reading, the grid search and the smoothed normals besides the contact itself); the
analytic sphere takes as long again and is run by ``python examples/hertz_sphere.py``.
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
@pytest.mark.parametrize("tool", ["mesh"])
def test_sphere_indentation_follows_hertz(tool):
    err, d, _, _ = hertz.run_hertz(0.02, tool, steps=1, per_radius=8.0)
    assert d[-1] == pytest.approx(0.02)
    assert abs(err[-1]) < 0.01, err
    assert np.isfinite(err[-1])
