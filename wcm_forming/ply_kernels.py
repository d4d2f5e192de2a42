"""Ply–ply contact kernels (numba): node-to-node penalty contact with friction between the
coincident node pairs of sliding ply interfaces.

A pair is a node i of the lower ply's top and the node u of the upper ply's bottom that
coincided in the reference stack, with the tributary area A and the unit normal n of the
interface (reference, lower → upper). With the relative position r = x_u − x_i:

    g = r·n,  p = −k g where g ≤ 0 (an open gap g > 0 carries nothing),
    f_u = A (p n + t_T),  f_i = −f_u,

and the tangential traction t_T of the regularised friction family of
:mod:`wcm_forming.friction` (elastic slip at k_t = ratio·k, returned to
lim = (1 − w) lim_dry + w lim_wet, lim_s = min(max(μ_s p, c_s |v_T|), τ_s)).
The normal is the reference one: this is the small-sliding formulation (coincident
meshes, node-to-node), valid while the slip stays well below the element size and the
interface rotates little (:mod:`wcm_forming.ply_contact` checks the slip).

The pair state lives in :class:`PlyPairs` (a namedtuple numba caches functions on).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .friction_tangent import add_friction_tangent, limit_gradient, slip_limit, stick_stiffness

#: ply pairs: lower and upper node, area, unit normal (k, 3); the friction table per pair
#: (k, 2, 4) rows dry / wet, columns μ, τ_max, stiffness ratio, film viscosity η/h; the
#: state: wet weight w, penalty per area now / at the step start / end, traction (k, 3),
#: pressure, force on the upper node (k, 3), spring ω² (two-body)
PlyPairs = namedtuple("PlyPairs", [
    "lower", "upper", "area", "normal", "law", "wet", "k", "k0", "k1", "traction",
    "pressure", "force", "omega2"])

#: the pair state a snapshot saves
PLY_STATE = ("wet", "k", "k0", "k1", "traction", "pressure", "force", "omega2")


def empty_pairs(n=0):
    """A :class:`PlyPairs` of n pairs with zeroed state (no pairs by default)."""
    i64 = np.zeros(n, dtype=np.int64)
    return PlyPairs(i64, i64.copy(), np.zeros(n), np.zeros((n, 3)), np.zeros((n, 2, 4)),
                    np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, 3)),
                    np.zeros(n), np.zeros((n, 3)), np.zeros(n))


@njit(cache=True)
def _open(pp, j):
    """An open pair carries nothing: pressure, traction and force zero."""
    pp.pressure[j] = 0.0
    for c in range(3):
        pp.traction[j, c] = 0.0
        pp.force[j, c] = 0.0


@njit(cache=True)
def ply_forces(t, x, vhalf, dt_step, m_node, pp, ct_t, update_friction, fcon):
    """Explicit step: add the ply pairs' forces to fcon (after the tool contact zeroed it).

    The penalty goes linearly from k0 to k1 over the coupling step ``ct_t`` (as the tool
    contact); the tangential trial t ← t − k_t Δt v_rel with the relative velocity of the
    last step, the film shear rate is |v_rel,T|. Writes the pairs' state and ω².
    """
    span = ct_t[1] - ct_t[0]
    s_time = min(1.0, max(0.0, (t - ct_t[0]) / span)) if span > 0 else 1.0
    for j in range(pp.lower.shape[0]):
        i, u = pp.lower[j], pp.upper[j]
        k = pp.k0[j] + (pp.k1[j] - pp.k0[j]) * s_time
        pp.k[j] = k
        n0, n1, n2 = pp.normal[j, 0], pp.normal[j, 1], pp.normal[j, 2]
        A = pp.area[j]
        pp.omega2[j] = max(pp.k0[j], pp.k1[j]) * A * (1.0 / m_node[i] + 1.0 / m_node[u])
        g = ((x[u, 0] - x[i, 0]) * n0 + (x[u, 1] - x[i, 1]) * n1
             + (x[u, 2] - x[i, 2]) * n2)
        if g > 0.0:       # open (a touching pair, g = 0, keeps its normal stiffness)
            _open(pp, j)
            continue
        p = -k * g
        v0 = vhalf[u, 0] - vhalf[i, 0]
        v1 = vhalf[u, 1] - vhalf[i, 1]
        v2 = vhalf[u, 2] - vhalf[i, 2]
        vn = v0 * n0 + v1 * n1 + v2 * n2
        v0, v1, v2 = v0 - vn * n0, v1 - vn * n1, v2 - vn * n2
        speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        w = pp.wet[j]
        t0, t1, t2 = pp.traction[j, 0], pp.traction[j, 1], pp.traction[j, 2]
        if update_friction:
            kt = stick_stiffness(pp.law, j, w, k)
            t0 -= kt * dt_step * v0
            t1 -= kt * dt_step * v1
            t2 -= kt * dt_step * v2
        tn = t0 * n0 + t1 * n1 + t2 * n2
        t0, t1, t2 = t0 - tn * n0, t1 - tn * n1, t2 - tn * n2
        lim = slip_limit(pp.law, j, w, p, speed)
        tm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        if tm > lim:
            sc = lim / tm
            t0, t1, t2 = t0 * sc, t1 * sc, t2 * sc
        pp.pressure[j] = p
        pp.traction[j, 0], pp.traction[j, 1], pp.traction[j, 2] = t0, t1, t2
        f0, f1, f2 = A * (p * n0 + t0), A * (p * n1 + t1), A * (p * n2 + t2)
        pp.force[j, 0], pp.force[j, 1], pp.force[j, 2] = f0, f1, f2
        fcon[u, 0] += f0
        fcon[u, 1] += f1
        fcon[u, 2] += f2
        fcon[i, 0] -= f0
        fcon[i, 1] -= f1
        fcon[i, 2] -= f2


@njit(cache=True)
def ply_omega2_max(pp):
    """Largest two-body spring ω² = k A (1/m_i + 1/m_u) of the pairs (0: none)."""
    wm = 0.0
    for j in range(pp.omega2.shape[0]):
        wm = max(wm, pp.omega2[j])
    return wm


@njit(cache=True)
def ply_work(pp, dt_prev, dt, vhalf, vnew):
    """Contact energy increment of the pairs' forces at t^n: −Σ f_u·Δr with the
    trapezoidal Δr = ½(Δt^{n−½} v_rel^{n−½} + Δt^n v_rel^{n+½}) (as the tool pairs)."""
    w = 0.0
    for j in range(pp.lower.shape[0]):
        i, u = pp.lower[j], pp.upper[j]
        for c in range(3):
            dr = 0.5 * (dt_prev * (vhalf[u, c] - vhalf[i, c]) + dt * (vnew[u, c] - vnew[i, c]))
            w -= pp.force[j, c] * dr
    return w


@njit(cache=True)
def ply_forces_implicit(x, x0, h, pp, tt0, fcon, kc):
    """Implicit load step of length h: forces at x by return mapping from the step start
    x0 (tractions tt0), added to fcon; kc (k, 3, 3) = −∂f_u/∂r, the consistent tangent.

    Trial t = P(t⁰ − k_t Δs), Δs = Δr = (x_u − x_u⁰) − (x_i − x_i⁰), slip rate |P Δs|/h.
    Stick: kc = A(k n⊗n + k_t P); slip (t = lim e): kc = A(k n⊗n + k_t (lim/|t|)(P − e⊗e)
    − e⊗∂lim/∂r) with ∂lim/∂r = Σ_s w_s (−μ_s k n on the Coulomb branch, c_s e_s/h on the
    film branch, 0 at τ_max), e_s = PΔs/|PΔs|.
    """
    kc[:] = 0.0
    for j in range(pp.lower.shape[0]):
        i, u = pp.lower[j], pp.upper[j]
        nv = pp.normal[j]
        A, k, w = pp.area[j], pp.k1[j], pp.wet[j]
        pp.k[j] = k
        g = 0.0
        for c in range(3):
            g += (x[u, c] - x[i, c]) * nv[c]
        if g > 0.0:       # open (a touching pair, g = 0, keeps its normal stiffness)
            _open(pp, j)
            continue
        p = -k * g
        kt = stick_stiffness(pp.law, j, w, k)
        ds = np.empty(3)
        for c in range(3):
            ds[c] = (x[u, c] - x0[u, c]) - (x[i, c] - x0[i, c])
        dn = ds[0] * nv[0] + ds[1] * nv[1] + ds[2] * nv[2]
        for c in range(3):
            ds[c] -= dn * nv[c]
        slip = math.sqrt(ds[0] * ds[0] + ds[1] * ds[1] + ds[2] * ds[2])
        speed = slip / h if h > 0 else 0.0
        t = np.empty(3)
        for c in range(3):
            t[c] = tt0[j, c] - kt * ds[c]
        tn = t[0] * nv[0] + t[1] * nv[1] + t[2] * nv[2]
        for c in range(3):
            t[c] -= tn * nv[c]
        tm = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
        lim = slip_limit(pp.law, j, w, p, speed)
        for a in range(3):
            for b in range(3):
                kc[j, a, b] = A * k * nv[a] * nv[b]
        slipping, e = add_friction_tangent(kc, j, A, kt, nv, t, tm, lim)
        if slipping:
            dlim = limit_gradient(pp.law, j, w, p, speed, k, nv, ds, slip, h)
            for a in range(3):
                for b in range(3):
                    kc[j, a, b] -= A * e[a] * dlim[b]
        pp.pressure[j] = p
        for c in range(3):
            pp.traction[j, c] = t[c]
            f = A * (p * nv[c] + t[c])
            pp.force[j, c] = f
            fcon[u, c] += f
            fcon[i, c] -= f
