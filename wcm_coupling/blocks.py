"""The coupling matrices of the monolithic u–p system and their face integrals.

Everything here is a sparse matrix on the current positions x (trilinear hexahedra,
2 × 2 × 2 Gauss points, exact for them; quads with 2 × 2 points), node-major:

- :func:`volume_coupling_matrix` / :func:`volume_coupling_from`: G_v (3n × n),
  G_v p = ∫ p ∇N_a dv, with scikit-fem forms or from the element integrals in numpy;
- :func:`face_coupling_matrix`: F (3n × n), F p = ∮ N_a p n da over given faces, so
  G = G_v − F over the loaded faces is :func:`wcm_coupling.fluid_force.nodal_fluid_force`;
- :func:`element_volume_gradients`: the element integrals ∫_e N_a ∇N_b dv and ∫_e N_a dv
  that G_v and the derivative of the volume source share;
- :func:`source_jacobian`: Δt ∂s/∂x of the skeleton's volume source in the resin balance.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from wcm_core import sparse_fast

from .fluid_force import _DN, N_FACE, N_GAUSS, face_gauss
from .kernels import element_integrals
from .patterns import CooPattern

#: the last CooPattern per (kind, n_nodes) with the connectivity it was built for
_PATTERNS = {}


def _pattern(kind, conn, n_nodes, rows_cols):
    """The CooPattern of ``kind`` on connectivity ``conn`` (cached while conn is equal)."""
    hit = _PATTERNS.get((kind, n_nodes))
    if hit is not None and hit[0].shape == conn.shape and sparse_fast.same_array(hit[0], conn):
        return hit[1]
    rows, cols, shape = rows_cols()
    pat = CooPattern(rows, cols, shape)
    _PATTERNS[(kind, n_nodes)] = (np.array(conn, copy=True), pat)
    return pat


def volume_coupling_matrix(mesh, x):
    """G_v (3n × n) with scikit-fem: G_v[3a + i, b] = ∫ ∂N_a/∂x_i N_b dv.

    Parameters
    ----------
    mesh : wcm_core.mesh.Mesh
    x : ndarray (n, 3)
        Current positions.

    Returns
    -------
    scipy.sparse.csr_matrix (3n × n)
    """
    from skfem import BilinearForm, ElementHex1, ElementVector, asm
    from skfem.assembly import Basis
    from skfem.helpers import div

    m = mesh.to_skfem(x)
    ub = Basis(m, ElementVector(ElementHex1()), intorder=3)
    pb = ub.with_element(ElementHex1())

    @BilinearForm
    def coupling(p, v, w):
        return p * div(v)

    return asm(coupling, pb, ub).tocsr()


def face_coupling_matrix(x, faces, n_nodes):
    """F (3n × n): F[3a + i, b] = ∮ N_a N_b n_i da over outward quads.

    Parameters
    ----------
    x : ndarray (n, 3)
        Current positions.
    faces : ndarray (k, 4) or None
        Outward boundary quads; None or empty gives an empty matrix.
    n_nodes : int

    Returns
    -------
    scipy.sparse.csr_matrix (3n × n)
    """
    if faces is None or not len(faces):
        return sp.csr_matrix((3 * n_nodes, n_nodes))
    nda = face_gauss(x[faces])                                   # (k, q, 3)
    fe = np.einsum("qa,qb,kqi->kaib", N_FACE, N_FACE, nda)       # (k, 4, 3, 4)

    def rows_cols():
        shape = fe.shape
        rows = (3 * faces[:, :, None, None] + np.arange(3)[None, None, :, None])
        return (np.broadcast_to(rows, shape), np.broadcast_to(faces[:, None, None, :], shape),
                (3 * n_nodes, n_nodes))
    return _pattern("face", np.asarray(faces), n_nodes, rows_cols).matrix(fe)


def element_volume_gradients(x, cells):
    """Element integrals on positions x.

    Returns
    -------
    ge : ndarray (m, 8, 8, 3)
        ∫_e N_a ∇N_b dv.
    vea : ndarray (m, 8)
        ∫_e N_a dv.
    """
    ge, vea, _ = element_integrals(x, cells, N_GAUSS, _DN)     # compiled (kernels.py)
    return ge, vea


def volume_coupling_from(ge, cells, n_nodes):
    """G_v (3n × n) from the element integrals ``ge`` of :func:`element_volume_gradients`:
    G_v[3b + i, a] = Σ_e ∫_e N_a ∂N_b/∂x_i dv (:func:`volume_coupling_matrix` without a
    scikit-fem basis)."""
    def rows_cols():
        m = len(cells)
        return (np.broadcast_to(3 * cells[:, None, :, None] + np.arange(3), (m, 8, 8, 3)),
                np.broadcast_to(cells[:, :, None, None], (m, 8, 8, 3)),
                (3 * n_nodes, n_nodes))
    return _pattern("volume", cells, n_nodes, rows_cols).matrix(ge)


def source_jacobian(x, cells, phi, pore=True, element_integrals=None):
    """Δt ∂s/∂x (n × 3n) of the skeleton's volume source in the resin balance.

    The source is the change over the step of the nodal pore volumes
    P_a = Σ_e (1 − φ_e) V_ea (``pore``) or of the nodal volumes V_a = Σ_e V_ea, with
    V_ea = ∫_e N_a dv and φ_e = φ0 V0_e / V_e (fibers conserved per element)::

        ∂P_a/∂x_b = Σ_e [(1 − φ_e) ∫_e N_a ∇N_b dv + φ_e (V_ea/V_e) ∫_e ∇N_b dv]

    and ∂V_a/∂x_b = Σ_e ∫_e N_a ∇N_b dv (the volume block G_v transposed).

    Parameters
    ----------
    x : ndarray (n, 3)
        Current positions.
    cells : ndarray (m, 8)
    phi : ndarray (m,)
        Fiber volume content on x.
    pore : bool
        Pore-volume source (True) or volume-rate source.
    element_integrals : tuple, optional
        ``element_volume_gradients(x, cells)`` when already computed.

    Returns
    -------
    scipy.sparse.csr_matrix (n × 3n)
    """
    ge, vea = (element_volume_gradients(x, cells) if element_integrals is None
               else element_integrals)
    if pore:
        ve = vea.sum(axis=1)
        dve = ge.sum(axis=1)                                     # (m, 8, 3) ∫_e ∇N_b dv
        ge = ((1.0 - phi)[:, None, None, None] * ge
              + (phi[:, None] * vea / ve[:, None])[:, :, None, None] * dve[:, None])
    n = int(x.shape[0])

    def rows_cols():
        m = len(cells)
        return (np.broadcast_to(cells[:, :, None, None], (m, 8, 8, 3)),
                np.broadcast_to(3 * cells[:, None, :, None] + np.arange(3), (m, 8, 8, 3)),
                (n, 3 * n))
    return _pattern("source", cells, n, rows_cols).matrix(ge)


__all__ = ["element_volume_gradients", "face_coupling_matrix", "source_jacobian",
           "volume_coupling_from", "volume_coupling_matrix"]
