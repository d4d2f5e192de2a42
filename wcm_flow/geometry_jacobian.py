"""How the resin balance of a saturated step changes with the node positions.

The nodal balance :meth:`wcm_flow.FlowSubmodel.saturated_system` solves is
r_a(x, p) = ∫ ∇N_a · w dv + s_a(x) with the flux-like vector

    w = (K/μ)(∇p − ρ_f g)  [+ (τ/Δt) ∇(p − p(t)) with the pressure stabilisation]

on the current geometry x. A monolithic u–p Newton needs ∂r/∂x. The source part ∂s/∂x
belongs to the skeleton's volume (the coupling differentiates it); this module gives the
rest, H = ∂(∫ ∇N_a · w dv)/∂x, element by element at the 2 × 2 × 2 Gauss points. With
∇N_a = J⁻ᵀ ∇_ξ N_a and dv = det J dξ,

    ∂(∇N_a)_i/∂x_bk = −(∇N_a)_k (∇N_b)_i,      ∂(det J)/∂x_bk = det J (∇N_b)_k,

so that, for a fixed tensor k in w = k(∇p − c),

    ∂/∂x_bk ∫ ∇N_a · w dv = ∫ [ (∇N_a · w)(∇N_b)_k − (∇N_a)_k (∇N_b · w)
                                − (∇p)_k (∇N_a · k ∇N_b) ] dv.

The permeability depends on the fiber volume content φ_e = φ0 V0/V_e (fibers conserve
their volume), so K(φ_e) adds ∫ ∇N_a · (∂K/∂φ)(∇p − ρ_f g) dv/μ · ∂φ_e/∂x_bk with
∂φ_e/∂x_bk = −(φ_e/V_e) ∂V_e/∂x_bk. The rotation of the material frame with the skeleton
is left out (it needs the skeleton's definition of the frame; in compaction the frame
does not rotate, and a Newton missing it converges linearly where it does):
``tests/test_flow_geometry_jacobian.py`` checks H against central differences.
"""

from __future__ import annotations

import numba
import numpy as np

from wcm_core import hexgeom, sparse_fast, threads

from .assembly import element_coordinates, gauss_point_gradients

_DN = np.ascontiguousarray(hexgeom.shape_gradients(hexgeom.GAUSS2))   # (8 qp, 8 nodes, 3)


@numba.njit(parallel=True, cache=True)
def _element_derivatives(x, cells, p, dp, kmu, dkmu, tau, rho_g, wet, dn, out):
    """out[e, a, b, k] = ∂r_a/∂x_bk of element e (see the module docstring).

    ``kmu`` K/μ, ``dkmu`` ∂(K/μ)/∂φ · ∂φ/∂V (per element, already times −φ/V), ``tau``
    τ/Δt applied to ``dp`` = p − p(t) (zeros: no stabilisation), ``rho_g`` ρ_f g on the
    ``wet`` elements.
    """
    m = cells.shape[0]
    for e in numba.prange(m):
        xe = element_coordinates(x, cells, e)
        for a in range(8):
            for b in range(8):
                for k in range(3):
                    out[e, a, b, k] = 0.0
        G = np.empty((8, 3))
        dvol = np.zeros((8, 3))         # ∂V_e/∂x_bk
        rphi = np.zeros(8)              # ∫ ∇N_a · (∂K/∂φ)/μ (∇p − ρg) dv
        g = np.empty(3)
        gs = np.empty(3)
        c = np.empty(3)
        w = np.empty(3)
        kg = np.empty((8, 3))
        tg = np.empty((8, 3))
        for i in range(3):
            c[i] = rho_g[i] if wet[e] else 0.0
        for q in range(8):
            det = gauss_point_gradients(xe, dn, q, G)
            if det <= 0.0:
                continue
            for i in range(3):
                g[i] = 0.0
                gs[i] = 0.0
            for a in range(8):
                for i in range(3):
                    g[i] += p[cells[e, a]] * G[a, i]
                    gs[i] += dp[cells[e, a]] * G[a, i]
            # w = K/μ (∇p − c) + τ/Δt ∇(p − p(t)); wd = ∂(K/μ)/∂φ (∇p − c)
            wd = np.empty(3)
            for i in range(3):
                w[i] = 0.0
                wd[i] = 0.0
                for j in range(3):
                    w[i] += kmu[e, i, j] * (g[j] - c[j]) + tau[e, i, j] * gs[j]
                    wd[i] += dkmu[e, i, j] * (g[j] - c[j])
            for a in range(8):
                for i in range(3):
                    kg[a, i] = 0.0
                    tg[a, i] = 0.0
                    for j in range(3):
                        kg[a, i] += kmu[e, i, j] * G[a, j]
                        tg[a, i] += tau[e, i, j] * G[a, j]
            for a in range(8):
                gw = G[a, 0] * w[0] + G[a, 1] * w[1] + G[a, 2] * w[2]
                rphi[a] += (G[a, 0] * wd[0] + G[a, 1] * wd[1] + G[a, 2] * wd[2]) * det
                for b in range(8):
                    bw = G[b, 0] * w[0] + G[b, 1] * w[1] + G[b, 2] * w[2]
                    akb = G[a, 0] * kg[b, 0] + G[a, 1] * kg[b, 1] + G[a, 2] * kg[b, 2]
                    atb = G[a, 0] * tg[b, 0] + G[a, 1] * tg[b, 1] + G[a, 2] * tg[b, 2]
                    for k in range(3):
                        out[e, a, b, k] += (gw * G[b, k] - G[a, k] * bw - g[k] * akb
                                            - gs[k] * atb) * det
            for b in range(8):
                for k in range(3):
                    dvol[b, k] += det * G[b, k]
        for a in range(8):
            for b in range(8):
                for k in range(3):
                    out[e, a, b, k] += rphi[a] * dvol[b, k]


