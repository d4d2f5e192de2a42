"""The optimised paths of the coupling equal the algorithms they replace to round-off.

- IQN-ILS: QR updating (qr_insert) and downdating (qr_delete) against a fresh QR per
  dropped column and ``lstsq`` (the accelerator before issue 14's rewrite);
- the coupled Jacobian on a cached pattern against slicing and ``bmat``;
- the compiled element integrals and the cached COO patterns against numpy/scipy.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from wcm_core import Simulation, hexgeom
from wcm_coupling import blocks, fluid_force
from wcm_coupling.accelerators import relaxations
from wcm_coupling.cases import column_nodes, terzaghi_scene
from wcm_coupling.monolithic import MonolithicCoupling
from wcm_coupling.patterns import BlockPattern, CooPattern


class ReferenceIQNILS:
    """IQN-ILS as it was: a QR per filter pass, one dropped column per pass, lstsq."""

    def __init__(self, reuse=8, max_columns=50, eps=1e-10, omega=0.1):
        self.reuse, self.max_columns, self.eps, self.omega = reuse, max_columns, eps, omega
        self.steps, self.V, self.W, self.r_old, self.xt_old = [], [], [], None, None
        self.dropped = 0

    def start_step(self):
        if self.V:
            self.steps.append((np.array(self.V).T, np.array(self.W).T))
        self.steps = self.steps[-self.reuse:] if self.reuse else []
        self.V, self.W, self.r_old, self.xt_old = [], [], None, None

    def update(self, x, xt):
        r = xt - x
        if self.r_old is not None:
            self.V.insert(0, r - self.r_old)
            self.W.insert(0, xt - self.xt_old)
        self.r_old, self.xt_old = r.copy(), xt.copy()
        cv = list(self.V) + [c for V, _ in reversed(self.steps) for c in V.T]
        cw = list(self.W) + [c for _, W in reversed(self.steps) for c in W.T]
        m = min(len(cv), self.max_columns, len(r))
        if m == 0:
            return x + self.omega * r
        V, W = np.array(cv[:m]).T, np.array(cw[:m]).T
        while V.shape[1] > 1:
            _, R = np.linalg.qr(V)
            bad = np.flatnonzero(np.abs(np.diag(R)) < self.eps * np.linalg.norm(R))
            if not bad.size:
                break
            keep = np.ones(V.shape[1], dtype=bool)
            keep[bad[0]] = False
            V, W = V[:, keep], W[:, keep]
            self.dropped += 1
        alpha, *_ = np.linalg.lstsq(V, -r, rcond=None)
        return xt + W @ alpha


def _affine_steps(n, steps, seed, max_columns=50, reuse=8, rank=6):
    """Iterates of both accelerators on x = A x + b_k over several coupling steps, A of
    rank ``rank`` and b_k in its range: the iterates stay in a ``rank``-dimensional
    subspace, so the reused columns become dependent and the filter drops them."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    lam = np.zeros(n)
    new = relaxations.get("iqn-ils")({"max_columns": max_columns, "reuse": reuse})
    ref = ReferenceIQNILS(reuse=reuse, max_columns=max_columns)
    worst, count = 0.0, 0
    for _ in range(steps):
        b = Q[:, :rank] @ rng.normal(size=rank)
        lam[:rank] = rng.uniform(-3.0, 0.3, rank)
        A = Q @ np.diag(lam) @ Q.T
        new.start_step()
        ref.start_step()
        x = np.zeros(n)
        for _ in range(3 * rank):
            xt = A @ x + b
            if np.linalg.norm(xt - x) < 1e-8 * np.linalg.norm(xt):
                break
            a, c = new.update(x, xt), ref.update(x, xt)
            worst = max(worst, float(np.abs(a - c).max() / max(np.abs(c).max(), 1e-300)))
            count += 1
            x = c
    return worst, ref.dropped, count


@pytest.mark.parametrize("n, max_columns, rank", [(12, 50, 6), (8, 50, 4), (12, 8, 6)])
def test_iqn_ils_qr_updates_equal_the_refactoring_filter(n, max_columns, rank):
    worst, dropped, count = _affine_steps(n, 6, seed=n, max_columns=max_columns, rank=rank)
    assert dropped > 0          # the filter was exercised
    # (on histories whose columns are round-off, both choices are equally valid and not
    # equal: docs/performance.md)
    assert worst < 1e-10, (worst, dropped, count)


def test_cached_coo_pattern_equals_scipy():
    rng = np.random.default_rng(0)
    r, c, v = rng.integers(0, 9, 200), rng.integers(0, 7, 200), rng.normal(size=200)
    a = CooPattern(r, c, (9, 7)).matrix(v)
    b = sp.csr_matrix((v, (r, c)), shape=(9, 7))
    assert abs(a - b).max() < 1e-14
    assert np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)


