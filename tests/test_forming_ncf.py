"""The UD-NCF draping law (udncf-hyperelastic) on homogeneous element tests.

Picture frame against the frame's kinematics and the law's shear curve, fiber
tension/compression asymmetry, the fiber direction following the material under large
shear (not the polar rotation), objectivity, and the scene checks of the law.
"""

import math

import numpy as np
import pytest
from test_forming_element import build, rotation, set_positions

from wcm_core import load_scene
from wcm_core.errors import SceneError
from wcm_core.schema import validate
from wcm_forming.ncf_law import UDNCFHyperelastic, shear_curve

# φ0 = φ_ref of kit-exponential: the compaction law is stress free in the reference
PHI_REF = 0.12
LAW = {"law": "udncf-hyperelastic"}
P = validate(UDNCFHyperelastic.parameters, {})


def frame_positions(X, L, d):
    """Picture frame of side L whose arms run along the fiber (x) and the stitching (y)
    directions, pinned at the origin, the diagonal corner pulled by d along the diagonal:
    the arms keep their length and turn by ±(θ − π/2)/2 about the diagonal, with the
    frame angle θ = 2 acos((√2 L + d)/(2L)). Returns positions and θ."""
    theta = 2.0 * math.acos((math.sqrt(2.0) * L + d) / (2.0 * L))
    diag = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    perp = np.array([-1.0, 1.0, 0.0]) / math.sqrt(2.0)
    arm1 = math.cos(theta / 2) * diag - math.sin(theta / 2) * perp
    arm2 = math.cos(theta / 2) * diag + math.sin(theta / 2) * perp
    # pin-jointed frame: a point (X, Y) of the sample sits at X arm1 + Y arm2
    x = X[:, :1] * arm1 + X[:, 1:2] * arm2
    x[:, 2] = X[:, 2]
    return x, theta


def test_picture_frame_kinematics_and_shear_curve():
    """Picture frame (pure shear): the shear angle field is the frame's angle change
    π/2 − θ(d) to round-off, and the frame force, the internal forces' virtual work
    Σ f·∂x/∂d, is V0 τ(γ) dγ/dd with dγ/dd = 1/(L sin(θ/2)): the law's own τ(γ), linear
    G12·γ below the locking transition and of slope G12 + G12_lock beyond locking."""
    f, mesh, _ = build(LAW, {"law": "kit-exponential"}, angles=(0.0, 0.0, 0.0),
                       phi0=PHI_REF, hourglass=0.05)
    X, L, V0 = mesh.points, 3.0, 27.0
    lock, width = math.radians(P["locking_angle"]), math.radians(P["locking_width"])
    h = 1e-6
    ds = np.linspace(0.05, 1.6, 12)
    gam, force = [], []
    for d in ds:
        x, theta = frame_positions(X, L, d)
        set_positions(f, x)
        g_field = np.radians(f.registry.read("shear_angle"))
        g_kin = math.pi / 2 - theta
        np.testing.assert_allclose(g_field, g_kin, atol=1e-13)
        np.testing.assert_allclose(f.registry.read("strain_fiber"), 0.0, atol=1e-13)
        np.testing.assert_allclose(f.registry.read("strain_perpendicular"), 0.0, atol=1e-13)
        dx = (frame_positions(X, L, d + h)[0] - frame_positions(X, L, d - h)[0]) / (2 * h)
        fr = float((f.fint * dx).sum())
        ref = V0 * float(shear_curve(g_kin, P["G12"], P["G12_lock"], lock, width)[0]) \
            / (L * math.sin(theta / 2))
        assert fr == pytest.approx(ref, rel=1e-7)
        assert f.ehg.max() < 1e-20          # homogeneous: no hourglass
        gam.append(g_kin)
        force.append(fr * L * math.sin(theta / 2) / V0)   # back to τ
    gam, tau = np.array(gam), np.array(force)
    below = gam < lock - width
    assert below.sum() >= 3 and (~below).sum() >= 3
    np.testing.assert_allclose(tau[below], P["G12"] * gam[below], rtol=1e-7)
    beyond = gam > lock + 0.01
    assert beyond.sum() >= 2
    slope = np.diff(tau[beyond]) / np.diff(gam[beyond])
    np.testing.assert_allclose(slope, P["G12"] + P["G12_lock"], rtol=1e-6)


