"""Draping verification on a coarse mesh: a biaxial stack in the pin-jointed limit pushed a
short way into a die by a spherical punch (examples/drape_hemisphere.py, scaled down)
against the kinematic drape of the sphere, and its diagonal symmetry.

Reference. Where the fabric lies on the punch, the pin-jointed net is fixed by the two
generators (by symmetry the yarns through the pole in the planes x = 0 and y = 0, great
circles, their length kept) and inextensibility: the shear at fabric point (u, v)
depends only on the rectangle [0, u] × [0, v] (the characteristic domain of the
Chebyshev net), all of it on the sphere when (u, v) is. So on the cells in contact with
the punch the FE shear angle must approach the sphere's kinematic drape,
``drape(Sphere(R_m), ...)`` with R_m = R_p + t/2 (the mid-surface), whatever the die and
the flange do — an independent reference (tests/test_kinematic_drape.py checks it
against the sine-Gordon equation).
"""

import importlib.util
import math
import os

import numpy as np
import pytest

from wcm_forming.kinematic_drape import Sphere, drape

_PATH = os.path.join(os.path.dirname(__file__), "..", "examples", "drape_hemisphere.py")


def _example():
    spec = importlib.util.spec_from_file_location("drape_hemisphere_example", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def coarse():
    """Punch R_p = 20 mm, die edge 4 mm, quarter blank 30 × 30 mm in 12 × 12 cells
    (2.5 mm), 40 % of the full stroke (8 mm deep) in 0.02 s."""
    ex = _example()
    geo = ex.geometry(radius=20.0, fillet=4.0)
    fe = ex.run_fe(12, half_size=30.0, end=0.02, stroke=0.4, holder_force=5.0, geo=geo)
    return ex, geo, fe


@pytest.mark.slow
def test_shear_on_the_punch_follows_the_kinematic_drape(coarse):
    """On the diagonal cells that lie on the punch, FE shear angle = the sphere's
    pin-jointed net's within TOL; the fibers stay inextensible."""
    ex, geo, fe = coarse
    rm = geo["R_m"]
    k = np.arange(fe["n"])
    u = (k + 0.5) * fe["h"]
    # on the punch: all four top nodes of the cell within t/10 of the sphere
    d = np.linalg.norm(fe["top"][k, k] - fe["punch_centre"], axis=2) - geo["R_p"]
    on = np.abs(d).max(axis=1) < 0.1 * geo["t"]
    assert on.sum() >= 5, d
    net = drape(Sphere(rm), (0.0, 0.0, rm), 0.5, int(math.ceil(u[on].max() / 0.5)) + 2)
    g_kin = net.shear_angle_at(u[on], u[on])
    g_fe = fe["gamma"][k, k][on]
    assert g_kin.max() > 8.0
    assert np.abs(g_fe - g_kin).max() < 1.0, np.c_[u[on], g_fe, g_kin]
    assert fe["fiber_strain"] < 1e-3


@pytest.mark.slow
def test_shear_field_has_the_diagonal_symmetry(coarse):
    """γ(x, y) = γ(y, x) (the biaxial layer is symmetric under the mirror x ↔ y, which
    the quarter model does not impose), within 1°."""
    ex, geo, fe = coarse
    assert ex.symmetry_error(fe) < 1.0
