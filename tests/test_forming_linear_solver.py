"""The implicit forming's linear solvers: the reused AMG hierarchy and its rebuild rule,
rigid modes per body, the direct solvers, and the error for a missing optional solver."""

import numpy as np
import pytest
import scipy.sparse as sp

from wcm_core.errors import SceneError
from wcm_core.linalg import ReusedAMG
from wcm_forming.linear_solver import (
    AMG_DEFAULTS,
    FormingSolver,
    body_labels,
    body_rigid_modes,
    pardiso_available,
)


def laplace3d(m, kz=1.0):
    """7-point Laplacian on m³ nodes with z-coupling kz (anisotropy), Dirichlet around."""
    t = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(m, m))
    i = sp.identity(m)
    return (sp.kron(sp.kron(t, i), i) + sp.kron(sp.kron(i, t), i)
            + kz * sp.kron(sp.kron(i, i), t)).tocsr()


def params(solver, **amg):
    return {"solver": solver, "direct_max_dofs": None, "krylov_rtol": 1e-10,
            "amg": {**AMG_DEFAULTS, **amg}}


def test_hierarchy_is_reused_for_nearby_matrices_and_rebuilt_when_iterations_grow():
    A = laplace3d(14)
    b = np.ones(A.shape[0])
    amg = ReusedAMG(1e-10, rebuild_factor=1.5)
    its = []
    for s in (1.0, 1.02, 0.98, 1.01):            # a Newton sequence: small changes
        x, k = amg.solve(A * s + sp.identity(A.shape[0]) * 1e-3 * s, b)
        its.append(k)
        assert np.linalg.norm((A * s + sp.identity(A.shape[0]) * 1e-3 * s) @ x - b) \
            <= 1e-9 * np.linalg.norm(b)
    assert amg.stats["builds"] == 1                # reused throughout
    # a very different matrix (strong z anisotropy): the stale hierarchy needs more than
    # 1.5x the iterations, so the next solve builds a new one
    B = laplace3d(14, kz=1e3)
    x1, k1 = amg.solve(B, b)
    assert k1 > 1.5 * its[0]
    x2, k2 = amg.solve(B, b)
    assert amg.stats["builds"] == 2 and k2 < k1
    assert np.linalg.norm(B @ x2 - b) <= 1e-9 * np.linalg.norm(b)


def test_single_precision_hierarchy_keeps_double_precision_answer_and_iterations():
    A = laplace3d(12, kz=10.0)
    b = np.linspace(1.0, 2.0, A.shape[0])
    xd, kd = ReusedAMG(1e-10, single=False).solve(A, b)
    xs, ks = ReusedAMG(1e-10, single=True).solve(A, b)
    assert np.linalg.norm(A @ xs - b) <= 1e-10 * np.linalg.norm(b)
    assert abs(ks - kd) <= 2
    assert np.abs(xs - xd).max() <= 1e-8 * np.abs(xd).max()


def test_nonsymmetric_matrix_goes_to_gmres():
    A = laplace3d(10)
    C = A + sp.diags([0.3], [1], shape=A.shape)    # a convection-like skew part
    b = np.ones(A.shape[0])
    x, k = ReusedAMG(1e-10).solve(C.tocsr(), b)
    assert k > 0 and np.linalg.norm(C @ x - b) <= 1e-9 * np.linalg.norm(b)


def test_rigid_modes_per_body():
    # two hexahedra that share no node, and two that share a face
    apart = np.array([[0, 1, 2, 3, 4, 5, 6, 7], [8, 9, 10, 11, 12, 13, 14, 15]])
    joined = np.array([[0, 1, 2, 3, 4, 5, 6, 7], [4, 5, 6, 7, 8, 9, 10, 11]])
    lab = body_labels(apart, 16)
    assert len(set(lab[:8])) == 1 and len(set(lab[8:])) == 1 and lab[0] != lab[8]
    assert body_labels(joined, 12).max() == 0
    x = np.random.default_rng(0).normal(size=(16, 3))
    B = body_rigid_modes(x, lab)
    assert B.shape == (48, 12)
    # each mode moves one body only, and a rotation mode is a rigid motion of it
    assert np.all(B[24:, :6] == 0.0) and np.all(B[:24, 6:] == 0.0)
    u = B[:24, 3].reshape(8, 3)
    d = x[:8, None, :] - x[None, :8, :]
    du = u[:, None, :] - u[None, :, :]
    assert np.abs(np.einsum("ijk,ijk->ij", d, du)).max() < 1e-12   # no stretch