class GeometryJacobian:
    """H = ∂(∫ ∇N_a · w dv)/∂x (n × 3n) of the saturated resin balance (module doc).

    Parameters
    ----------
    cells : ndarray (m, 8)
        Hexahedra (VTK order).
    n_nodes : int
    """

    def __init__(self, cells, n_nodes):
        self.cells = np.ascontiguousarray(cells, dtype=np.int64)
        self.n = int(n_nodes)
        m = len(cells)
        rows = np.broadcast_to(self.cells[:, :, None, None], (m, 8, 8, 3)).ravel()
        cols = np.broadcast_to(3 * self.cells[:, None, :, None]
                               + np.arange(3)[None, None, None, :], (m, 8, 8, 3)).ravel()
        # the CSR pattern once; each element entry's slot in its data array
        self._csr_index = None
        keys, self._slot = np.unique(rows * (3 * self.n) + cols, return_inverse=True)
        self._slot = self._slot.ravel()
        self._indices = (keys % (3 * self.n)).astype(np.int64)
        self._indptr = np.concatenate([[0], np.cumsum(np.bincount(keys // (3 * self.n),
                                                                  minlength=self.n))])

    def matrix(self, x, p, kmu, dkmu_dv, tau=None, dp=None, rho_g=None, wet=None):
        """The Jacobian at positions x and pressure p.

        Parameters
        ----------
        x : ndarray (n, 3)
        p : ndarray (n,)
            Pressure (MPa), fixed values included.
        kmu : ndarray (m, 3, 3)
            K/μ per element.
        dkmu_dv : ndarray (m, 3, 3)
            ∂(K/μ)/∂V_e per element (the permeability law's φ-derivative times
            ∂φ_e/∂V_e = −φ_e/V_e); zeros for a permeability that does not depend on φ.
        tau : ndarray (m, 3, 3), optional
            Pressure stabilisation τ/Δt (mm²/(MPa·s)), acting on ``dp`` = p − p(t).
        rho_g : ndarray (3,), optional
            ρ_f g (MPa/mm) on the ``wet`` elements (m,) bool.

        Returns
        -------
        scipy.sparse.csr_matrix (n × 3n)
        """
        m = len(self.cells)
        out = np.empty((m, 8, 8, 3))
        tau = np.zeros((m, 3, 3)) if tau is None else np.ascontiguousarray(tau, float)
        dp = np.zeros(self.n) if dp is None else np.ascontiguousarray(dp, float)
        rg = np.zeros(3) if rho_g is None else np.asarray(rho_g, dtype=float)
        wet = np.ones(m, dtype=np.bool_) if wet is None else np.asarray(wet, dtype=np.bool_)
        with threads.region("flow.geometry_jacobian", m):
            _element_derivatives(np.ascontiguousarray(x, float), self.cells,
                                 np.ascontiguousarray(p, float), dp,
                                 np.ascontiguousarray(kmu, float),
                                 np.ascontiguousarray(dkmu_dv, float), tau, rg, wet, _DN, out)
        data = np.bincount(self._slot, out.ravel(), minlength=len(self._indices))
        if self._csr_index is None:     # scipy's index dtype, once
            self._csr_index = (sparse_fast.index_array(self._indices),
                               sparse_fast.index_array(self._indptr))
        return sparse_fast.csr(data, *self._csr_index, (self.n, 3 * self.n))


__all__ = ["GeometryJacobian"]
