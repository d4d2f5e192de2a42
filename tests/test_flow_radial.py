"""Radial injection from a hole into a rigid plate (tests/refs/radial.json).

Isotropic: the front radius follows t* = (2R² ln R - R² + 1)/4, R = r_f/r0,
t = t* n μ r0²/(K p_in), inverted with Lambert W. Anisotropic (Kx = 4 Ky): the front is an
ellipse with x_f/y_f = √(Kx/Ky) = 2; exact for an elliptical hole with semi-axes
r0 √(Kx/Ke), r0 √(Ky/Ke), Ke = √(Kx Ky) (equal-area approximation for a circular hole).

Meshes: one element thick, on polar grids around the hole (tests/flow_meshes.py), so the
hole is exact. The front is measured from the resin itself: its volume gives the
equivalent radius; its second moments the ellipse's axes and orientation.
"""

import numpy as np
import pytest
from flow_meshes import MU, N_POR, P_IN, R0, RADIAL, flow_model, front_radius, polar_plate

REF = RADIAL
INP = REF["inputs"]
H = 1.0  # plate thickness (mm)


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


def test_isotropic_front_radius_within_0_3_percent():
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
        assert abs(model.resin.balance_error()) < 1e-10     # measured 1.6e-14
    assert len(errs) == 7
    assert np.max(np.abs(errs)) < 0.003, errs           # measured ≤ 9.9e-4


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
    """Exact reference: elliptical hole; fibers (K1) and hole rotated by ``angle``.

    The mesh is the isotropic polar grid stretched by (√(Kx/Ke), √(Ky/Ke)): the discrete
    problem is the isotropic one mapped, so axis ratio and orientation are exact to
    round-off (measured 1.6e-15 and 6e-14°) and the sizes carry the isotropic error
    (measured +2.4e-3 … +2.6e-3).
    """
    mesh = polar_plate(R0, 60.0, 50, 40, thickness=H, scale=(SX, SY), rotate=angle,
                       fiber_angle=angle)
    c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
    rot = np.array([[c, -s], [s, c]])
    hole = rot @ (np.pi / 4 * R0**4 * np.diag([SX**2, SY**2])) @ rot.T
    rows = [r for r in REF["anisotropic"]["table"] if r["x_f_mm"] < 50]
    for (_t, model), row in zip(run(mesh, ANISO, [r["t_s"] for r in rows]), rows):
        a, b, ang = ellipse_axes(model, mesh, hole)
        assert a / b == pytest.approx(REF["anisotropic"]["axis_ratio_xf_over_yf"], rel=1e-12)
        assert a == pytest.approx(row["x_f_mm"], rel=0.008)
        assert b == pytest.approx(row["y_f_mm"], rel=0.008)
        assert abs((ang - angle + 90) % 180 - 90) < 1e-9


@pytest.mark.slow
def test_elliptic_front_rotated_fibers_circular_hole():
    """Fibers at 30° on a mesh that knows nothing of them: the ellipse turns with K.

    Circular hole: the reference is the equal-area approximation, whose error decays as
    the front grows (measured axis-ratio error 2.0 % at x_f ≈ 30 mm, 1.4 % at 39 mm and
    1.2 % at 46 mm on this mesh; 1.3 % and 0.7 % at 25 and 45 mm on a finer one). The
    polar grid is symmetric about the fiber direction (48 sectors of 7.5°), so the
    orientation is exact (measured 6e-14°).
    """
    mesh = polar_plate(R0, 60.0, 40, 48, thickness=H, fiber_angle=30.0)
    hole = np.pi / 4 * R0**4 * np.eye(2)
    ratios = []
    for _, model in run(mesh, ANISO, [20.0, 40.0, 60.0]):
        a, b, ang = ellipse_axes(model, mesh, hole)
        ratios.append(a / b)
        assert abs(ang - 30.0) < 1e-9
    err = np.array(ratios) / REF["anisotropic"]["axis_ratio_xf_over_yf"] - 1.0
    # measured -1.95 %, -1.41 %, -1.20 %: short, and shrinking as the front grows
    assert np.all((err < 0.0) & (err > -0.03)), err
    assert np.all(np.diff(np.abs(err)) < 0.0), err
