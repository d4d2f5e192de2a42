"""Terzaghi force transfer: the nodal fluid force on the skeleton and its split.

Total stress σ = σ' − p I (Biot coefficient 1, incompressible constituents). The weak
form of the mixture's equilibrium gives, per skeleton node a, on the current geometry,

    f_a = ∫ Bᵀ p m dv = ∫ p ∇N_a dv          (m = (1, 1, 1, 0, 0, 0) in Voigt notation)

which already contains the buoyancy share −φ∇p and the drag share −(1−φ)∇p (their sum
−∇p after integration by parts, plus the boundary term ∮ N_a p n da). On faces where
the resin itself presses on something outside — a tool, or resin around an immersed
stack — that outside takes the traction p n directly, and ``loaded_faces`` subtract the
boundary term there: f_a −= ∮ N_a p n da. The tool's reaction is then the skeleton's
contact (effective) force plus ∮ p n da. A uniform pressure on a fully immersed block
gives f = 0 exactly (the divergence theorem holds exactly for trilinear hexes with
2×2×2 points).

The Gauss-point helpers :func:`volume_gauss` and :func:`face_gauss` are shared with the
coupling matrices of :mod:`wcm_coupling.blocks`.
"""

from __future__ import annotations

import numpy as np

from wcm_core import hexgeom

from .kernels import volume_gauss_compiled

#: shape functions at the 2 × 2 × 2 Gauss points (8 qp, 8 nodes); the weights are 1
N_GAUSS = hexgeom.shape_functions(hexgeom.GAUSS2)
_DN = hexgeom.shape_gradients(hexgeom.GAUSS2)         # (8 qp, 8 nodes, 3)
_CORNERS = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
_S, _T = (_CORNERS / np.sqrt(3.0)).T                  # 2 × 2 Gauss points of a quad
#: bilinear quad shape functions at its 2 × 2 Gauss points (4 qp, 4 nodes)
N_FACE = 0.25 * (1 + _S[:, None] * _CORNERS[:, 0]) * (1 + _T[:, None] * _CORNERS[:, 1])
_DNS = 0.25 * _CORNERS[:, 0] * (1 + _T[:, None] * _CORNERS[:, 1])
_DNT = 0.25 * _CORNERS[:, 1] * (1 + _S[:, None] * _CORNERS[:, 0])


def volume_gauss(x):
    """Physical shape-function gradients (m, q, 8, 3) and det J (m, q) at the 2 × 2 × 2
    Gauss points of hexahedra with corners x (m, 8, 3)."""
    m = len(x)
    # compiled (wcm_coupling.kernels): the einsum/inv/det version cost ~10× more here
    return volume_gauss_compiled(np.reshape(x, (8 * m, 3)),
                                 np.arange(8 * m, dtype=np.int64).reshape(m, 8), _DN)


def face_gauss(xf):
    """n da per unit dξ dη (k, q, 3) at the 2 × 2 Gauss points of quads with corners
    xf (k, 4, 3); n is outward on the mesh's outward-oriented boundary faces."""
    return np.cross(np.einsum("qa,kai->kqi", _DNS, xf), np.einsum("qa,kai->kqi", _DNT, xf))


def nodal_fluid_force(points, cells, pressure, loaded_faces=None):
    """f_a = ∫ p ∇N_a dv − ∮_loaded N_a p n da, shape (n, 3), N.

    Parameters
    ----------
    points : ndarray (n, 3)
        Current coordinates (mm).
    cells : ndarray (m, 8)
        Hexahedra (VTK order).
    pressure : ndarray (n,)
        Nodal pore pressure (MPa).
    loaded_faces : ndarray (k, 4), optional
        Outward quads where the resin presses on a tool or on surrounding resin.
    """
    x = points[cells]
    g, det = volume_gauss(x)
    pq = pressure[cells] @ N_GAUSS.T                  # (m, q) pressure at Gauss points
    fe = np.einsum("mq,mq,mqai->mai", pq, det, g)     # weights are 1 for 2x2x2 Gauss
    f = np.zeros((len(points), 3))
    np.add.at(f, cells.ravel(), fe.reshape(-1, 3))
    if loaded_faces is not None and len(loaded_faces):
        f -= face_pressure_force(points, loaded_faces, pressure)
    return f


def face_pressure_force(points, faces, pressure):
    """Nodal forces ∮ N_a p n da (n, 3) of the pressure on outward quads (2×2 Gauss)."""
    nda = face_gauss(points[faces])                   # (k, q, 3)
    pq = pressure[faces] @ N_FACE.T                   # (k, q)
    fe = np.einsum("qa,kq,kqi->kai", N_FACE, pq, nda)
    f = np.zeros((len(points), 3))
    np.add.at(f, faces.ravel(), fe.reshape(-1, 3))
    return f


def pressure_gradient(points, cells, pressure):
    """Element-mean ∇p (m, 3) on the current geometry (MPa/mm)."""
    g, det = volume_gauss(points[cells])
    gp = np.einsum("ma,mqai->mqi", pressure[cells], g)
    return np.einsum("mq,mqi->mi", det, gp) / det.sum(axis=1)[:, None]


def force_split(points, cells, pressure, fiber_volume_content):
    """Body-force densities of the fluid on the skeleton (m, 3), N/mm³, for output only.

    Returns ``(buoyancy, drag)`` = (−φ∇p, −(1−φ)∇p); their sum is −∇p. Adding the drag on
    top of the full pressure force would count it twice: f = ∫ p ∇N_a dv holds both.
    """
    gp = pressure_gradient(points, cells, pressure)
    phi = np.asarray(fiber_volume_content)[:, None]
    return -phi * gp, -(1.0 - phi) * gp