def test_block_pattern_equals_bmat_of_the_slices():
    rng = np.random.default_rng(1)
    K = sp.random(15, 15, 0.3, random_state=1, format="csr") + sp.identity(15)
    G = sp.random(15, 5, 0.4, random_state=2, format="csr")
    Gt = sp.random(5, 15, 0.4, random_state=3, format="csr")
    A = sp.random(5, 5, 0.5, random_state=4, format="csr")
    fu, fp = np.sort(rng.choice(15, 11, replace=False)), np.array([0, 2, 3])
    pat = BlockPattern()
    for scale in (1.0, 3.0):      # the second call reuses the maps
        data = pat.assemble(scale * K, G, Gt, A, fu, fp)
        J = sp.bmat([[scale * K[fu][:, fu], -G[fu][:, fp]], [Gt[fp][:, fu], A[fp][:, fp]]])
        assert np.abs(pat.matrix(data).toarray() - J.toarray()).max() == 0.0


def test_compiled_element_integrals_equal_numpy():
    rng = np.random.default_rng(2)
    x = hexgeom.CORNERS[None] * np.array([1.0, 2.0, 0.5]) + 0.1 * rng.normal(size=(6, 8, 3))
    g, det = fluid_force.volume_gauss(x)
    J = np.einsum("mai,qaj->mqij", x, fluid_force._DN)
    g0 = np.einsum("qaj,mqji->mqai", fluid_force._DN, np.linalg.inv(J))
    assert np.abs(g - g0).max() < 1e-13 and np.abs(det - np.linalg.det(J)).max() < 1e-13
    ge, vea = blocks.element_volume_gradients(x.reshape(-1, 3), np.arange(48).reshape(6, 8))
    ge0 = np.einsum("qa,mq,mqbi->mabi", fluid_force.N_GAUSS, np.linalg.det(J), g0)
    assert np.abs(ge - ge0).max() < 1e-13
    assert np.abs(vea - np.linalg.det(J) @ fluid_force.N_GAUSS).max() < 1e-13


def _monolithic_column(monkeypatch, cached):
    monkeypatch.setattr(MonolithicCoupling, "cached_pattern", cached)
    s = terzaghi_scene(scheme="monolithic", nz=8, dt=0.2, end=1.0)
    s["forming"] = {"integrator": "implicit"}
    sim = Simulation(s)
    col, _ = column_nodes(sim.mesh)
    while not sim.done:
        sim.step()
    p = np.asarray(sim.registry.read("pressure"))[col].copy()
    u = np.asarray(sim.registry.read("displacement"))[col, 2].copy()
    return p, u, sim.finish().summary["coupling"]["iterations"]


def test_monolithic_cached_pattern_equals_the_sliced_assembly(monkeypatch):
    p1, u1, k1 = _monolithic_column(monkeypatch, True)
    p0, u0, k0 = _monolithic_column(monkeypatch, False)
    assert k1 == k0
    # Newton converged to rtol 1e-8 either way; the two corrections differ by round-off
    assert np.abs(p1 - p0).max() < 1e-9 * np.abs(p0).max()
    assert np.abs(u1 - u0).max() < 1e-9 * np.abs(u0).max()


def test_compiled_element_volumes_equal_hexgeom():
    from wcm_flow.element_volumes import volumes

    rng = np.random.default_rng(3)
    x = hexgeom.CORNERS[None] * np.array([1.0, 2.0, 0.5]) + 0.1 * rng.normal(size=(6, 8, 3))
    pts, cells = x.reshape(-1, 3), np.arange(48).reshape(6, 8)
    assert np.abs(volumes(pts, cells) - hexgeom.volumes(pts, cells)).max() < 1e-14


def test_direct_pressure_solve_on_the_cached_free_block_equals_slicing():
    from wcm_flow.solver import DirectSolver

    n = 30
    A = (sp.random(n, n, 0.2, random_state=5) + 10 * sp.identity(n)).tocsr()
    free = np.ones(n, dtype=bool)
    free[[0, 7, 19]] = False
    b = np.arange(n, dtype=float)
    s = DirectSolver({})
    for scale in (1.0, 2.0):    # the second solve reuses the map
        x = s.solve(scale * A, b, free=free)
        idx = np.flatnonzero(free)
        ref = b / (scale * A).diagonal()
        ref[idx] = np.linalg.solve((scale * A)[idx][:, idx].toarray(), b[idx])
        assert np.abs(x - ref).max() < 1e-12 * np.abs(ref).max()
