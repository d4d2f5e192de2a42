"""The 8-node hexahedron of the forming model: geometry, material point and kernel.

Element choice
--------------
Total Lagrangian hexahedron with **one-point integration and Flanagan–Belytschko
hourglass control** (Flanagan & Belytschko 1981, IJNME 17: 679), used as a
solid-shell in ply stacks (one or more elements per ply through the thickness).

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
exactly, the requirement of DESIGN §2.1. Out-of-plane shear does not change λ3.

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
from numba import njit, prange

from wcm_core import hexgeom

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
    gdir : ndarray (m, 3)
        Σ_a (B̄_a · d_i)² in the material directions (1/(2 L_i²) for a brick).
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
    gdir = np.einsum("mai,mdi->mda", bbar, frames) ** 2
    gdir = gdir.sum(axis=2)
    bsq = np.einsum("mai,mai->m", bbar, bbar)
    return (np.ascontiguousarray(bbar), vol, np.ascontiguousarray(gamma),
            np.ascontiguousarray(gdir), bsq)


# ---------------------------------------------------------------------------------------
# compaction laws (kind codes of wcm_forming.compaction)
@njit(cache=True)
def compaction_pressure(kind, row, tx, ty, tm, phi):
    """Compressive pressure p(φ) and dp/dφ of a compaction law (kernel form)."""
    if kind == 0:
        return 0.0, 0.0
    if kind == 1:   # kit-exponential
        phi_ref = row[0]
        if row[1] > 0.5:
            eps = math.log(phi / phi_ref)
            deps = 1.0 / phi
        else:
            eps = 1.0 - phi_ref / phi
            deps = phi_ref / (phi * phi)
        e0, eps0, a0, ei, eii, eiii = row[3], row[4], row[5], row[6], row[7], row[8]
        ex = 0.0
        if eps > eps0:
            ex = a0 * math.exp(ei * (eps - eii) + eiii)
        if row[2] > 0.5:    # secant reading
            return (e0 + ex) * eps, (e0 + ex + ex * ei * eps) * deps
        sig = e0 * eps
        if eps > eps0:
            sig += (ex - a0 * math.exp(ei * (eps0 - eii) + eiii)) / ei
        return sig, (e0 + ex) * deps
    if kind == 2:   # Toll power law
        phi_ref, k, n = row[0], row[1], row[2]
        return k * (phi ** n - phi_ref ** n), k * n * phi ** (n - 1.0)
    # monotone cubic table, linear outside
    nt = tx.shape[0]
    if phi <= tx[0]:
        return ty[0] + tm[0] * (phi - tx[0]), tm[0]
    if phi >= tx[nt - 1]:
        return ty[nt - 1] + tm[nt - 1] * (phi - tx[nt - 1]), tm[nt - 1]
    lo, hi = 0, nt - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if tx[mid] <= phi:
            lo = mid
        else:
            hi = mid
    h = tx[hi] - tx[lo]
    t = (phi - tx[lo]) / h
    h00 = (1 + 2 * t) * (1 - t) ** 2
    h10 = t * (1 - t) ** 2
    h01 = t * t * (3 - 2 * t)
    h11 = t * t * (t - 1)
    p = h00 * ty[lo] + h10 * h * tm[lo] + h01 * ty[hi] + h11 * h * tm[hi]
    d00 = 6 * t * t - 6 * t
    d10 = 3 * t * t - 4 * t + 1
    d01 = -d00
    d11 = 3 * t * t - 2 * t
    dp = (d00 * ty[lo] + d01 * ty[hi]) / h + d10 * tm[lo] + d11 * tm[hi]
    return p, dp


@njit(cache=True)
def membrane_stress(kind, r, e11, e22, e33, e12, e13, e23, out):
    """S in the material frame (out[0:6] = 11, 22, 33, 12, 13, 23) and tangents.

    out[6:9]: ∂S_ii/∂E_ii; out[9:12]: |∂S_ii/∂E_jj| for (12, 13, 23); out[12:15]: shear
    tangents ∂S_ij/∂γ_ij for (12, 13, 23).
    """
    if kind == 0:       # linear-elastic, r = (λ, μ)
        lam, mu = r[0], r[1]
        tr = e11 + e22 + e33
        out[0] = lam * tr + 2 * mu * e11
        out[1] = lam * tr + 2 * mu * e22
        out[2] = lam * tr + 2 * mu * e33
        out[3] = 2 * mu * e12
        out[4] = 2 * mu * e13
        out[5] = 2 * mu * e23
        out[6] = out[7] = out[8] = lam + 2 * mu
        out[9] = out[10] = out[11] = abs(lam)
        out[12] = out[13] = out[14] = mu
    elif kind == 1:     # orthotropic, r = C11 C22 C33 C12 C13 C23 G12 G13 G23
        out[0] = r[0] * e11 + r[3] * e22 + r[4] * e33
        out[1] = r[3] * e11 + r[1] * e22 + r[5] * e33
        out[2] = r[4] * e11 + r[5] * e22 + r[2] * e33
        out[3] = 2 * r[6] * e12
        out[4] = 2 * r[7] * e13
        out[5] = 2 * r[8] * e23
        out[6], out[7], out[8] = r[0], r[1], r[2]
        out[9], out[10], out[11] = abs(r[3]), abs(r[4]), abs(r[5])
        out[12], out[13], out[14] = r[6], r[7], r[8]
    else:               # udncf, r = E1t E1c E2 E2nl G12 G12nl G13 G23
        e1 = r[0] if e11 >= 0.0 else r[1]
        out[0] = e1 * e11
        out[1] = r[2] * e22 + r[3] * e22 ** 3
        out[2] = 0.0
        g = 2 * e12
        out[3] = r[4] * g + r[5] * g ** 3
        out[4] = 2 * r[6] * e13
        out[5] = 2 * r[7] * e23
        # the stable step takes the stiffer branch: a fiber that is in compression now may
        # be in tension within the step (a compression-based step is 45× too long then)
        out[6] = max(r[0], r[1])
        out[7] = r[2] + 3 * r[3] * e22 * e22
        out[8] = 0.0
        out[9] = out[10] = out[11] = 0.0
        out[12] = r[4] + 3 * r[5] * g * g
        out[13], out[14] = r[6], r[7]


@njit(cache=True)
def element_point(e, x, cells, bbar, vol, gamma, gdir, bsq, frames, mat, phi0, mem_kind,
                  mem_row, comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m, hg_coef, rho,
                  fe, sig, omega2, ehg, kdir, jac, work):
    """Internal force (fe[e], incl. hourglass), Cauchy stress and ω² bound of element e."""
    # F = Σ x_a ⊗ B̄_a
    f00 = f01 = f02 = f10 = f11 = f12 = f20 = f21 = f22 = 0.0
    for a in range(8):
        n = cells[e, a]
        x0, x1, x2 = x[n, 0], x[n, 1], x[n, 2]
        b0, b1, b2 = bbar[e, a, 0], bbar[e, a, 1], bbar[e, a, 2]
        f00 += x0 * b0
        f01 += x0 * b1
        f02 += x0 * b2
        f10 += x1 * b0
        f11 += x1 * b1
        f12 += x1 * b2
        f20 += x2 * b0
        f21 += x2 * b1
        f22 += x2 * b2
    # J = det F by the first row of the cofactor
    c00 = f11 * f22 - f12 * f21
    c01 = f12 * f20 - f10 * f22
    c02 = f10 * f21 - f11 * f20
    J = f00 * c00 + f01 * c01 + f02 * c02
    jac[e] = J
    if not J > 0.0:
        for a in range(8):
            fe[e, a, 0] = fe[e, a, 1] = fe[e, a, 2] = 0.0
        omega2[e] = 0.0
        return
    # C = FᵀF
    C00 = f00 * f00 + f10 * f10 + f20 * f20
    C11 = f01 * f01 + f11 * f11 + f21 * f21
    C22 = f02 * f02 + f12 * f12 + f22 * f22
    C01 = f00 * f01 + f10 * f11 + f20 * f21
    C02 = f00 * f02 + f10 * f12 + f20 * f22
    C12 = f01 * f02 + f11 * f12 + f21 * f22
    # material directions (rows of the reference frame)
    a0, a1, a2 = frames[e, 0, 0], frames[e, 0, 1], frames[e, 0, 2]
    p0, p1, p2 = frames[e, 1, 0], frames[e, 1, 1], frames[e, 1, 2]
    n0, n1, n2 = frames[e, 2, 0], frames[e, 2, 1], frames[e, 2, 2]
    # C·d for the three directions
    ca0 = C00 * a0 + C01 * a1 + C02 * a2
    ca1 = C01 * a0 + C11 * a1 + C12 * a2
    ca2 = C02 * a0 + C12 * a1 + C22 * a2
    cp0 = C00 * p0 + C01 * p1 + C02 * p2
    cp1 = C01 * p0 + C11 * p1 + C12 * p2
    cp2 = C02 * p0 + C12 * p1 + C22 * p2
    cn0 = C00 * n0 + C01 * n1 + C02 * n2
    cn1 = C01 * n0 + C11 * n1 + C12 * n2
    cn2 = C02 * n0 + C12 * n1 + C22 * n2
    caa = a0 * ca0 + a1 * ca1 + a2 * ca2
    cpp = p0 * cp0 + p1 * cp1 + p2 * cp2
    cnn = n0 * cn0 + n1 * cn1 + n2 * cn2
    cap = a0 * cp0 + a1 * cp1 + a2 * cp2
    can = a0 * cn0 + a1 * cn1 + a2 * cn2
    cpn = p0 * cn0 + p1 * cn1 + p2 * cn2
    k = mat[e]
    membrane_stress(mem_kind[k], mem_row[k], 0.5 * (caa - 1.0), 0.5 * (cpp - 1.0),
                    0.5 * (cnn - 1.0), 0.5 * cap, 0.5 * can, 0.5 * cpn, work[e])
    w = work[e]
    s11, s22, s33, s12, s13, s23 = w[0], w[1], w[2], w[3], w[4], w[5]
    # S = Σ S_pq d_p ⊗ d_q in the reference axes
    S00 = (s11 * a0 * a0 + s22 * p0 * p0 + s33 * n0 * n0
           + 2 * (s12 * a0 * p0 + s13 * a0 * n0 + s23 * p0 * n0))
    S11 = (s11 * a1 * a1 + s22 * p1 * p1 + s33 * n1 * n1
           + 2 * (s12 * a1 * p1 + s13 * a1 * n1 + s23 * p1 * n1))
    S22 = (s11 * a2 * a2 + s22 * p2 * p2 + s33 * n2 * n2
           + 2 * (s12 * a2 * p2 + s13 * a2 * n2 + s23 * p2 * n2))
    S01 = (s11 * a0 * a1 + s22 * p0 * p1 + s33 * n0 * n1
           + s12 * (a0 * p1 + p0 * a1) + s13 * (a0 * n1 + n0 * a1) + s23 * (p0 * n1 + n0 * p1))
    S02 = (s11 * a0 * a2 + s22 * p0 * p2 + s33 * n0 * n2
           + s12 * (a0 * p2 + p0 * a2) + s13 * (a0 * n2 + n0 * a2) + s23 * (p0 * n2 + n0 * p2))
    S12 = (s11 * a1 * a2 + s22 * p1 * p2 + s33 * n1 * n2
           + s12 * (a1 * p2 + p1 * a2) + s13 * (a1 * n2 + n1 * a2) + s23 * (p1 * n2 + n1 * p2))
    # nominal tangents per material direction: S_ii + λ_i² ∂S_ii/∂E_ii
    k1 = max(s11, 0.0) + caa * w[6]
    k2 = max(s22, 0.0) + cpp * w[7]
    k3 = max(s33, 0.0) + cnn * w[8]
    q12 = math.sqrt(caa * cpp) * w[9]
    q13 = math.sqrt(caa * cnn) * w[10]
    q23 = math.sqrt(cpp * cnn) * w[11]
    # compaction on the thickness stretch λ3 = 1/sqrt(n0·C⁻¹·n0); C⁻¹ = cof(C)/det C
    ck = comp_kind[k]
    lam3 = 1.0
    mn0 = mn1 = mn2 = 0.0
    if ck != 0:
        i00 = C11 * C22 - C12 * C12
        i01 = C02 * C12 - C01 * C22
        i02 = C01 * C12 - C02 * C11
        i11 = C00 * C22 - C02 * C02
        i12 = C01 * C02 - C00 * C12
        i22 = C00 * C11 - C01 * C01
        detc = J * J
        mn0 = (i00 * n0 + i01 * n1 + i02 * n2) / detc
        mn1 = (i01 * n0 + i11 * n1 + i12 * n2) / detc
        mn2 = (i02 * n0 + i12 * n1 + i22 * n2) / detc
        lam3 = 1.0 / math.sqrt(n0 * mn0 + n1 * mn1 + n2 * mn2)
        phi = phi0[e] / lam3
        t0, t1 = tab_ptr[k], tab_ptr[k + 1]
        pc, dpc = compaction_pressure(ck, comp_row[k], tab_x[t0:t1], tab_y[t0:t1],
                                      tab_m[t0:t1], phi)
        sc = -pc * lam3 ** 3     # S_c = −p λ3³ m⊗m
        S00 += sc * mn0 * mn0
        S11 += sc * mn1 * mn1
        S22 += sc * mn2 * mn2
        S01 += sc * mn0 * mn1
        S02 += sc * mn0 * mn2
        S12 += sc * mn1 * mn2
        k3 += abs(dpc) * phi / lam3        # |d(−p)/dλ3| = p'(φ) φ0/λ3²
    # P = F S ; f_a = V0 P B̄_a
    P00 = f00 * S00 + f01 * S01 + f02 * S02
    P01 = f00 * S01 + f01 * S11 + f02 * S12
    P02 = f00 * S02 + f01 * S12 + f02 * S22
    P10 = f10 * S00 + f11 * S01 + f12 * S02
    P11 = f10 * S01 + f11 * S11 + f12 * S12
    P12 = f10 * S02 + f11 * S12 + f12 * S22
    P20 = f20 * S00 + f21 * S01 + f22 * S02
    P21 = f20 * S01 + f21 * S11 + f22 * S12
    P22 = f20 * S02 + f21 * S12 + f22 * S22
    v0 = vol[e]
    for a in range(8):
        b0, b1, b2 = bbar[e, a, 0], bbar[e, a, 1], bbar[e, a, 2]
        fe[e, a, 0] = v0 * (P00 * b0 + P01 * b1 + P02 * b2)
        fe[e, a, 1] = v0 * (P10 * b0 + P11 * b1 + P12 * b2)
        fe[e, a, 2] = v0 * (P20 * b0 + P21 * b1 + P22 * b2)
    # Cauchy σ = P Fᵀ / J
    sig[e, 0, 0] = (P00 * f00 + P01 * f01 + P02 * f02) / J
    sig[e, 0, 1] = (P00 * f10 + P01 * f11 + P02 * f12) / J
    sig[e, 0, 2] = (P00 * f20 + P01 * f21 + P02 * f22) / J
    sig[e, 1, 1] = (P10 * f10 + P11 * f11 + P12 * f12) / J
    sig[e, 1, 2] = (P10 * f20 + P11 * f21 + P12 * f22) / J
    sig[e, 2, 2] = (P20 * f20 + P21 * f21 + P22 * f22) / J
    sig[e, 1, 0] = sig[e, 0, 1]
    sig[e, 2, 0] = sig[e, 0, 2]
    sig[e, 2, 1] = sig[e, 1, 2]
    # stable-step bound (Gershgorin on G^½ A G^½, G diagonal in the material frame)
    g1, g2, g3 = gdir[e, 0], gdir[e, 1], gdir[e, 2]
    r1 = g1 * k1 + math.sqrt(g1 * g2) * q12 + math.sqrt(g1 * g3) * q13
    r2 = g2 * k2 + math.sqrt(g1 * g2) * q12 + math.sqrt(g2 * g3) * q23
    r3 = g3 * k3 + math.sqrt(g1 * g3) * q13 + math.sqrt(g2 * g3) * q23
    r4 = (g1 + g2) * w[12]
    r5 = (g1 + g3) * w[13]
    r6 = (g2 + g3) * w[14]
    lam = max(r1, r2, r3, r4, r5, r6)
    om2 = 8.0 * lam / rho[e]
    kdir[e, 0], kdir[e, 1], kdir[e, 2] = k1, k2, k3
    # hourglass amplitudes along the reference material directions (see module doc)
    ua0, ua1, ua2 = a0, a1, a2
    ub0, ub1, ub2 = p0, p1, p2
    un0, un1, un2 = n0, n1, n2
    if hg_coef > 0.0:
        # incremental: Q_ik += k_i Δq_ik, with q and Q kept in work[e, 15:27] and [27:39]
        # stiffnesses frozen per coupling step in work[e, 39:42] (see the module doc)
        kh1, kh2, kh3 = w[39], w[40], w[41]
        dw = 0.0
        for m in range(4):
            q1 = q2 = q3 = 0.0
            for a in range(8):
                n = cells[e, a]
                ga = gamma[e, m, a]
                q1 += ga * (x[n, 0] * ua0 + x[n, 1] * ua1 + x[n, 2] * ua2)
                q2 += ga * (x[n, 0] * ub0 + x[n, 1] * ub1 + x[n, 2] * ub2)
                q3 += ga * (x[n, 0] * un0 + x[n, 1] * un1 + x[n, 2] * un2)
            iq, iQ = 15 + 3 * m, 27 + 3 * m
            d1, d2, d3 = q1 - w[iq], q2 - w[iq + 1], q3 - w[iq + 2]
            t1 = w[iQ] + kh1 * d1
            t2 = w[iQ + 1] + kh2 * d2
            t3 = w[iQ + 2] + kh3 * d3
            dw += 0.5 * ((w[iQ] + t1) * d1 + (w[iQ + 1] + t2) * d2 + (w[iQ + 2] + t3) * d3)
            w[iq], w[iq + 1], w[iq + 2] = q1, q2, q3
            w[iQ], w[iQ + 1], w[iQ + 2] = t1, t2, t3
            for a in range(8):
                ga = gamma[e, m, a]
                fe[e, a, 0] += ga * (t1 * ua0 + t2 * ub0 + t3 * un0)
                fe[e, a, 1] += ga * (t1 * ua1 + t2 * ub1 + t3 * un1)
                fe[e, a, 2] += ga * (t1 * ua2 + t2 * ub2 + t3 * un2)
        ehg[e] += dw
        om2 = max(om2, max(kh1, kh2, kh3) / (rho[e] * v0))
    omega2[e] = om2


@njit(parallel=True, cache=True)
def element_forces(x, cells, bbar, vol, gamma, gdir, bsq, frames, mat, phi0, mem_kind,
                   mem_row, comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m, hg_coef, rho,
                   fe, sig, omega2, ehg, kdir, jac, work):
    """Run :func:`element_point` on every element (parallel, each writes only its own rows)."""
    for e in prange(cells.shape[0]):
        element_point(e, x, cells, bbar, vol, gamma, gdir, bsq, frames, mat, phi0, mem_kind,
                      mem_row, comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m, hg_coef,
                      rho, fe, sig, omega2, ehg, kdir, jac, work)


@njit(parallel=True, cache=True)
def gather(fe, node_ptr, node_ent, out):
    """Nodal sum out[n] = Σ fe over the (element, corner) entries of node n (no races)."""
    flat = fe.reshape(-1, 3)
    for n in prange(out.shape[0]):
        s0 = s1 = s2 = 0.0
        for j in range(node_ptr[n], node_ptr[n + 1]):
            i = node_ent[j]
            s0 += flat[i, 0]
            s1 += flat[i, 1]
            s2 += flat[i, 2]
        out[n, 0], out[n, 1], out[n, 2] = s0, s1, s2


def node_element_map(cells, n_nodes):
    """CSR map node -> flat (element·8 + corner) entries, for :func:`gather`."""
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
