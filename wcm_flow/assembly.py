"""Darcy operator on the current geometry: compiled kernel and scikit-fem reference.

Weak form of the resin mass balance div v_s + div q = 0, q = -(K/μ)(∇p - ρ_f g), for
trilinear hexahedra, 2×2×2 Gauss points::

    A_ab = ∫ ∇N_a · (K/μ) ∇N_b dv            (Darcy operator, SPD up to constants)
    g_a  = ∫ ∇N_a · (K/μ) ρ_f g dv           (gravity)
    V_a  = ∫ N_a dv,  P_a = ∫ N_a (1 - φ) dv   (nodal control volume and its pore volume)

The sparsity pattern of A never changes, so :class:`DarcyPattern` maps the element
matrices straight into the CSR data array (a race-free parallel gather, no COO sort per
step). The kernels are parfors run inside :func:`wcm_core.threads.region`: one thread
below ``THRESHOLDS["flow.assembly"]`` elements. :func:`assemble_skfem` builds the same
matrix with scikit-fem's ElementHex1: it is the reference the compiled kernel is tested
against and the benchmark's baseline.
"""

from __future__ import annotations

import numba
import numpy as np

from wcm_core import hexgeom, sparse_fast, threads
from wcm_core.errors import RunError

_DN = np.ascontiguousarray(hexgeom.shape_gradients(hexgeom.GAUSS2))   # (8 qp, 8 nodes, 3)
_N = np.ascontiguousarray(hexgeom.shape_functions(hexgeom.GAUSS2))    # (8 qp, 8 nodes)
_DN0 = np.ascontiguousarray(hexgeom.shape_gradients(np.zeros(3)))     # (8, 3) at the centre


@numba.njit(cache=True, inline="always")
def element_coordinates(x, cells, e):
    """The (8, 3) nodal coordinates of hexahedron e (a fresh array: safe under prange)."""
    xe = np.empty((8, 3))
    for a in range(8):
        for i in range(3):
            xe[a, i] = x[cells[e, a], i]
    return xe


@numba.njit(cache=True, inline="always")
def gauss_point_gradients(xe, dn, q, G):
    """det J at Gauss point q of the element with corners ``xe`` (8, 3); when positive,
    also the shape-function gradients ∇N_a = J⁻ᵀ ∇_ξ N_a into ``G`` (8, 3)."""
    # J_ij = dx_i/dξ_j
    j00 = j01 = j02 = j10 = j11 = j12 = j20 = j21 = j22 = 0.0
    for a in range(8):
        d0, d1, d2 = dn[q, a, 0], dn[q, a, 1], dn[q, a, 2]
        j00 += xe[a, 0] * d0
        j01 += xe[a, 0] * d1
        j02 += xe[a, 0] * d2
        j10 += xe[a, 1] * d0
        j11 += xe[a, 1] * d1
        j12 += xe[a, 1] * d2
        j20 += xe[a, 2] * d0
        j21 += xe[a, 2] * d1
        j22 += xe[a, 2] * d2
    c00 = j11 * j22 - j12 * j21
    c01 = j02 * j21 - j01 * j22
    c02 = j01 * j12 - j02 * j11
    det = j00 * c00 + j10 * c01 + j20 * c02
    if det <= 0.0:
        return det
    inv = 1.0 / det
    # rows of J^{-1}: (J^{-1})_ji, grad N_a = J^{-T} dN/dξ
    i00, i01, i02 = c00 * inv, c01 * inv, c02 * inv
    i10 = (j12 * j20 - j10 * j22) * inv
    i11 = (j00 * j22 - j02 * j20) * inv
    i12 = (j02 * j10 - j00 * j12) * inv
    i20 = (j10 * j21 - j11 * j20) * inv
    i21 = (j01 * j20 - j00 * j21) * inv
    i22 = (j00 * j11 - j01 * j10) * inv
    for a in range(8):
        d0, d1, d2 = dn[q, a, 0], dn[q, a, 1], dn[q, a, 2]
        G[a, 0] = d0 * i00 + d1 * i10 + d2 * i20
        G[a, 1] = d0 * i01 + d1 * i11 + d2 * i21
        G[a, 2] = d0 * i02 + d1 * i12 + d2 * i22
    return det


