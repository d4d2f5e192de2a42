"""The 8-node hexahedron of the forming model: geometry, material point and kernel.

Element choice
--------------
Total Lagrangian hexahedron with **one-point integration and Flanagan–Belytschko
hourglass control** (Flanagan & Belytschko 1981, "A uniform strain hexahedron and
quadrilateral with orthogonal hourglass control", IJNME 17: 679), used as a solid-shell
in ply stacks (one or more elements per ply through the thickness).

- The deformation gradient is F = Σ_a x_a ⊗ B̄_a with the *uniform gradient*
  B̄_a = (1/V0) ∫ ∂N_a/∂X dV0 (exact with 2×2×2 Gauss points). Σ_a X_a ⊗ B̄_a = I and
  the divergence theorem make it pass the patch test on distorted meshes.
- Internal force f_a = V0 · P · B̄_a with P = F S (first Piola–Kirchhoff).
- Hourglass: FB vectors γ_k = (h_k − (h_k·X_b) B̄_b)/8 (k = 4 modes) are orthogonal to
  every linear field, so any affine motion x = A X + c (homogeneous deformation, rigid
  rotation) has zero hourglass amplitude q_ik = Σ_a γ_ka (x_a · d_i) and no hourglass
  force. The stiffness of direction i is k_i = c_hg · K_i · V0 · Σ_a |B̄_a|², with K_i
  a modulus of the material in direction i: the membrane law's small-strain modulus in
  the ply plane (for udncf the fiber *tension* modulus), the current thickness tangent
  (compaction stiffening) through the thickness, frozen over each coupling step;
  generalized forces are incremental, Q_ik ← Q_ik + k_i Δq_ik. A stiffness following
  the instantaneous tangent pumps energy into the mesh whenever the tangent oscillates
  (udncf fibers switch between tension and compression stiffness 2000× apart): a
  laterally free stack blew up that way, in total and in incremental form alike, and
  even when updated only between coupling steps. Soft directions get soft control.
  The directions d_i are the *reference* material directions: amplitudes linear in x
  make the hourglass forces conservative. Taking them in the rotating current frame
  instead (force direction following the deformation) made a laterally free stack
  flutter: a stiff fiber-direction hourglass force that turns with the soft shear is
  a follower load. The price: after large rotations (> ~30°) the stiff hourglass
  resistance stays with the reference fiber direction. The hourglass work ∫ Q dq is
  reported separately from the internal energy.
- One element through a ply carries bending through hourglass stiffness only (as
  Abaqus C3D8R): use several elements through the stack for bending.

Material point
--------------
S = S_membrane(E) + S_compaction, E = ½(FᵀF − I) in the reference material frame (see
:mod:`wcm_forming.materials`). The compaction law acts on the thickness stretch
λ3 = 1/|F⁻ᵀ n0| (distance between deformed ply planes) through the energy w(λ3) with
w'(λ3) = −p(φ), φ = φ0/λ3. Then S_c = −p λ3³ m⊗m with m = C⁻¹ n0 and the Cauchy
stress is σ_c = −p (λ3/J) n⊗n: in pure thickness compaction (λ3 = J) σ33 = −p(φ0/J)
exactly: laterally confined compaction carries exactly the law's pressure at the
current fiber volume content. Out-of-plane shear does not change λ3.

Stable time step
----------------
For lumped mass ρV0/8 per node, the element's uniform-strain eigenvalues are those of
(8/ρ) G^½ A G^½ with G_ij = Σ_a B̄_a·d_i B̄_a·d_j and A the tangent in the material
frame. G is taken diagonal in the material frame (exact for bricks aligned with the
plies) and λ_max is bounded by Gershgorin's row sums; normal tangents are nominal
(dP_ii/dλ_i = S_ii + λ_i² ∂S_ii/∂E_ii, and dp/dλ3 for compaction), so the bound follows
compaction stiffening. A bilinear law takes its stiffer branch (udncf: the fiber tension
modulus even while the fibers are in compression), because the branch can switch
within a step; following the current branch made selective mass scaling blow up. The
hourglass modes are orthogonal to the uniform-strain modes:
ω² = max(ω²_uniform, ω²_hourglass), dt_e = 2/ω. For a one-dimensional bar this is the
exact Courant limit L/c.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wcm_core import hexgeom

from .law_kernels import compaction_pressure, membrane_stress

#: hourglass base vectors h_k over the 8 corners (ξη, ηζ, ζξ, ξηζ)
HOURGLASS_BASE = np.stack([
    hexgeom.CORNERS[:, 0] * hexgeom.CORNERS[:, 1],
    hexgeom.CORNERS[:, 1] * hexgeom.CORNERS[:, 2],
    hexgeom.CORNERS[:, 2] * hexgeom.CORNERS[:, 0],
    hexgeom.CORNERS[:, 0] * hexgeom.CORNERS[:, 1] * hexgeom.CORNERS[:, 2],
])


def element_geometry(points, cells, frames):
    """Reference quantities of every element.

    Returns
    -------
    bbar : ndarray (m, 8, 3)
        Uniform gradients B̄_a = (1/V0) ∫ ∂N_a/∂X dV0.
    vol : ndarray (m,)
        Reference volumes V0.
    gamma : ndarray (m, 4, 8)
        Flanagan–Belytschko hourglass vectors.
    gdir : ndarray (m, 6)
        g_i = Σ_a (B̄_a · d_i)² in the material directions (1/(2 L_i²) for a brick), then
        √(g1 g2), √(g1 g3), √(g2 g3) for the step bound.
    bsq : ndarray (m,)
        Σ_a |B̄_a|².
    """
    xe = points[cells]                                      # (m, 8, 3)
    dn = hexgeom.shape_gradients(hexgeom.GAUSS2)            # (q, 8, 3)
    jac = np.einsum("mai,qaj->mqij", xe, dn)                # dX/dξ
    det = np.linalg.det(jac)
    if np.any(det <= 0):
        e = int(np.flatnonzero(det.min(axis=1) <= 0)[0])
        raise ValueError(f"element {e} is inverted or degenerate in the reference mesh")
    jinv = np.linalg.inv(jac)
    # ∂N_a/∂X = dN/dξ · (dX/dξ)⁻¹, weighted by det (Gauss weights 1)
    grad = np.einsum("qaj,mqji->mqai", dn, jinv)
    vol = det.sum(axis=1)
    bbar = np.einsum("mqai,mq->mai", grad, det) / vol[:, None, None]
    hx = np.einsum("ka,mai->mki", HOURGLASS_BASE, xe)       # h_k · X_i
    gamma = (HOURGLASS_BASE[None] - np.einsum("mki,mai->mka", hx, bbar)) / 8.0
    g = (np.einsum("mai,mdi->mda", bbar, frames) ** 2).sum(axis=2)
    gdir = np.concatenate([g, np.sqrt(g[:, [0, 0, 1]] * g[:, [1, 2, 2]])], axis=1)
    bsq = np.einsum("mai,mai->m", bbar, bbar)
    return (np.ascontiguousarray(bbar), vol, np.ascontiguousarray(gamma),
            np.ascontiguousarray(gdir), bsq)


@njit(cache=True, error_model="numpy", inline="always")
def deformation_measures(f00, f01, f02, f10, f11, f12, f20, f21, f22):
    """J = det F̃ and C̃ = F̃ᵀF̃ in the material frame (caa = a0·C·a0, cap = a0·C·b0, ...)
    of F̃ = F R0ᵀ given by its components; ``(J, caa, cpp, cnn, cap, can, cpn)``."""
    J = (f00 * (f11 * f22 - f12 * f21) + f01 * (f12 * f20 - f10 * f22)
         + f02 * (f10 * f21 - f11 * f20))
    return (J, f00 * f00 + f10 * f10 + f20 * f20, f01 * f01 + f11 * f11 + f21 * f21,
            f02 * f02 + f12 * f12 + f22 * f22, f00 * f01 + f10 * f11 + f20 * f21,
            f00 * f02 + f10 * f12 + f20 * f22, f01 * f02 + f11 * f12 + f21 * f22)


@njit(cache=True, error_model="numpy", inline="always")
def material_point(k, phi0e, J, caa, cpp, cnn, cap, can, cpn, mem_kind, mem_row, comp_kind,
                   comp_row, tab_ptr, tab_x, tab_y, tab_m):
    """Second Piola–Kirchhoff stress S̃ (material frame) of material k at C̃ and the
    tangents of the step bound, as a 15-tuple (S11, S22, S33, S12, S13, S23; nominal
    tangents k1, k2, k3; couplings q12, q13, q23; shear tangents t12, t13, t23).

    Shared by the explicit element (:func:`element_point`) and the implicit tangent
    (:mod:`wcm_forming.stiffness`), so both integrators see the same material.
    """
    (s11, s22, s33, s12, s13, s23, d11, d22, d33, c12, c13, c23, t12, t13,
     t23) = membrane_stress(mem_kind[k], mem_row, k, 0.5 * (caa - 1.0), 0.5 * (cpp - 1.0),
                            0.5 * (cnn - 1.0), 0.5 * cap, 0.5 * can, 0.5 * cpn)
    # nominal tangents per material direction: S_ii + λ_i² ∂S_ii/∂E_ii
    k1 = max(s11, 0.0) + caa * d11
    k2 = max(s22, 0.0) + cpp * d22
    k3 = max(s33, 0.0) + cnn * d33
    # couplings λ_i λ_j |∂S_ii/∂E_jj|, with λ_i λ_j ≤ (λ_i² + λ_j²)/2 (no square roots)
    q12 = 0.5 * (caa + cpp) * c12
    q13 = 0.5 * (caa + cnn) * c13
    q23 = 0.5 * (cpp + cnn) * c23
    # compaction on the thickness stretch λ3 = 1/sqrt(n0·C⁻¹·n0) = 1/sqrt(C̃⁻¹_33)
    ck = comp_kind[k]
    if ck != 0:
        detc = J * J
        m0 = (cap * cpn - can * cpp) / detc         # C̃⁻¹ e3 (cofactor column 3)
        m1 = (cap * can - caa * cpn) / detc
        m2 = (caa * cpp - cap * cap) / detc
        lam3 = 1.0 / math.sqrt(m2)
        phi = phi0e / lam3
        pc, dpc = compaction_pressure(ck, comp_row, k, tab_x, tab_y, tab_m, tab_ptr[k],
                                      tab_ptr[k + 1], phi)
        sc = -pc * lam3 ** 3     # S_c = −p λ3³ m⊗m
        s11 += sc * m0 * m0
        s22 += sc * m1 * m1
        s33 += sc * m2 * m2
        s12 += sc * m0 * m1
        s13 += sc * m0 * m2
        s23 += sc * m1 * m2
        k3 += abs(dpc) * phi / lam3        # |d(−p)/dλ3| = p'(φ) φ0/λ3²
    return (s11, s22, s33, s12, s13, s23, k1, k2, k3, q12, q13, q23, t12, t13, t23)


@njit(cache=True, error_model="numpy", inline="always")
def _hourglass_mode(hq, hf, e, m, kh1, kh2, kh3, h0, h1, h2, a0, a1, a2, p0, p1, p2, n0, n1,
                    n2):
    """One hourglass mode m: amplitudes q_i = H·d_i (state hq[e, m]), incremental
    Q_i += k_i Δq_i (state hf[e, m]); returns Σ_i Q_i d_i and the work."""
    q1 = h0 * a0 + h1 * a1 + h2 * a2
    q2 = h0 * p0 + h1 * p1 + h2 * p2
    q3 = h0 * n0 + h1 * n1 + h2 * n2
    d1, d2, d3 = q1 - hq[e, m, 0], q2 - hq[e, m, 1], q3 - hq[e, m, 2]
    Q1, Q2, Q3 = hf[e, m, 0], hf[e, m, 1], hf[e, m, 2]
    t1 = Q1 + kh1 * d1
    t2 = Q2 + kh2 * d2
    t3 = Q3 + kh3 * d3
    dw = 0.5 * ((Q1 + t1) * d1 + (Q2 + t2) * d2 + (Q3 + t3) * d3)
    hq[e, m, 0], hq[e, m, 1], hq[e, m, 2] = q1, q2, q3
    hf[e, m, 0], hf[e, m, 1], hf[e, m, 2] = t1, t2, t3
    return (t1 * a0 + t2 * p0 + t3 * n0, t1 * a1 + t2 * p1 + t3 * n1,
            t1 * a2 + t2 * p2 + t3 * n2, dw)


@njit(cache=True, error_model="numpy", inline="always")
def element_point(e, x, cells, bmat, vol, gamma, gdir, frames, mat, phi0, mem_kind, mem_row,
                  comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m, hg_coef, rho, fe, sig,
                  omega2, ehg, kdir, jac, hg_q, hg_f, hg_k):
    """Internal force (fe[e], incl. hourglass), Cauchy stress and ω² bound of element e.

    ``bmat`` holds the uniform gradients in the material frame, B̃_a = R0 B̄_a (R0 rows
    a0, b0, n0), so that F̃ = Σ x_a ⊗ B̃_a = F R0ᵀ, C̃ = F̃ᵀF̃ is C in the material frame,
    P̃ = F̃ S̃ and f_a = V0 P̃ B̃_a: no rotation of S is needed.
    """
    # F̃ = F R0ᵀ: columns F a0, F b0, F n0
    f00 = f01 = f02 = f10 = f11 = f12 = f20 = f21 = f22 = 0.0
    for a in range(8):
        n = cells[e, a]
        x0, x1, x2 = x[n, 0], x[n, 1], x[n, 2]
        b0, b1, b2 = bmat[e, a, 0], bmat[e, a, 1], bmat[e, a, 2]
        f00 += x0 * b0
        f01 += x0 * b1
        f02 += x0 * b2
        f10 += x1 * b0
        f11 += x1 * b1
        f12 += x1 * b2
        f20 += x2 * b0
        f21 += x2 * b1
        f22 += x2 * b2
    # J = det F̃ = det F (R0 is a rotation); C̃ = F̃ᵀF̃ in the material frame
    J, caa, cpp, cnn, cap, can, cpn = deformation_measures(f00, f01, f02, f10, f11, f12,
                                                           f20, f21, f22)
    jac[e] = J
    if not J > 0.0:
        for a in range(8):
            fe[e, a, 0] = fe[e, a, 1] = fe[e, a, 2] = 0.0
        omega2[e] = 0.0
        return
    k = mat[e]
    (s11, s22, s33, s12, s13, s23, k1, k2, k3, q12, q13, q23, t12, t13,
     t23) = material_point(k, phi0[e], J, caa, cpp, cnn, cap, can, cpn, mem_kind, mem_row,
                           comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m)
    # P̃ = F̃ S̃
    P00 = f00 * s11 + f01 * s12 + f02 * s13
    P01 = f00 * s12 + f01 * s22 + f02 * s23
    P02 = f00 * s13 + f01 * s23 + f02 * s33
    P10 = f10 * s11 + f11 * s12 + f12 * s13
    P11 = f10 * s12 + f11 * s22 + f12 * s23
    P12 = f10 * s13 + f11 * s23 + f12 * s33
    P20 = f20 * s11 + f21 * s12 + f22 * s13
    P21 = f20 * s12 + f21 * s22 + f22 * s23
    P22 = f20 * s13 + f21 * s23 + f22 * s33
    v0 = vol[e]
    # Cauchy σ = P̃ F̃ᵀ / J (global axes)
    rj = 1.0 / J
    sig[e, 0, 0] = (P00 * f00 + P01 * f01 + P02 * f02) * rj
    sig[e, 0, 1] = (P00 * f10 + P01 * f11 + P02 * f12) * rj
    sig[e, 0, 2] = (P00 * f20 + P01 * f21 + P02 * f22) * rj
    sig[e, 1, 1] = (P10 * f10 + P11 * f11 + P12 * f12) * rj
    sig[e, 1, 2] = (P10 * f20 + P11 * f21 + P12 * f22) * rj
    sig[e, 2, 2] = (P20 * f20 + P21 * f21 + P22 * f22) * rj
    sig[e, 1, 0] = sig[e, 0, 1]
    sig[e, 2, 0] = sig[e, 0, 2]
    sig[e, 2, 1] = sig[e, 1, 2]
    a0, a1, a2 = frames[e, 0, 0], frames[e, 0, 1], frames[e, 0, 2]
    p0, p1, p2 = frames[e, 1, 0], frames[e, 1, 1], frames[e, 1, 2]
    n0, n1, n2 = frames[e, 2, 0], frames[e, 2, 1], frames[e, 2, 2]
    # stable-step bound (Gershgorin on G^½ A G^½, G diagonal in the material frame)
    g1, g2, g3 = gdir[e, 0], gdir[e, 1], gdir[e, 2]
    w12, w13, w23 = gdir[e, 3] * q12, gdir[e, 4] * q13, gdir[e, 5] * q23
    r1 = g1 * k1 + w12 + w13
    r2 = g2 * k2 + w12 + w23
    r3 = g3 * k3 + w13 + w23
    r4 = (g1 + g2) * t12
    r5 = (g1 + g3) * t13
    r6 = (g2 + g3) * t23
    lam = max(r1, r2, r3, r4, r5, r6)
    om2 = 8.0 * lam / rho[e]
    kdir[e, 0], kdir[e, 1], kdir[e, 2] = k1, k2, k3
    # hourglass along the reference material directions (see the module doc):
    # H_m = Σ_a γ_ma x_a, q_im = H_m · d_i, Q_im += k_i Δq_im, f_a += Σ_m γ_ma Σ_i Q_im d_i
    T00 = T01 = T02 = T10 = T11 = T12 = T20 = T21 = T22 = T30 = T31 = T32 = 0.0
    if hg_coef > 0.0:
        h00 = h01 = h02 = h10 = h11 = h12 = h20 = h21 = h22 = h30 = h31 = h32 = 0.0
        for a in range(8):
            n = cells[e, a]
            x0, x1, x2 = x[n, 0], x[n, 1], x[n, 2]
            g = gamma[e, 0, a]
            h00 += g * x0
            h01 += g * x1
            h02 += g * x2
            g = gamma[e, 1, a]
            h10 += g * x0
            h11 += g * x1
            h12 += g * x2
            g = gamma[e, 2, a]
            h20 += g * x0
            h21 += g * x1
            h22 += g * x2
            g = gamma[e, 3, a]
            h30 += g * x0
            h31 += g * x1
            h32 += g * x2
        # stiffnesses frozen per coupling step
        kh1, kh2, kh3 = hg_k[e, 0], hg_k[e, 1], hg_k[e, 2]
        T00, T01, T02, dw0 = _hourglass_mode(hg_q, hg_f, e, 0, kh1, kh2, kh3, h00, h01, h02,
                                             a0, a1, a2, p0, p1, p2, n0, n1, n2)
        T10, T11, T12, dw1 = _hourglass_mode(hg_q, hg_f, e, 1, kh1, kh2, kh3, h10, h11, h12,
                                             a0, a1, a2, p0, p1, p2, n0, n1, n2)
        T20, T21, T22, dw2 = _hourglass_mode(hg_q, hg_f, e, 2, kh1, kh2, kh3, h20, h21, h22,
                                             a0, a1, a2, p0, p1, p2, n0, n1, n2)
        T30, T31, T32, dw3 = _hourglass_mode(hg_q, hg_f, e, 3, kh1, kh2, kh3, h30, h31, h32,
                                             a0, a1, a2, p0, p1, p2, n0, n1, n2)
        ehg[e] += dw0 + dw1 + dw2 + dw3
        om2 = max(om2, max(kh1, kh2, kh3) / (rho[e] * v0))
    # f_a = V0 P B̄_a + hourglass
    for a in range(8):
        b0, b1, b2 = bmat[e, a, 0], bmat[e, a, 1], bmat[e, a, 2]
        g0, g1, g2, g3 = gamma[e, 0, a], gamma[e, 1, a], gamma[e, 2, a], gamma[e, 3, a]
        fe[e, a, 0] = (v0 * (P00 * b0 + P01 * b1 + P02 * b2)
                       + g0 * T00 + g1 * T10 + g2 * T20 + g3 * T30)
        fe[e, a, 1] = (v0 * (P10 * b0 + P11 * b1 + P12 * b2)
                       + g0 * T01 + g1 * T11 + g2 * T21 + g3 * T31)
        fe[e, a, 2] = (v0 * (P20 * b0 + P21 * b1 + P22 * b2)
                       + g0 * T02 + g1 * T12 + g2 * T22 + g3 * T32)
    omega2[e] = om2


def node_element_map(cells, n_nodes):
    """CSR map node -> flat (element·8 + corner) entries: the nodal gather of fe."""
    flat = cells.ravel()
    order = np.argsort(flat, kind="stable")
    counts = np.bincount(flat, minlength=n_nodes)
    ptr = np.zeros(n_nodes + 1, dtype=np.int64)
    np.cumsum(counts, out=ptr[1:])
    return ptr, order.astype(np.int64)


# ---------------------------------------------------------------------------------------
def element_forces_numpy(x, cells, bbar, vol, gamma, frames, phi0, udncf, kit, kh):
    """The same element (udncf membrane + kit-exponential tangent law, nominal strain,
    hourglass from the undeformed state with stiffnesses ``kh`` (m, 3)) vectorised with
    numpy: the baseline of ``benchmarks/explicit_kernel.py`` and a cross-check of the
    kernel in the tests. Returns ``(fe, sigma)``.
    """
    xe = x[cells]                                            # (m, 8, 3)
    F = np.einsum("mai,maj->mij", xe, bbar)
    J = np.linalg.det(F)
    C = np.einsum("mki,mkj->mij", F, F)
    Em = 0.5 * (np.einsum("mpi,mij,mqj->mpq", frames, C, frames) - np.eye(3))
    E1t, E1c, E2, E2nl, G12, G12nl, G13, G23 = udncf[:8]
    s = np.zeros_like(Em)
    e11 = Em[:, 0, 0]
    s[:, 0, 0] = np.where(e11 >= 0, E1t, E1c) * e11
    s[:, 1, 1] = E2 * Em[:, 1, 1] + E2nl * Em[:, 1, 1] ** 3
    g = 2 * Em[:, 0, 1]
    s[:, 0, 1] = s[:, 1, 0] = G12 * g + G12nl * g ** 3
    s[:, 0, 2] = s[:, 2, 0] = 2 * G13 * Em[:, 0, 2]
    s[:, 1, 2] = s[:, 2, 1] = 2 * G23 * Em[:, 1, 2]
    S = np.einsum("mpi,mpq,mqj->mij", frames, s, frames)
    n0 = frames[:, 2, :]
    m = np.linalg.solve(C, n0[..., None])[..., 0]
    lam3 = 1.0 / np.sqrt(np.einsum("mi,mi->m", n0, m))
    phi = phi0 / lam3
    phi_ref, e0, eps0, a0, ei, eii, eiii = kit[0], kit[3], kit[4], kit[5], kit[6], kit[7], \
        kit[8]
    eps = 1.0 - phi_ref / phi
    ex = np.where(eps > eps0, a0 * np.exp(ei * (eps - eii) + eiii), 0.0)
    pc = e0 * eps + np.where(eps > eps0, (ex - a0 * np.exp(ei * (eps0 - eii) + eiii)) / ei, 0.0)
    S = S - (pc * lam3 ** 3)[:, None, None] * np.einsum("mi,mj->mij", m, m)
    P = np.einsum("mik,mkj->mij", F, S)
    fe = vol[:, None, None] * np.einsum("mij,maj->mai", P, bbar)
    sigma = np.einsum("mik,mjk->mij", P, F) / J[:, None, None]
    # hourglass along the reference material directions, first increment from q = 0
    d = frames
    q = np.einsum("mka,mai,mdi->mkd", gamma, xe, d)          # (m, 4 modes, 3 dirs)
    fe = fe + np.einsum("mka,mkd,mdi->mai", gamma, kh[:, None, :] * q, d)
    return fe, sigma
