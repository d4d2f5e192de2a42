"""CSR/CSC matrices on trusted index arrays, without scipy's per-construction checks.

Every ``scipy.sparse.csr_matrix((data, indices, indptr))`` call selects an index dtype
(scanning both index arrays), checks the format and prunes: ~25 µs of bookkeeping, which
on a few-hundred-node scene costs more than the arithmetic that uses the matrix, and the
monolithic Newton builds ~20 of them per step on patterns that never change
(docs/performance.md, "Small scenes"). :func:`csr` and :func:`csc` build the same object
(same class, same arrays, shared, not copied) from index arrays their caller built once
and vouches for: sorted, in range, of the index dtype scipy would pick (int32 below 2³¹).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

_MAXPRINT = sp.csr_matrix((1, 1)).maxprint


def _make(cls, data, indices, indptr, shape):
    m = cls.__new__(cls)
    m._shape = (int(shape[0]), int(shape[1]))
    m.maxprint = _MAXPRINT
    m.data, m.indices, m.indptr = data, indices, indptr
    return m


def csr(data, indices, indptr, shape):
    """``scipy.sparse.csr_matrix((data, indices, indptr), shape)`` without its checks.

    Parameters
    ----------
    data : ndarray (nnz,)
        Values (not copied).
    indices, indptr : ndarray of int32
        A valid CSR pattern with ``indptr[-1] == len(data)`` (not checked).
    shape : tuple of int
    """
    return _make(sp.csr_matrix, data, indices, indptr, shape)


def csc(data, indices, indptr, shape):
    """``scipy.sparse.csc_matrix((data, indices, indptr), shape)`` without its checks
    (as :func:`csr`)."""
    return _make(sp.csc_matrix, data, indices, indptr, shape)


def index_array(a):
    """A read-only copy of ``a`` in the index dtype scipy picks for it (int32 when every
    value fits): every matrix of a pattern shares it, so a library compacting one in
    place (``eliminate_zeros``, ``sort_indices`` on unsorted rows) fails loudly instead of
    corrupting the others."""
    a = np.asarray(a)
    fits = a.size == 0 or (a.max() < 2**31 - 1 and a.min() > -2**31)
    out = a.astype(np.int32 if fits else np.int64)
    out.flags.writeable = False
    return out


def same_array(a, b):
    """``numpy.array_equal(a, b)`` for two ndarrays (the cache checks of fixed patterns
    and geometries), without its argument conversion: equal shapes and entries."""
    if a is b:
        return True
    if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)):
        return bool(np.array_equal(a, b))
    return a.shape == b.shape and bool((a == b).all())
