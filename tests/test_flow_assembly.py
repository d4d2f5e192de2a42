"""Darcy assembly, permeability laws, solvers and the prescribed-motion provider."""

import numpy as np
import pytest

import wcm_core
from wcm_core import stack_mesh
from wcm_flow.assembly import DarcyPattern, assemble_skfem
from wcm_flow.permeability import make_law, permeability_tensors
from wcm_flow.schema import SCHEMA
from wcm_flow.solver import apply_dirichlet, make_solver


def distorted_mesh(seed=0):
    m = stack_mesh((10.0, 5.0), (6, 4), [0.5, 0.7], angles=[30.0, 90.0], elements_through=2)
    rng = np.random.default_rng(seed)
    x = m.points + 0.04 * rng.standard_normal(m.points.shape)
    return m, x


def tensors(m, k=(3e-5, 1e-5, 1e-7)):
    return np.einsum("mji,mj,mjk->mik", m.frames, np.tile(k, (m.n_elements, 1)), m.frames)


def test_compiled_assembly_equals_scikit_fem():
    m, x = distorted_mesh()
    kmu = tensors(m) / 1e-7
    a = DarcyPattern(m.cells, m.n_nodes).assemble(x, kmu, np.full(m.n_elements, 0.5))
    A = DarcyPattern(m.cells, m.n_nodes).matrix(a.data)
    B, _ = assemble_skfem(m, x, kmu, intorder=3)
    assert abs(A - B).max() <= 1e-13 * abs(B).max()
    assert abs(A @ np.ones(m.n_nodes)).max() <= 1e-13 * abs(B).max()   # constants: no flux
    assert a.volume.sum() == pytest.approx(m.volumes(x).sum(), rel=1e-13)
    np.testing.assert_allclose(a.pore_volume, 0.5 * a.volume, rtol=1e-14)


def test_two_point_gauss_is_exact_on_affine_elements():
    """For parallelepipeds the integrand is polynomial of degree ≤ 2 per direction:
    scikit-fem's default 4×4×4 rule gives the same matrix as 2×2×2."""
    m = stack_mesh((4.0, 3.0), (4, 3), [1.0], elements_through=2)
    x = m.points @ np.array([[1.0, 0.0, 0.0], [0.3, 1.0, 0.0], [0.1, -0.2, 0.5]]).T
    kmu = tensors(m)
    A, _ = assemble_skfem(m, x, kmu, intorder=3)
    B, _ = assemble_skfem(m, x, kmu, intorder=None)
    assert abs(A - B).max() <= 1e-12 * abs(B).max()


def test_gravity_load_of_hydrostatic_pressure():
    """p = ρ g·x balances gravity: A p - g = 0 in the interior (no flow)."""
    m, x = distorted_mesh(1)
    kmu = tensors(m)
    rho_g = np.array([0.0, 0.0, -1.1e-9 * 9810.0])
    pat = DarcyPattern(m.cells, m.n_nodes)
    a = pat.assemble(x, kmu, np.full(m.n_elements, 0.5), rho_g)
    g = np.bincount(m.cells.ravel(), a.gravity.ravel(), m.n_nodes)
    p = x @ rho_g
    r = pat.matrix(a.data) @ p - g
    assert abs(r).max() <= 1e-12 * abs(g).max()


@pytest.mark.parametrize("strength", ["symmetric", "evolution"])
def test_amg_cg_matches_direct(strength):
    m = stack_mesh((20.0, 5.0), (24, 8), [1.0], angles=30.0, elements_through=4)
    x = m.points
    pat = DarcyPattern(m.cells, m.n_nodes)
    indices, indptr = pat.indices.copy(), pat.indptr.copy()
    a = pat.assemble(x, tensors(m) / 1e-7, np.full(m.n_elements, 0.5))
    fixed = np.zeros(m.n_nodes, dtype=bool)
    fixed[m.region_nodes("right")] = True
    values = np.where(fixed, 0.05, 0.0)
    data, rhs = apply_dirichlet(pat, a.data, -1e-3 * a.volume, fixed, values)
    A = pat.matrix(data)
    sp = SCHEMA.fields["solver"]
    params = sp.check({"kind": "amg", "rtol": 1e-10, "strength": strength}, "solver", None)
    amg = make_solver(params)
    x_amg = amg.solve(A, rhs)
    x_dir = make_solver(sp.check({"kind": "direct"}, "solver", None)).solve(A, rhs)
    # measured 2.8e-10 (symmetric), 9.4e-11 (evolution) of max |p|
    np.testing.assert_allclose(x_amg, x_dir, rtol=0, atol=1e-9 * abs(x_dir).max())
    assert 0 < amg.stats["iterations"] <= 30
    # reuse: a slightly different matrix is solved with the same hierarchy
    x2 = amg.solve(pat.matrix(data * 1.01), rhs, x0=x_amg)
    # measured 4.3e-10 / 2.3e-11
    np.testing.assert_allclose(x2, x_dir / 1.01, rtol=0, atol=1.5e-9 * abs(x_dir).max())
    assert amg.stats["rebuilds"] == 1 and not amg.stats["rebuilt"]
    # the shared CSR pattern survives pyamg (evolution strength compacts its input in place)
    np.testing.assert_array_equal(pat.indices, indices)
    np.testing.assert_array_equal(pat.indptr, indptr)


