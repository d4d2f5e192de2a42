"""Radial injection from a hole into a rigid plate (tests/refs/radial.json).

Isotropic: the front radius follows t* = (2R² ln R - R² + 1)/4, R = r_f/r0,
t = t* n μ r0²/(K p_in), inverted with Lambert W. Anisotropic (Kx = 4 Ky): the front is an
ellipse with x_f/y_f = √(Kx/Ky) = 2; exact for an elliptical hole with semi-axes
r0 √(Kx/Ke), r0 √(Ky/Ke), Ke = √(Kx Ky) (equal-area approximation for a circular hole).

Meshes: one element thick, on polar grids around the hole (tests/flow_meshes.py), so the
hole is exact. The front is measured from the resin itself: its volume gives the
equivalent radius; its second moments the ellipse's axes and orientation.
"""

import json
import os

import numpy as np
import pytest
from flow_meshes import flow_model, polar_plate
from scipy.special import lambertw

REF = json.load(open(os.path.join(os.path.dirname(__file__), "refs", "radial.json")))
INP = REF["inputs"]
N_POR, MU, P_IN, R0 = INP["n"], INP["mu"], INP["p_in"], INP["r0"]
H = 1.0  # plate thickness (mm)


def front_radius(t, K, r0=R0):
    """r_f(t) from the Lambert-W closed form of the reference (hole radius ``r0``)."""
    z = 4.0 * t * K * P_IN / (N_POR * MU * r0**2) - 1.0
    return r0 * np.sqrt(z / np.real(lambertw(z / np.e)))


def test_closed_form_matches_reference_tables():
    for row in REF["isotropic"]["table"]:
        assert front_radius(row["t_s"], INP["K"]) == pytest.approx(row["r_f_mm"], rel=1e-9)
    for row in REF["anisotropic"]["table"]:
        rho = front_radius(row["t_s"], INP["Ke"])
        assert rho * np.sqrt(INP["Kx"] / INP["Ke"]) == pytest.approx(row["x_f_mm"], rel=1e-9)


def run(mesh, law, times):
    model, _ = flow_model(mesh, {"viscosity": MU, "permeability": law,
                                 "inlets": [{"region": "hole", "pressure": P_IN}],
                                 "solver": {"kind": "direct"}}, phi0=1.0 - N_POR)
    t = 0.0
    for t1 in times:
        model.advance(t, t1 - t)
        t = t1
        yield t, model


def test_isotropic_front_radius_within_2_percent():
    mesh = polar_plate(R0, 50.0, 60, 8, thickness=H, quarter=True)
    times = [r["t_s"] for r in REF["isotropic"]["time_to_reach"] if r["r_f_mm"] <= 40]
    times += [r["t_s"] for r in REF["isotropic"]["table"] if r["r_f_mm"] <= 45]
    rows = {r["t_s"]: r["r_f_mm"] for r in REF["isotropic"]["time_to_reach"]}
    rows.update({r["t_s"]: r["r_f_mm"] for r in REF["isotropic"]["table"]})
    law = {"law": "constant", "K1": INP["K"]}
    errs = []
    for t, model in run(mesh, law, sorted(times)):
        area = model.resin.volume.sum() / (N_POR * H) * 4.0          # quarter plate
        r_num = np.sqrt(area / np.pi + R0**2)
        errs.append(r_num / rows[t] - 1.0)
        assert model.resin.balance_error() < 1e-10
    assert len(errs) == 7
    assert np.max(np.abs(errs)) < 0.02, errs            # measured ≤ 1.1e-3


def ellipse_axes(model, mesh, hole_moment):
    """Semi-axes (a, b) and major-axis angle (degrees) of the resin region plus the hole.

    For a full ellipse ∫ x xᵀ dA has eigenvalues π a³b/4 and π ab³/4 and area π ab.
    """
    x = mesh.points[:, :2]
    M = np.einsum("a,ai,aj->ij", model.resin.volume, x, x) / (N_POR * H) + hole_moment
    area = model.resin.volume.sum() / (N_POR * H) + np.pi * R0**2
    lam, vec = np.linalg.eigh(M)
    ab = area / np.pi
    a, b = np.sqrt(4 * lam[1] / (np.pi * ab)), np.sqrt(4 * lam[0] / (np.pi * ab))
    angle = np.degrees(np.arctan2(vec[1, 1], vec[0, 1])) % 180.0
    return a, b, angle


SX = np.sqrt(INP["Kx"] / INP["Ke"])
SY = np.sqrt(INP["Ky"] / INP["Ke"])
ANISO = {"law": "constant", "K1": INP["Kx"], "K2": INP["Ky"]}


@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_elliptic_front_elliptic_hole(angle):
    """Exact reference: elliptical hole; fibers (K1) and hole rotated by ``angle``."""
    mesh = polar_plate(R0, 60.0, 50, 40, thickness=H, scale=(SX, SY), rotate=angle,
                       fiber_angle=angle)
    c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
    rot = np.array([[c, -s], [s, c]])
    hole = rot @ (np.pi / 4 * R0**4 * np.diag([SX**2, SY**2])) @ rot.T
    rows = [r for r in REF["anisotropic"]["table"] if r["x_f_mm"] < 50]
    for (_t, model), row in zip(run(mesh, ANISO, [r["t_s"] for r in rows]), rows):
        a, b, ang = ellipse_axes(model, mesh, hole)
        assert a / b == pytest.approx(REF["anisotropic"]["axis_ratio_xf_over_yf"], rel=0.03)
        assert a == pytest.approx(row["x_f_mm"], rel=0.02)
        assert b == pytest.approx(row["y_f_mm"], rel=0.02)
        assert abs((ang - angle + 90) % 180 - 90) < 0.5


def test_elliptic_front_rotated_fibers_circular_hole():
    """Fibers at 30° on a mesh that knows nothing of them: the ellipse turns with K.

    Circular hole: the reference is the equal-area approximation, whose error decays as
    the front grows (measured axis-ratio error 2.0 % at x_f ≈ 30 mm, 1.4 % at 39 mm and
    1.2 % at 46 mm on this mesh; 1.3 % and 0.7 % at 25 and 45 mm on a finer one).
    """
    mesh = polar_plate(R0, 60.0, 40, 48, thickness=H, fiber_angle=30.0)
    hole = np.pi / 4 * R0**4 * np.eye(2)
    ratios = []
    for _, model in run(mesh, ANISO, [20.0, 40.0, 60.0]):
        a, b, ang = ellipse_axes(model, mesh, hole)
        ratios.append(a / b)
        assert abs(ang - 30.0) < 1.0
    np.testing.assert_allclose(ratios, REF["anisotropic"]["axis_ratio_xf_over_yf"], rtol=0.03)
