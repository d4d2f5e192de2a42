"""Draping verification on a coarse mesh: a biaxial layer in the pin-jointed limit drawn by
a spherical punch into a matched spherical cavity (examples/drape_hemisphere.py
``--quick``: punch R = 20 mm, quarter blank 14 × 14 mm in 10 × 10 cells, full stroke)
against the kinematic drape of the same sphere, and the diagonal symmetry.

Reference. At the end of the stroke the fabric lies between the punch and the cavity,
its mid-surface on the sphere R_m = R_p + t/2. The pin-jointed net on it is fixed by the
two generators (by symmetry the yarns through the pole in the planes x = 0 and y = 0:
great circles, their length kept) and inextensibility, so the FE shear angle at fabric
point (u, v) must approach ``drape(Sphere(R_m), ...)``'s — an independent reference
(tests/test_kinematic_drape.py checks the net against the sine-Gordon equation of the
Chebyshev net).
"""

import importlib.util
import os

import numpy as np
import pytest

_PATH = os.path.join(os.path.dirname(__file__), "..", "examples", "drape_hemisphere.py")


def _example():
    spec = importlib.util.spec_from_file_location("drape_hemisphere_example", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def coarse():
    """The ``--quick`` case: R_p = 20 mm, 1.4 mm cells, stroke 20.3 mm in 0.04 s."""
    ex = _example()
    geo = ex.geometry(radius=20.0)
    fe = ex.run_fe(10, half_size=14.0, end=0.04, geo=geo)
    net = ex.kinematic(spacing=0.7, geo=geo, half_size=14.0)   # h/2
    return ex, geo, fe, net


@pytest.mark.slow
def test_diagonal_shear_follows_the_kinematic_drape(coarse):
    """Every diagonal cell on the punch within 0.6° of the net (measured ≤ 0.32°; the
    corner cell, half off the punch at the free edge, within 3°: measured 2.3° low), the
    maximum within 3° (issue 15); the fibers stay inextensible; the run is quasi-static."""
    ex, geo, fe, net = coarse
    u, _, g = ex.fe_diagonal(fe)
    gk = net.shear_angle_at(u, u)
    on = ex.on_punch(fe, geo)[np.arange(fe["n"]), np.arange(fe["n"])]
    assert on[:-1].all()
    assert gk.max() > 20.0
    assert np.abs(g - gk)[on].max() < 0.6, np.c_[u, g, gk]
    assert np.abs(g - gk).max() < 3.0
    c = ex.compare(fe, net)
    assert abs(c["fe_max"] - c["kin_max"]) < 3.0
    assert fe["fiber_strain"] < 1e-3
    assert fe["summary"]["submodels"]["forming"]["kinetic_internal_ratio"] < 0.2


@pytest.mark.slow
def test_shear_field_has_the_diagonal_symmetry(coarse):
    """γ(x, y) = γ(y, x) — the biaxial layer is symmetric under the mirror x ↔ y, which the
    quarter model does not impose — within 1° (issue 15; measured 0.14°)."""
    ex, geo, fe, net = coarse
    assert ex.symmetry_error(fe) < 1.0
    assert np.nanmax(np.abs(fe["gamma"])) > 20.0