def test_direct_and_amg_agree_and_auto_switches_by_size():
    A = laplace3d(12) + sp.identity(12 ** 3) * 1e-2
    b = np.ones(A.shape[0])
    xd = FormingSolver(params("superlu")).solve(A, b)
    s = FormingSolver(params("amg"))
    xa = s.solve(A, b)
    assert np.abs(xa - xd).max() <= 1e-8 * np.abs(xd).max()
    assert s.stats["krylov_iterations"] > 0 and s.stats["amg_builds"] == 1
    auto = FormingSolver({**params("auto"), "direct_max_dofs": 1000})
    assert auto.uses_amg(A.shape[0]) and not auto.uses_amg(999)


@pytest.mark.skipif(pardiso_available(), reason="pypardiso is installed here")
def test_pardiso_without_the_extra_is_a_scene_error():
    with pytest.raises(SceneError, match="pypardiso"):
        FormingSolver(params("pardiso"))


@pytest.mark.skipif(not pardiso_available(), reason="the optional pypardiso is absent")
def test_pardiso_gives_the_superlu_answer():
    A = laplace3d(10) + sp.diags([0.2], [3], shape=(1000, 1000))
    b = np.ones(1000)
    xs = FormingSolver(params("superlu")).solve(A.tocsr(), b)
    xp = FormingSolver(params("pardiso")).solve(A.tocsr(), b)
    assert np.abs(xp - xs).max() <= 1e-10 * np.abs(xs).max()   # measured 1.8e-11


def test_stiffness_pattern_assembles_like_a_dense_sum():
    """The node-graph pattern (index arithmetic) puts every element entry where a dense
    sum over elements puts it, and the diagonal blocks where the contact springs go."""
    from wcm_forming.stiffness import StiffnessPattern

    nx = 3
    idx = np.arange(3 * (nx + 1) ** 2).reshape(3, nx + 1, nx + 1)
    cells = np.array([[idx[k, j, i], idx[k, j, i + 1], idx[k, j + 1, i + 1], idx[k, j + 1, i],
                       idx[k + 1, j, i], idx[k + 1, j, i + 1], idx[k + 1, j + 1, i + 1],
                       idx[k + 1, j + 1, i]]
                      for k in range(2) for j in range(nx) for i in range(nx)])
    nn = idx.size
    ke = np.random.default_rng(3).normal(size=(len(cells), 24, 24))
    dense = np.zeros((3 * nn, 3 * nn))
    for e, c in enumerate(cells):
        dofs = (3 * c[:, None] + np.arange(3)).ravel()
        dense[np.ix_(dofs, dofs)] += ke[e]
    pat = StiffnessPattern(cells, nn)
    data = pat.data(ke)
    assert np.abs(pat.matrix(data).toarray() - dense).max() < 1e-12
    blocks = data[pat.block]                          # (nn, 3, 3)
    for a in (0, 7, nn - 1):
        assert np.allclose(blocks[a], dense[3 * a:3 * a + 3, 3 * a:3 * a + 3])


