"""Fixed sparsity patterns: element values into CSR, blocks into the coupled Jacobian.

A monolithic Newton iteration builds the same matrices on the same mesh again and
again; only the values change. Building them through ``scipy.sparse`` COO conversion,
fancy-index slicing (``K[fu][:, fu]``) and ``bmat`` costs ~0.2 ms per operation in
index bookkeeping, tens of operations per iteration: on a few-hundred-node column that
was most of the step (docs/performance.md). Here the index maps are computed once:

- :class:`CooPattern`: element entries with fixed (row, col) → CSR data by one
  ``bincount`` over a stored inverse map (duplicates summed);
- :class:`BlockPattern`: the coupled Jacobian ``[[K, −G], [G̃, A]]`` restricted to the
  free rows/columns, with its diagonal always in the pattern, as CSC data gathered from
  the blocks' own CSR data; rebuilt only when a block's pattern or the free sets change
  (checked by comparing the index arrays, O(nnz)).

The values are the blocks' own entries (no arithmetic), so the assembled matrix equals
the ``bmat`` of the slices exactly; only the summation order of duplicates in
:class:`CooPattern` can differ from scipy's (round-off).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from wcm_core import sparse_fast


def _csr(data, indices, indptr, shape):
    """A CSR matrix on trusted, canonical index arrays without scipy's format checks."""
    m = sparse_fast.csr(data, indices, indptr, shape)
    m.has_canonical_format = True
    return m


class CooPattern:
    """Entries at fixed (rows, cols) summed into a canonical CSR matrix.

    Parameters
    ----------
    rows, cols : ndarray of int
        Row and column of each entry (any shape, same size), duplicates allowed.
    shape : tuple of int
    """

    def __init__(self, rows, cols, shape):
        key = np.ravel(rows).astype(np.int64) * shape[1] + np.ravel(cols)
        uniq, self.inverse = np.unique(key, return_inverse=True)
        self.inverse = self.inverse.ravel()
        self.nnz, self.shape = len(uniq), tuple(shape)
        r = uniq // shape[1]
        self.indices = (uniq % shape[1]).astype(np.int32)
        self.indptr = np.searchsorted(r, np.arange(shape[0] + 1)).astype(np.int32)

    def matrix(self, values):
        """CSR matrix with the sums of ``values`` (same layout as rows/cols)."""
        data = np.bincount(self.inverse, weights=np.ravel(values), minlength=self.nnz)
        return _csr(data, self.indices, self.indptr, self.shape)


def _canonical(S):
    S = S.tocsr()
    if not S.has_canonical_format:
        S = S.copy()
        S.sum_duplicates()
    return S


class BlockPattern:
    """CSC pattern of ``[[K, s G], [G̃, A]]`` on free rows/columns (module docstring).

    :meth:`assemble` returns the CSC matrix and keeps what the callers need besides:
    the positions of the diagonal (``diag``) and the row of every entry (``rows``).
    """

    def __init__(self):
        self._key = None

    def _matches(self, blocks, sels):
        if self._key is None:
            return False
        kb, ks = self._key
        return all(sparse_fast.same_array(a.indptr, b[0])
                   and sparse_fast.same_array(a.indices, b[1]) for a, b in zip(blocks, kb)) and \
            all(sparse_fast.same_array(a, b) for a, b in zip(sels, ks))

    def _build(self, blocks, sels):
        fu, fp = sels
        nu = len(fu)
        grid = ((0, fu, fu), (1, fu, fp), (2, fp, fu), (3, fp, fp))
        marks, off = [], 0
        for b, r, c in grid:     # entry markers off + k + 1 of each block, sliced
            S = blocks[b]
            M = _csr(np.arange(off + 1, off + S.nnz + 1, dtype=float), S.indices, S.indptr,
                     S.shape)
            marks.append(M[r][:, c])
            off += S.nnz
        J = sp.bmat([[marks[0], marks[1]], [marks[2], marks[3]]], format="csc")
        n = J.shape[0]
        P = (abs(J) + sp.identity(n, format="csc")).tocsc()   # the diagonal in the pattern
        P.sort_indices()
        cols = np.repeat(np.arange(n), np.diff(P.indptr))
        pkey = cols.astype(np.int64) * n + P.indices
        Jc = J.tocoo()
        pos = np.searchsorted(pkey, Jc.col.astype(np.int64) * n + Jc.row)
        src = Jc.data.astype(np.int64) - 1
        self.maps, start = [], 0
        for b in range(4):
            sel = (src >= start) & (src < start + blocks[b].nnz)
            self.maps.append((pos[sel], src[sel] - start))
            start += blocks[b].nnz
        self.indptr, self.indices, self.n, self.nu = P.indptr, P.indices, n, nu
        self.rows = P.indices
        self.cols = cols
        self.diag = np.searchsorted(pkey, np.arange(n, dtype=np.int64) * (n + 1))
        self._key = ([(S.indptr.copy(), S.indices.copy()) for S in blocks],
                     [np.array(s, copy=True) for s in sels])

    def assemble(self, K, G, Gt, A, fu, fp, sign_g=-1.0):
        """Data of the coupled Jacobian on the free unknowns (CSC order).

        Parameters
        ----------
        K : sparse (3n × 3n), G : sparse (3n × n), Gt : sparse (n × 3n), A : sparse (n × n)
        fu, fp : ndarray of int
            Free skeleton dofs and free pressure nodes.
        sign_g : float
            Factor of the G block (−1: the Jacobian's −G).

        Returns
        -------
        ndarray
            Values on :attr:`indices`/:attr:`indptr`; zeros where only the diagonal of
            the pattern is (structurally) present.
        """
        blocks = [_canonical(S) for S in (K, G, Gt, A)]
        if not self._matches(blocks, (fu, fp)):
            self._build(blocks, (fu, fp))
        data = np.zeros(len(self.indices))
        for (pos, src), S, f in zip(self.maps, blocks, (1.0, sign_g, 1.0, 1.0)):
            data[pos] = S.data[src] if f == 1.0 else f * S.data[src]
        return data

    def matrix(self, data):
        """CSC matrix with this pattern and ``data``."""
        m = sparse_fast.csc(data, self.indices, self.indptr, (self.n, self.n))
        m.has_canonical_format = True
        return m

    def block_row_abs_max(self, data, block):
        """max_i Σ_j |J_ij| over the rows of the diagonal block 0 (skeleton) or 1
        (resin), from the entries of that block only (:func:`~wcm_core.tolerance.
        roundoff_floor` of the block)."""
        b = 0 if block == 0 else 3
        pos = self.maps[b][0]
        r = self.rows[pos]
        if not len(r):
            return 0.0
        sums = np.bincount(r, np.abs(data[pos]), minlength=self.n)
        return float(sums.max())
