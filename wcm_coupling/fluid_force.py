"""Terzaghi force transfer: the nodal fluid force on the skeleton and its split.

Total stress σ = σ' − p I (Biot coefficient 1, incompressible constituents). The weak
form of the mixture's equilibrium gives, per skeleton node a, on the current geometry,

    f_a = ∫ Bᵀ p m dv = ∫ p ∇N_a dv                       (DESIGN §2.4)

which already contains the buoyancy share −φ∇p and the drag share −(1−φ)∇p (their sum
−∇p after integration by parts, plus the boundary term ∮ N_a p n da). On faces where
the resin itself presses on something outside — a tool, or resin around an immersed
stack — that outside takes the traction p n directly, and ``loaded_faces`` subtract the
boundary term there: f_a −= ∮ N_a p n da. The tool's reaction is then the skeleton's
contact (effective) force plus ∮ p n da. A uniform pressure on a fully immersed block
gives f = 0 exactly (the divergence theorem holds exactly for trilinear hexes with
2×2×2 points).
"""

from __future__ import annotations

import numpy as np

from wcm_core import hexgeom

_N = hexgeom.shape_functions(hexgeom.GAUSS2)          # (8 qp, 8 nodes)
_DN = hexgeom.shape_gradients(hexgeom.GAUSS2)         # (8 qp, 8 nodes, 3)
_Q2 = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float) / np.sqrt(3.0)


def _grad_n(x):
    """Physical shape-function gradients (m, q, 8, 3) and det J (m, q) on corners x (m, 8, 3)."""
    J = np.einsum("mai,qaj->mqij", x, _DN)           # dx_i/dξ_j
    det = np.linalg.det(J)
    inv = np.linalg.inv(J)                           # dξ_j/dx_i
    return np.einsum("qaj,mqji->mqai", _DN, inv), det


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
    g, det = _grad_n(x)
    pq = pressure[cells] @ _N.T                       # (m, q) pressure at Gauss points
    fe = np.einsum("mq,mq,mqai->mai", pq, det, g)     # weights are 1 for 2x2x2 Gauss
    f = np.zeros((len(points), 3))
    np.add.at(f, cells.ravel(), fe.reshape(-1, 3))
    if loaded_faces is not None and len(loaded_faces):
        f -= face_pressure_force(points, loaded_faces, pressure)
    return f


def face_pressure_force(points, faces, pressure):
    """Nodal forces ∮ N_a p n da (n, 3) of the pressure on outward quads (2×2 Gauss)."""
    xf = points[faces]                                 # (k, 4, 3)
    s, t = _Q2[:, 0], _Q2[:, 1]
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
    N = 0.25 * (1 + s[:, None] * corners[:, 0]) * (1 + t[:, None] * corners[:, 1])  # (q, 4)
    dNs = 0.25 * corners[:, 0] * (1 + t[:, None] * corners[:, 1])
    dNt = 0.25 * corners[:, 1] * (1 + s[:, None] * corners[:, 0])
    xs = np.einsum("qa,kai->kqi", dNs, xf)
    xt = np.einsum("qa,kai->kqi", dNt, xf)
    nda = np.cross(xs, xt)                            # n da per unit dξ dη (weights 1)
    pq = pressure[faces] @ N.T                        # (k, q)
    fe = np.einsum("qa,kq,kqi->kai", N, pq, nda)
    f = np.zeros((len(points), 3))
    np.add.at(f, faces.ravel(), fe.reshape(-1, 3))
    return f


def pressure_gradient(points, cells, pressure):
    """Element-mean ∇p (m, 3) on the current geometry (MPa/mm)."""
    g, det = _grad_n(points[cells])
    gp = np.einsum("ma,mqai->mqi", pressure[cells], g)
    return np.einsum("mq,mqi->mi", det, gp) / det.sum(axis=1)[:, None]


def force_split(points, cells, pressure, fiber_volume_content):
    """Body-force densities of the fluid on the skeleton (m, 3), N/mm³, for output only.

    Returns ``(buoyancy, drag)`` = (−φ∇p, −(1−φ)∇p); their sum is −∇p. Adding the drag on
    top of the full pressure force would count it twice (DESIGN §2.4).
    """
    gp = pressure_gradient(points, cells, pressure)
    phi = np.asarray(fiber_volume_content)[:, None]
    return -phi * gp, -(1.0 - phi) * gp