def test_laws_and_tensor_rotation():
    phi = np.array([0.4, 0.5, 0.6])
    k1, k2, k3 = make_law("exponential").principal(phi)
    np.testing.assert_allclose(k1, 0.0278 * np.exp(-14.28 * phi))
    np.testing.assert_allclose(k2, 0.008 * np.exp(-14.28 * phi))
    np.testing.assert_allclose(k3, 0.00015 * np.exp(-12.0 * phi))
    for name in ("kozeny-carman", "gebart"):
        k = np.array(make_law(name).principal(phi))
        assert np.all(k > 0) and np.all(np.diff(k, axis=1) < 0)   # tighter: less permeable
    kc = make_law({"law": "kozeny-carman", "fiber_radius": 0.004, "k1": 0.5}).principal(0.5)
    assert kc[0] == pytest.approx(0.004**2 * 0.125 / (4 * 0.5 * 0.25))
    g1, g2, _ = make_law({"law": "gebart", "packing": "quadratic"}).principal(0.5)
    r2 = 0.0035**2
    assert g1 == pytest.approx(8 * r2 * 0.125 / (57 * 0.25))
    assert g2 == pytest.approx(16 / (9 * np.pi * np.sqrt(2)) * (np.sqrt(np.pi / 2) - 1) ** 2.5
                               * r2)
    frames = wcm_core.mesh.frames_from_angles([30.0])
    K = permeability_tensors(make_law({"law": "constant", "K1": 4.0, "K2": 1.0, "K3": 0.1}),
                             np.array([0.5]), frames)[0]
    a = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6), 0.0])
    np.testing.assert_allclose(K @ a, 4.0 * a, atol=1e-14)
    np.testing.assert_allclose(K @ [0, 0, 1.0], [0, 0, 0.1], atol=1e-14)
    np.testing.assert_allclose(K, K.T, atol=0)


def test_motion_fields_are_consistent():
    """volume_rate = d/dt ∫ N_a dv, φ = φ0 H0/h, frames stay orthonormal."""
    sc = {"time": {"end": 1.0, "step": 0.5},
          "mesh": {"size": [4.0, 2.0], "elements": [4, 2],
                   "plies": {"count": 2, "thickness": 0.5, "angle": [0.0, 45.0]}},
          "preform": {"fiber_volume_content": 0.4},
          "motion": {"closing_velocity": [[0.0, 0.1], [1.0, 0.3]]}}
    sim = wcm_core.Simulation(sc)
    pat = DarcyPattern(sim.mesh.cells, sim.mesh.n_nodes)
    one = np.tile(np.eye(3), (sim.mesh.n_elements, 1, 1))

    def nodal_volume(x):
        return pat.assemble(x, one, np.full(sim.mesh.n_elements, 0.4)).volume

    sim.step()
    r = sim.registry
    x, rate = r.read("coordinates").copy(), r.read("volume_rate").copy()
    h = 1.0 - (0.1 * 0.5 + 0.1 * 0.5**2)     # v = 0.1 + 0.2 t: ∫ v = 0.1 t + 0.1 t²
    assert x[:, 2].max() == pytest.approx(h)
    np.testing.assert_allclose(r.read("fiber_volume_content"), 0.4 / h)
    eps = 1e-6
    sim2 = wcm_core.Simulation(sc)
    sim2.step(0.5 + eps)
    dv = (nodal_volume(sim2.registry.read("coordinates")) - nodal_volume(x)) / eps
    np.testing.assert_allclose(rate, dv, rtol=1e-5)
    f = r.read("material_frame")
    np.testing.assert_allclose(np.einsum("mij,mkj->mik", f, f), one, atol=1e-14)