@numba.njit(parallel=True, cache=True, fastmath=False)
def _element_kernel(x, cells, kmu, phi, rho_g, dn, nq, ke, vol, pore, grav, detmin):
    m = cells.shape[0]
    for e in numba.prange(m):
        xe = element_coordinates(x, cells, e)
        for a in range(64):
            ke[e, a] = 0.0
        for a in range(8):
            vol[e, a] = 0.0
            grav[e, a] = 0.0
        dmin = np.inf
        kg = np.empty(3)
        for i in range(3):  # (K/μ) ρ_f g, constant in the element
            kg[i] = kmu[e, i, 0] * rho_g[0] + kmu[e, i, 1] * rho_g[1] + kmu[e, i, 2] * rho_g[2]
        G = np.empty((8, 3))
        KG = np.empty((8, 3))
        for q in range(8):
            det = gauss_point_gradients(xe, dn, q, G)
            dmin = min(dmin, det)
            if det <= 0.0:
                continue
            for a in range(8):
                for i in range(3):
                    KG[a, i] = (kmu[e, i, 0] * G[a, 0] + kmu[e, i, 1] * G[a, 1]
                                + kmu[e, i, 2] * G[a, 2])
            for a in range(8):
                for b in range(a, 8):
                    s = (G[a, 0] * KG[b, 0] + G[a, 1] * KG[b, 1] + G[a, 2] * KG[b, 2]) * det
                    ke[e, 8 * a + b] += s
                vol[e, a] += nq[q, a] * det
                grav[e, a] += (G[a, 0] * kg[0] + G[a, 1] * kg[1] + G[a, 2] * kg[2]) * det
        for a in range(8):
            for b in range(a):
                ke[e, 8 * a + b] = ke[e, 8 * b + a]
            pore[e, a] = (1.0 - phi[e]) * vol[e, a]
        detmin[e] = dmin


@numba.njit(parallel=True, cache=True)
def _gather(values, order, starts, out):
    """out[k] = Σ values[order[starts[k]:starts[k+1]]] (CSR entry k from element entries)."""
    for k in numba.prange(out.shape[0]):
        s = 0.0
        for j in range(starts[k], starts[k + 1]):
            s += values[order[j]]
        out[k] = s


@numba.njit(parallel=True, cache=True)
def _centre_gradients(x, cells, p, dn0, kmu, rho_g, grad, flux):
    """Pressure gradient and Darcy flux -(K/μ)(∇p - ρ_f g) at element centres (ξ = 0)."""
    for e in numba.prange(cells.shape[0]):
        J = np.zeros((3, 3))
        gp = np.zeros(3)                     # dp/dξ
        for a in range(8):
            n = cells[e, a]
            for j in range(3):
                gp[j] += p[n] * dn0[a, j]
                for i in range(3):
                    J[i, j] += x[n, i] * dn0[a, j]
        c00 = J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]
        c01 = J[0, 2] * J[2, 1] - J[0, 1] * J[2, 2]
        c02 = J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]
        det = J[0, 0] * c00 + J[1, 0] * c01 + J[2, 0] * c02
        inv = 1.0 / det
        # ∇p = J^{-T} dp/dξ with J^{-1} rows (c0*, c1*, c2*)/det
        i10 = (J[1, 2] * J[2, 0] - J[1, 0] * J[2, 2]) * inv
        i11 = (J[0, 0] * J[2, 2] - J[0, 2] * J[2, 0]) * inv
        i12 = (J[0, 2] * J[1, 0] - J[0, 0] * J[1, 2]) * inv
        i20 = (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]) * inv
        i21 = (J[0, 1] * J[2, 0] - J[0, 0] * J[2, 1]) * inv
        i22 = (J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) * inv
        g0 = c00 * inv * gp[0] + i10 * gp[1] + i20 * gp[2]
        g1 = c01 * inv * gp[0] + i11 * gp[1] + i21 * gp[2]
        g2 = c02 * inv * gp[0] + i12 * gp[1] + i22 * gp[2]
        grad[e, 0], grad[e, 1], grad[e, 2] = g0, g1, g2
        d0, d1, d2 = g0 - rho_g[0], g1 - rho_g[1], g2 - rho_g[2]
        for i in range(3):
            flux[e, i] = -(kmu[e, i, 0] * d0 + kmu[e, i, 1] * d1 + kmu[e, i, 2] * d2)


