"""The skeleton materials of a scene as kernel tables, and their numba evaluation.

A material has a membrane law (:mod:`wcm_forming.materials`) and optionally a
compaction law (:mod:`wcm_forming.compaction`). The element kernel cannot call Python
objects, so :func:`pack_laws` turns them into tables: per material a membrane kind code
with a parameter row, a compaction kind code with a parameter row, and a slice of one
concatenated pressure table (φ, p, PCHIP slopes) for tabulated laws.
:func:`membrane_stress` and :func:`compaction_pressure` evaluate those tables inside
the kernels (inlined into :func:`wcm_forming.element.material_point`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wcm_core.schema import validate

from .compaction import N_PARAMS as N_COMP
from .compaction import KitExponential, make_compaction_law
from .materials import N_PARAMS as N_MEM
from .materials import make_membrane_law


def make_laws(materials):
    """Membrane and compaction law instances of the ``[materials.NAME]`` tables, in order.

    A udncf (or udncf-hyperelastic) material without a compaction law gets kit-exponential
    with its defaults (Table 1 of the KIT publication); the elastic laws get none.
    """
    mem, comp = [], []
    for name, m in materials.items():
        mem.append(make_membrane_law(m["membrane"], f"materials.{name}"))
        spec = m["compaction"]
        if spec is None and m["membrane"]["law"] in ("udncf", "udncf-hyperelastic"):
            spec = {"law": "kit-exponential", **validate(KitExponential.parameters, {})}
        comp.append(make_compaction_law(spec))
    return mem, comp


def material_of_elements(materials, mesh):
    """Material index of every element (−1: none; later materials win on overlaps)."""
    mat = -np.ones(mesh.n_elements, dtype=np.int64)
    for k, m in enumerate(materials.values()):
        mat[mesh.region_elements(m["region"])] = k
    return mat


def pack_laws(membrane, compaction):
    """The eight kernel tables of the laws (one entry per material).

    Returns
    -------
    tuple
        ``(membrane_kind, membrane_params, compaction_kind, compaction_params, table_ptr,
        table_phi, table_p, table_slope)``: kind codes (int64), parameter rows, and the
        offsets (n + 1,) of each material's slice of the concatenated pressure table.
    """
    nm = len(membrane)
    mem_kind = np.zeros(nm, dtype=np.int64)
    mem_row = np.zeros((nm, N_MEM))
    comp_kind = np.zeros(nm, dtype=np.int64)
    comp_row = np.zeros((nm, N_COMP))
    tx, ty, tm, tptr = [], [], [], [0]
    for k in range(nm):
        mem_kind[k], mem_row[k] = membrane[k].kernel_row()
        if compaction[k] is not None:
            kind, row, x_, y_, m_ = compaction[k].kernel_data()
            comp_kind[k], comp_row[k] = kind, row
        else:
            x_ = y_ = m_ = np.zeros(1)
        tx.append(x_)
        ty.append(y_)
        tm.append(m_)
        tptr.append(tptr[-1] + len(tx[-1]))
    return (mem_kind, mem_row, comp_kind, comp_row, np.asarray(tptr, dtype=np.int64),
            np.concatenate(tx), np.concatenate(ty), np.concatenate(tm))


# -- kernels (kind codes of wcm_forming.compaction and wcm_forming.materials) ------------
@njit(cache=True, error_model="numpy", inline="always")
def compaction_pressure(kind, rows, k, tx, ty, tm, t0, t1, phi):
    """Compressive pressure p(φ) and dp/dφ of a compaction law (kernel form)."""
    if kind == 0:
        return 0.0, 0.0
    if kind == 1:   # kit-exponential
        phi_ref = rows[k, 0]
        if rows[k, 1] > 0.5:
            eps = math.log(phi / phi_ref)
            deps = 1.0 / phi
        else:
            eps = 1.0 - phi_ref / phi
            deps = phi_ref / (phi * phi)
        e0, eps0, a0 = rows[k, 3], rows[k, 4], rows[k, 5]
        ei, eii, eiii = rows[k, 6], rows[k, 7], rows[k, 8]
        ex = 0.0
        if eps > eps0:
            ex = a0 * math.exp(ei * (eps - eii) + eiii)
        if rows[k, 2] > 0.5:    # secant reading
            return (e0 + ex) * eps, (e0 + ex + ex * ei * eps) * deps
        sig = e0 * eps
        if eps > eps0:
            sig += (ex - a0 * math.exp(ei * (eps0 - eii) + eiii)) / ei
        return sig, (e0 + ex) * deps
    if kind == 2:   # Toll power law
        phi_ref, kk, n = rows[k, 0], rows[k, 1], rows[k, 2]
        return kk * (phi ** n - phi_ref ** n), kk * n * phi ** (n - 1.0)
    # monotone cubic table, linear outside
    if phi <= tx[t0]:
        return ty[t0] + tm[t0] * (phi - tx[t0]), tm[t0]
    if phi >= tx[t1 - 1]:
        return ty[t1 - 1] + tm[t1 - 1] * (phi - tx[t1 - 1]), tm[t1 - 1]
    lo, hi = t0, t1 - 1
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


@njit(cache=True, error_model="numpy", inline="always")
def ncf_stress(rows, k, e11, e22, e12, e13, e23):
    """S and tangents of ``udncf-hyperelastic`` (the 15-tuple of :func:`membrane_stress`).

    r = (E1t, E1c, E2, E2_cubic, E2c, G12, G12_lock, γ_lock, w, G13, G23); S = 2 ∂W/∂C
    with the shear angle γ = asin(I8/√(I4 I6)) (equations in :mod:`wcm_forming.ncf_law`).
    """
    E1t, E1c, E2, E2n, E2c = rows[k, 0], rows[k, 1], rows[k, 2], rows[k, 3], rows[k, 4]
    G, Gl, gl, w, G13, G23 = (rows[k, 5], rows[k, 6], rows[k, 7], rows[k, 8], rows[k, 9],
                              rows[k, 10])
    i4 = 1.0 + 2.0 * e11
    i6 = 1.0 + 2.0 * e22
    q = math.sqrt(i4 * i6)
    c = 2.0 * e12 / q               # sin γ
    cg = math.sqrt(max(1.0 - c * c, 1e-300))
    ag = math.asin(min(abs(c), 1.0))
    # τ(γ): tangent rising by a smoothstep from γ_lock − w to γ_lock
    t = (ag - (gl - w)) / w
    if t <= 0.0:
        phi, sm = 0.0, 0.0
    elif t < 1.0:
        phi, sm = w * (t ** 3 - 0.5 * t ** 4), 3.0 * t * t - 2.0 * t ** 3
    else:
        phi, sm = 0.5 * w + (ag - gl), 1.0
    tau = G * ag + Gl * phi
    if c < 0.0:
        tau = -tau
    dtau = G + Gl * sm
    s1 = E1t * e11 if e11 >= 0.0 else E1c * e11
    if e22 >= 0.0:
        s2, d2 = E2 * e22 + E2n * e22 ** 3, E2 + 3.0 * E2n * e22 * e22
    else:
        s2, d2 = E2c * e22, E2c
    tc = tau * c / cg
    # ∂S12/∂(2E12) at fixed I4, I6: (τ' + τ tan γ)/(cos²γ I4 I6)
    t12 = (dtau + abs(tau) * abs(c) / cg) / (cg * cg * i4 * i6)
    return (s1 - tc / i4, s2 - tc / i6, 0.0, tau / (cg * q), 2 * G13 * e13, 2 * G23 * e23,
            max(E1t, E1c), max(d2, E2c), 0.0, 0.0, 0.0, 0.0, t12, G13, G23)


@njit(cache=True, error_model="numpy", inline="always")
def membrane_stress(kind, rows, k, e11, e22, e33, e12, e13, e23):
    """S in the material frame and its tangents (kernel form), as a 15-tuple.

    (S11, S22, S33, S12, S13, S23; ∂S_ii/∂E_ii for 11, 22, 33; |∂S_ii/∂E_jj| for 12, 13,
    23; shear tangents ∂S_ij/∂γ_ij for 12, 13, 23).
    """
    if kind == 0:       # linear-elastic, r = (λ, μ)
        lam, mu = rows[k, 0], rows[k, 1]
        tr = e11 + e22 + e33
        m2 = lam + 2 * mu
        return (lam * tr + 2 * mu * e11, lam * tr + 2 * mu * e22, lam * tr + 2 * mu * e33,
                2 * mu * e12, 2 * mu * e13, 2 * mu * e23, m2, m2, m2, abs(lam), abs(lam),
                abs(lam), mu, mu, mu)
    r0, r1, r2, r3, r4 = rows[k, 0], rows[k, 1], rows[k, 2], rows[k, 3], rows[k, 4]
    r5, r6, r7, r8 = rows[k, 5], rows[k, 6], rows[k, 7], rows[k, 8]
    if kind == 1:       # orthotropic, r = C11 C22 C33 C12 C13 C23 G12 G13 G23
        return (r0 * e11 + r3 * e22 + r4 * e33, r3 * e11 + r1 * e22 + r5 * e33,
                r4 * e11 + r5 * e22 + r2 * e33, 2 * r6 * e12, 2 * r7 * e13, 2 * r8 * e23,
                r0, r1, r2, abs(r3), abs(r4), abs(r5), r6, r7, r8)
    if kind == 3:       # udncf-hyperelastic (wcm_forming.ncf_law)
        return ncf_stress(rows, k, e11, e22, e12, e13, e23)
    # udncf, r = E1t E1c E2 E2nl G12 G12nl G13 G23 δ
    e1 = r0 if e11 >= 0.0 else r1
    s1 = e1 * e11
    d1 = max(r0, r1)
    if 0.0 < e11 < r8:   # C¹ blend S11 = E1c e + (E1t − E1c) δ (2σ² − σ³), σ = e/δ
        sg = e11 / r8
        s1 = r1 * e11 + (r0 - r1) * r8 * sg * sg * (2.0 - sg)
        d1 = max(d1, r1 + (r0 - r1) * sg * (4.0 - 3.0 * sg))
    g = 2 * e12
    # the stable step takes the stiffer branch: a fiber that is in compression now may
    # be in tension within the step (a compression-based step is 45× too long then)
    return (s1, r2 * e22 + r3 * e22 ** 3, 0.0, r4 * g + r5 * g ** 3, 2 * r6 * e13,
            2 * r7 * e23, d1, r2 + 3 * r3 * e22 * e22, 0.0, 0.0, 0.0, 0.0,
            r4 + 3 * r5 * g * g, r6, r7)
