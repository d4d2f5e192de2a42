"""Tangent stiffness of the forming element for the implicit integrator.

The element force is f_a = V0 P̃(F̃) B̃_a + f_a^hg with F̃ = Σ_b x_b ⊗ B̃_b linear in the
nodal positions (:mod:`wcm_forming.element`), so its exact Jacobian is

    ∂f_ai/∂x_bj = V0 Σ_JL B̃_aJ (∂P̃_iJ/∂F̃_jL) B̃_bL + Σ_m γ_ma γ_mb Σ_d k_d d_i d_j,

the second term being the hourglass springs (stiffness k_d frozen over a coupling step,
directions d the reference material axes). ∂P̃/∂F̃ (9 × 9, material and geometric part
together) is taken by central differences of the shared material point
(:func:`wcm_forming.element.material_point`) with a step of 1e-7·max(1, |F̃|):
18 material evaluations per element, truncation ~1e-14 relative for the smooth laws,
round-off ~1e-9 relative; the Newton iteration then converges quadratically to that
level. At a kink of a law (udncf fibers at zero strain, where the tension and
compression moduli differ) the central difference averages both branches.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from wcm_core import sparse_fast

from .element import deformation_measures, material_point


@njit(cache=True, error_model="numpy", inline="always")
def _pk1(k, phi0e, f, mem_kind, mem_row, comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m,
         out):
    """P̃ = F̃ S̃(C̃) into out (9,), row-major (i, J); F̃ given row-major in f (9,)."""
    J, caa, cpp, cnn, cap, can, cpn = deformation_measures(f[0], f[1], f[2], f[3], f[4],
                                                           f[5], f[6], f[7], f[8])
    r = material_point(k, phi0e, J, caa, cpp, cnn, cap, can, cpn, mem_kind, mem_row,
                       comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m)
    s11, s22, s33, s12, s13, s23 = r[0], r[1], r[2], r[3], r[4], r[5]
    for i in range(3):
        a, b, c = f[3 * i], f[3 * i + 1], f[3 * i + 2]
        out[3 * i] = a * s11 + b * s12 + c * s13
        out[3 * i + 1] = a * s12 + b * s22 + c * s23
        out[3 * i + 2] = a * s13 + b * s23 + c * s33


@njit(parallel=True, cache=True, error_model="numpy")
def element_stiffness(x, cells, bmat, vol, gamma, frames, mat, phi0, mem_kind, mem_row,
                      comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m, hg_coef, hg_k, ke):
    """Element tangents ke (m, 24, 24), rows/columns (node a, component i) → 3a + i.

    ``hg_k`` (m, 3) holds the frozen hourglass stiffnesses k_d (see
    :func:`wcm_forming.element.element_point`).
    """
    for e in prange(cells.shape[0]):
        f = np.zeros(9)
        for a in range(8):
            n = cells[e, a]
            for i in range(3):
                for J in range(3):
                    f[3 * i + J] += x[n, i] * bmat[e, a, J]
        k = mat[e]
        scale = 0.0
        for c in range(9):
            scale = max(scale, abs(f[c]))
        h = 1e-7 * max(1.0, scale)
        dP = np.zeros((9, 9))          # dP[iJ, jL]
        pp = np.zeros(9)
        pm = np.zeros(9)
        for c in range(9):
            fc = f[c]
            f[c] = fc + h
            _pk1(k, phi0[e], f, mem_kind, mem_row, comp_kind, comp_row, tab_ptr, tab_x,
                 tab_y, tab_m, pp)
            f[c] = fc - h
            _pk1(k, phi0[e], f, mem_kind, mem_row, comp_kind, comp_row, tab_ptr, tab_x,
                 tab_y, tab_m, pm)
            f[c] = fc
            for r in range(9):
                dP[r, c] = (pp[r] - pm[r]) / (2.0 * h)
        v0 = vol[e]
        # W[iJ, b j] = Σ_L dP[iJ, jL] B̃_bL
        W = np.zeros((9, 24))
        for r in range(9):
            for b in range(8):
                for j in range(3):
                    s = 0.0
                    for L in range(3):
                        s += dP[r, 3 * j + L] * bmat[e, b, L]
                    W[r, 3 * b + j] = s
        for a in range(8):
            for i in range(3):
                for col in range(24):
                    s = 0.0
                    for J in range(3):
                        s += bmat[e, a, J] * W[3 * i + J, col]
                    ke[e, 3 * a + i, col] = v0 * s
        if hg_coef > 0.0:
            # Σ_d k_d d⊗d, d the reference material axes (rows of frames[e])
            D = np.zeros((3, 3))
            for d in range(3):
                kd = hg_k[e, d]
                for i in range(3):
                    for j in range(3):
                        D[i, j] += kd * frames[e, d, i] * frames[e, d, j]
            for a in range(8):
                for b in range(8):
                    g = 0.0
                    for m in range(4):
                        g += gamma[e, m, a] * gamma[e, m, b]
                    for i in range(3):
                        for j in range(3):
                            ke[e, 3 * a + i, 3 * b + j] += g * D[i, j]


class StiffnessPattern:
    """Fixed sparsity of the global 3n × 3n tangent and the map from element entries.

    ``matrix(ke)`` sums the element tangents into a CSR matrix with the sorted, fixed
    pattern (the pattern of a hex mesh never changes; only the values do). The pattern
    is built from the node graph (64 node pairs per element) and expanded to 3 × 3
    blocks by index arithmetic: the row of dof 3a + i starts at 9·ptr[a] + 3·i·deg(a),
    ptr and deg the node graph's CSR row start and row length (a unique over all 576
    dof pairs per element took half the set-up of a 100k-element scene).
    """

    def __init__(self, cells, n_nodes):
        m = len(cells)
        nn = np.int64(n_nodes)
        rows = np.repeat(cells.astype(np.int64), 8, axis=1)            # (m, 64): node a
        cols = np.tile(cells.astype(np.int64), (1, 8))                 # node b
        uniq, inv = np.unique((rows * nn + cols).ravel(), return_inverse=True)
        r, c = np.divmod(uniq, nn)
        ptr = np.searchsorted(r, np.arange(n_nodes + 1)).astype(np.int64)
        deg = np.diff(ptr)
        npairs = len(uniq)
        self.n = 3 * n_nodes
        self.nnz = 9 * npairs
        # element entry (e, a, i, b, j) → 9 ptr[a] + 3 i deg[a] + 3 (pair − ptr[a]) + j
        na = rows.ravel()
        base = (9 * ptr[na] + 3 * (inv.ravel() - ptr[na])).reshape(m, 8, 1, 8, 1)
        step_i = (3 * deg[na]).reshape(m, 8, 1, 8, 1)
        i3 = np.arange(3).reshape(1, 1, 3, 1, 1)
        j3 = np.arange(3).reshape(1, 1, 1, 1, 3)
        self.inverse = (base + i3 * step_i + j3).reshape(-1)
        start = 9 * ptr[:-1, None] + 3 * np.arange(3)[None, :] * deg[:, None]
        self.indptr = np.append(start.ravel(), self.nnz).astype(np.int64)
        # columns: row (a, i) holds 3 c + j for the pairs (a, c) of node a, i = 0, 1, 2
        expanded = (3 * c[:, None] + np.arange(3)).ravel()
        owner = np.repeat(np.arange(n_nodes), 9 * deg)
        t = (np.arange(self.nnz) - 9 * ptr[owner]) % (3 * deg[owner])
        self.indices = expanded[3 * ptr[owner] + t]
        # position of each node's 3 × 3 diagonal block in data (contact springs)
        d = np.searchsorted(uniq, np.arange(nn) * nn + np.arange(nn)) - ptr[:-1]
        self.block = (9 * ptr[:-1, None, None] + 3 * d[:, None, None]
                      + 3 * np.arange(3)[None, :, None] * deg[:, None, None]
                      + np.arange(3)[None, None, :])

    def data(self, ke):
        return np.bincount(self.inverse, weights=ke.ravel(), minlength=self.nnz)

    def matrix(self, data):
        if getattr(self, "_csr_index", None) is None:   # scipy's index dtype, once
            self._csr_index = (sparse_fast.index_array(self.indices),
                               sparse_fast.index_array(self.indptr))
        return sparse_fast.csr(data, *self._csr_index, (self.n, self.n))
