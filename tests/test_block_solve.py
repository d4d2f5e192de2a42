"""The block-preconditioned GMRES of the monolithic scheme keeps its AMG hierarchies.

Above ``newton.direct_max_dofs`` the coupled u–p Jacobian is solved by GMRES with the block
lower-triangular AMG preconditioner (:class:`wcm_coupling.block_solve.BlockSolver`); its
two hierarchies are built once and reused over Newton iterations and coupling steps while
the iterations stay flat, and the Newton answer is the direct one to the Krylov/Newton
tolerance.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from wcm_core import Simulation
from wcm_core.linalg import rigid_modes
from wcm_coupling.block_solve import BlockSolver
from wcm_coupling.cases import squeeze_strip_scene
from wcm_coupling.monolithic import MonolithicCoupling


def strip(limit):
    sc = squeeze_strip_scene("blocked", nx=32, end=0.1, dt=0.05)
    sc["mesh"]["elements"] = [32, 8]
    sc["mesh"]["size"] = [100.0, 25.0]
    sc["forming"] = {"integrator": "implicit"}
    sc["coupling"] = {"scheme": "monolithic", "newton": {"direct_max_dofs": limit}}
    return sc


def run(scene, reuse=True):
    MonolithicCoupling.reuse_block_hierarchy = reuse
    try:
        sim = Simulation(scene)
        while not sim.done:
            sim.step()
        res = sim.finish()
    finally:
        MonolithicCoupling.reuse_block_hierarchy = True
    return (np.asarray(sim.registry.read("pressure")),
            np.asarray(sim.registry.read("displacement")), res.summary["coupling"])


def test_hierarchy_is_built_once_and_the_answer_is_the_direct_one():
    pd, ud, cd = run(strip(10**9))
    pg, ug, cg = run(strip(1))
    pf, uf, cf = run(strip(1), reuse=False)
    print(f"Newton {cg['iterations']} (direct {cd['iterations']}), GMRES {cg['krylov_iterations']}"
          f" reused / {cf['krylov_iterations']} fresh, builds {cg['amg_builds']} / "
          f"{cf['amg_builds']}, max |dp|/|p| {np.abs(pg - pd).max() / np.abs(pd).max():.1e}")
    assert cg["iterations"] >= 3                   # several Newton iterations ...
    assert cg["amg_builds"] == 1                   # ... on one hierarchy
    assert cf["amg_builds"] == cf["iterations"]    # the old path: one per iteration
    assert cg["max_krylov_iterations"] <= 2 * cf["max_krylov_iterations"]
    assert np.abs(pg - pd).max() < 1e-8 * np.abs(pd).max()
    assert np.abs(ug - ud).max() < 1e-8 * np.abs(ud).max()


def laplace_system(n, c):
    """A small coupled system with the monolithic block structure; c scales K's diagonal."""
    m = int(round(n ** 0.5))
    L1 = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(m, m))
    L = (sp.kron(L1, sp.eye(m)) + sp.kron(sp.eye(m), L1)).tocsr()
    K = (sp.kron(L, sp.eye(3)) + c * sp.eye(3 * m * m)).tocsr()
    G = sp.kron(sp.eye(m * m), np.ones((3, 1))).tocsr() * 0.1
    Gt = G.T.tocsr()
    A = (L + 0.01 * sp.eye(m * m)).tocsr()
    J = sp.bmat([[K, -G], [Gt, A]], format="csr")
    return K, G, Gt, A, J


def test_a_changed_matrix_reuses_then_rebuilds_when_iterations_grow():
    g = np.arange(20.0)
    x = np.column_stack([np.repeat(g, 20), np.tile(g, 20), np.zeros(400)])
    modes = lambda: rigid_modes(x)  # noqa: E731
    bs = BlockSolver(1e-10)
    for c in (1.0, 1.01, 1.02):          # near-equal matrices: one hierarchy
        K, G, Gt, A, J = laplace_system(400, c)
        rhs = np.ones(J.shape[0])
        sol, _ = bs.solve(K, G, Gt, A, J, rhs, modes)
        assert np.linalg.norm(J @ sol - rhs) <= 10 * 1e-10 * np.linalg.norm(rhs)
    assert bs.stats["builds"] == 1 and bs.stats["solves"] == 3
    first = bs.stats["iterations"]
    # half the skeleton 100x stiffer: the kept coarse levels no longer fit, the iterations
    # grow beyond rebuild_factor x the first count, the next solve builds afresh
    D = sp.diags(np.sqrt(np.where(np.arange(K.shape[0]) < K.shape[0] // 2, 1.0, 100.0)))
    K2 = (D @ K @ D).tocsr()
    J2 = sp.bmat([[K2, -G], [Gt, A]], format="csr")
    _, stale = bs.solve(K2, G, Gt, A, J2, rhs, modes)
    assert stale > bs.factor * first and bs.stats["builds"] == 1
    sol, again = bs.solve(K2, G, Gt, A, J2, rhs, modes)
    assert bs.stats["builds"] == 2 and again <= bs.factor * first
    assert np.linalg.norm(J2 @ sol - rhs) <= 10 * 1e-10 * np.linalg.norm(rhs)


def test_gmres_reaches_the_true_residual_and_stops_at_its_roundoff_floor():
    import scipy.sparse.linalg as spla

    from wcm_core.krylov import gmres

    n = 400
    A = sp.diags([-1.0, 2.05, -0.8], [-1, 0, 1], shape=(n, n), format="csr")
    b = np.linspace(1.0, 2.0, n)
    d = 1.0 / A.diagonal()
    x, its, rel = gmres(A, b, lambda r: d * r, 1e-10, restart=20, maxiter=2000)
    assert rel <= 1e-10 and np.linalg.norm(b - A @ x) <= 1e-10 * np.linalg.norm(b)
    # a target below round-off: an exact preconditioner converges in a few iterations,
    # then the floor stops the iteration (scipy's gmres restarts up to maxiter there)
    lu = spla.splu(A.tocsc())
    x, its, rel = gmres(A, b, lu.solve, 1e-20, restart=20, maxiter=2000)
    assert its <= 10 and rel <= 1e-14