def test_pruned_roundoff_entries_leave_the_answer_and_the_iterations():
    from wcm_core.prune import prune_roundoff

    A = laplace3d(12, kz=10.0)
    rng = np.random.default_rng(3)
    # round-off entries on a wider pattern (as an assembled 3 x 3 block pattern has)
    E = sp.random(A.shape[0], A.shape[0], density=2e-3, random_state=rng) * 1e-15
    Ar = (A + E + E.T).tocsr()
    P = prune_roundoff(Ar)
    assert P.nnz == A.nnz and abs(P - A).max() <= 1e-14
    assert prune_roundoff(Ar, tol=0.6).nnz == A.shape[0]      # off-diagonals are 1/2 and
    b = np.linspace(1.0, 2.0, A.shape[0])                     # 10/20 of √(a_ii a_jj)
    x0, k0 = ReusedAMG(1e-10, prune=0.0).solve(Ar, b)
    x1, k1 = ReusedAMG(1e-10).solve(Ar, b)
    # (with theta = 0 every stored entry is a strong connection: round-off entries join
    # aggregates across the pattern, and the unpruned hierarchy needs more iterations)
    assert k1 <= k0 + 1
    assert np.linalg.norm(Ar @ x1 - b) <= 1e-10 * np.linalg.norm(b)
    assert np.abs(x1 - x0).max() <= 1e-8 * np.abs(x0).max()


def test_dropping_weak_couplings_from_the_hierarchy_keeps_the_answer_and_helps_thin_layers():
    # layers coupled 1e-4 as weakly as in plane: theta = 0 aggregates across the layers
    # (24 CG iterations); the hierarchy on the matrix without the weak couplings (their
    # magnitude on the diagonal) solves each layer's 2D problem well (8 measured)
    A = laplace3d(16, kz=1e-4)
    b = np.linspace(1.0, 2.0, A.shape[0])
    x0, k0 = ReusedAMG(1e-10, drop=0.0).solve(A, b)
    amg = ReusedAMG(1e-10, drop=1e-3)
    x1, k1 = amg.solve(A, b)
    assert amg.ml.levels[0].A.nnz < A.nnz               # the hierarchy's matrix is sparser
    assert k1 < 0.5 * k0
    assert np.linalg.norm(A @ x1 - b) <= 1e-10 * np.linalg.norm(b)   # CG on the full A
    assert np.abs(x1 - x0).max() <= 1e-8 * np.abs(x0).max()
    # an isotropic matrix has nothing below the tolerance: the same hierarchy
    B = laplace3d(12)
    assert ReusedAMG(1e-10, drop=1e-3).solve(B, b[:B.shape[0]])[1] == \
        ReusedAMG(1e-10).solve(B, b[:B.shape[0]])[1]


def _anisotropic_laplacian(nx, ny, nz, strong):
    """7-point Laplacian on an nx × ny × nz grid, x couplings ``strong`` times the others
    (the fibre direction of a ply stack), Dirichlet on all sides."""
    def t(n):
        return sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))

    ex, ey, ez = sp.eye(nx), sp.eye(ny), sp.eye(nz)
    return (strong * sp.kron(sp.kron(ez, ey), t(nx)) + sp.kron(sp.kron(ez, t(ny)), ex)
            + sp.kron(sp.kron(t(nz), ey), ex)).tocsr()


def test_line_smoother_finds_the_strong_lines_and_cuts_the_iterations():
    import scipy.sparse.linalg as spla

    from wcm_core.line_smoother import LineSmoother

    nx, ny, nz = 24, 24, 4
    A = _anisotropic_laplacian(nx, ny, nz, 1e3)
    # every grid line along x is one line of the smoother
    assert LineSmoother(A, theta=0.4).n_lines == ny * nz
    b = np.random.default_rng(3).standard_normal(A.shape[0])
    ref = spla.spsolve(A.tocsc(), b)
    its = {}
    for smoother in ("gauss_seidel", "line_gauss_seidel"):
        amg = ReusedAMG(1e-10, smoother=smoother, max_coarse=10, smooth=False)
        x, its[smoother] = amg.solve(A, b)
        assert np.abs(x - ref).max() <= 1e-8 * np.abs(ref).max()
    assert its["line_gauss_seidel"] <= 0.5 * its["gauss_seidel"], its
    # a swapped matrix (hierarchy reused) gets the line factors of the new matrix
    A2 = _anisotropic_laplacian(nx, ny, nz, 1.2e3)
    x2, _ = amg.solve(A2, b)
    assert amg.stats["builds"] == 1
    assert np.abs(x2 - spla.spsolve(A2.tocsc(), b)).max() <= 1e-8 * np.abs(ref).max()
