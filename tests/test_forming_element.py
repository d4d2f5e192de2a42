"""The element alone: patch test, objectivity, and the numba kernel against numpy."""

import numpy as np
import pytest

from wcm_core import FieldRegistry, load_scene, stack_mesh
from wcm_forming import FormingSubmodel
from wcm_forming.element import element_forces_numpy

E, NU = 1000.0, 0.3


def build(membrane, compaction=None, distort=0.0, angles=(0.0, 30.0, 90.0), phi0=0.5,
          seed=0, hourglass=0.05):
    """A 3×3×3 block (3 plies), interior nodes moved randomly by ``distort`` mm."""
    mesh = stack_mesh((3.0, 3.0), (3, 3), [1.0, 1.0, 1.0], angles=list(angles))
    rng = np.random.default_rng(seed)
    p = mesh.points
    inner = np.all((p > 1e-9) & (p < 3.0 - 1e-9), axis=1)
    mesh.points[inner] += distort * rng.uniform(-1, 1, (inner.sum(), 3))
    scene = load_scene({
        "time": {"end": 1.0, "step": 1.0},
        "mesh": {"generator": "stack", "size": [3.0, 3.0], "elements": [3, 3],
                 "plies": {"count": 3, "thickness": 1.0}},
        "materials": {"m": {"membrane": membrane,
                            **({"compaction": compaction} if compaction else {})}},
        "forming": {"hourglass": {"stiffness": hourglass}},
    })
    reg = FieldRegistry(mesh.n_nodes, mesh.n_elements)
    reg.declare("initial_fiber_volume_content", "element", (), "1", "core")
    reg.publish("initial_fiber_volume_content", np.full(mesh.n_elements, phi0), "core")
    f = FormingSubmodel(scene["forming"], scene)
    assert f.check_scene(mesh) == []
    f.declare(reg, mesh)
    f.setup(reg, mesh)
    return f, mesh, inner


def set_positions(f, x):
    f.x[...] = x
    f.evaluate_forces(0.0)


def svk_cauchy(F, lam, mu):
    Eg = 0.5 * (F.T @ F - np.eye(3))
    S = lam * np.trace(Eg) * np.eye(3) + 2 * mu * Eg
    return F @ S @ F.T / np.linalg.det(F)


F_PATCH = np.array([[1.05, 0.02, -0.03], [0.01, 0.97, 0.04], [0.02, -0.01, 0.93]])


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


@pytest.mark.parametrize("membrane,compaction", [
    ({"law": "linear-elastic", "youngs_modulus": E, "poisson_ratio": NU}, None),
    ({"law": "udncf"}, {"law": "kit-exponential"}),
    ({"law": "udncf-hyperelastic"}, {"law": "kit-exponential"}),
])
def test_patch_test_distorted_mesh(membrane, compaction):
    """x = F X + c on a distorted mesh: every element has the same exact stress and the
    interior nodes are in equilibrium (zero residual), with no hourglass force."""
    # one fiber angle: plies of different angles carry different stresses under the same F
    f, mesh, inner = build(membrane, compaction, distort=0.2, angles=(30.0, 30.0, 30.0))
    X = mesh.points
    set_positions(f, X @ F_PATCH.T + np.array([0.3, -0.2, 0.1]))
    scale = np.abs(f.fint).max()
    assert scale > 0
    assert np.abs(f.fint[inner]).max() < 1e-12 * scale
    assert f.ehg.max() < 1e-20 * scale
    if membrane["law"] == "linear-elastic":
        lam = E * NU / ((1 + NU) * (1 - 2 * NU))
        mu = E / (2 * (1 + NU))
        ref = svk_cauchy(F_PATCH, lam, mu)
        np.testing.assert_allclose(f.sig, np.broadcast_to(ref, f.sig.shape), atol=1e-10 * E)
    else:   # one stress everywhere
        np.testing.assert_allclose(f.sig, np.broadcast_to(f.sig[0], f.sig.shape),
                                   atol=1e-12 * np.abs(f.sig).max())


