"""Explicit central-difference integration (lumped mass), compiled with numba.

One call of :func:`run_explicit` advances from ``t`` to ``t_end`` in explicit steps
(sub-cycling inside a coupling step). Per step n (Belytschko, Liu & Moran 2000, "Nonlinear
Finite Elements for Continua and Structures", Box 6.1):

1. a^n = M⁻¹ (f_ext^n + f_contact^n − f_int^n − α M v^{n−½});
2. v^{n+½} = v^{n−½} + ½(Δt^{n−½} + Δt^n) a^n, prescribed components overwritten with
   (x_presc(t^{n+1}) − x^n)/Δt^n and their reaction recorded;
3. x^{n+1} = x^n + Δt^n v^{n+½}; tools move; forces at n+1 (element kernel, contact).

Δt^n = safety · 2/√(ω²_elem,max + ω²_contact,max) from the current tangents
(:mod:`wcm_forming.element`), so it follows compaction stiffening down; within a coupling
step it only shrinks, and between coupling steps it grows by ``DT_GROWTH`` at most (a
step following an excited mode's tangents up and down pumps energy into it).
Energies are works by the trapezoidal rule in displacement (BLM eq. 6.2.14–16): a force
f^n works on ½(Δx^{n−½} + Δx^{n+½}) = ½(Δt^{n−½} v^{n−½} + Δt^n v^{n+½}), exact for
constant loads and linear springs with any step sequence: internal work (element +
hourglass), external work (loads, gravity, prescribed-motion reactions, tools), contact
work (penalty storage + friction dissipation, taken on the relative velocity between
node and tool) and damping. The kinetic energy is taken with v^n = ½(v^{n−½} + v^{n+½}).
The sums run to t^n + Δt^n/2; the net work of that half interval (``S_AHEAD``) is taken
off in the balance at t^n. The first step starts from v^0 (its interval is Δt/2, its
increment ½Δt v^{½}); the balance's initial kinetic energy ``S_KE0`` is the leapfrog's
½ m v^{−½}·v^{½} with v^{−½} = 2v^0 − v^{½}, which closes the balance of a step load from
rest once it has settled. A balance error above ``energy_tolerance`` of the largest
energy so far (after the first 50 steps) stops the run: that is what an unstable step
looks like (a stable one rings by about (ωΔt)²/4 of an excited mode's energy).

The kernels take the named state of :mod:`wcm_forming.state` (``el``, ``ct``,
``tools``, ``hist``, ``bc``) and write into its arrays.

Developers: numba's on-disk cache (``cache=True``) of the functions here does not notice
edits of the modules whose kernels are compiled into them (:mod:`wcm_forming.element`,
:mod:`wcm_forming.law_kernels`, :mod:`wcm_forming.explicit_contact`,
:mod:`wcm_forming.histories`). After changing one, delete
``wcm_forming/__pycache__/*.nbi`` (or touch this file), or runs use the old code.
Installed packages are not affected (all files change).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .element import element_point
from .explicit_contact import contact_forces, tool_state
from .histories import history_value, motion
from .ply_kernels import ply_forces, ply_omega2_max, ply_work

# status codes of run_explicit
OK, INVERTED, NONFINITE, UNSTABLE, MAX_STEPS = 0, 1, 2, 3, 4

# indices of the float state vector
(S_DT_PREV, S_KE, S_WINT, S_WEXT, S_ECON, S_EDAMP, S_WMS, S_EHG, S_KE0, S_DT, S_DT_MIN,
 S_DT_MAX, S_STEPS, S_DT_CRIT, S_WTOOL, S_AHEAD, S_EMAX, S_DT_BASE) = range(18)
N_STATE = 18


#: largest growth of the explicit step from one coupling step to the next; within a coupling
#: step it only shrinks. A step that follows the tangents of an excited mode up and down
#: modulates Δt at the mode's frequency and pumps energy into it (parametric resonance:
#: an undamped 2×2×2 cube at safety 0.8, re-dividing each coupling step of ~10 explicit
#: steps, blew up so; a fixed step of the same size is stable). The growth applies to
#: the step taken (rest/N): with N < 1/DT_GROWTH steps per coupling step N does not go
#: down again, since letting the bound-limited candidate grow and N drop by one (a jump
#: of 1/(N−1)) every few coupling steps pumped the same cube too.
DT_GROWTH = 0.02

@njit(parallel=True, cache=True, error_model="numpy")
def _elements_parallel(x, cells, bbar, vol, gamma, gdir, frames, mat, phi0, mem_kind,
                       mem_row, comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m, hg_coef, rho,
                       fe, sig, omega2, ehg, kdir, jac, hg_q, hg_f, hg_k, node_ptr, node_ent,
                       fint):
    # each element writes only its own rows of fe; nodes gather through the CSR map
    nbad = 0
    ehg_sum = 0.0
    for e in prange(cells.shape[0]):
        element_point(e, x, cells, bbar, vol, gamma, gdir, frames, mat, phi0, mem_kind,
                      mem_row, comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m, hg_coef,
                      rho, fe, sig, omega2, ehg, kdir, jac, hg_q, hg_f, hg_k)
        ehg_sum += ehg[e]
        if not jac[e] > 0.0:
            nbad += 1
    flat = fe.reshape(-1, 3)
    for n in prange(fint.shape[0]):
        s0 = s1 = s2 = 0.0
        for j in range(node_ptr[n], node_ptr[n + 1]):
            i = node_ent[j]
            s0 += flat[i, 0]
            s1 += flat[i, 1]
            s2 += flat[i, 2]
        fint[n, 0], fint[n, 1], fint[n, 2] = s0, s1, s2
    return nbad, ehg_sum


@njit(cache=True)
def element_forces(x, el, omega2, fint):
    """Element kernel on all elements of ``el`` (:class:`wcm_forming.state.Elements`) at
    positions x: internal nodal forces fint, element state, ω² bounds; returns (number
    of inverted elements, hourglass energy)."""
    # always the parfor-compiled kernel: even on one thread it runs about 2x faster than
    # the same loop compiled serially (measured 190 vs 400 ns per element; the parfor's
    # outlined loop body gets its array arguments marked noalias). The caller sets the
    # thread count (numba.set_num_threads is not cacheable inside compiled code): the
    # submodel's region of wcm_core.threads, serial below THRESHOLDS["forming.explicit"].
    return _elements_parallel(
        x, el.cells, el.grad, el.volume, el.hourglass_vectors, el.grad_norms, el.frames,
        el.material, el.phi0, el.membrane_kind, el.membrane_params, el.compaction_kind,
        el.compaction_params, el.table_ptr, el.table_phi, el.table_p, el.table_slope,
        el.hourglass_coef, el.density, el.corner_force, el.stress, omega2,
        el.hourglass_energy, el.tangent, el.jacobian, el.hg_amplitude, el.hg_force,
        el.hg_stiffness, el.node_ptr, el.node_entries, fint)


@njit(cache=True)
def compute_forces(t, dt_step, update_friction, x, vhalf, m_node, el, ct, tools, hist,
                   fint, fcon, omega2, omega2_pairs, tool_pos, tool_vel, pp, surf):
    """Element and contact forces at positions x and time t (tools moved to t; ``pp`` the
    sliding ply pairs, :mod:`wcm_forming.ply_kernels`; ``surf`` the shaped tools'
    contact state, :mod:`wcm_forming.contact_search`)."""
    (pr_node, pr_tool, pr_area, pr_elem, pr_dir, pr_kfac, pr_k, pr_tt, pr_p, pr_fc, pr_k0,
     pr_k1, ct_t, pr_held, pr_wet) = ct
    (tool_p0, tool_n, tool_mode, tool_hist, tool_hkind, tool_mass, tool_s, tool_sdot,
     tool_law, tool_press, tool_force) = tools
    h_ptr, h_t, h_v = hist
    nbad, ehg_sum = element_forces(x, el, omega2, fint)
    for T in range(tool_p0.shape[0]):
        tool_state(T, t, tool_p0, tool_n, tool_mode, tool_hist, tool_hkind, tool_s, tool_sdot,
                   h_ptr, h_t, h_v, tool_pos, tool_vel)
    contact_forces(t, x, vhalf, dt_step, m_node, pr_node, pr_tool, pr_area, pr_k0, pr_k1,
                   ct_t, pr_k, pr_tt, pr_p, pr_fc, tool_n, tool_law, pr_wet,
                   tool_pos, tool_vel, update_friction, fcon, omega2_pairs, pr_held, surf)
    ply_forces(t, x, vhalf, dt_step, m_node, pp, ct_t, update_friction, fcon)
    for T in range(tool_p0.shape[0]):
        tool_force[T, 0] = tool_force[T, 1] = tool_force[T, 2] = 0.0
    for j in range(pr_node.shape[0]):
        T = pr_tool[j]
        for i in range(3):
            tool_force[T, i] += pr_fc[j, i]
    return nbad, ehg_sum


@njit(cache=True)
def critical_omega2(omega2, omega2_pairs, pr_tool, pr_area, pr_k0, pr_k1, tool_mode,
                    tool_mass):
    """Largest ω² of the mesh: elements plus penalty springs (nodes and force tools)."""
    wm = 0.0
    for e in range(omega2.shape[0]):
        wm = max(wm, omega2[e])
    wc = 0.0
    for j in range(omega2_pairs.shape[0]):
        wc = max(wc, omega2_pairs[j])
    nt = tool_mode.shape[0]
    for T in range(nt):
        if tool_mode[T] == 1:
            ks = 0.0
            for j in range(pr_tool.shape[0]):
                if pr_tool[j] == T:
                    ks += max(pr_k0[j], pr_k1[j]) * pr_area[j]
            wc = max(wc, ks / tool_mass[T])
    return wm + wc


@njit(cache=True)
def _predict(dt_avg, alpha, m_node, vhalf, fext, fbc, fcon, fint, ftot, vnew):
    """a = f/m with f = f_ext + f_contact − f_int − α m v; v^{n+½} = v^{n−½} + Δt a."""
    for n in range(m_node.shape[0]):
        m = m_node[n]
        for i in range(3):
            f = fext[n, i] + fbc[n, i] + fcon[n, i] - fint[n, i] - alpha * m * vhalf[n, i]
            ftot[n, i] = f
            vnew[n, i] = vhalf[n, i] + dt_avg * f / m


@njit(cache=True)
def _update(first, dt_prev, dt, alpha, m_node, vhalf, vnew, x, fext, fbc, fint):
    """Work increments of the forces at t^n, then v ← v^{n+½}, x ← x + Δt v.

    A force f^n works on ½(Δx^{n−½} + Δx^{n+½}) = ½(Δt^{n−½} v^{n−½} + Δt^n v^{n+½})
    (the trapezoidal rule in displacement, BLM eq. 6.2.14–16: exact for constant loads and
    linear springs, also when the step changes). At the first step (Δt^{−½} = 0, v^0 =
    v^{−½}) that is ½Δt v^{½}; the leapfrog's initial kinetic energy ½ m v^{−½}·v^{½}
    with the symmetric v^{−½} = v^0 − (v^{½} − v^0) is returned as ``ke0``.
    Serial on purpose: this pass is memory-bound, and a parallel launch on a busy
    2-core machine costs milliseconds (measured 2.5 ms for a trivial prange).
    """
    ke = w_int = w_ext = w_damp = ahead = ke0 = 0.0
    for n in range(m_node.shape[0]):
        m = m_node[n]
        for i in range(3):
            vo = vhalf[n, i]
            vw = vnew[n, i]
            dx = 0.5 * (dt_prev * vo + dt * vw)
            if first:
                ke += 0.5 * m * vo * vo
                ke0 += 0.5 * m * (vo * vo - (vw - vo) * (vw - vo))
            else:
                vn = 0.5 * (vo + vw)
                ke += 0.5 * m * vn * vn
            w_int += fint[n, i] * dx
            w_ext += (fext[n, i] + fbc[n, i]) * dx
            w_damp += alpha * m * vo * dx
            ahead += m * (vw - vo) * vw
            vhalf[n, i] = vw
            x[n, i] += dt * vw
    return ke, w_int, w_ext, w_damp, ahead, ke0


@njit(cache=True)
def energy_balance(st):
    """W_ext + W_ms − (E_kin − E_kin,0 + W_int + E_con + E_damp) at t^n: the work sums run
    to t^n + Δt^n/2 (f^n has worked on ½Δx^{n+½} already), so the net work of that half
    interval (``S_AHEAD``) is taken off."""
    return (st[S_WEXT] + st[S_WMS] - st[S_AHEAD]
            - (st[S_KE] - st[S_KE0] + st[S_WINT] + st[S_ECON] + st[S_EDAMP]))


@njit(cache=True)
def run_explicit(t, t_end, max_steps, ctrl, X, x, vhalf, m_node, fext, el, ct, tools, hist, bc,
                 fint, fcon, omega2, omega2_pairs, tool_pos, tool_vel, st, out_int, pp, surf):
    """Advance from t to t_end; returns (status, t). See the module docstring.

    ``ctrl`` = (safety factor, fixed step or 0, mass damping α, energy tolerance, time
    tolerance). ``st`` is the float state (energies, last steps); ``out_int[0]`` gets the
    offending element or node on failure.
    """
    safety, fixed_dt, alpha, etol, ttol = ctrl[0], ctrl[1], ctrl[2], ctrl[3], ctrl[4]
    (bc_node, bc_comp, bc_hist, bc_hkind, bcf_node, bcf_hist, bcf_share) = bc
    (pr_node, pr_tool, pr_area, pr_elem, pr_dir, pr_kfac, pr_k, pr_tt, pr_p, pr_fc, pr_k0,
     pr_k1, ct_t, pr_held, pr_wet) = ct
    (tool_p0, tool_n, tool_mode, tool_hist, tool_hkind, tool_mass, tool_s, tool_sdot,
     tool_law, tool_press, tool_force) = tools
    h_ptr, h_t, h_v = hist
    jac = el.jacobian
    nn = x.shape[0]
    nt = tool_p0.shape[0]
    ftot = np.zeros((nn, 3))
    vnew = np.zeros((nn, 3))
    fbc = np.zeros((nn, 3))
    tool_acc = np.zeros(nt)
    steps = 0
    dt_hold = 0.0
    while t < t_end - ttol:
        if steps >= max_steps:
            return MAX_STEPS, t
        om2 = critical_omega2(omega2, omega2_pairs, pr_tool, pr_area, pr_k0, pr_k1,
                              tool_mode, tool_mass) + ply_omega2_max(pp)
        dt_crit = 2.0 / math.sqrt(om2) if om2 > 0 else 1e300
        dt = fixed_dt if fixed_dt > 0 else safety * dt_crit
        rest = t_end - t
        if dt_hold == 0.0 or dt < dt_hold * (1.0 - 1e-12):
            if dt_hold == 0.0 and fixed_dt == 0.0 and st[S_DT_BASE] > 0.0:
                # a new coupling step: the step grows by DT_GROWTH at most
                dt = min(dt, (1.0 + DT_GROWTH) * st[S_DT_BASE])
            # equal steps to the end of the coupling step (no sliver of a last step)
            nsub = math.ceil(rest / dt * (1.0 - 1e-12))
            # the reference for growth: the step taken, unless a coupling step shorter
            # than the bound cut it (then the bound-limited candidate)
            st[S_DT_BASE] = dt if nsub <= 1 else rest / nsub
            dt = rest / nsub
            dt_hold = dt
        else:
            # within a coupling step the step only shrinks (see DT_GROWTH)
            dt = rest / max(1.0, math.floor(rest / dt_hold + 0.5))
        dt_prev = st[S_DT_PREV]
        first = dt_prev == 0.0
        dt_avg = 0.5 * (dt_prev + dt)
        # loads at t: constant part, boundary force histories
        fbc[:] = 0.0
        for j in range(bcf_node.shape[0]):
            fv = history_value(bcf_hist[j], h_ptr, h_t, h_v, t)
            for i in range(3):
                fbc[bcf_node[j], i] += bcf_share[j] * fv[i]
        w_con = 0.0
        _predict(dt_avg, alpha, m_node, vhalf, fext, fbc, fcon, fint, ftot, vnew)
        # prescribed components: velocity from the prescribed position at t + dt
        w_reac = 0.0
        for j in range(bc_node.shape[0]):
            n, i = bc_node[j], bc_comp[j]
            target = X[n, i]
            if bc_hist[j] >= 0:
                d, v = motion(bc_hist[j], bc_hkind[j], h_ptr, h_t, h_v, t + dt)
                target += d[i]
            vnew[n, i] = (target - x[n, i]) / dt
            reac = m_node[n] * (vnew[n, i] - vhalf[n, i]) / dt_avg - ftot[n, i]
            w_reac += reac * 0.5 * (dt_prev * vhalf[n, i] + dt * vnew[n, i])
        for j in range(pr_node.shape[0]):
            n, T = pr_node[j], pr_tool[j]
            for i in range(3):
                dx = 0.5 * (dt_prev * vhalf[n, i] + dt * vnew[n, i])
                w_con -= pr_fc[j, i] * (dx - tool_vel[T, i] * dt_avg)
        w_con += ply_work(pp, dt_prev, dt, vhalf, vnew)
        # tools: force-controlled ones integrate their own motion, others do work
        w_tool = 0.0
        ke = 0.0
        w_damp = 0.0
        ahead = 0.0
        for T in range(nt):
            if tool_mode[T] == 1:
                fpress = history_value(tool_press[T], h_ptr, h_t, h_v, t)[0]
                fn = (tool_force[T, 0] * tool_n[T, 0] + tool_force[T, 1] * tool_n[T, 1]
                      + tool_force[T, 2] * tool_n[T, 2])
                tool_acc[T] = (fpress - fn) / tool_mass[T] - alpha * tool_sdot[T]
                sd0 = tool_sdot[T]
                sd_new = sd0 + dt_avg * tool_acc[T]
                ds = 0.5 * (dt_prev * sd0 + dt * sd_new)
                if first:
                    ke += 0.5 * tool_mass[T] * sd0 * sd0
                    st[S_KE0] += 0.5 * tool_mass[T] * (sd0 * sd0 - (sd_new - sd0) ** 2)
                else:
                    sdn = 0.5 * (sd0 + sd_new)
                    ke += 0.5 * tool_mass[T] * sdn * sdn
                ahead += tool_mass[T] * (sd_new - sd0) * sd_new
                w_tool += fpress * ds
                w_damp += alpha * tool_mass[T] * sd0 * ds
                tool_sdot[T] = sd_new
            else:
                for i in range(3):
                    w_tool += tool_force[T, i] * tool_vel[T, i] * dt_avg
        # work increments of the forces at t, then v ← v^{n+½}, x ← x + Δt v
        ke_n, w_int, w_ext, wd, ah, ke0 = _update(first, dt_prev, dt, alpha, m_node, vhalf,
                                                  vnew, x, fext, fbc, fint)
        if first:
            st[S_KE0] += ke0
        ke += ke_n
        w_damp += wd
        # net work of the half interval [t^n, t^n + Δt/2] already in the sums:
        # ½ Δt f^n·v^{n+½} with f^n Δt_avg = m (v^{n+½} − v^{n−½})
        st[S_AHEAD] = 0.5 * dt / dt_avg * (ahead + ah)
        st[S_WINT] += w_int
        st[S_WEXT] += w_ext + w_reac + w_tool
        st[S_WTOOL] += w_tool
        st[S_ECON] += w_con
        st[S_EDAMP] += w_damp
        st[S_KE] = ke
        for T in range(nt):
            if tool_mode[T] == 1:
                tool_s[T] += dt * tool_sdot[T]
        t = t + dt
        steps += 1
        st[S_DT_PREV] = dt
        st[S_DT] = dt
        st[S_DT_CRIT] = dt_crit
        st[S_DT_MIN] = min(st[S_DT_MIN], dt)
        st[S_DT_MAX] = max(st[S_DT_MAX], dt)
        st[S_STEPS] += 1
        nbad, ehg_sum = compute_forces(t, dt, True, x, vhalf, m_node, el, ct, tools, hist,
                                       fint, fcon, omega2, omega2_pairs, tool_pos, tool_vel,
                                       pp, surf)
        # failure checks: inverted elements, non-finite values, energy blow-up
        if nbad > 0:
            for e in range(jac.shape[0]):
                if not jac[e] > 0.0:
                    out_int[0] = e
                    return INVERTED, t
        if not math.isfinite(ke) or not math.isfinite(w_int):
            return NONFINITE, t
        st[S_EHG] = ehg_sum
        bal = energy_balance(st)
        st[S_EMAX] = max(st[S_EMAX], abs(st[S_WEXT]), ke, abs(st[S_WINT]), abs(st[S_ECON]))
        # against the largest energy so far: in an undamped oscillation all the current
        # energies return to ~0 while the (bounded) error of the trapezoidal rule does not
        if st[S_STEPS] > 50 and abs(bal) > etol * max(st[S_EMAX], 1e-14):
            return UNSTABLE, t
    return OK, t