def test_fiber_tension_compression_asymmetry():
    """Uniaxial fiber stretch λ: σ_aa = λ E (λ² − 1)/2 with E1_tension for λ > 1 and
    E1_compression (buckling rovings) for λ < 1, no other stress."""
    f, mesh, _ = build(LAW, {"law": "kit-exponential"}, angles=(30.0, 30.0, 30.0),
                       phi0=PHI_REF)
    X = mesh.points
    a = np.array([math.cos(math.radians(30)), math.sin(math.radians(30)), 0.0])
    sig = {}
    for lam in (1.01, 0.99):
        F = np.eye(3) + (lam - 1.0) * np.outer(a, a)
        set_positions(f, X @ F.T)
        s = f.sig[0]
        sig[lam] = a @ s @ a
        assert np.abs(s - sig[lam] * np.outer(a, a)).max() < 1e-12 * abs(sig[lam])
        wr = f.registry.read("wrinkling_indicator")
        np.testing.assert_allclose(wr, max(0.0, -math.log(lam)), atol=1e-14)
    assert sig[1.01] == pytest.approx(1.01 * P["E1_tension"] * (1.01 ** 2 - 1) / 2, rel=1e-12)
    assert sig[0.99] == pytest.approx(0.99 * P["E1_compression"] * (0.99 ** 2 - 1) / 2,
                                      rel=1e-12)
    assert sig[1.01] / -sig[0.99] > 1000


def test_fiber_stress_follows_the_material_fiber_under_large_shear():
    """Fiber pre-stretch plus 40° trellising shear: the stress stays along the current
    fiber F a0 (not along R a0 of the polar decomposition, ~20° away), and the
    fiber_direction field is F a0/|F a0|."""
    law = {**LAW, "G12": 1e-6, "G12_lock": 0.0, "E2": 1e-6, "E2_cubic": 0.0,
           "E2_compression": 1e-6}
    f, mesh, _ = build(law, {"law": "kit-exponential"}, angles=(0.0, 0.0, 0.0),
                       phi0=PHI_REF)
    X = mesh.points
    g = math.radians(40.0)
    # the fibers (x) stretched by 1 %, the stitching lines turned by g towards them
    F = np.array([[1.01 * math.cos(0.3), math.sin(g - 0.3), 0.0],
                  [1.01 * math.sin(0.3), math.cos(g - 0.3), 0.0], [0.0, 0.0, 1.0]])
    set_positions(f, X @ F.T)
    a = F[:, 0] / np.linalg.norm(F[:, 0])
    np.testing.assert_allclose(f.registry.read("fiber_direction"),
                               np.broadcast_to(a, (mesh.n_elements, 3)), atol=1e-14)
    np.testing.assert_allclose(f.registry.read("shear_angle"), 40.0, atol=1e-12)
    s = f.sig[0]
    saa = a @ s @ a
    assert saa > 100.0
    assert np.linalg.norm(s @ a - saa * a) < 1e-6 * saa
    u, _, vt = np.linalg.svd(F)
    ra = (u @ vt)[:, 0]                  # R a0 of F = R U
    assert math.degrees(math.acos(ra @ a)) > 15.0


def test_rigid_rotation_of_a_sheared_state():
    """A sheared and stretched block rigidly rotated: σ → R σ Rᵀ, shear angle and
    wrinkling indicator unchanged, fiber direction rotated with R; a rigid rotation of
    the reference leaves no stress."""
    f, mesh, _ = build(LAW, {"law": "kit-exponential"}, angles=(0.0, 45.0, 90.0),
                       phi0=PHI_REF, distort=0.1)
    X = mesh.points
    c = X.mean(axis=0)
    for axis, ang in (([0, 0, 1], 0.7), ([1, 1, 0], 1.9)):
        set_positions(f, (X - c) @ rotation(axis, ang).T + c)
        assert np.abs(f.sig).max() < 1e-14 * P["E1_tension"]   # round-off of E1·ε
    F = np.array([[0.98, 0.45, 0.0], [0.05, 1.02, 0.0], [0.0, 0.0, 0.97]])
    set_positions(f, (X - c) @ F.T + c)
    sig0 = f.sig.copy()
    read = f.registry.read
    g0, w0, a0 = read("shear_angle").copy(), read("wrinkling_indicator").copy(), \
        read("fiber_direction").copy()
    assert np.abs(g0).max() > 10.0 and w0.max() > 0.0
    for axis, ang in (([0, 0, 1], 0.7), ([0.3, -1, 0.5], 2.5)):
        R = rotation(axis, ang)
        set_positions(f, (X - c) @ (R @ F).T + c)
        np.testing.assert_allclose(f.sig, R @ sig0 @ R.T, atol=1e-11 * np.abs(sig0).max())
        np.testing.assert_allclose(read("shear_angle"), g0, atol=1e-10)
        np.testing.assert_allclose(read("wrinkling_indicator"), w0, atol=1e-13)
        np.testing.assert_allclose(read("fiber_direction"), a0 @ R.T, atol=1e-13)


