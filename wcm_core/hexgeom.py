"""Trilinear 8-node hexahedron geometry in VTK/Abaqus C3D8 node order.

Node order (natural coordinates ξ, η, ζ ∈ [-1, 1])::

       7-------6
      /|      /|        ζ
     4-------5 |        |  η
     | 3-----|-2        | /
     |/      |/         |/
     0-------1          +---- ξ

This is the order ParaView (VTK_HEXAHEDRON), meshio, Gmsh and Abaqus use. scikit-fem's
MeshHex1 orders nodes differently: :data:`SKFEM_FROM_VTK` maps ours to theirs.
"""

from __future__ import annotations

import numpy as np

#: natural coordinates of the 8 corners, shape (8, 3)
CORNERS = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
     [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=float)

#: ``t_skfem = t_vtk[:, SKFEM_FROM_VTK]`` (skfem.io.meshio.INV_HEX_MAPPING[:8])
SKFEM_FROM_VTK = np.array([0, 4, 3, 1, 7, 5, 2, 6])

#: quad faces of a hex (local node ids), outward normals by the right-hand rule
FACES = np.array(
    [[0, 3, 2, 1],   # ζ = -1
     [4, 5, 6, 7],   # ζ = +1
     [0, 1, 5, 4],   # η = -1
     [2, 3, 7, 6],   # η = +1
     [0, 4, 7, 3],   # ξ = -1
     [1, 2, 6, 5]])  # ξ = +1


def shape_functions(xi):
    """Shape functions N (…, 8) at natural points ``xi`` (…, 3)."""
    xi = np.asarray(xi, dtype=float)
    return 0.125 * np.prod(1.0 + xi[..., None, :] * CORNERS, axis=-1)


def shape_gradients(xi):
    """Derivatives dN/dξ (…, 8, 3) at natural points ``xi`` (…, 3)."""
    xi = np.asarray(xi, dtype=float)
    f = 1.0 + xi[..., None, :] * CORNERS          # (…, 8, 3)
    g = np.empty(f.shape)
    g[..., 0] = CORNERS[:, 0] * f[..., 1] * f[..., 2]
    g[..., 1] = CORNERS[:, 1] * f[..., 0] * f[..., 2]
    g[..., 2] = CORNERS[:, 2] * f[..., 0] * f[..., 1]
    return 0.125 * g


GAUSS2 = CORNERS / np.sqrt(3.0)  # 2x2x2 Gauss points, weights 1


def jacobian_determinants(points, cells, xi=CORNERS):
    """det(dx/dξ) of every element at the natural points ``xi``, shape (m, len(xi))."""
    x = points[cells]                                  # (m, 8, 3)
    dn = shape_gradients(xi)                           # (q, 8, 3)
    J = np.einsum("mai,qaj->mqij", x, dn)
    return np.linalg.det(J)


def volumes(points, cells):
    """Element volumes by 2x2x2 Gauss quadrature (exact for trilinear hexes)."""
    return jacobian_determinants(points, cells, GAUSS2).sum(axis=1)


def inverse_map_batch(xe, x, iterations=25, tol=1e-12):
    """Natural coordinates of points ``x`` (P, 3) in hexes with corners ``xe`` (P, 8, 3).

    Newton on x(ξ) = Σ N_a(ξ) x_a for all points at once.

    Returns
    -------
    xi : ndarray (P, 3)
    converged : ndarray of bool (P,)
    """
    xi = np.zeros(x.shape)
    done = np.zeros(len(x), dtype=bool)
    for _ in range(iterations):
        r = np.einsum("pa,pai->pi", shape_functions(xi), xe) - x
        J = np.einsum("pai,paj->pij", xe, shape_gradients(xi))
        ok = np.abs(np.linalg.det(J)) > 1e-300
        d = np.zeros_like(xi)
        d[ok] = np.linalg.solve(J[ok], r[ok][..., None])[..., 0]
        xi = np.clip(xi - d, -5.0, 5.0)   # keep far-away candidates from overflowing
        done = ok & (np.max(np.abs(d), axis=1) < tol)
        if done.all():
            break
    return xi, done
