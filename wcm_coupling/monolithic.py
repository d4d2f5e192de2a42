"""The ``monolithic`` scheme: one Newton iteration on skeleton and resin together.

This module owns the Newton loop (residuals, line search, cut-back, the coupled linear
solve); the coupling matrices are in :mod:`wcm_coupling.blocks`. It talks to the two
sides only through :class:`wcm_core.protocols.ImplicitSkeleton` and
:class:`wcm_core.protocols.SaturatedFlow` and the registry, so a research code's own
skeleton or flow that implements them can take either place.

Per coupling step [t, t + Δt] (backward Euler; BDF2 with ``time_scheme = "bdf2"``, the
flow's :mod:`wcm_flow.time_scheme`), with x the skeleton positions and p the
nodal pore pressure, the residuals are

    r_u = f_int(x) − f_con(x) − f_ext − G(x) p                 (skeleton equilibrium)
    r_p = A(x) p + s(x) − b                                    (resin balance, free nodes)

G p = ∫ p ∇N_a dv − ∮_loaded N_a p n da is the fluid force of
:func:`wcm_coupling.fluid_force.nodal_fluid_force`, V_a = ∫ N_a dv the nodal volumes,
A the Darcy operator with the pressure stabilisation, b the flow's boundary loads and s
the skeleton source as the flow defines it — by default the nodal pore-volume change
(P_a(x) − P_a^n)/Δt, P_a = ∫ N_a (1 − φ) dv (``SaturatedFlow.saturated_system``). The
Jacobian

    [ K        −G      ] [Δx]     [r_u]
    [ D/Δt      A      ] [Δp] = − [r_p]

uses the exact source derivative D = Δt ∂s/∂x (:func:`~wcm_coupling.blocks.source_jacobian`;
for the volume rate D = G_vᵀ, the volume part of G transposed) and neglects the
derivatives of G and A with respect to x at fixed p (a quasi-Newton: the rate is linear
where the pressure is large compared to the skeleton's stiffness). The coupling block
G_v is integrated on the current geometry with scikit-fem forms
(``newton.assembly = "scikit-fem"``) or with the same Gauss points in numpy (default,
shared with D; equal to round-off). The system is solved directly (SuperLU with static
pivots, the matrix gathered into a pattern kept across iterations:
:mod:`wcm_coupling.coupled_direct`) or, above ``direct_max_dofs``, by GMRES with a
block-triangular preconditioner: AMG on K and AMG on the approximate Schur complement
A + D diag(K)⁻¹ G / Δt, both hierarchies reused across Newton iterations and coupling
steps until the GMRES iterations grow (:class:`wcm_coupling.block_solve.BlockSolver`).

After convergence the flow submodel takes the step on the converged geometry (its own
bookkeeping of resin, vents and fill), which reproduces p; the difference is checked.
The split schemes converge to this answer as their tolerance tightens
(tests/test_coupling_monolithic.py), which makes it their reference.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from wcm_core import sparse_fast
from wcm_core.errors import RunError, SceneError
from wcm_core.linalg import rigid_modes, static_pivot_solve
from wcm_core.plugins import coupling_schemes
from wcm_core.schema import Bool, Choice, Float, Int, Regions, Section
from wcm_core.tolerance import EPS, ROUNDOFF_FACTOR, ScaledTolerance, norm2, roundoff_floor

from .base import TIME_SCHEME, TwoWayCoupling
from .block_solve import BlockSolver
from .blocks import (
    element_volume_gradients,
    face_coupling_matrix,
    source_jacobian,
    volume_coupling_from,
    volume_coupling_matrix,
)
from .coupled_direct import CoupledDirectSolver
from .log import CouplingLog


def _merit(trial, ref):
    """Merit of a line-search trial measured with the tolerances of the iterate ``ref``."""
    (ru, rp), (tu, tp) = trial["norms"], ref["tols"]
    return math.hypot(ru / tu, rp / tp)


@coupling_schemes.register("monolithic")
class MonolithicCoupling(TwoWayCoupling):
    """Coupled u–p Newton for the implicit forming integrator (module doc)."""

    time_schemes = ("backward-euler", "bdf2")
    #: direct solves on the cached pattern (coupled_direct); False: the sliced-and-bmat
    #: assembly of the same matrix (kept for the comparison in tests and benchmarks)
    cached_pattern = True
    #: keep the block preconditioner's AMG hierarchies across Newton iterations and
    #: coupling steps (block_solve.BlockSolver); False: rebuilt for every solve (the
    #: behaviour before, kept for the comparison in benchmarks/monolithic_scaling.py)
    reuse_block_hierarchy = True
    #: strength of connection of the Schur AMG (block_solve.SCHUR_STRENGTH; "symmetric":
    #: the one before, for the same comparison)
    block_schur_strength = "evolution"

    parameters = Section({
        "newton": Section({
            "max_iterations": Int(30, "Newton iterations per coupling step.", ge=1),
            "rtol": Float(1e-8, "Converged when both residuals are below rtol times their "
                          "scale (forces: |f_int| + |f_con| + |f_ext| + |G p|; resin: "
                          "|A p| + |ΔV/Δt| + |b|) plus atol.", "1", gt=0),
            "atol_force": Float(None, "Absolute part for the skeleton residual; default "
                                "(absent) 1e-3·rtol·S_u,max, S_u,max the largest force "
                                "scale of the iterate and the run's converged steps.", "N",
                                ge=0),
            "atol_flow": Float(None, "Absolute part for the resin residual; default (absent) "
                               "1e-3·rtol·S_p,max, as atol_force with the resin scale.",
                               "mm^3/s", ge=0),
            "line_search": Int(8, "Largest number of step halvings.", ge=0),
            "direct_max_dofs": Int(30000, "Largest coupled system solved directly; above, "
                                   "GMRES with a block AMG preconditioner.", ge=1),
            "krylov_rtol": Float(1e-10, "Relative tolerance of the GMRES solve.", gt=0),
            "geometry_jacobian": Bool(True, "Include how the Darcy term of the resin "
                                      "balance changes with the node positions (its "
                                      "geometry and the permeability's dependence on the "
                                      "fiber volume content) in the Jacobian; without it "
                                      "Newton converges only linearly where the pressure "
                                      "drop compacts the stack (flow-driven compaction)."),
            "assembly": Choice(("numpy", "scikit-fem"), "numpy", "Assembly of the coupling "
                               "block G_v: scikit-fem forms (a basis per iteration, ~30 ms "
                               "for 1k nodes), or the same 2 × 2 × 2-point integrals with "
                               "numpy, shared with the flow's volume-source derivative (equal to "
                               "round-off: tests/test_coupling_monolithic.py)."),
        }, "Newton iteration of the coupled system."),
        "step": Section({
            "adaptive": Bool(False, "Grow the coupling step after easy convergence "
                             "(time.step is the largest); a failed step is always repeated "
                             "in shorter steps."),
            "min": Float(1e-6, "Smallest coupling step.", "s", gt=0),
            "growth": Float(1.5, "Growth factor.", gt=1),
            "target_iterations": Int(6, "Grow after at most this many iterations.", ge=1),
            "cutback": Float(0.5, "Cut-back factor on non-convergence.", gt=0, lt=1),
            "max_cutbacks": Int(12, "Cut-backs allowed within one coupling step (all its "
                                "sub-steps together); then the run stops with its "
                                "diagnostic instead of creeping on.", ge=0),
        }, "Coupling-step control."),
        "time_scheme": TIME_SCHEME,
        "pressure_stabilisation": Float(1.0, "Factor of the pressure stabilisation of the "
                                        "flow (as the strong scheme; 0 switches it off).",
                                        ge=0),
        "immersed": Regions([], "Faces where the stack is immersed in resin at the pore "
                            "pressure (the resin's traction acts on them)."),
    })

    def setup(self):
        super().setup()
        self.setup_force_controlled_tools(supported=True)
        self.require_implicit_skeleton("the coupled Newton system uses its tangent")
        self.require_saturated_flow()
        self._setup_time_scheme()
        self.setup_two_way()
        prm = self.params["newton"]      # absolute parts scaled with the run's forces/rates
        self.atol_force = ScaledTolerance(prm["atol_force"], prm["rtol"])
        self.atol_flow = ScaledTolerance(prm["atol_flow"], prm["rtol"])
        self.floors = None
        self.log = CouplingLog(self.out_dir)
        self.step_index = 0
        self.stats = {"iterations": 0, "max_iterations": 0, "steps": 0, "cutbacks": 0,
                      "flow_mismatch": 0.0}
        self._last = {}
        self.dt_next = None
        self.last_residuals = []
        # per step: the faces the resin loads, those each tool presses on, tool normals
        self.loaded, self.pressed, self.normals = None, [], None
        self._cutbacks_left = self.params["step"]["max_cutbacks"]
        self._direct = None
        self._block = None

    def _setup_time_scheme(self):
        """Hand ``time_scheme`` to the flow, which owns the resin balance's derivatives."""
        name = self.params["time_scheme"]
        if name == "backward-euler":
            return
        fl = self.flow
        if not (hasattr(fl, "set_time_scheme") and hasattr(fl, "source_step")):
            raise SceneError([("coupling.time_scheme", f"\"{name}\": the flow submodel "
                               f"'{fl.section}' has no set_time_scheme/source_step (only "
                               f"backward Euler)")])
        if not fl.source_is_pore_volume:
            raise SceneError([("coupling.time_scheme", f"\"{name}\" needs "
                               f"{fl.section}.source = \"pore_volume_change\" (the "
                               f"published volume_rate is the skeleton's own first-order "
                               f"rate)")])
        fl.set_time_scheme(name)

    # -- one coupling step --------------------------------------------------------------
    def advance(self, t, dt):
        self.step_index += 1
        self._cutbacks_left = self.params["step"]["max_cutbacks"]
        self.reset_densest()
        taken = self._interval(t, dt)
        for m in self.others:
            m.advance(t, taken)
        self.publish_split()
        return taken

    def max_time_step(self, t):
        return self.dt_next if self.params["step"]["adaptive"] else None

    def _interval(self, t, dt):
        """Step from t by dt; on failure repeat with cut-back (sub-steps) down to step.min.
        Returns the step taken (dt, or its first part with an adaptive step)."""
        st = self.params["step"]
        states = (self.skeleton.snapshot(), self.flow.snapshot())
        ok, k, why = self._newton(t, dt)
        if ok:
            self._after(dt, k)
            return dt
        self.skeleton.restore(states[0])
        self.flow.restore(states[1])
        h = dt * st["cutback"]
        if h < st["min"] or self._cutbacks_left <= 0:
            seq = ", ".join(f"{a:.3e}/{b:.3e}" for a, b in self.last_residuals[-6:])
            limit = (f"below step.min = {st['min']:g} s" if h < st["min"] else
                     f"after step.max_cutbacks = {st['max_cutbacks']} cut-backs")
            raise RunError(
                f"monolithic coupling: Newton did not converge at coupling step "
                f"{self.step_index} (t = {t + dt:g} s, dt = {dt:g} s, {limit}): {why}; "
                f"last relative residuals (skeleton/resin): {seq}{self.infeasibility()}",
                {"scheme": "monolithic", "step": self.step_index, "t": t + dt,
                 "residuals": [list(r) for r in self.last_residuals],
                 "fiber_volume_content_max": self.densest[0]})
        self._cutbacks_left -= 1
        self.stats["cutbacks"] += 1
        if st["adaptive"]:
            return self._interval(t, h)
        done = 0.0
        while done < dt * (1 - 1e-12):
            done += self._interval(t + done, min(h, dt - done))
        return dt

    def _after(self, dt, k):
        st = self.params["step"]
        self.stats["steps"] += 1
        self.stats["iterations"] += k
        self.stats["max_iterations"] = max(self.stats["max_iterations"], k)
        if st["adaptive"]:
            self.dt_next = dt * st["growth"] if k <= st["target_iterations"] else dt

    def _newton(self, t, dt):
        """Newton on (x, p); returns (converged, iterations, reason)."""
        prm = self.params["newton"]
        sk, reg = self.skeleton, self.registry
        stab = self.params["pressure_stabilisation"]
        reg.publish("external_force", np.zeros((self.mesh.n_nodes, 3)), "coupling")
        if stab > 0:    # τ of the step-start geometry, as the strong scheme's first iterate
            self.publish_stabilisation(stab)
        self.publish_held()
        sk.begin_coupled_step(t, dt)
        # the wetted tool faces of the step start carry the resin's load through the step
        self.loaded = self.loaded_faces()
        # a resin film's shear load, lagged: that of the step start through the step
        # (docs/flow.md "Superficial resin film", shear load)
        self.shear = self.film_shear_force()
        self.pressed = list(self.contact_faces().values())
        self.normals = sk.tool_normals() if self.force_tools else None
        x = sk.initial_guess()
        p = np.array(reg.read("pressure"), dtype=float)
        self.last_residuals = []
        cur = self._residuals(t, dt, x, p)
        if cur is None:   # the extrapolated start inverts an element: from the step start
            x = sk.initial_guess(extrapolate=False)
            cur = self._residuals(t, dt, x, p)
        if cur is None:
            return False, 0, "an element inverted at the first iterate (forming or flow)"
        if self.floors is None:   # the first test of the run: the round-off levels first
            fu, fp = np.flatnonzero(cur["free"]), np.flatnonzero(~cur["fixed"])
            self._set_floors(sk.tangent(x)[fu][:, fu], cur["A"].tocsr()[fp][:, fp], x,
                             cur["p"], dt)
            cur = self._residuals(t, dt, x, p)
        p = cur["p"]
        for k in range(prm["max_iterations"] + 1):
            self.last_residuals.append(cur["rel"])
            self.log.append(step=self.step_index, t=t + dt, dt=dt, iteration=k,
                            residual_abs=cur["merit"], residual_rel=max(cur["rel"]),
                            displacement_rel=None, relaxation=1.0,
                            converged=cur["eu"] <= 1 and cur["ep"] <= 1)
            if cur["eu"] <= 1.0 and cur["ep"] <= 1.0:
                self._commit(t, dt, x, cur)
                return True, k, ""
            if k == prm["max_iterations"] or not math.isfinite(cur["merit"]):
                break
            dx, ds, dp = self._correction(sk.tangent(x), cur, t, dt, x)
            s = 1.0
            travel = sk.tool_travel() if self.force_tools else None
            for _ in range(prm["line_search"] + 1):     # backtracking on the merit
                xt, pt = x + s * dx.reshape(-1, 3), p + s * dp
                if self.force_tools:
                    sk.set_tool_travel(travel + s * ds)
                trial = self._residuals(t, dt, xt, pt)
                # the merit with the scales of the current iterate: with the trial's own
                # scales (which move with p) a Newton step that reduces both residuals can
                # look like an ascent (flow-driven compaction stalled on exactly that)
                if trial is not None and _merit(trial, cur) <= (1 - 1e-4 * s) * cur["merit"]:
                    break
                s *= 0.5
            if trial is None:
                return False, k + 1, ("an element inverted (forming or flow) all along the "
                                      "line search")
            x, p, cur = xt, trial["p"], trial
        return False, prm["max_iterations"], (f"no convergence in "
                                              f"{prm['max_iterations']} Newton iterations")

    def _residuals(self, t, dt, x, p):
        """Both residuals at (x, p) and what the correction needs; None for an unusable
        iterate (an inverted element in the skeleton or at a Gauss point of the flow)."""
        prm = self.params["newton"]
        sk, nn = self.skeleton, self.mesh.n_nodes
        r_u, ok = sk.residual(x)          # loads of the step end (incl. boundary forces)
        if not ok:
            return None
        sk.publish_iterate(x, dt)
        elem = element_volume_gradients(x, self.mesh.cells)
        if prm["assembly"] == "scikit-fem":
            Gv = volume_coupling_matrix(self.mesh, x)
        else:
            Gv = volume_coupling_from(elem[0], self.mesh.cells, nn)
        if self.loaded is not None and len(self.loaded):
            Gv = Gv - face_coupling_matrix(x, self.loaded, nn)
        G = Gv
        try:
            A, b, fixed, p_fix, s = self.flow.saturated_system(t, dt)
        except RunError:   # e.g. a Gauss point inverted that the one-point element misses
            return None
        p = np.where(fixed, p_fix, p)
        fp = G @ p
        r_u = np.asarray(r_u).ravel() - fp
        if getattr(self, "shear", None) is not None:
            r_u = r_u - self.shear.ravel()
        r_T, W = self._tool_terms(x, p)
        Ap = A @ p
        r_p = np.where(fixed, 0.0, Ap + s - b)
        free = sk.free_dofs
        su = sk.reference_force(r_u.reshape(-1, 3)) + norm2(fp)
        nf = ~fixed
        sp_ = norm2(Ap[nf]) + norm2(s[nf]) + norm2(b[nf])
        ru = math.hypot(norm2(r_u[free]), norm2(r_T))
        # (a state at rest has zero scales: its residual is zero too, and converged)
        fl = self.floors or (0.0, 0.0)
        tu = max(prm["rtol"] * su + self.atol_force(su, fl[0]), 1e-300)
        tp = max(prm["rtol"] * sp_ + self.atol_flow(sp_, fl[1]), 1e-300)
        eu = ru / tu
        rp = norm2(r_p[nf])
        ep = rp / tp
        # the volume-source derivative D is built only for a correction, not for line-search
        # trials or the converged iterate
        phi = np.asarray(self.registry.read("fiber_volume_content"), dtype=float)
        self.note_densest()
        return {"r_u": r_u, "r_p": r_p, "G": G, "elem": elem, "phi": phi, "A": A,
                "fixed": fixed, "free": free, "p": p, "fp": fp, "eu": eu, "ep": ep,
                "merit": math.hypot(eu, ep), "r_T": r_T, "W": W,
                "norms": (ru, rp),
                "tols": (tu, tp), "scales": (su, sp_),
                "rel": (ru / max(su, 1e-300),
                        rp / max(sp_, 1e-300))}

    def _set_floors(self, Kff, App, x, p, dt):
        """Round-off levels of both residuals: positions and pressure to ε, the pore
        volumes to ε V (:func:`wcm_core.tolerance.roundoff_floor`)."""
        vol = float(self.mesh.volumes(x).max()) if self.mesh.n_elements else 0.0
        n = App.shape[0]
        self.floors = (roundoff_floor(Kff, float(np.abs(x).max()), Kff.shape[0]),
                       roundoff_floor(App, float(np.abs(p).max()), n)
                       + ROUNDOFF_FACTOR * EPS * vol / dt * math.sqrt(max(n, 1)))

    def _correction(self, K, cur, t, dt, x):
        """Solve the coupled Jacobian system for (Δx, Δs, Δp) on the free unknowns."""
        prm = self.params["newton"]
        fu = np.flatnonzero(cur["free"])
        fp = np.flatnonzero(~cur["fixed"])
        D = source_jacobian(x, self.mesh.cells, cur["phi"],
                            pore=self.flow.source_is_pore_volume,
                            element_integrals=cur["elem"])
        # D/Δt (BDF2: α D/Δt) as scipy's division computes it (data times 1/h), on D's
        # own pattern
        h = dt if self.params["time_scheme"] == "backward-euler" else self.flow.source_step(dt)
        Gt = sparse_fast.csr(D.data * (1 / h), D.indices, D.indptr, D.shape)
        Gt.has_canonical_format = D.has_canonical_format
        if prm["geometry_jacobian"]:    # ∂(A p − b)/∂x on the iterate's geometry
            Gt = Gt + self.flow.geometry_jacobian(t, dt, cur["p"])
        nt = len(cur["r_T"])
        if (self.cached_pattern and not nt
                and len(fu) + len(fp) <= prm["direct_max_dofs"]):
            return self._direct_on_pattern(K, Gt, cur, x, dt, fu, fp)
        Kff = K[fu][:, fu]
        G = cur["G"].tocsr()[fu][:, fp]
        Gt = Gt.tocsr()[fp][:, fu]
        App = cur["A"].tocsr()[fp][:, fp]
        # round-off levels of both residuals (positions and pressure to ε, the pore volumes
        # to ε V): the derived tolerances never ask for less (wcm_core.tolerance)
        self._set_floors(Kff, App, x, cur["p"], dt)
        r_u = cur["r_u"][fu]
        if nt:   # force-controlled tools: their travels join the skeleton unknowns
            Kus, Ksu, Kss = self.skeleton.tool_blocks()
            Kff = sp.bmat([[Kff, Kus[fu]], [Ksu[:, fu], Kss]], format="csr")
            G = sp.vstack([G, -cur["W"][:, fp]]).tocsr()
            Gt = sp.hstack([Gt, sp.csr_matrix((len(fp), nt))]).tocsr()
            r_u = np.concatenate([r_u, cur["r_T"]])
        J = sp.bmat([[Kff, -G], [Gt, App]], format="csc")
        rhs = -np.concatenate([r_u, cur["r_p"][fp]])
        if J.shape[0] <= prm["direct_max_dofs"]:
            # symmetric diagonal scaling first: the skeleton's diagonal goes with E, the
            # resin's with K/μ, so in other units (E and μ × 1e-5) the relative shift 1e-13
            # of the larger one made the other block's Newton a poor quasi-Newton (81
            # instead of 12 iterations on Mandel)
            d = np.abs(J.diagonal())
            w = 1.0 / np.sqrt(np.where(d > 0, d, 1.0))
            W = sp.diags(w)
            sol = w * static_pivot_solve((W @ J @ W).tocsc(), w * rhs)
        else:
            sol = self._block_gmres(Kff, G, Gt, App, J.tocsr(), rhs, x, fu, nt)
        return self._split(sol, fu, fp, nt)

    def _split(self, sol, fu, fp, nt):
        dx = np.zeros(3 * self.mesh.n_nodes)
        dx[fu] = sol[:len(fu)]
        dp = np.zeros(self.mesh.n_nodes)
        dp[fp] = sol[len(fu) + nt:]
        return dx, sol[len(fu):len(fu) + nt], dp

    def _direct_on_pattern(self, K, Gt, cur, x, dt, fu, fp):
        """The direct branch of :meth:`_correction` on the cached pattern
        (:mod:`wcm_coupling.coupled_direct`): the same matrix, scaling, floors and solve
        without building the sliced blocks."""
        if self._direct is None:
            self._direct = CoupledDirectSolver()
        data = self._direct.assemble(K, cur["G"], Gt, cur["A"], fu, fp)
        # the floors of _set_floors from the blocks' rows; V_max from the element
        # integrals (Σ_a ∫ N_a dv = the element volume)
        vol = float(cur["elem"][1].sum(axis=1).max()) if self.mesh.n_elements else 0.0
        nu, n = len(fu), len(fp)
        c = ROUNDOFF_FACTOR * EPS
        self.floors = (c * self._direct.row_abs_max(data, 0) * float(np.abs(x).max())
                       * math.sqrt(max(nu, 1)),
                       c * self._direct.row_abs_max(data, 1) * float(np.abs(cur["p"]).max())
                       * math.sqrt(max(n, 1)) + c * vol / dt * math.sqrt(max(n, 1)))
        rhs = -np.concatenate([cur["r_u"][fu], cur["r_p"][fp]])
        return self._split(self._direct.solve(data, rhs), fu, fp, 0)

    def _tool_terms(self, x, p):
        """Residuals (k,) of the force-controlled tools (contact + resin along n − F) and
        their derivative W (k × n) with respect to p; the resin part −∮ p n da is handed
        to the skeleton (``set_tool_fluid_force``) and published."""
        if not self.force_tools:
            return np.zeros(0), None
        nn = self.mesh.n_nodes
        fluid = np.zeros((len(self.pressed), 3))
        rows = []
        for T, faces in enumerate(self.pressed):
            F = face_coupling_matrix(x, faces, nn)
            fluid[T] = -(F @ p).reshape(-1, 3).sum(axis=0)
            if T in self.force_tools:
                rows.append(-(F.T @ np.tile(self.normals[T], nn)))
        self.skeleton.set_tool_fluid_force(fluid)
        self.registry.publish("tool_fluid_force", fluid, "coupling")
        return self.skeleton.tool_residual(), sp.csr_matrix(np.array(rows))

    def _block_gmres_solver(self):
        if self._block is None:
            self._block = BlockSolver(self.params["newton"]["krylov_rtol"],
                                      reuse=self.reuse_block_hierarchy,
                                      schur_strength=self.block_schur_strength)
        return self._block

    def _block_gmres(self, Kff, G, Gt, App, J, rhs, x, fu, nt=0):
        sol, its = self._block_gmres_solver().solve(Kff, G, Gt, App, J, rhs,
                                                    lambda: rigid_modes(x)[fu], nt)
        st = self._block.stats
        self.stats["krylov_iterations"] = self.stats.get("krylov_iterations", 0) + its
        self.stats["max_krylov_iterations"] = max(self.stats.get("max_krylov_iterations", 0),
                                                  its)
        self.stats["amg_builds"] = st["builds"]
        self.stats["block_setup_time"] = st["setup_time"]
        self.stats["block_solve_time"] = st["solve_time"]
        self.stats["block_setup_cpu"] = st["setup_cpu"]
        self.stats["block_solve_cpu"] = st["solve_cpu"]
        return sol

    def _commit(self, t, dt, x, cur):
        """Accept the converged iterate: skeleton state, then the flow's own step."""
        reg = self.registry
        k = len(self.last_residuals) - 1
        self.atol_force.note(cur["scales"][0])
        self.atol_flow.note(cur["scales"][1])
        f = cur["fp"].reshape(-1, 3)
        if getattr(self, "shear", None) is not None:
            f = f + self.shear
        self.skeleton.accept_coupled_step(
            t, dt, x, f, k, float(norm2(cur["r_u"][cur["free"]])))
        reg.publish("external_force", f, "coupling")
        self.flow.advance(t, dt)
        pf = np.asarray(reg.read("pressure"))
        p = cur["p"]
        # relative to the larger of the two pressure maxima; 0 while both are zero (a
        # stack not yet wetted), not the difference over a floor of 1e-300
        scale = max(float(np.abs(p).max()), float(np.abs(pf).max()))
        mismatch = float(np.abs(pf - p).max()) / scale if scale > 0.0 else 0.0
        self.stats["flow_mismatch"] = max(self.stats["flow_mismatch"], mismatch)
        self._last = {"iterations": k, "residual_skeleton": cur["rel"][0],
                      "residual_resin": cur["rel"][1], "dt": dt}

    def diagnostics(self, row=None):
        return {**self._last, **self.reactions(row or {})}

    def history_units(self):
        return {**super().history_units(), "iterations": "1", "residual_skeleton": "1",
                "residual_resin": "1", "dt": "s"}

    def summary(self):
        s = dict(self.stats)
        s["mean_iterations"] = s["iterations"] / max(s["steps"], 1)
        s["time_scheme"] = self.params["time_scheme"]
        return s

    def snapshot(self):
        return {"step_index": self.step_index, "stats": dict(self.stats),
                "dt_next": self.dt_next, "floors": self.floors,
                "atol_scales": (self.atol_force.scale, self.atol_flow.scale)}

    def restore(self, state):
        self.step_index = state["step_index"]
        self.stats = dict(state["stats"])
        self.dt_next = state["dt_next"]
        # the round-off floors and tolerance scales of the run so far: without them the
        # restarted Newton stopped at other iterates (24 of 29 fields off by ≤ 7e-12)
        self.floors = state.get("floors")
        self.atol_force.scale, self.atol_flow.scale = state.get("atol_scales", (0.0, 0.0))

    def warm_state(self):
        """The block preconditioner's reused hierarchies, for a bitwise restart."""
        return None if self._block is None else self._block.warm_state()

    def restore_warm_state(self, state):
        if state is not None:
            self._block_gmres_solver().restore_warm_state(state)

    def close(self):
        self.log.close()


__all__ = ["MonolithicCoupling"]