def test_scene_checks_of_the_law():
    """Unknown keys and a locking transition starting below zero are refused with the key."""
    base = {"time": {"end": 1.0, "step": 1.0},
            "mesh": {"generator": "stack", "size": [3.0, 3.0], "elements": [3, 3],
                     "plies": {"count": 1, "thickness": 1.0}}}
    with pytest.raises(SceneError, match="G12_locking"):
        load_scene({**base, "materials": {"m": {"membrane": {**LAW, "G12_locking": 1.0}}}})
    with pytest.raises(SceneError, match="locking_angle"):
        load_scene({**base, "materials": {"m": {"membrane": {**LAW,
                                                             "locking_angle": 95.0}}}})
    with pytest.raises(SceneError, match=r"materials\.m\.membrane\.locking_width"):
        UDNCFHyperelastic({**P, "locking_width": 60.0}, "materials.m")


def _energy(C, p):
    """W(C̃) of the law written from its definition (the shear part integrated
    numerically from τ(γ)): the reference for S = 2 ∂W/∂C."""
    from scipy.integrate import quad
    lock, width = math.radians(p["locking_angle"]), math.radians(p["locking_width"])
    ea, eb = 0.5 * (C[0, 0] - 1), 0.5 * (C[1, 1] - 1)
    w = 0.5 * (p["E1_tension"] if ea >= 0 else p["E1_compression"]) * ea ** 2
    w += (0.5 * p["E2"] * eb ** 2 + 0.25 * p["E2_cubic"] * eb ** 4 if eb >= 0
          else 0.5 * p["E2_compression"] * eb ** 2)
    g = math.asin(C[0, 1] / math.sqrt(C[0, 0] * C[1, 1]))
    w += quad(lambda t: float(shear_curve(t, p["G12"], p["G12_lock"], lock, width)[0]),
              0.0, g, epsabs=1e-15, epsrel=1e-13)[0]
    return w + 0.5 * p["G13"] * C[0, 2] ** 2 + 0.5 * p["G23"] * C[1, 2] ** 2


@pytest.mark.parametrize("F", [
    np.array([[1.02, 0.30, 0.01], [0.10, 0.95, -0.02], [0.0, 0.0, 1.0]]),     # γ ≈ 22°
    np.array([[0.97, 0.75, 0.02], [-0.05, 0.80, 0.01], [0.0, 0.0, 1.0]]),     # γ ≈ 45°
    np.array([[0.99, 0.90, 0.0], [0.0, 0.50, 0.0], [0.0, 0.0, 1.0]]),         # γ ≈ 61°
])
def test_stress_is_the_energy_derivative(F):
    """S = 2 ∂W/∂C in the material frame, by central differences of the law's energy
    written independently (fiber, stitching, shear-angle, out-of-plane parts)."""
    f, mesh, _ = build(LAW, {"law": "kit-exponential"}, angles=(0.0, 0.0, 0.0),
                       phi0=PHI_REF, hourglass=0.0)
    set_positions(f, mesh.points @ F.T)
    J = np.linalg.det(F)
    Fi = np.linalg.inv(F)
    S = J * Fi @ f.sig[0] @ Fi.T
    C = F.T @ F
    h = 1e-6
    dW = np.zeros((3, 3))
    for i in range(3):
        for j in range(i, 3):
            dC = np.zeros((3, 3))
            dC[i, j] = dC[j, i] = h
            d = (_energy(C + dC, P) - _energy(C - dC, P)) / (2 * h)
            dW[i, j] = dW[j, i] = d if i == j else 0.5 * d
    # the compaction law adds −p λ3³ m⊗m with p(φ0/λ3) = 0 here (λ3 = 1, φ0 = φ_ref)
    np.testing.assert_allclose(S, 2 * dW, atol=2e-7 * np.abs(S).max())
