"""The Reynolds operator of a resin film on a surface of quads (the film's discretisation).

A film of thickness h between a tool and the stack surface carries the lubrication flux
q_f = −(h³/(12 μ)) ∇_s p (per unit width, ∇_s the surface gradient), and its balance is
the Reynolds equation

    ∇_s · (h³/(12 μ) ∇_s p) = ∂h/∂t + q_n,

q_n the resin leaving the film into the stack. Its weak form on bilinear quads (P1 on
each quad's tangent plane, 2×2 Gauss points, h interpolated from the nodes, h³ at the
points) gives the film's conductance and its nodal volumes

    C_ab = ∫ (h³/(12 μ)) ∇_s N_a · ∇_s N_b da,    V_a = ∫ N_a h da,

so that C p = −d V/dt − Q_n node by node. :class:`FilmOperator` computes both on any
quad surface in 3D (the stack's top face, or a flat test mesh) and scatters C into the
CSR data array of the porous Darcy matrix, whose pattern already couples the four
nodes of every boundary quad of a hex.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

_G = 1.0 / np.sqrt(3.0)
#: 2×2 Gauss points on [-1, 1]² (unit weights) and the corners in cyclic order
GAUSS = np.array([[-_G, -_G], [_G, -_G], [_G, _G], [-_G, _G]])
CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def _shape(points):
    """Bilinear shape functions (q, 4) and their ξ-derivatives (q, 4, 2) at ``points``."""
    xi, eta = points[:, 0:1], points[:, 1:2]
    cx, cy = CORNERS[None, :, 0], CORNERS[None, :, 1]
    n = 0.25 * (1 + cx * xi) * (1 + cy * eta)
    dn = np.stack([0.25 * cx * (1 + cy * eta), 0.25 * cy * (1 + cx * xi)], axis=-1)
    return n, dn


class FilmOperator:
    """Conductance and nodal volumes of a film on the quads ``quads``.

    Parameters
    ----------
    quads : ndarray of int (k, 4)
        Corner node ids of the film's quads in cyclic order (any orientation).
    n_nodes : int
        Number of nodes of the mesh the ids refer to.
    pattern : wcm_flow.assembly.DarcyPattern, optional
        CSR pattern to scatter into (:meth:`add_to`); it must couple every quad's nodes.

    Attributes
    ----------
    nodes : ndarray of int
        The film's nodes (sorted).
    """

    def __init__(self, quads, n_nodes, pattern=None):
        self.quads = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
        self.n = int(n_nodes)
        self.nodes = np.unique(self.quads)
        self._n, self._dn = _shape(GAUSS)
        rows = np.repeat(self.quads, 4, axis=1).ravel()
        cols = np.tile(self.quads, (1, 4)).ravel()
        self._rows, self._cols = rows, cols
        self._pos = None
        if pattern is not None:
            keys = pattern.rows.astype(np.int64) * self.n + pattern.indices
            want = rows * self.n + cols
            pos = np.searchsorted(keys, want)
            if np.any(pos >= keys.size) or np.any(keys[np.minimum(pos, keys.size - 1)] != want):
                raise ValueError("film quads couple nodes the Darcy pattern does not")
            self._pos = pos

    def _metric(self, x):
        """Covariant tangents' metric at the Gauss points: (G⁻¹ (k, q, 2, 2), √det G)."""
        X = np.asarray(x, dtype=float)[self.quads]                 # (k, 4, 3)
        a = np.einsum("qaj,kai->kqji", self._dn, X)                # (k, q, 2, 3)
        g = np.einsum("kqji,kqli->kqjl", a, a)
        det = g[..., 0, 0] * g[..., 1, 1] - g[..., 0, 1] * g[..., 1, 0]
        inv = np.stack([np.stack([g[..., 1, 1], -g[..., 0, 1]], -1),
                        np.stack([-g[..., 1, 0], g[..., 0, 0]], -1)], -2) / det[..., None, None]
        return inv, np.sqrt(det)

    def element_matrices(self, x, h, mu):
        """C_e (k, 4, 4) = ∫ (h³/(12 μ)) ∇_s N_a · ∇_s N_b da per quad, mm³/(MPa s).

        Parameters
        ----------
        x : ndarray (n, 3)
            Node positions (mm).
        h : ndarray (n,)
            Film thickness at the nodes (mm); only the film's nodes are read.
        mu : float
            Viscosity (MPa s).
        """
        inv, jac = self._metric(x)
        hq = self._n @ np.asarray(h, dtype=float)[self.quads].T      # (q, k)
        c = (hq.T ** 3) / (12.0 * mu) * jac                           # (k, q)
        return np.einsum("kq,qaj,kqjl,qbl->kab", c, self._dn, inv, self._dn)

    def nodal_integrals(self, x, h):
        """(∫ N_a h da, ∫ N_a da) per node (n,): the film volume and the nodal area."""
        _, jac = self._metric(x)
        hq = self._n @ np.asarray(h, dtype=float)[self.quads].T      # (q, k)
        wv = np.einsum("qa,kq->ka", self._n, hq.T * jac)
        wa = np.einsum("qa,kq->ka", self._n, jac)
        vol = np.bincount(self.quads.ravel(), wv.ravel(), self.n)
        area = np.bincount(self.quads.ravel(), wa.ravel(), self.n)
        return vol, area

    def matrix(self, x, h, mu):
        """The film conductance C (n × n CSR) on its own (tests, stand-alone films)."""
        ke = self.element_matrices(x, h, mu)
        return sp.csr_matrix((ke.ravel(), (self._rows, self._cols)), shape=(self.n, self.n))

    def add_to(self, data, x, h, mu):
        """``data`` + C scattered into the pattern's CSR data array (a new array)."""
        if self._pos is None:
            raise ValueError("FilmOperator built without a pattern")
        out = np.array(data, dtype=float, copy=True)
        np.add.at(out, self._pos, self.element_matrices(x, h, mu).ravel())
        return out

    def thickness_jacobian(self, x, h, mu, p, step):
        """∂(C p + V/Δt)/∂h (n × n CSR): how the film's flux and volume rate change with
        the nodal thickness (the metric held fixed; Δt = ``step``).

        ∂(C p)_a/∂h_b = ∫ (3 h²/(12 μ)) N_b ∇_s N_a · ∇_s p da,
        ∂V_a/∂h_b = ∫ N_a N_b da.
        """
        inv, jac = self._metric(x)
        hq = (self._n @ np.asarray(h, dtype=float)[self.quads].T).T          # (k, q)
        pe = np.asarray(p, dtype=float)[self.quads]                         # (k, 4)
        gp = np.einsum("qbl,kb->kql", self._dn, pe)                          # dp/dξ
        flux = np.einsum("qaj,kqjl,kql->kqa", self._dn, inv, gp)             # ∇N_a·∇p
        c = 3.0 * hq**2 / (12.0 * mu) * jac
        ke = np.einsum("kq,kqa,qb->kab", c, flux, self._n)
        ke += np.einsum("kq,qa,qb->kab", jac / step, self._n, self._n)
        return sp.csr_matrix((ke.ravel(), (self._rows, self._cols)), shape=(self.n, self.n))

    def metric_jacobian(self, x, h, mu, p, step):
        """∂(C p + V/Δt)/∂x (n × 3n CSR) at fixed nodal thickness: how the film's flux and
        volume rate change when the surface's nodes move (in plane: the metric; along the
        normal: the tilt of the quads). Node-major columns (3 b + i).

        With the covariant tangents a_j = Σ_b ∂N_b/∂ξ_j x_b, G = [a_j · a_l], J = √det G
        and the surface gradients ∇_s N_b = Σ_j ∂N_b/∂ξ_j (G⁻¹ a)_j:

            ∂J/∂x_bi = J (∇_s N_b)_i,
            ∂G_jl/∂x_bi = ∂N_b/∂ξ_j a_li + a_ji ∂N_b/∂ξ_l,
            ∂(J G⁻¹)/∂x_bi = J ((∇_s N_b)_i G⁻¹ − G⁻¹ ∂G G⁻¹),

        so ∂(C p)_a/∂x_bi = Σ_q k_q ∂N_a/∂ξ · ∂(J G⁻¹) ∂p/∂ξ (k = h³/(12 μ)) and
        ∂V_a/∂x_bi = Σ_q N_a h_q J (∇_s N_b)_i.
        """
        X = np.asarray(x, dtype=float)[self.quads]                 # (k, 4, 3)
        dn, nq = self._dn, self._n
        a = np.einsum("qaj,kai->kqji", dn, X)                      # (k, q, 2, 3)
        inv, jac = self._metric(x)
        acon = np.einsum("kqjl,kqli->kqji", inv, a)                # contravariant tangents
        gs = np.einsum("qbj,kqji->kqbi", dn, acon)                 # ∇_s N_b (k, q, 4, 3)
        # ∂G_jl/∂x_bi (k, q, b, i, j, l)
        dg = (np.einsum("qbj,kqli->kqbijl", dn, a)
              + np.einsum("kqji,qbl->kqbijl", a, dn))
        dS = jac[..., None, None, None, None] * (
            gs[..., None, None] * inv[:, :, None, None]
            - np.einsum("kqjm,kqbimn,kqnl->kqbijl", inv, dg, inv))
        hq = (nq @ np.asarray(h, dtype=float)[self.quads].T).T              # (k, q)
        pe = np.asarray(p, dtype=float)[self.quads]
        gp = np.einsum("qbl,kb->kql", dn, pe)                                # ∂p/∂ξ
        kq = hq**3 / (12.0 * mu)
        ke = np.einsum("kq,qaj,kqbijl,kql->kabi", kq, dn, dS, gp)
        ke += np.einsum("qa,kq,kqbi->kabi", nq, hq * jac / step, gs)
        rows = np.broadcast_to(self.quads[:, :, None, None], ke.shape).ravel()
        cols = (3 * self.quads[:, None, :, None] + np.arange(3)).astype(np.int64)
        cols = np.broadcast_to(cols, ke.shape).ravel()
        return sp.csr_matrix((ke.ravel(), (rows, cols)), shape=(self.n, 3 * self.n))

    def surface_gradient(self, x, p):
        """∇_s p at each quad's centre (k, 3), MPa/mm."""
        n0, dn0 = _shape(np.zeros((1, 2)))
        X = np.asarray(x, dtype=float)[self.quads]
        a = np.einsum("aj,kai->kji", dn0[0], X)                   # (k, 2, 3)
        g = np.einsum("kji,kli->kjl", a, a)
        dp = np.einsum("aj,ka->kj", dn0[0], np.asarray(p, dtype=float)[self.quads])
        return np.einsum("kj,kjl,kli->ki", dp, np.linalg.inv(g), a)


def force_on_surface(op, x, p):
    """∫ p da over the film's quads (N): the film's normal force on the tool."""
    _, area = op.nodal_integrals(x, np.zeros(op.n))
    return float(np.dot(area, p))


__all__ = ["FilmOperator", "force_on_surface"]
