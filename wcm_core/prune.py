"""Dropping round-off entries from a sparse matrix before an iterative solve.

An assembled tangent keeps every entry of its fixed pattern (3 × 3 blocks for every node
pair), also those that cancel to round-off: on the dry compaction stack (orthotropic
plies aligned with the axes) a third of the entries are below 1e-14 of
√(|a_ii| |a_jj|). A Krylov iteration and a Gauss–Seidel sweep touch every stored entry;
dropping those entries leaves the matrix equal to round-off and makes each iteration
1.5–1.8× cheaper (docs/performance.md, "Large scenes: implicit forming"). With a larger
tolerance and diagonal compensation the same function makes a sparser matrix for an
AMG preconditioner alone (the Krylov iteration keeps the assembled one).

>>> import numpy as np, scipy.sparse as sp
>>> A = sp.csr_matrix(np.array([[4.0, 1e-20, 1.0], [1e-20, 4.0, 0.0], [1.0, 0.0, 4.0]]))
>>> prune_roundoff(A).nnz
5
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp

#: entries with |a_ij| ≤ TOL √(|a_ii| |a_jj|) are round-off (the Krylov tolerances of wcm
#: are 1e-10 and above)
TOL = 1e-12


@numba.njit(cache=True)
def _prune(indptr, indices, data, diag, tol, compensate):
    n = len(indptr) - 1
    keep = np.empty(len(data), dtype=np.bool_)
    ptr = np.zeros(n + 1, dtype=indptr.dtype)
    lost = np.zeros(n)
    for i in range(n):
        c = 0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            v = data[k]
            ok = j == i or v * v > tol * tol * abs(diag[i] * diag[j])
            keep[k] = ok
            c += ok
            if not ok:
                lost[i] += abs(v)
        ptr[i + 1] = ptr[i] + c
    m = ptr[n]
    ind = np.empty(m, dtype=indices.dtype)
    val = np.empty(m, dtype=data.dtype)
    q = 0
    for i in range(n):
        for k in range(indptr[i], indptr[i + 1]):
            if keep[k]:
                ind[q] = indices[k]
                val[q] = data[k]
                if compensate and indices[k] == i:
                    val[q] += np.sign(data[k]) * lost[i]
                q += 1
    return ptr, ind, val


def prune_roundoff(A, tol=TOL, compensate=False):
    """A copy of CSR matrix A without the entries below ``tol`` · √(|a_ii| |a_jj|).

    Parameters
    ----------
    A : scipy.sparse matrix
        Square; converted to CSR.
    tol : float
        Relative drop tolerance (the diagonal is always kept).
    compensate : bool
        Add the dropped |a_ij| of each row to its diagonal (away from zero): for a
        symmetric positive definite A the result stays so and bounds A from above, the
        classical diagonal compensation of a preconditioner's matrix.

    Returns
    -------
    scipy.sparse.csr_matrix
    """
    A = A.tocsr()
    if A.shape[0] == 0:
        return A
    diag = np.asarray(A.diagonal(), dtype=np.float64)
    ptr, ind, val = _prune(A.indptr, A.indices, A.data, diag, float(tol), bool(compensate))
    return sp.csr_matrix((val, ind, ptr), shape=A.shape)


__all__ = ["TOL", "prune_roundoff"]