class DarcyPattern:
    """Fixed CSR pattern of the nodal Darcy operator of a hex mesh and its assembly.

    Parameters
    ----------
    cells : ndarray (m, 8)
        Hexahedra in VTK order.
    n_nodes : int

    Attributes
    ----------
    indptr, indices : ndarray
        CSR structure (sorted column indices).
    rows : ndarray
        Row of every CSR entry (for masking Dirichlet rows and columns).
    diag : ndarray
        Position of the diagonal entry of every row in the data array.
    """

    def __init__(self, cells, n_nodes):
        self.cells = np.ascontiguousarray(cells, dtype=np.int64)
        self.n = int(n_nodes)
        m = len(self.cells)
        r = np.repeat(self.cells, 8, axis=1).ravel()            # entry (e, 8a+b) -> row a
        c = np.tile(self.cells, (1, 8)).ravel()                 # -> column b
        key = r * self.n + c
        order = np.argsort(key, kind="stable")
        skey = key[order]
        first = np.ones(len(skey), dtype=bool)
        first[1:] = skey[1:] != skey[:-1]
        starts = np.flatnonzero(first)
        uk = skey[starts]
        self.order = order.astype(np.int64)
        self.starts = np.append(starts, len(skey)).astype(np.int64)
        self.rows = (uk // self.n).astype(np.int64)
        self.indices = (uk % self.n).astype(np.int32)
        self.indptr = np.searchsorted(self.rows, np.arange(self.n + 1)).astype(np.int32)
        self.nnz = len(uk)
        self.diag = np.flatnonzero(self.rows == self.indices)
        # every matrix of this pattern shares these arrays: read-only, so that a library
        # compacting a matrix in place (eliminate_zeros, sort_indices) fails loudly
        for a in (self.indptr, self.indices, self.rows, self.diag):
            a.flags.writeable = False
        if len(self.diag) != self.n:
            raise RunError("the flow mesh has nodes that belong to no element")
        self.m = m

    def matrix(self, data):
        """CSR matrix with this pattern and ``data``."""
        return sparse_fast.csr(data, self.indices, self.indptr, (self.n, self.n))

    def assemble(self, x, kmu, phi, rho_g=None):
        """Assemble on the current coordinates ``x``.

        Parameters
        ----------
        x : ndarray (n, 3)
            Current node coordinates.
        kmu : ndarray (m, 3, 3)
            Mobility K/μ per element (mm²/(MPa·s)).
        phi : ndarray (m,)
            Fiber volume content per element.
        rho_g : ndarray (3,), optional
            Resin density times gravity (MPa/mm); None: no gravity term.

        Returns
        -------
        Assembled
            CSR data of A, nodal gravity load g, nodal volumes V and pore volumes P.
        """
        m = self.m
        ke = np.empty((m, 64))
        vol = np.empty((m, 8))
        pore = np.empty((m, 8))
        grav = np.empty((m, 8))
        detmin = np.empty(m)
        rg = np.zeros(3) if rho_g is None else np.asarray(rho_g, dtype=float)
        data = np.empty(self.nnz)
        with threads.region("flow.assembly", m):
            _element_kernel(np.ascontiguousarray(x, dtype=float), self.cells,
                            np.ascontiguousarray(kmu, dtype=float),
                            np.ascontiguousarray(phi, dtype=float), rg, _DN, _N, ke, vol,
                            pore, grav, detmin)
            _gather(ke.ravel(), self.order, self.starts, data)
        if not np.all(detmin > 0.0):
            e = int(np.argmin(detmin))
            raise RunError(f"flow: element {e} is inverted or degenerate on the current "
                           f"geometry (Jacobian {detmin[e]:.3g} at a Gauss point)",
                           {"element": e})
        flat = self.cells.ravel()
        return Assembled(
            data=data,
            gravity=grav if rho_g is not None else None,
            volume=np.bincount(flat, vol.ravel(), self.n),
            pore_volume=np.bincount(flat, pore.ravel(), self.n),
        )

    def gradients(self, x, p, kmu, rho_g=None):
        """Pressure gradient ∇p (MPa/mm) and Darcy flux -(K/μ)(∇p - ρ_f g) (mm/s) at the
        element centres, each (m, 3)."""
        grad = np.empty((self.m, 3))
        flux = np.empty((self.m, 3))
        rg = np.zeros(3) if rho_g is None else np.asarray(rho_g, dtype=float)
        with threads.region("flow.gradients", self.m):
            _centre_gradients(np.ascontiguousarray(x, dtype=float), self.cells,
                              np.ascontiguousarray(p, dtype=float), _DN0,
                              np.ascontiguousarray(kmu, dtype=float), rg, grad, flux)
        return grad, flux


class Assembled:
    """Result of one assembly.

    Attributes
    ----------
    data : ndarray (nnz,)
        CSR data of A.
    gravity : ndarray (m, 8) or None
        Element gravity loads ∫ ∇N_a · (K/μ) ρ_f g dv (summed over wet elements only).
    volume, pore_volume : ndarray (n,)
        Nodal control volumes ∫ N_a dv and their pore volumes ∫ N_a (1 - φ) dv.
    """

    def __init__(self, data, gravity, volume, pore_volume):
        self.data = data
        self.gravity = gravity
        self.volume = volume
        self.pore_volume = pore_volume


def assemble_skfem(mesh, x, kmu, intorder=3, basis=None):
    """The Darcy operator by scikit-fem (ElementHex1), the reference and baseline.

    Parameters
    ----------
    mesh : wcm_core.Mesh
    x : ndarray (n, 3)
        Current coordinates.
    kmu : ndarray (m, 3, 3)
        Mobility K/μ per element.
    intorder : int or None
        Quadrature order; 3 gives 2×2×2 Gauss points, None scikit-fem's default
        (4×4×4 for ElementHex1).
    basis : skfem.Basis, optional
        Reuse a basis built on the same geometry.

    Returns
    -------
    (scipy.sparse.csr_matrix, skfem.Basis)
    """
    from skfem import Basis, BilinearForm, ElementHex1, asm
    from skfem.helpers import dot, grad

    if basis is None:
        m = mesh.to_skfem(x)
        kw = {} if intorder is None else {"intorder": intorder}
        basis = Basis(m, ElementHex1(), **kw)
    nq = basis.X.shape[-1]
    kq = np.broadcast_to(np.transpose(kmu, (1, 2, 0))[..., None], (3, 3, len(kmu), nq))

    @BilinearForm
    def darcy(u, v, w):
        return dot(np.einsum("ij...,j...->i...", w["kmu"], grad(u)), grad(v))

    return asm(darcy, basis, kmu=kq).tocsr(), basis
