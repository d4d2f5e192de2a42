"""Implicit quasi-static integrator: Newton with line search on nodal equilibrium.

Per load step [t, t + h] (backward Euler in the loads; no inertia):

    r(x) = f_int(x) − f_con(x; x^n) − f_ext(t + h) = 0   on the free components,

prescribed components at their value at t + h, tools at their position at t + h.
f_int is the explicit element's force (:func:`wcm_forming.element.element_point`; the
hourglass springs integrated from the step start, Q = Q^n + k (q − q^n), so evaluations
do not accumulate), its tangent is :func:`wcm_forming.stiffness.element_stiffness`.

Contact (:func:`contact_forces`): the same penalty planes as the explicit integrator,
normal traction p = −k g, the tangential traction by return mapping from the step start
(regularised stick, then the Coulomb / τ_max limit):

    t_trial = P (t^n − k_t Δs),  Δs = (x − x^n) − (x_tool − x_tool^n),   P = I − n⊗n,
    t = t_trial                             if |t_trial| ≤ min(μ p, τ_max)   (stick)
    t = min(μ p, τ_max) t_trial/|t_trial|   otherwise                         (slip)

with the consistent tangent (stick: k_t P; slip: k_t (lim/|t_trial|)(P − e⊗e) plus
μ k e⊗n while the Coulomb branch is active — not symmetric).

The Newton correction is solved with a sparse direct factorisation (SuperLU) up to
``direct_max_dofs`` unknowns, else with CG (GMRES when Coulomb slip makes the tangent
non-symmetric) preconditioned by pyamg smoothed aggregation (rigid-body modes as
near-nullspace). A backtracking line search halves
the step while the residual does not decrease (or an element inverts). A load step
that does not converge is repeated with a shorter step (cut-back); steps grow again
after easy convergence. Residual norms of every iteration are kept (``last_residuals``)
and summarised in history.csv (``forming.newton_*``).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit

from wcm_core.errors import RunError
from wcm_core.reproducible import fixed_seed

from . import explicit as ex
from .stiffness import StiffnessPattern, element_stiffness


@njit(cache=True)
def contact_forces(x, x0, pr_node, pr_tool, pr_area, pr_k, tt0, tool_n, tool_mu, tool_tau,
                   tool_ktr, pos1, dpos, pr_tt, pr_p, pr_fc, fcon, kc):
    """Penalty contact and friction by return mapping from the step start (module doc).

    Writes the tractions (pr_p, pr_tt), pair forces pr_fc, nodal forces fcon and the
    3 × 3 stiffness kc = −∂f/∂x of every pair.
    """
    fcon[:] = 0.0
    kc[:] = 0.0
    for j in range(pr_node.shape[0]):
        i, T = pr_node[j], pr_tool[j]
        n0, n1, n2 = tool_n[T, 0], tool_n[T, 1], tool_n[T, 2]
        nv = (n0, n1, n2)
        g = ((x[i, 0] - pos1[T, 0]) * n0 + (x[i, 1] - pos1[T, 1]) * n1
             + (x[i, 2] - pos1[T, 2]) * n2)
        if g >= 0.0:
            pr_p[j] = 0.0
            for c in range(3):
                pr_tt[j, c] = 0.0
                pr_fc[j, c] = 0.0
            continue
        k, A = pr_k[j], pr_area[j]
        kt = tool_ktr[T] * k
        p = -k * g
        t = np.empty(3)
        for c in range(3):
            t[c] = tt0[j, c] - kt * ((x[i, c] - x0[i, c]) - dpos[T, c])
        tn = t[0] * n0 + t[1] * n1 + t[2] * n2
        for c in range(3):
            t[c] -= tn * nv[c]
        tm = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
        lim = min(tool_mu[T] * p, tool_tau[T])
        for a in range(3):
            for b in range(3):
                kc[j, a, b] = A * k * nv[a] * nv[b]
        if tm <= lim:
            for a in range(3):
                for b in range(3):
                    kc[j, a, b] += A * kt * ((1.0 if a == b else 0.0) - nv[a] * nv[b])
        else:
            sc = lim / tm
            e = t / tm
            for a in range(3):
                for b in range(3):
                    kc[j, a, b] += A * kt * sc * ((1.0 if a == b else 0.0) - nv[a] * nv[b]
                                                  - e[a] * e[b])
            if tool_mu[T] * p < tool_tau[T]:       # Coulomb branch: lim = μ p(x)
                for a in range(3):
                    for b in range(3):
                        kc[j, a, b] += A * tool_mu[T] * k * e[a] * nv[b]
            for c in range(3):
                t[c] *= sc
        pr_p[j] = p
        for c in range(3):
            pr_tt[j, c] = t[c]
            pr_fc[j, c] = A * (p * nv[c] + t[c])
            fcon[i, c] += pr_fc[j, c]


def rigid_modes(x):
    """Six rigid-body modes (3n, 6) at positions x: the AMG near-nullspace."""
    n = len(x)
    c = x - x.mean(axis=0)
    B = np.zeros((n, 3, 6))
    for i in range(3):
        B[:, i, i] = 1.0
    B[:, 1, 3], B[:, 2, 3] = -c[:, 2], c[:, 1]
    B[:, 0, 4], B[:, 2, 4] = c[:, 2], -c[:, 0]
    B[:, 0, 5], B[:, 1, 5] = -c[:, 1], c[:, 0]
    return B.reshape(3 * n, 6)


class LinearSolver:
    """Newton corrections: SuperLU up to ``direct_max_dofs`` unknowns, else CG/GMRES with a
    pyamg smoothed-aggregation preconditioner (built per call: the tangent changes)."""

    def __init__(self, kind, direct_max_dofs, rtol, maxiter=400):
        self.kind, self.direct_max, self.rtol, self.maxiter = kind, direct_max_dofs, rtol, \
            maxiter
        self.stats = {"solves": 0, "krylov_iterations": 0, "direct": 0}

    def solve(self, K, b, near_null=None):
        """Solve K x = b; ``near_null()`` gives the AMG near-nullspace (called only when
        the AMG path is taken)."""
        n = K.shape[0]
        self.stats["solves"] += 1
        direct = self.kind == "direct" or (self.kind == "auto" and n <= self.direct_max)
        # a tiny diagonal shift keeps a rigid mode that nothing holds (all contact nodes
        # slipping, no pin) from making the factorisation singular; the residual, not
        # the correction, decides convergence, so the answer is unchanged
        if direct:
            shift = 1e-12 * float(np.abs(K.diagonal()).max()) if n else 0.0
            self.stats["direct"] += 1
            return spla.splu((K + sp.diags(np.full(n, shift))).tocsc()).solve(b)
        K = K.tocsr()
        import pyamg

        # the tangent is symmetric unless friction slips on the Coulomb branch: then CG
        # with a symmetric hierarchy, else GMRES (scipy's: pyamg's Householder GMRES ran
        # 13x slower per iteration on 5.6k unknowns)
        scale = float(abs(K).max())
        symmetric = float(abs(K - K.T).max()) <= 1e-10 * scale
        # coarse solve by sparse LU: the default dense pseudo-inverse goes through
        # multithreaded BLAS, which on a busy 2-core machine made CG 45x slower (3.6 s
        # instead of 0.08 s for 29 iterations on 5.6k unknowns)
        with fixed_seed():      # reproducible hierarchies (wcm_core.reproducible)
            ml = pyamg.smoothed_aggregation_solver(
                K, B=None if near_null is None else near_null(),
                symmetry="hermitian" if symmetric else "nonsymmetric",
                max_coarse=500, coarse_solver="splu")
        res = []

        def count(_):
            res.append(1)

        if symmetric:
            x, _ = spla.cg(K, b, M=ml.aspreconditioner(), rtol=self.rtol,
                           maxiter=self.maxiter, callback=count)
        else:
            x, _ = spla.gmres(K, b, M=ml.aspreconditioner(), rtol=self.rtol, restart=100,
                              maxiter=max(1, self.maxiter // 100), callback=count,
                              callback_type="pr_norm")
        self.stats["krylov_iterations"] += len(res)
        rel = float(np.linalg.norm(b - K @ x)) / max(float(np.linalg.norm(b)), 1e-300)
        if not rel <= 10 * self.rtol:
            raise RunError(f"forming (implicit): the AMG-Krylov solve of the Newton "
                           f"correction stopped at relative residual {rel:.3g} after "
                           f"{len(res)} iterations (target {self.rtol:g}); try "
                           f"forming.implicit.solver = \"direct\"",
                           {"residuals": [float(r) for r in res[-10:]]})
        return x


class QuasiStatic:
    """The implicit integrator of a :class:`wcm_forming.submodel.FormingSubmodel`.

    Works on the submodel's arrays (positions, element and contact state) so that the
    fields, diagnostics, snapshots and the explicit integrator see one state.
    Coupling schemes use :meth:`begin`, :meth:`evaluate`, :meth:`tangent`,
    :attr:`free` and :meth:`accept` to build their own (monolithic) Newton system.
    """

    def __init__(self, model, params):
        self.m = model
        self.p = params
        mesh = model.mesh
        self.nn = mesh.n_nodes
        self.pattern = StiffnessPattern(mesh.cells, self.nn)
        self.ke = np.zeros((mesh.n_elements, 24, 24))
        npairs = len(model.ct[0])
        self.kc = np.zeros((npairs, 3, 3))
        bc_node, bc_comp = model.bc[0], model.bc[1]
        self.presc_dofs = np.unique(3 * bc_node + bc_comp)
        self.free = np.ones(3 * self.nn, dtype=bool)
        self.free[self.presc_dofs] = False
        self.solver = LinearSolver(params["solver"], params["direct_max_dofs"],
                                   params["krylov_rtol"])
        self.h_next = None
        # force-controlled tools: their travel s along the normal is an unknown, with the
        # equilibrium (force of the tool on the stack)·n = F(t)
        self.ftools = np.flatnonzero(model.tools_arr[2] == 1)
        self.s = model.tools_arr[6][self.ftools].copy()
        self.velocity = np.zeros((self.nn, 3))
        self.reaction = None       # f_int − f_con − f_ext at the last converged state
        self.fload_last = None     # the load of the last converged state (energy sums)
        self.last_residuals = []   # |r_free| per Newton iteration of the last load step
        self.stats = {"load_steps": 0, "newton_iterations": 0, "cutbacks": 0,
                      "max_iterations": 0, "line_search_halvings": 0}
        self.step_stats = {"newton_iterations": 0, "load_steps": 0, "cutbacks": 0,
                           "residual": 0.0}

    # -- loads at a time --------------------------------------------------------------
    def tool_positions(self, t):
        (p0, nrm, mode, th, thk, _, s, sdot) = self.m.tools_arr[:8]
        h_ptr, h_t, h_v = self.m.hist
        nt = len(p0)
        pos, vel = np.zeros((nt, 3)), np.zeros((nt, 3))
        for T in range(nt):
            ex.tool_state(T, t, p0, nrm, mode, th, thk, s, sdot, h_ptr, h_t, h_v, pos, vel)
        return pos

    def prescribed(self, t):
        """Positions of the prescribed components at t (flat dof values)."""
        m = self.m
        bc_node, bc_comp, bc_hist, bc_hkind = m.bc[:4]
        h_ptr, h_t, h_v = m.hist
        val = np.empty(len(bc_node))
        for j in range(len(bc_node)):
            n, i = bc_node[j], bc_comp[j]
            v = m.X[n, i]
            if bc_hist[j] >= 0:
                v += ex.motion(bc_hist[j], bc_hkind[j], h_ptr, h_t, h_v, t)[0][i]
            val[j] = v
        out = np.empty(3 * self.nn)
        out[3 * bc_node + bc_comp] = val
        return out[self.presc_dofs]

    def boundary_force(self, t):
        m = self.m
        bcf_node, bcf_hist, bcf_share = m.bc[4:7]
        h_ptr, h_t, h_v = m.hist
        f = np.zeros((self.nn, 3))
        for j in range(len(bcf_node)):
            f[bcf_node[j]] += bcf_share[j] * np.asarray(
                ex.history_value(bcf_hist[j], h_ptr, h_t, h_v, t))
        return f

    # -- one load step ------------------------------------------------------------------
    def begin(self, t, h, fext):
        """Start the load step [t, t + h] with external force fext (n, 3) at t + h."""
        m = self.m
        self.t0, self.h = t, h
        self.x0 = m.x.copy()
        self.tt0 = m.ct[7].copy()
        self.hg0 = m.work[:, 15:39].copy()
        self.ehg0 = m.ehg.copy()
        self.fint0, self.fcon0 = m.fint.copy(), m.fcon.copy()
        self.pos0 = self.tool_positions(t)
        self.pos1 = self.tool_positions(t + h)
        self.fload = fext + self.boundary_force(t + h)
        self.fload0 = self.fload_last
        self.presc1 = self.prescribed(t + h)
        if self.reaction is None:     # first step: the state the set-up left
            self.fload0 = fext + self.boundary_force(t)
            self.reaction = self._on_prescribed(m.fint - m.fcon - self.fload0)
        if self.fload0 is None:
            self.fload0 = self.fload.copy()
        self.fc_pairs0 = m.ct[9].copy()
        self.pr_p0 = m.ct[8].copy()
        tl = m.tools_arr
        self.s0 = tl[6][self.ftools].copy()
        h_ptr, h_t, h_v = m.hist
        self.fpress = np.array([ex.history_value(tl[11][T], h_ptr, h_t, h_v, t + h)[0]
                                for T in self.ftools])
        # the resin's push on the tool faces (a two-way coupling publishes it, as the
        # resin's part of the force each tool exerts on the stack): part of the balance
        reg = m.registry
        fluid = reg.get("tool_fluid_force") if reg.has("tool_fluid_force") else None
        self.tool_fluid = (np.zeros((len(tl[0]), 3)) if fluid is None
                           else np.array(fluid, dtype=float))

    def guess(self):
        """Start of the Newton iteration: prescribed values at t + h, free components
        extrapolated with the last load step's velocity."""
        x = (self.x0 + self.h * self.velocity).ravel()
        x[self.presc_dofs] = self.presc1
        self.s = self.s0 + self.h * self.m.tools_arr[7][self.ftools]
        x = x.reshape(-1, 3)
        self._touch(x)
        return x

    def _touch(self, x):
        """Move every force-controlled tool that touches no node at x onto the stack: by
        its smallest gap plus the penetration F/Σ kA of all its nodes engaged (without
        inertia a tool out of contact has no equilibrium). Returns True if one moved."""
        m = self.m
        moved = False
        for c, T in enumerate(self.ftools):
            sel = np.flatnonzero(m.ct[1] == T)
            if not len(sel) or self.fpress[c] <= 0.0:
                continue
            nrm = m.tools_arr[1][T]
            m.tools_arr[6][T] = self.s[c]
            pos = self.tool_positions(self.t0 + self.h)[T]
            gap = (x[m.ct[0][sel]] - pos) @ nrm
            if gap.min() < 0.0:
                continue
            ka = float(np.sum(m.ct[11][sel] * m.ct[2][sel]))
            self.s[c] += gap.min() + self.fpress[c] / ka
            moved = True
        return moved

    def tool_residual(self):
        """(force of each force-controlled tool on the stack: contact + resin)·n − F(t + h),
        N (after :meth:`evaluate`; the resin part is ``self.tool_fluid``)."""
        m = self.m
        out = np.empty(len(self.ftools))
        for k, T in enumerate(self.ftools):
            sel = m.ct[1] == T
            f = m.ct[9][sel].sum(axis=0) + self.tool_fluid[T]
            out[k] = float(f @ m.tools_arr[1][T]) - self.fpress[k]
        return out

    def tool_blocks(self):
        """Couplings of the tool travels: ∂r/∂s (3n × k), ∂r_T/∂x (k × 3n), ∂r_T/∂s (k × k).

        A pair's force depends on x − s n (gap and slip), so ∂f/∂s = kc n with
        kc = −∂f/∂x the pair stiffness of :func:`contact_forces`."""
        m = self.m
        k = len(self.ftools)
        n3 = 3 * self.nn
        rows, cols, vals = [], [], []
        rows2, cols2, vals2 = [], [], []
        kss = np.zeros((k, k))
        for c, T in enumerate(self.ftools):
            nrm = m.tools_arr[1][T]
            for j in np.flatnonzero(m.ct[1] == T):
                i = m.ct[0][j]
                kn = self.kc[j] @ nrm            # ∂f_j/∂s
                rows += list(3 * i + np.arange(3))
                cols += [c] * 3
                vals += list(-kn)                # r = f_int − f_con − ...: ∂r/∂s = −∂f/∂s
                rows2 += [c] * 3
                cols2 += list(3 * i + np.arange(3))
                vals2 += list(-(self.kc[j].T @ nrm))   # ∂(n·f_j)/∂x_i = −kcᵀ n
                kss[c, c] += float(nrm @ kn)
            if not kss[c, c] > 0.0:
                name = self.m.tools[T]["name"]
                raise RunError(f"forming (implicit): the force-controlled tool '{name}' "
                               f"touches no node at t = {self.t0 + self.h:.6g} s: its travel "
                               "is undetermined in a quasi-static solve (no inertia); start "
                               "it in contact or use the explicit integrator",
                               {"tool": name, "t": self.t0 + self.h})
        return (sp.csr_matrix((vals, (rows, cols)), shape=(n3, k)),
                sp.csr_matrix((vals2, (rows2, cols2)), shape=(k, n3)), sp.csr_matrix(kss))

    def evaluate(self, x, fload=None):
        """Residual r = f_int − f_con − f_load (n, 3) at positions x; returns (r, ok) with
        ok False when an element is inverted. Leaves the element and contact state of x
        in the submodel's arrays."""
        m = self.m
        (cells, bmat, vol, gamma, gdir, bsq, frames, mat, phi0, mem_kind, mem_row, comp_kind,
         comp_row, tab_ptr, tab_x, tab_y, tab_m, hg_coef, rho, fe, sig, ehg, kdir, jac, work,
         node_ptr, node_ent) = m.el
        work[:, 15:39] = self.hg0
        ehg[:] = self.ehg0
        if len(self.ftools):       # force-controlled tools at their current travel
            m.tools_arr[6][self.ftools] = self.s
            self.pos1 = self.tool_positions(self.t0 + self.h)
        with m._threads():
            nbad, _ = ex._elements_parallel(
                x, cells, bmat, vol, gamma, gdir, bsq, frames, mat, phi0, mem_kind, mem_row,
                comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m, hg_coef, rho, fe, sig,
                m.omega2, ehg, kdir, jac, work, node_ptr, node_ent, m.fint)
        ct, tl = m.ct, m.tools_arr
        contact_forces(x, self.x0, ct[0], ct[1], ct[2], ct[11], self.tt0, tl[1], tl[8], tl[9],
                       tl[10], self.pos1, self.pos1 - self.pos0, ct[7], ct[8], ct[9], m.fcon,
                       self.kc)
        f = self.fload if fload is None else fload
        return m.fint - m.fcon - f, nbad == 0

    def tangent(self, x):
        """Global tangent ∂r/∂x (3n × 3n CSR) at x (after :meth:`evaluate` at x)."""
        m = self.m
        (cells, bmat, vol, gamma, gdir, bsq, frames, mat, phi0, mem_kind, mem_row, comp_kind,
         comp_row, tab_ptr, tab_x, tab_y, tab_m, hg_coef, rho, fe, sig, ehg, kdir, jac, work,
         node_ptr, node_ent) = m.el
        with m._threads():
            element_stiffness(x, cells, bmat, vol, gamma, frames, mat, phi0, mem_kind,
                              mem_row, comp_kind, comp_row, tab_ptr, tab_x, tab_y, tab_m,
                              hg_coef, work, self.ke)
        data = self.pattern.data(self.ke)
        if len(self.kc):
            np.add.at(data, self.pattern.block[m.ct[0]].ravel(), self.kc.ravel())
        return self.pattern.matrix(data)

    def reference_force(self, r):
        """Force scale of the convergence test: |f_int| + |f_con| + |f_load| + |reaction|."""
        m = self.m
        return (float(np.linalg.norm(m.fint)) + float(np.linalg.norm(m.fcon))
                + float(np.linalg.norm(self.fload))
                + float(np.linalg.norm(r.ravel()[~self.free])))

    def newton(self, x):
        """Newton iterations from x (and the tool travels ``self.s``); returns
        (converged, x, iterations)."""
        p = self.p
        free = self.free
        nt = len(self.ftools)

        def norm(r):
            rt = self.tool_residual() if nt else np.zeros(0)
            return math.sqrt(float(np.sum(r.ravel()[free] ** 2)) + float(np.sum(rt ** 2)))

        r, ok = self.evaluate(x)
        if not ok:
            return False, x, 0
        res = [norm(r)]
        self.last_residuals = res
        for it in range(p["max_iterations"] + 1):
            tol = p["rtol"] * self.reference_force(r) + p["atol"]
            if res[-1] <= tol:
                return True, x, it
            if it == p["max_iterations"] or not math.isfinite(res[-1]):
                break
            if nt and self._touch(x):      # a tool lost contact: put it back, re-evaluate
                r, ok = self.evaluate(x)
                res.append(norm(r))
                continue
            K = self.tangent(x)
            Kff = K[free][:, free]
            rhs = -r.ravel()[free]
            if nt:
                Kus, Ksu, Kss = self.tool_blocks()
                Kff = sp.bmat([[Kff, Kus[free]], [Ksu[:, free], Kss]], format="csr")
                rhs = np.concatenate([rhs, -self.tool_residual()])
            sol = self.solver.solve(Kff, rhs, lambda x=x: np.vstack(
                [rigid_modes(x)[free], np.zeros((nt, 6))]))
            dx = np.zeros(3 * self.nn)
            dx[free] = sol[:int(free.sum())]
            dx = dx.reshape(-1, 3)
            ds = sol[int(free.sum()):]
            s_start = self.s.copy()
            step = 1.0
            for _ in range(p["line_search"] + 1):
                xt = x + step * dx
                self.s = s_start + step * ds
                rt, ok = self.evaluate(xt)
                rn = norm(rt)
                if ok and math.isfinite(rn) and rn <= (1.0 - 1e-4 * step) * res[-1]:
                    break
                step *= 0.5
                self.stats["line_search_halvings"] += 1
            else:
                if not (ok and math.isfinite(rn)):
                    self.s = s_start
                    self.evaluate(x)
                    return False, x, it + 1
            x, r = xt, rt
            res.append(rn)
        return False, x, len(res) - 1

    def accept(self, x):
        """Make the converged x of the load step the submodel's state (after evaluate(x)):
        works by the trapezoidal rule, velocity, tool positions and forces."""
        m = self.m
        h = self.h
        dx = x - self.x0
        # reactions on the prescribed components
        reac = self._on_prescribed(m.fint - m.fcon - self.fload)
        st = m.st
        st[ex.S_WINT] += 0.5 * float(np.sum((self.fint0 + m.fint) * dx))
        st[ex.S_WEXT] += 0.5 * float(np.sum((self.fload0 + self.fload + self.reaction
                                             + reac) * dx))
        dpos = self.pos1 - self.pos0
        pr_node, pr_tool = m.ct[0], m.ct[1]
        rel = dx[pr_node] - dpos[pr_tool]
        fc = 0.5 * (self.fc_pairs0 + m.ct[9])
        st[ex.S_ECON] -= float(np.sum(fc * rel))
        tf = np.zeros_like(m.tools_arr[12])
        np.add.at(tf, pr_tool, m.ct[9])
        tf0 = m.tools_arr[12].copy()
        st[ex.S_WEXT] += 0.5 * float(np.sum((tf0 + tf) * dpos))
        st[ex.S_WTOOL] += 0.5 * float(np.sum((tf0 + tf) * dpos))
        m.tools_arr[12][:] = tf
        st[ex.S_EHG] = float(m.ehg.sum())
        st[ex.S_KE] = 0.0
        st[ex.S_DT] = h
        st[ex.S_DT_MIN] = min(st[ex.S_DT_MIN], h)
        st[ex.S_DT_MAX] = max(st[ex.S_DT_MAX], h)
        m.x[:] = x
        self.velocity = dx / h
        m.vhalf[:] = self.velocity
        m.tool_pos[:] = self.pos1
        m.tool_vel[:] = dpos / h
        m.tools_arr[6][self.ftools] = self.s
        m.tools_arr[7][self.ftools] = (self.s - self.s0) / h
        self.reaction = reac
        self.fload_last = self.fload.copy()
        self.stats["load_steps"] += 1

    def _on_prescribed(self, r):
        return np.where(self.free.reshape(-1, 3), 0.0, r)

    def restore_start(self):
        """Back to the state at the start of the load step (after a failed Newton)."""
        m = self.m
        m.x[:] = self.x0
        m.ct[7][:] = self.tt0
        m.work[:, 15:39] = self.hg0
        m.ehg[:] = self.ehg0
        self.s = self.s0.copy()
        self.evaluate(self.x0)          # element state at x0 (hourglass from hg0)
        m.ct[7][:], m.ct[8][:], m.ct[9][:] = self.tt0, self.pr_p0, self.fc_pairs0
        m.fint[:], m.fcon[:] = self.fint0, self.fcon0

    # -- a coupling step ----------------------------------------------------------------
    def advance(self, t, dt, fext):
        """Quasi-static load steps from t to t + dt with cut-back; raises RunError when a
        step below ``step.min`` does not converge."""
        ps = self.p["step"]
        tau = 0.0
        h = dt if self.h_next is None else min(self.h_next, dt)
        if ps["initial"] is not None and self.h_next is None:
            h = min(ps["initial"], dt)
        its_total = 0
        self.step_stats = {"newton_iterations": 0, "load_steps": 0, "cutbacks": 0,
                           "residual": 0.0}
        while tau < dt * (1.0 - 1e-12):
            h = min(h, dt - tau)
            if dt - tau - h < 1e-9 * dt:
                h = dt - tau
            self.begin(t + tau, h, fext)
            ok, x, its = self.newton(self.guess())
            its_total += its
            if not ok:
                self.restore_start()
                self.stats["cutbacks"] += 1
                self.step_stats["cutbacks"] += 1
                if h * ps["cutback"] < ps["min"]:
                    seq = ", ".join(f"{v:.3e}" for v in self.last_residuals[-8:])
                    raise RunError(
                        f"forming (implicit): Newton did not converge in the load step at "
                        f"t = {t + tau:.6g} s with h = {h:.3g} s (step.min = {ps['min']:g} "
                        f"s); last residual norms [N]: {seq}",
                        {"t": t + tau, "h": h, "residuals": list(self.last_residuals)})
                h *= ps["cutback"]
                continue
            self.accept(x)
            tau += h
            self.step_stats["load_steps"] += 1
            self.stats["max_iterations"] = max(self.stats["max_iterations"], its)
            self.step_stats["residual"] = self.last_residuals[-1]
            if its <= ps["target_iterations"]:
                h *= ps["growth"]
        self.h_next = h
        self.stats["newton_iterations"] += its_total
        self.step_stats["newton_iterations"] = its_total

    # -- state ------------------------------------------------------------------------
    def snapshot(self):
        return {"h_next": self.h_next, "velocity": self.velocity.copy(), "s": self.s.copy(),
                "reaction": None if self.reaction is None else self.reaction.copy(),
                "fload_last": None if self.fload_last is None else self.fload_last.copy(),
                "stats": dict(self.stats)}

    def restore(self, s):
        self.h_next = s["h_next"]
        self.velocity = s["velocity"].copy()
        self.s = s["s"].copy()
        self.reaction = None if s["reaction"] is None else s["reaction"].copy()
        self.fload_last = None if s["fload_last"] is None else s["fload_last"].copy()
        self.stats = dict(s["stats"])

    def summary(self):
        s = dict(self.stats)
        s["mean_iterations"] = s["newton_iterations"] / max(s["load_steps"], 1)
        s["linear_solves"] = self.solver.stats["solves"]
        s["krylov_iterations"] = self.solver.stats["krylov_iterations"]
        return s
