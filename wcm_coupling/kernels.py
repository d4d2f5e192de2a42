"""Compiled element loops of the coupling matrices (serial numba, cached on disk).

What :func:`wcm_coupling.fluid_force.volume_gauss` and
:func:`wcm_coupling.blocks.element_volume_gradients` compute with numpy (``einsum``,
``linalg.inv``/``det`` on (m, 8, 3, 3) stacks), in one pass per element without the
temporaries: on a few-hundred-element column the numpy versions cost ~0.3 ms each in
call overhead and array allocation, several times per Newton iteration. The results
are the same to round-off (the inverse is the adjugate over the determinant instead of
LAPACK's LU; tests/test_coupling_fast_path.py).

The loops run serially: the regions are small (a few µs per element) and the thread
settings of the numba kernels belong to the submodels that own them.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _gauss_point(xe, dn, q, g):
    """Physical gradients g (8, 3) at Gauss point q of an element with corners xe (8, 3);
    returns det J."""
    j = np.zeros((3, 3))
    for a in range(8):
        for i in range(3):
            for k in range(3):
                j[i, k] += xe[a, i] * dn[q, a, k]
    c00 = j[1, 1] * j[2, 2] - j[1, 2] * j[2, 1]
    c01 = j[1, 2] * j[2, 0] - j[1, 0] * j[2, 2]
    c02 = j[1, 0] * j[2, 1] - j[1, 1] * j[2, 0]
    det = j[0, 0] * c00 + j[0, 1] * c01 + j[0, 2] * c02
    inv = np.empty((3, 3))           # inv[k, i] = dξ_k/dx_i
    inv[0, 0] = c00 / det
    inv[1, 0] = c01 / det
    inv[2, 0] = c02 / det
    inv[0, 1] = (j[0, 2] * j[2, 1] - j[0, 1] * j[2, 2]) / det
    inv[1, 1] = (j[0, 0] * j[2, 2] - j[0, 2] * j[2, 0]) / det
    inv[2, 1] = (j[0, 1] * j[2, 0] - j[0, 0] * j[2, 1]) / det
    inv[0, 2] = (j[0, 1] * j[1, 2] - j[0, 2] * j[1, 1]) / det
    inv[1, 2] = (j[0, 2] * j[1, 0] - j[0, 0] * j[1, 2]) / det
    inv[2, 2] = (j[0, 0] * j[1, 1] - j[0, 1] * j[1, 0]) / det
    for a in range(8):
        for i in range(3):
            g[a, i] = dn[q, a, 0] * inv[0, i] + dn[q, a, 1] * inv[1, i] + dn[q, a, 2] * inv[2, i]
    return det


@numba.njit(cache=True)
def volume_gauss_kernel(x, cells, dn, g, det):
    """g (m, q, 8, 3) = ∇N at the Gauss points, det (m, q) = det J, of hexahedra
    ``cells`` on positions ``x`` (n, 3); ``dn`` (q, 8, 3) = dN/dξ."""
    xe = np.empty((8, 3))
    for e in range(cells.shape[0]):
        for a in range(8):
            for i in range(3):
                xe[a, i] = x[cells[e, a], i]
        for q in range(dn.shape[0]):
            det[e, q] = _gauss_point(xe, dn, q, g[e, q])


@numba.njit(cache=True)
def element_integrals_kernel(x, cells, n, dn, ge, vea, det):
    """ge (m, 8, 8, 3) = ∫_e N_a ∇N_b dv, vea (m, 8) = ∫_e N_a dv and det (m, q), with the
    shape functions n (q, 8) and their derivatives dn (q, 8, 3) at Gauss points of
    weight 1."""
    xe = np.empty((8, 3))
    g = np.empty((8, 3))
    for e in range(cells.shape[0]):
        for a in range(8):
            for i in range(3):
                xe[a, i] = x[cells[e, a], i]
            vea[e, a] = 0.0
            for b in range(8):
                for i in range(3):
                    ge[e, a, b, i] = 0.0
        for q in range(dn.shape[0]):
            d = _gauss_point(xe, dn, q, g)
            det[e, q] = d
            for a in range(8):
                w = n[q, a] * d
                vea[e, a] += w
                for b in range(8):
                    for i in range(3):
                        ge[e, a, b, i] += w * g[b, i]


def volume_gauss_compiled(x, cells, dn):
    """(g, det) of :func:`volume_gauss_kernel` as new arrays."""
    m, nq = len(cells), dn.shape[0]
    g = np.empty((m, nq, 8, 3))
    det = np.empty((m, nq))
    volume_gauss_kernel(np.ascontiguousarray(x, dtype=float),
                        np.ascontiguousarray(cells, dtype=np.int64), dn, g, det)
    return g, det


def element_integrals(x, cells, n, dn):
    """(ge, vea, det) of :func:`element_integrals_kernel` as new arrays."""
    m, nq = len(cells), dn.shape[0]
    ge = np.empty((m, 8, 8, 3))
    vea = np.empty((m, 8))
    det = np.empty((m, nq))
    element_integrals_kernel(np.ascontiguousarray(x, dtype=float),
                             np.ascontiguousarray(cells, dtype=np.int64), n, dn, ge, vea,
                             det)
    return ge, vea, det
