"""Tool motion and penalty contact of the explicit integrator (numba kernels).

:func:`tool_state` puts each tool where its history (or, force controlled, its travel
along the normal) has it at a time; :func:`contact_forces` evaluates the penalty
planes with friction (elastic slip; every law of :mod:`wcm_forming.friction`) for the
explicit step. The implicit
integrator's return mapping from the step start is in
:mod:`wcm_forming.implicit_contact`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .contact_search import pair_normal_gap, surface_gaps
from .friction_tangent import slip_limit, stick_stiffness
from .histories import motion


@njit(cache=True)
def tool_state(T, t, tool_p0, tool_n, tool_mode, tool_hist, tool_hkind, tool_s, tool_sdot,
               h_ptr, h_t, h_v, pos, vel):
    """Current plane point and velocity of tool T into pos[T], vel[T]."""
    if tool_mode[T] == 1:       # force controlled: rigid body along its normal
        for i in range(3):
            pos[T, i] = tool_p0[T, i] + tool_s[T] * tool_n[T, i]
            vel[T, i] = tool_sdot[T] * tool_n[T, i]
    elif tool_hist[T] >= 0:
        d, v = motion(tool_hist[T], tool_hkind[T], h_ptr, h_t, h_v, t)
        for i in range(3):
            pos[T, i] = tool_p0[T, i] + d[i]
            vel[T, i] = v[i]
    else:
        for i in range(3):
            pos[T, i] = tool_p0[T, i]
            vel[T, i] = 0.0


def tool_positions(tools, hist, t):
    """Plane points (n_tools, 3) of :class:`~wcm_forming.state.Tools` at t (force
    control: at the current travel)."""
    nt = len(tools.tool_origin)
    pos, vel = np.zeros((nt, 3)), np.zeros((nt, 3))
    for T in range(nt):
        tool_state(T, t, tools.tool_origin, tools.tool_normal, tools.tool_mode,
                   tools.tool_history, tools.tool_history_kind, tools.tool_travel,
                   tools.tool_travel_rate, *hist, pos, vel)
    return pos


@njit(cache=True)
def contact_forces(t, x, vhalf, dt_step, m_node, pr_node, pr_tool, pr_area, pr_k0, pr_k1,
                   ct_t, pr_k, pr_tt, pr_p, pr_fc, tool_n, tool_law, pr_wet,
                   tool_pos, tool_vel, update_friction, fcon, omega2_pairs, pr_held, surf):
    """Penalty normal contact with friction (elastic slip) on rigid tools: planes
    with their normal, shaped tools (``surf``, :mod:`wcm_forming.contact_search`) with
    the gap and local normal of each node; the normal, gap and accumulated tangential
    slip of each pair go to ``surf``.

    The penalty per unit area of each node goes linearly in time from ``pr_k0`` at the
    start of the coupling step ``ct_t[0]`` to ``pr_k1`` at its end ``ct_t[1]``; the
    submodel sets pr_k1 = factor · K_d / L_d of the element under the node (its tangent
    K_d in the material direction d closest to the tool normal, its length
    L_d = 1/√(2 Σ_a (B̄_a·d)²) in that direction), so the penalty is scaled to the softest
    material that touches and follows compaction stiffening one coupling step (or one
    part of ~1000 explicit steps of a longer one, ``wcm_forming.submodel``) behind,
    continuously. Within a step it does not depend on positions: the contact springs
    are linear and symmetric. (Rejected after trying them: a penalty following the
    element's tangent instantly couples the node to the element's other nodes through a
    non-symmetric stiffness, which fluttered in a 4 × 4 stack; a penalty frozen per
    coupling step jumps at every step; one relaxing with a lag of a few explicit steps
    is a delayed stiffness, negative damping, and blew up.)
    Tangential traction t_T ← t_T − k_t Δs_T (Δs_T relative tangential slip of the last
    step, k_t = ratio·k blended by the wet weight ``pr_wet``), then returned to the limit
    of the tool's friction table ``tool_law`` (:func:`wcm_forming.friction_tangent.slip_limit`:
    min(μ p, τ_max) for Coulomb, with the film branch η|v_T|/h of the node's velocity
    relative to the tool, blended dry/wet by w): elastic slip is |t_T|/k_t. A pair with
    ``pr_held`` 1 pulls too (the resin seals the face: the stack cannot leave the tool);
    in tension it carries no friction.
    """
    fcon[:] = 0.0
    surface_gaps(x, pr_node, pr_tool, tool_pos, surf)
    span = ct_t[1] - ct_t[0]
    s_time = min(1.0, max(0.0, (t - ct_t[0]) / span)) if span > 0 else 1.0
    for j in range(pr_node.shape[0]):
        i = pr_node[j]
        T = pr_tool[j]
        k = pr_k0[j] + (pr_k1[j] - pr_k0[j]) * s_time
        pr_k[j] = k
        g, n0, n1, n2 = pair_normal_gap(j, i, T, x, tool_n, tool_pos, surf)
        omega2_pairs[j] = max(pr_k0[j], pr_k1[j]) * pr_area[j] / m_node[i]
        if (g >= 0.0 and pr_held[j] == 0.0) or g == np.inf:
            pr_p[j] = 0.0
            pr_tt[j, 0] = pr_tt[j, 1] = pr_tt[j, 2] = 0.0
            pr_fc[j, 0] = pr_fc[j, 1] = pr_fc[j, 2] = 0.0
            continue
        p = -k * g
        pr_p[j] = p
        t0, t1, t2 = pr_tt[j, 0], pr_tt[j, 1], pr_tt[j, 2]
        w = pr_wet[j]
        # the slip rate of the film branch: the tangential velocity relative to the tool
        v0 = vhalf[i, 0] - tool_vel[T, 0]
        v1 = vhalf[i, 1] - tool_vel[T, 1]
        v2 = vhalf[i, 2] - tool_vel[T, 2]
        vn = v0 * n0 + v1 * n1 + v2 * n2
        speed = math.sqrt((v0 - vn * n0) ** 2 + (v1 - vn * n1) ** 2 + (v2 - vn * n2) ** 2)
        if update_friction:
            kt = stick_stiffness(tool_law, T, w, k)
            s0, s1, s2 = dt_step * v0, dt_step * v1, dt_step * v2
            t0 -= kt * s0
            t1 -= kt * s1
            t2 -= kt * s2
            sn = s0 * n0 + s1 * n1 + s2 * n2
            surf.pair_slip[j] += math.sqrt((s0 - sn * n0) ** 2 + (s1 - sn * n1) ** 2
                                           + (s2 - sn * n2) ** 2)
        # keep it tangential, then the law's limit (none in tension)
        tn = t0 * n0 + t1 * n1 + t2 * n2
        t0, t1, t2 = t0 - tn * n0, t1 - tn * n1, t2 - tn * n2
        lim = slip_limit(tool_law, T, w, p, speed) if p > 0.0 else 0.0
        tm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        if tm > lim:
            s = lim / tm
            t0, t1, t2 = t0 * s, t1 * s, t2 * s
        pr_tt[j, 0], pr_tt[j, 1], pr_tt[j, 2] = t0, t1, t2
        a = pr_area[j]
        pr_fc[j, 0] = a * (p * n0 + t0)
        pr_fc[j, 1] = a * (p * n1 + t1)
        pr_fc[j, 2] = a * (p * n2 + t2)
        fcon[i, 0] += pr_fc[j, 0]
        fcon[i, 1] += pr_fc[j, 1]
        fcon[i, 2] += pr_fc[j, 2]

