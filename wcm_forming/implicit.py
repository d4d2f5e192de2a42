"""Implicit quasi-static integrator: Newton with line search on nodal equilibrium.

Per load step [t, t + h] (backward Euler in the loads; no inertia):

    r(x) = f_int(x) − f_con(x; x^n) − f_ext(t + h) = 0   on the free components,

prescribed components at their value at t + h, tools at their position at t + h.
f_int is the explicit element's force (:func:`wcm_forming.element.element_point`; the
hourglass springs integrated from the step start, Q = Q^n + k (q − q^n), so evaluations
do not accumulate), its tangent is :func:`wcm_forming.stiffness.element_stiffness`.

Contact (:func:`wcm_forming.implicit_contact.contact_forces`): the same penalty planes as
the explicit integrator, normal traction p = −k g, the tangential traction by return
mapping from the step start (regularised stick, then the Coulomb / τ_max limit):

    t_trial = P (t^n − k_t Δs),  Δs = (x − x^n) − (x_tool − x_tool^n),   P = I − n⊗n,
    t = t_trial                             if |t_trial| ≤ min(μ p, τ_max)   (stick)
    t = min(μ p, τ_max) t_trial/|t_trial|   otherwise                         (slip)

with the consistent tangent (stick: k_t P; slip: k_t (lim/|t_trial|)(P − e⊗e) plus
μ k e⊗n while the Coulomb branch is active — not symmetric).

The Newton correction is solved by :class:`wcm_forming.linear_solver.FormingSolver`:
sparse direct (SuperLU or PARDISO) up to ``direct_max_dofs`` unknowns, else CG (GMRES
when Coulomb slip makes the tangent non-symmetric) preconditioned by a reused pyamg
smoothed-aggregation hierarchy (rigid-body modes of each body as near-null space). A
backtracking line search halves the step while the residual does not decrease (or an
element inverts). A load step
that does not converge is repeated with a shorter step (cut-back); steps grow again
after easy convergence. Residual norms of every iteration are kept (``last_residuals``)
and summarised in history.csv (``forming.newton_*``).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from wcm_core.errors import RunError
from wcm_core.tolerance import ScaledTolerance, norm2, roundoff_floor

from . import explicit as ex
from .explicit_contact import tool_positions
from .histories import boundary_forces, history_value, prescribed_values
from .implicit_contact import augment, contact_forces, tool_blocks, tool_residual, touch
from .linear_solver import FormingSolver, body_labels, body_rigid_modes
from .stiffness import StiffnessPattern, element_stiffness


class QuasiStatic:
    """The implicit integrator of a :class:`wcm_forming.submodel.FormingSubmodel`.

    Works on the submodel's arrays (positions, element and contact state) so that the
    fields, diagnostics, snapshots and the explicit integrator see one state. A
    monolithic coupling reaches it through the submodel's ``ImplicitSkeleton`` methods
    (:mod:`wcm_core.protocols`), which call :meth:`begin`, :meth:`guess`,
    :meth:`evaluate`, :meth:`tangent`, :meth:`set_travel`,
    :meth:`set_tool_fluid_force` and :meth:`accept_coupled`.

    Attributes
    ----------
    free : ndarray (3n,) of bool
        The components not prescribed.
    stats, step_stats : dict
        Totals of the run and the statistics of the last coupling step.
    """

    def __init__(self, model, params):
        self.m = model
        self.p = params
        # the absolute part of the Newton test, scaled with the run's forces (None: derived)
        self.atol = ScaledTolerance(params["atol"], params["rtol"])
        self.floor = None
        mesh = model.mesh
        self.nn = mesh.n_nodes
        self.pattern = StiffnessPattern(mesh.cells, self.nn)
        self.ke = np.zeros((mesh.n_elements, 24, 24))
        npairs = len(model.ct.pair_node)
        self.kc = np.zeros((npairs, 3, 3))
        bc = model.bc
        self.presc_dofs = np.unique(3 * bc.presc_node + bc.presc_comp)
        self.free = np.ones(3 * self.nn, dtype=bool)
        self.free[self.presc_dofs] = False
        self.solver = FormingSolver(params)
        self.bodies = body_labels(mesh.cells, self.nn)
        self.h_next = None
        # force-controlled tools: their travel s along the normal is an unknown, with the
        # equilibrium (force of the tool on the stack)·n = F(t)
        self.ftools = np.flatnonzero(model.tools_arr.tool_mode == 1)
        self.s = model.tools_arr.tool_travel[self.ftools].copy()
        self.tool_fluid = np.zeros((len(model.tools_arr.tool_mode), 3))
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
        """Plane points (n_tools, 3) of the tools at t (force control: at travel s)."""
        return tool_positions(self.m.tools_arr, self.m.hist, t)

    def prescribed(self, t):
        """Positions of the prescribed components at t (flat dof values)."""
        return prescribed_values(self.m.bc, self.m.hist, self.m.X, t, self.presc_dofs)

    def boundary_force(self, t):
        """Nodal boundary forces (n, 3) at t (``[[boundary]] force``)."""
        return boundary_forces(self.m.bc, self.m.hist, self.nn, t)

    # -- one load step ------------------------------------------------------------------
    def begin(self, t, h, fext):
        """Start the load step [t, t + h] with external force fext (n, 3) at t + h."""
        m = self.m
        self.t0, self.h = t, h
        self.x0 = m.x.copy()
        self.tt0 = m.ct.pair_traction.copy()
        m.surf.pair_slip_start[:] = m.surf.pair_slip
        self.hg0 = (m.el.hg_amplitude.copy(), m.el.hg_force.copy())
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
        self.fc_pairs0 = m.ct.pair_force.copy()
        m.plies.begin_implicit()
        self.pr_p0 = m.ct.pair_pressure.copy()
        tl = m.tools_arr
        self.s0 = tl.tool_travel[self.ftools].copy()
        self.fpress = np.array([history_value(tl.tool_press_history[T], *m.hist, t + h)[0]
                                for T in self.ftools])
        # the resin's push on the tool faces (a two-way coupling publishes it, as the
        # resin's part of the force each tool exerts on the stack): part of the balance
        reg = m.registry
        fluid = reg.get("tool_fluid_force") if reg.has("tool_fluid_force") else None
        self.set_tool_fluid_force(np.zeros((len(tl.tool_origin), 3)) if fluid is None
                                  else fluid)

    # -- what a monolithic coupling sets and reads ------------------------------------
    def travel(self):
        """Travel (k,) of the force-controlled tools (a copy)."""
        return self.s.copy()

    def set_travel(self, s):
        """Set the travel of the force-controlled tools (a Newton update)."""
        self.s = np.array(s, dtype=float)

    def set_tool_fluid_force(self, force):
        """Resin part (n_tools, 3) of the force each tool exerts on the stack."""
        self.tool_fluid = np.array(force, dtype=float)

    def guess(self, extrapolate=True):
        """Start of the Newton iteration: prescribed values at t + h, free components
        extrapolated with the last load step's velocity (or, with ``extrapolate``
        False, at the step start)."""
        w = self.h if extrapolate else 0.0
        x = (self.x0 + w * self.velocity).ravel()
        x[self.presc_dofs] = self.presc1
        self.s = self.s0 + w * self.m.tools_arr.tool_travel_rate[self.ftools]
        x = x.reshape(-1, 3)
        self._touch(x)
        return x

    def _touch(self, x):
        """Put force-controlled tools that touch no node at x back onto the stack
        (:func:`wcm_forming.implicit_contact.touch`); True if one moved."""
        return touch(x, self.m.ct, self.m.tools_arr, self.m.hist, self.ftools, self.s,
                     self.fpress, self.t0 + self.h, self.m.surf)

    def tool_residual(self):
        """(force of each force-controlled tool on the stack: contact + resin)·n − F(t + h),
        N (after :meth:`evaluate`)."""
        return tool_residual(self.m.ct, self.m.tools_arr, self.ftools, self.fpress,
                             self.tool_fluid)

    def tool_blocks(self):
        """Couplings of the tool travels: ∂r/∂s (3n × k), ∂r_T/∂x (k × 3n), ∂r_T/∂s (k × k)
        (:func:`wcm_forming.implicit_contact.tool_blocks`)."""
        return tool_blocks(self.m.ct, self.m.tools_arr, self.ftools, self.kc, self.nn,
                           [t["name"] for t in self.m.tools], self.t0 + self.h)

    def evaluate(self, x):
        """Residual r = f_int − f_con − f_load (n, 3) at positions x; returns (r, ok) with
        ok False when an element is inverted. Leaves the element and contact state of x
        in the submodel's arrays."""
        m, el = self.m, self.m.el
        el.hg_amplitude[:], el.hg_force[:] = self.hg0
        el.hourglass_energy[:] = self.ehg0
        if len(self.ftools):       # force-controlled tools at their current travel
            m.tools_arr.tool_travel[self.ftools] = self.s
            self.pos1 = self.tool_positions(self.t0 + self.h)
        with m._threads():
            nbad, _ = ex.element_forces(x, el, m.omega2, m.fint)
        ct, tl = m.ct, m.tools_arr
        contact_forces(x, self.x0, self.h, ct.pair_node, ct.pair_tool, ct.pair_area,
                       ct.pair_penalty_end, self.tt0, tl.tool_normal, tl.tool_law,
                       ct.pair_wet, self.pos1,
                       self.pos1 - self.pos0, ct.pair_traction, ct.pair_pressure,
                       ct.pair_force, m.fcon, self.kc, ct.pair_held, m.surf)
        m.plies.implicit_forces(x, self.x0, self.h, m.fcon)     # sliding ply interfaces
        return m.fint - m.fcon - self.fload, nbad == 0

    def tangent(self, x):
        """Global tangent ∂r/∂x (3n × 3n CSR) at x (after :meth:`evaluate` at x)."""
        m, el = self.m, self.m.el
        with m._threads("forming.stiffness"):
            element_stiffness(x, el.cells, el.grad, el.volume, el.hourglass_vectors, el.frames,
                              el.material, el.phi0, el.membrane_kind, el.membrane_params,
                              el.compaction_kind, el.compaction_params, el.table_ptr,
                              el.table_phi, el.table_p, el.table_slope, el.hourglass_coef,
                              el.hg_stiffness, self.ke)
        data = self.pattern.data(self.ke)
        if len(self.kc):
            np.add.at(data, self.pattern.block[m.ct.pair_node].ravel(), self.kc.ravel())
        K = self.pattern.matrix(data)
        Kp = m.plies.stiffness(self.nn)
        return K if Kp is None else (K + Kp).tocsr()

    def reference_force(self, r):
        """Force scale of the convergence test: |f_int| + |f_con| + |f_load| + |reaction|."""
        m = self.m
        return (float(norm2(m.fint)) + float(norm2(m.fcon))
                + float(norm2(self.fload))
                + float(norm2(r.ravel()[~self.free])))

    def _set_floor(self, K, x):
        """The residual's round-off level from the tangent K at x (kept for the next tests,
        :func:`wcm_core.tolerance.roundoff_floor`); returns K on the free components."""
        Kff = K[self.free][:, self.free]
        self.floor = roundoff_floor(Kff, float(np.abs(x).max()), int(self.free.sum()))
        return Kff

    def _near_null(self, x, nt):
        """AMG near-null space: rigid modes of each body on the free components (and zero
        rows for the tool travels)."""
        B = body_rigid_modes(x, self.bodies)[self.free]
        return np.vstack([B, np.zeros((nt, B.shape[1]))]) if nt else B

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
            F = self.reference_force(r)
            if self.floor is None:      # the first test of the run: the floor from K first
                self._set_floor(self.tangent(x), x)
            tol = p["rtol"] * F + self.atol(F, self.floor)
            if res[-1] <= tol:
                self.atol.note(F)
                return True, x, it
            if it == p["max_iterations"] or not math.isfinite(res[-1]):
                break
            if nt and self._touch(x):      # a tool lost contact: put it back, re-evaluate
                r, ok = self.evaluate(x)
                res.append(norm(r))
                continue
            K = self.tangent(x)
            Kff = self._set_floor(K, x)
            rhs = -r.ravel()[free]
            if nt:
                Kus, Ksu, Kss = self.tool_blocks()
                Kff = sp.bmat([[Kff, Kus[free]], [Ksu[:, free], Kss]], format="csr")
                rhs = np.concatenate([rhs, -self.tool_residual()])
            sol = self.solver.solve(Kff, rhs, lambda x=x: self._near_null(x, nt))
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
        ct, tl = m.ct, m.tools_arr
        rel = dx[ct.pair_node] - dpos[ct.pair_tool]
        fc = 0.5 * (self.fc_pairs0 + ct.pair_force)
        st[ex.S_ECON] -= float(np.sum(fc * rel))
        st[ex.S_ECON] += m.plies.implicit_work(dx)
        tf = np.zeros_like(tl.tool_force)
        np.add.at(tf, ct.pair_tool, ct.pair_force)
        tf0 = tl.tool_force.copy()
        st[ex.S_WEXT] += 0.5 * float(np.sum((tf0 + tf) * dpos))
        st[ex.S_WTOOL] += 0.5 * float(np.sum((tf0 + tf) * dpos))
        tl.tool_force[:] = tf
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
        tl.tool_travel[self.ftools] = self.s
        tl.tool_travel_rate[self.ftools] = (self.s - self.s0) / h
        self.reaction = reac
        self.fload_last = self.fload.copy()
        self.stats["load_steps"] += 1

    def accept_coupled(self, x, load, iterations, residual):
        """Accept x as the end of a coupled step that a monolithic scheme converged in
        ``iterations`` Newton iterations to ``residual``; ``load`` (n, 3) or None is the
        coupling's nodal force the skeleton carried (it enters the work sums)."""
        if load is not None:
            self.fload = self.fload + np.asarray(load).reshape(-1, 3)
        self.accept(x)
        self.stats["newton_iterations"] += iterations
        self.stats["max_iterations"] = max(self.stats["max_iterations"], iterations)
        self.step_stats = {"newton_iterations": iterations, "load_steps": 1, "cutbacks": 0,
                           "residual": float(residual)}

    def _on_prescribed(self, r):
        return np.where(self.free.reshape(-1, 3), 0.0, r)

    def restore_start(self):
        """Back to the state at the start of the load step (after a failed Newton)."""
        m, ct = self.m, self.m.ct
        m.x[:] = self.x0
        self.s = self.s0.copy()
        self.evaluate(self.x0)          # element state at x0 (hourglass from hg0)
        ct.pair_traction[:], ct.pair_pressure[:], ct.pair_force[:] = (self.tt0, self.pr_p0,
                                                                      self.fc_pairs0)
        m.fint[:], m.fcon[:] = self.fint0, self.fcon0
        m.plies.restore_implicit()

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
            if ok and self.m.params["contact"]["augmented_iterations"]:
                ok, x, its2, n_aug = augment(self, x, self.m.params["contact"])
                its += its2
                self.stats["augmented_updates"] = self.stats.get("augmented_updates",
                                                                 0) + n_aug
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
                "stats": dict(self.stats), "atol_scale": self.atol.scale, "floor": self.floor,
                "tool_fluid": self.tool_fluid.copy()}

    def restore(self, s):
        self.h_next = s["h_next"]
        self.velocity = s["velocity"].copy()
        self.s = s["s"].copy()
        self.reaction = None if s["reaction"] is None else s["reaction"].copy()
        self.fload_last = None if s["fload_last"] is None else s["fload_last"].copy()
        self.stats = dict(s["stats"])
        # the tolerance's running scale and round-off floor: a restart that forgot them
        # ended Newton at other iterates (bitwise restart, docs/reliability.md)
        self.atol.scale = s.get("atol_scale", 0.0)
        self.floor = s.get("floor")
        if "tool_fluid" in s:
            self.tool_fluid = s["tool_fluid"].copy()

    def summary(self):
        s = dict(self.stats)
        s["mean_iterations"] = s["newton_iterations"] / max(s["load_steps"], 1)
        s["linear_solves"] = self.solver.stats["solves"]
        s["krylov_iterations"] = self.solver.stats["krylov_iterations"]
        s["max_krylov_iterations"] = self.solver.stats["max_krylov_iterations"]
        s["amg_builds"] = self.solver.stats["amg_builds"]
        return s