@pytest.mark.parametrize("membrane,compaction", [
    ({"law": "linear-elastic", "youngs_modulus": E, "poisson_ratio": NU}, None),
    ({"law": "orthotropic-elastic", "E1": 5000.0, "E2": 200.0, "E3": 100.0, "nu12": 0.2,
      "G12": 30.0}, None),
    ({"law": "udncf"}, {"law": "kit-exponential"}),
    ({"law": "udncf-hyperelastic"}, {"law": "kit-exponential"}),
])
def test_rigid_rotation_is_objective(membrane, compaction):
    """A stress-free and a pre-stretched block, rigidly rotated: the Cauchy stress only
    rotates (σ_R = R σ Rᵀ), material-frame strains stay, no hourglass energy appears."""
    f, mesh, _ = build(membrane, compaction, distort=0.1, phi0=0.12 if compaction else 0.5)
    X = mesh.points
    c = X.mean(axis=0)
    # stress free: phi0 = phi_ref for the compaction law, so the reference is unloaded
    for axis, ang in (([0, 0, 1], 0.7), ([1, 1, 0], 1.9), ([0.3, -1, 0.5], np.pi)):
        R = rotation(axis, ang)
        set_positions(f, (X - c) @ R.T + c)
        assert np.abs(f.sig).max() < 1e-12 * 1000
        assert np.abs(f.fint).max() < 1e-12 * 1000
    # pre-stretched
    set_positions(f, (X - c) @ F_PATCH.T + c)
    sig0 = f.sig.copy()
    strains0 = [np.array(f.registry.read(k)) for k in
                ("strain_fiber", "strain_perpendicular", "strain_shear", "strain_thickness")]
    scale = np.abs(sig0).max()
    assert scale > 0
    for axis, ang in (([0, 0, 1], 0.7), ([1, 1, 0], 1.9), ([0.3, -1, 0.5], 2.5)):
        R = rotation(axis, ang)
        set_positions(f, (X - c) @ (R @ F_PATCH).T + c)
        np.testing.assert_allclose(f.sig, R @ sig0 @ R.T, atol=1e-11 * scale)
        assert f.ehg.max() < 1e-20 * scale
        for k, s0 in zip(("strain_fiber", "strain_perpendicular", "strain_shear",
                          "strain_thickness"), strains0):
            np.testing.assert_allclose(f.registry.read(k), s0, atol=1e-12)
        frame = f.registry.read("material_frame")
        np.testing.assert_allclose(np.einsum("mij,mkj->mik", frame, frame),
                                   np.broadcast_to(np.eye(3), frame.shape), atol=1e-12)


def test_kernel_matches_numpy_implementation():
    """The numba kernel and the vectorised numpy baseline compute the same forces and
    stresses (udncf + kit-exponential + hourglass) on a non-homogeneous deformation."""
    f, mesh, _ = build({"law": "udncf"}, {"law": "kit-exponential"}, distort=0.2,
                       hourglass=0.1)
    rng = np.random.default_rng(3)
    x = mesh.points @ F_PATCH.T + 0.03 * rng.standard_normal(mesh.points.shape)
    set_positions(f, x)
    assert f.ehg.sum() > 0          # hourglass modes are excited
    el = f.el
    udncf = f.membrane[0].kernel_row()[1]
    kit = f.compaction[0].kernel_data()[1]
    fe, sig = element_forces_numpy(x, mesh.cells, f.bbar, el.volume, el.hourglass_vectors,
                                   el.frames, el.phi0, udncf, kit, el.hg_stiffness)
    scale = np.abs(fe).max()
    np.testing.assert_allclose(f.fe, fe, atol=1e-11 * scale)
    np.testing.assert_allclose(f.sig, sig, atol=1e-11 * np.abs(sig).max())


def test_hourglass_mode_is_resisted():
    """An hourglass mode of a single element gives no uniform strain, only the
    hourglass force, with energy ½ Σ k q² (k = c_hg K V Σ|B|²)."""
    f, mesh, _ = build({"law": "linear-elastic", "youngs_modulus": E, "poisson_ratio": 0.0},
                       None, angles=(0.0, 0.0, 0.0))
    # the xy-twist hourglass of every element: u_x = δ ξη pattern per element is not
    # conforming across elements; use a global bilinear field x·y that excites it
    X = mesh.points
    delta = 1e-3
    x = X.copy()
    x[:, 2] += delta * (X[:, 0] - 1.5) * (X[:, 1] - 1.5)
    set_positions(f, x)
    assert f.ehg.sum() > 0
    # in each element the hourglass amplitude q = Σ γ_a u_a is analytic: for a unit brick
    # and u_z = δ (x − 1.5)(y − 1.5), q = δ h·(ξη)/8 · ... = δ · (1/4) · 8 / 8 = δ/4
    k = 0.05 * E * 1.0 * 1.5           # c_hg K V Σ|B̄|² with Σ|B̄|² = 3/(2 l²) = 1.5
    q = delta / 4.0
    assert f.ehg == pytest.approx(np.full(mesh.n_elements, 0.5 * k * q * q), rel=1e-6)
