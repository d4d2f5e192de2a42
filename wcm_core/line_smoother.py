"""Line Gauss–Seidel: a smoother for matrices with strongly coupled lines of unknowns.

On the dry ply stacks the fibre-direction displacement couples along the fibre ~10⁴×
more strongly than across it (E₁ against the shear moduli). Point Gauss–Seidel then
smooths the error along the fibres only, and an aggregation-based coarse level, whose
aggregates are not lines, does not remove what is left (on the large compaction scene a
V-cycle with the coarse correction removed needed 85 instead of 78 CG iterations,
docs/performance.md). Relaxing whole lines at once — every unknown of a line updated by
one tridiagonal solve — removes those errors (Trottenberg, Oosterlee and Schüller 2001,
"Multigrid", §5.1: line relaxation in the direction of strong coupling).

The lines are found algebraically: unknown i and its most strongly, negatively coupled
neighbour j (−a_ij ≥ ``theta`` · √(a_ii a_jj)) are linked when each is one of the other's
two strongest such neighbours; the links form chains (every unknown has at most two),
each chain is a line. No mesh or coordinates are needed; unknowns without a strong
partner are lines of one (point Gauss–Seidel).

>>> import numpy as np, scipy.sparse as sp
>>> n = 50                                    # anisotropic 2D Laplacian, strong in x
>>> T = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
>>> A = (sp.kron(sp.eye(n), T) * 1e3 + sp.kron(T, sp.eye(n))).tocsr()
>>> s = LineSmoother(A)
>>> int(s.n_lines)                            # the n rows of the grid
50
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp


@numba.njit(cache=True)
def _best_two(indptr, indices, data, diag, theta):
    """The two most strongly negatively coupled neighbours of every row (−1: none)."""
    n = len(indptr) - 1
    best = -np.ones((n, 2), np.int64)
    for i in range(n):
        s1 = s2 = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if j == i or diag[i] <= 0.0 or diag[j] <= 0.0:
                continue
            s = -data[k] / np.sqrt(diag[i] * diag[j])
            if s < theta:
                continue
            if s > s1:
                s2, best[i, 1] = s1, best[i, 0]
                s1, best[i, 0] = s, j
            elif s > s2:
                s2, best[i, 1] = s, j
    return best


@numba.njit(cache=True)
def _chains(best):
    """Mutual links → chains; returns (order, ptr): the unknowns of line k are
    order[ptr[k]:ptr[k+1]], in chain order."""
    n = best.shape[0]
    nb = -np.ones((n, 2), np.int64)          # the (at most two) mutual links of each row
    for i in range(n):
        for a in range(2):
            j = best[i, a]
            if j < 0 or j < i:
                continue
            if best[j, 0] == i or best[j, 1] == i:
                if nb[i, 1] < 0 and nb[j, 1] < 0:     # both have a free slot
                    nb[i, 0 if nb[i, 0] < 0 else 1] = j
                    nb[j, 0 if nb[j, 0] < 0 else 1] = i
    seen = np.zeros(n, np.bool_)
    order = np.empty(n, np.int64)
    ptr = [0]
    q = 0
    for start in range(n):
        if seen[start]:
            continue
        # walk to one end of the chain (a cycle is cut where the walk returns)
        end, prev = start, -1
        while True:
            nxt = nb[end, 0] if nb[end, 0] != prev else nb[end, 1]
            if nxt < 0 or nxt == start:
                break
            prev, end = end, nxt
        cur, prev = end, -1
        while cur >= 0 and not seen[cur]:
            seen[cur] = True
            order[q] = cur
            q += 1
            nxt = nb[cur, 0] if nb[cur, 0] != prev else nb[cur, 1]
            prev, cur = cur, nxt
        ptr.append(q)
    return order, np.array(ptr, np.int64)


@numba.njit(cache=True)
def _factor(indptr, indices, data, order, ptr, pos):
    """Tridiagonal part of every line (in chain order), LDLᵀ-free Thomas factors:
    sub/super diagonals and the modified pivots."""
    n = len(order)
    lo = np.zeros(n)        # a(k, k-1) within the line
    up = np.zeros(n)        # a(k, k+1)
    piv = np.zeros(n)
    for ln in range(len(ptr) - 1):
        for q in range(ptr[ln], ptr[ln + 1]):
            i = order[q]
            for k in range(indptr[i], indptr[i + 1]):
                p = pos[indices[k]]
                if p == q:
                    piv[q] += data[k]
                elif p == q - 1 and q > ptr[ln]:
                    lo[q] += data[k]
                elif p == q + 1 and q + 1 < ptr[ln + 1]:
                    up[q] += data[k]
        for q in range(ptr[ln] + 1, ptr[ln + 1]):     # forward elimination pivots
            piv[q] -= lo[q] * up[q - 1] / piv[q - 1]
    return lo, up, piv


@numba.njit(cache=True)
def _sweep(indptr, indices, data, x, b, order, ptr, lo, up, piv, backward):
    """One Gauss–Seidel sweep over the lines: x_line += T_line⁻¹ (b − A x)_line."""
    nl = len(ptr) - 1
    r = np.empty(len(order))
    for kk in range(nl):
        ln = nl - 1 - kk if backward else kk
        a, e = ptr[ln], ptr[ln + 1]
        for q in range(a, e):
            i = order[q]
            s = b[i]
            for k in range(indptr[i], indptr[i + 1]):
                s -= data[k] * x[indices[k]]
            r[q] = s
        for q in range(a + 1, e):                     # Thomas: forward
            r[q] -= lo[q] * r[q - 1] / piv[q - 1]
        r[e - 1] /= piv[e - 1]
        for q in range(e - 2, a - 1, -1):             # and back
            r[q] = (r[q] - up[q] * r[q + 1]) / piv[q]
        for q in range(a, e):
            x[order[q]] += r[q]


class LineSmoother:
    """Symmetric line Gauss–Seidel (forward then backward over the lines).

    Parameters
    ----------
    A : scipy.sparse matrix
        Symmetric, positive diagonal (the lines are found on it).
    theta : float
        Strong negative coupling: −a_ij ≥ theta √(a_ii a_jj).
    sweeps : int
        Symmetric sweeps per call.

    Attributes
    ----------
    n_lines : int
        Lines, those of one unknown included.
    """

    def __init__(self, A, theta=0.25, sweeps=1):
        A = sp.csr_matrix(A)
        A.sort_indices()
        d = A.diagonal().astype(float)
        best = _best_two(A.indptr, A.indices, A.data.astype(float), d, theta)
        self.order, self.ptr = _chains(best)
        self.pos = np.empty(len(self.order), np.int64)
        self.pos[self.order] = np.arange(len(self.order))
        self.n_lines = len(self.ptr) - 1
        self.sweeps = sweeps
        self.set_matrix(A)

    def set_matrix(self, A):
        """Take a new matrix of the same pattern class (the lines are kept)."""
        A = sp.csr_matrix(A)
        A.sort_indices()
        self.A = A
        self.lo, self.up, self.piv = _factor(A.indptr, A.indices, A.data.astype(float),
                                             self.order, self.ptr, self.pos)

    def __call__(self, A, x, b):
        """pyamg smoother signature: x updated in place (A is the level's matrix)."""
        M = self.A
        x64, b64 = np.asarray(x, float), np.asarray(b, float)
        for _ in range(self.sweeps):
            _sweep(M.indptr, M.indices, M.data, x64, b64, self.order, self.ptr, self.lo,
                   self.up, self.piv, False)
            _sweep(M.indptr, M.indices, M.data, x64, b64, self.order, self.ptr, self.lo,
                   self.up, self.piv, True)
        if x64 is not x:
            x[:] = x64


__all__ = ["LineSmoother"]
