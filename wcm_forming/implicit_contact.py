"""Contact of the implicit integrator: return mapping from the step start, and the
equations of the force-controlled tools.

:func:`contact_forces` evaluates the penalty planes at positions x with the tangential
traction by return mapping from the step start (regularised stick, then the limit of
the tool's friction law; see :mod:`wcm_forming.implicit`) and the consistent 3 × 3 stiffness of
every pair. A force-controlled tool adds its travel s along the normal as an unknown
with the equation (force of the tool on the stack)·n = F(t): :func:`tool_residual`
and :func:`tool_blocks` give that equation and its couplings.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from numba import njit

from wcm_core.errors import RunError

from .contact_search import CYLINDER, PLANE, pair_gaps, pair_normal_gap, surface_gaps
from .explicit_contact import tool_positions
from .friction_tangent import add_friction_tangent, limit_gradient, slip_limit, stick_stiffness


@njit(cache=True)
def contact_forces(x, x0, h, pr_node, pr_tool, pr_area, pr_k, tt0, tool_n, tool_law, pr_wet,
                   pos1, dpos, pr_tt, pr_p, pr_fc, fcon, kc, pr_held, surf):
    """Penalty contact and friction by return mapping from the step start (module doc).

    Friction: the tool's table ``tool_law`` (n_tools, 2, 4) blended by the pair's wet
    weight ``pr_wet``, limit :func:`wcm_forming.friction_tangent.slip_limit` with the slip
    rate |P Δs|/h of the load step h (Δs the slip relative to the tool since x0); slip
    tangent k_t (lim/|t|)(P − e⊗e) − e ⊗ ∂lim/∂x
    (:func:`wcm_forming.friction_tangent.limit_gradient`), as the ply pairs.

    Writes the tractions (pr_p, pr_tt), pair forces pr_fc, nodal forces fcon and the
    3 × 3 stiffness kc = −∂f/∂x of every pair. Pairs with ``pr_held`` 1 also pull
    (without friction in tension), as in the explicit kernel. The normal pressure is
    p = λ − k g with the augmented-Lagrangian pressure λ of :func:`augment` (0 unless
    ``contact.augmented_iterations`` > 0). Shaped tools (``surf``)
    use each node's gap and normal; the normal force A p n(x) of a curved analytic
    surface adds −A p ∂n/∂x to kc (∂n/∂x = κ (P − n⊗n), see
    :func:`wcm_forming.contact_search.surface_gaps`), a mesh's facets none. The friction
    tangent keeps n fixed (its change with x is second order in the small tangential
    penetration). Writes the pair's normal, gap and slip (from the step start's) to
    ``surf``.
    """
    fcon[:] = 0.0
    kc[:] = 0.0
    surface_gaps(x, pr_node, pr_tool, pos1, surf)
    for j in range(pr_node.shape[0]):
        i, T = pr_node[j], pr_tool[j]
        g, n0, n1, n2 = pair_normal_gap(j, i, T, x, tool_n, pos1, surf)
        curv = 0.0 if surf.kind[T] == PLANE else surf.pair_curvature[j]
        nv = (n0, n1, n2)
        k, A = pr_k[j], pr_area[j]
        p = surf.pair_lambda[j] - k * g        # augmented Lagrangian: λ = 0 plain penalty
        # open: p < 0 (a touching pair, p = 0, keeps its normal stiffness: a tool that
        # starts exactly on the stack would otherwise leave the first Newton matrix singular)
        if (p < 0.0 and pr_held[j] == 0.0) or g == np.inf:
            pr_p[j] = 0.0
            for c in range(3):
                pr_tt[j, c] = 0.0
                pr_fc[j, c] = 0.0
            continue
        w = pr_wet[j]
        kt = stick_stiffness(tool_law, T, w, k)
        ds = np.empty(3)
        for c in range(3):
            ds[c] = (x[i, c] - x0[i, c]) - dpos[T, c]
        t = np.empty(3)
        for c in range(3):
            t[c] = tt0[j, c] - kt * ds[c]
        tn = t[0] * n0 + t[1] * n1 + t[2] * n2
        dsn = ds[0] * n0 + ds[1] * n1 + ds[2] * n2
        for c in range(3):
            t[c] -= tn * nv[c]
            ds[c] -= dsn * nv[c]
        tm = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
        slip = math.sqrt(ds[0] * ds[0] + ds[1] * ds[1] + ds[2] * ds[2])
        speed = slip / h if h > 0 else 0.0
        lim = slip_limit(tool_law, T, w, p, speed) if p > 0.0 else 0.0   # none in tension
        surf.pair_slip[j] = surf.pair_slip_start[j] + slip
        for a in range(3):
            for b in range(3):
                kc[j, a, b] = A * k * nv[a] * nv[b]
        if curv != 0.0:        # −A p ∂n/∂x
            cyl = surf.kind[T] == CYLINDER
            for a in range(3):
                for b in range(3):
                    pab = (1.0 if a == b else 0.0) - nv[a] * nv[b]
                    if cyl:
                        pab -= surf.axis[T, a] * surf.axis[T, b]
                    kc[j, a, b] -= A * p * curv * pab
        slipping, e = add_friction_tangent(kc, j, A, kt, nv, t, tm, lim)
        if slipping:      # the limit's own derivative: μ p(x), or the film's slip rate
            dlim = limit_gradient(tool_law, T, w, p, speed, k, nv, ds, slip, h)
            for a in range(3):
                for b in range(3):
                    kc[j, a, b] -= A * e[a] * dlim[b]
        pr_p[j] = p
        for c in range(3):
            pr_tt[j, c] = t[c]
            pr_fc[j, c] = A * (p * nv[c] + t[c])
            fcon[i, c] += pr_fc[j, c]


def augment(qs, x, contact):
    """Uzawa updates of the augmented-Lagrangian pressures after a converged load step.

    λ_j ← p_j (the converged pressure), then Newton again from x, until the pressure the
    penetration still carries, Σ A_j |p_j − λ_j| (the penetration is (p − λ)/k), is at
    most ``contact["augmented_tolerance"]`` · penalty · Σ A_j p_j: the penetration as a
    fraction of the touching elements' compression under the same pressure (plain
    penalty: 1/penalty), or until ``contact["augmented_iterations"]`` updates are spent.
    Each update shrinks the penetration by about K_node/(k A + K_node) (the penalty
    spring k A in series with the stack's stiffness at the node), without stiffening the
    friction or the Newton matrix.

    Parameters
    ----------
    qs : QuasiStatic
        The implicit integrator, after a converged :meth:`newton` at x.
    x : ndarray (n, 3)
        Its converged positions.
    contact : dict
        The ``forming.contact`` parameters.

    Returns
    -------
    (ok, x, Newton iterations, updates)
    """
    ct, surf = qs.m.ct, qs.m.surf
    its = updates = 0
    for _ in range(contact["augmented_iterations"]):
        on = ct.pair_pressure != 0.0
        load = float(np.sum(ct.pair_area[on] * np.abs(ct.pair_pressure[on])))
        left = float(np.sum(ct.pair_area[on] * np.abs(ct.pair_pressure[on]
                                                      - surf.pair_lambda[on])))
        if load == 0.0 or left <= contact["augmented_tolerance"] * contact["penalty"] * load:
            break
        surf.pair_lambda[:] = ct.pair_pressure
        ok, x, n = qs.newton(x)
        its += n
        updates += 1
        if not ok:
            return False, x, its, updates
    return True, x, its, updates


def touch(x, ct, tools, hist, ftools, s, fpress, t, surf):
    """Move every force-controlled tool that touches no node at x onto the stack: by its
    smallest gap plus the penetration F/Σ kA of all its nodes engaged (without inertia a
    tool out of contact has no equilibrium). Updates the travels ``s`` in place (and the
    tools' travel to s); returns True if one moved."""
    moved = False
    for c, T in enumerate(ftools):
        sel = np.flatnonzero(ct.pair_tool == T)
        if not len(sel) or fpress[c] <= 0.0:
            continue
        tools.tool_travel[T] = s[c]
        pos = tool_positions(tools, hist, t)
        gaps = np.empty(len(ct.pair_node))
        pair_gaps(x, ct.pair_node, ct.pair_tool, tools.tool_normal, pos, surf, gaps)
        gap = gaps[sel]
        if not np.isfinite(gap).any():
            continue
        gap = gap[np.isfinite(gap)]
        if gap.min() < 0.0:
            continue
        ka = float(np.sum(ct.pair_penalty_end[sel] * ct.pair_area[sel]))
        s[c] += gap.min() + fpress[c] / ka
        moved = True
    return moved


def tool_residual(ct, tools, ftools, fpress, tool_fluid):
    """(force of each force-controlled tool on the stack: contact + resin)·n − F, N.

    Parameters
    ----------
    ct, tools : ContactPairs, Tools
        After :func:`contact_forces` at the current iterate.
    ftools : ndarray
        Indices of the force-controlled tools.
    fpress : ndarray
        Their press force F at the step end.
    tool_fluid : ndarray (n_tools, 3)
        Resin part of the force each tool exerts on the stack.
    """
    out = np.empty(len(ftools))
    for k, T in enumerate(ftools):
        f = ct.pair_force[ct.pair_tool == T].sum(axis=0) + tool_fluid[T]
        out[k] = float(f @ tools.tool_normal[T]) - fpress[k]
    return out


def tool_blocks(ct, tools, ftools, kc, n_nodes, names, t):
    """Couplings of the tool travels: ∂r/∂s (3n × k), ∂r_T/∂x (k × 3n), ∂r_T/∂s (k × k).

    A pair's force depends on x − s n (gap and slip), so ∂f/∂s = kc n with kc = −∂f/∂x
    the pair stiffness of :func:`contact_forces`. ``names`` are the tool names, ``t`` the
    step end (for the error of a tool that touches nothing).
    """
    k = len(ftools)
    n3 = 3 * n_nodes
    rows, cols, vals = [], [], []
    rows2, cols2, vals2 = [], [], []
    kss = np.zeros((k, k))
    for c, T in enumerate(ftools):
        nrm = tools.tool_normal[T]
        for j in np.flatnonzero(ct.pair_tool == T):
            i = ct.pair_node[j]
            kn = kc[j] @ nrm                 # ∂f_j/∂s
            rows += list(3 * i + np.arange(3))
            cols += [c] * 3
            vals += list(-kn)                # r = f_int − f_con − ...: ∂r/∂s = −∂f/∂s
            rows2 += [c] * 3
            cols2 += list(3 * i + np.arange(3))
            vals2 += list(-(kc[j].T @ nrm))   # ∂(n·f_j)/∂x_i = −kcᵀ n
            kss[c, c] += float(nrm @ kn)
        if not kss[c, c] > 0.0:
            name = names[T]
            raise RunError(f"forming (implicit): the force-controlled tool '{name}' "
                           f"touches no node at t = {t:.6g} s: its travel is undetermined "
                           "in a quasi-static solve (no inertia); start it in contact or "
                           "use the explicit integrator", {"tool": name, "t": t})
    return (sp.csr_matrix((vals, (rows, cols)), shape=(n3, k)),
            sp.csr_matrix((vals2, (rows2, cols2)), shape=(k, n3)), sp.csr_matrix(kss))
