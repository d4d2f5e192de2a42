"""Monolithic u–p coupling: one Newton iteration on skeleton and resin together.

Per coupling step [t, t + Δt] (backward Euler), with x the skeleton positions and p the
nodal pore pressure, the residuals are

    r_u = f_int(x) − f_con(x) − f_ext − G(x) p                 (skeleton equilibrium)
    r_p = A(x) p + s(x) − b                                    (resin balance, free nodes)

G p = ∫ p ∇N_a dv − ∮_loaded N_a p n da is the fluid force of
:func:`wcm_coupling.fluid_force.nodal_fluid_force`, V_a = ∫ N_a dv the nodal volumes,
A the Darcy operator with the pressure stabilisation, b the flow's boundary loads and s
the skeleton source as the flow defines it — by default the nodal pore-volume change
(P_a(x) − P_a^n)/Δt, P_a = ∫ N_a (1 − φ) dv (:meth:`wcm_flow.submodel.FlowSubmodel.
saturated_system`). The Jacobian

    [ K        −G      ] [Δx]     [r_u]
    [ D/Δt      A      ] [Δp] = − [r_p]

uses the exact source derivative D = Δt ∂s/∂x (:func:`source_jacobian`; for the volume
rate D = G_vᵀ, the volume part of G transposed) and neglects the derivatives of G and A
with respect to x at fixed p (a quasi-Newton: the rate is linear where the pressure is
large compared to the skeleton's stiffness). The
coupling blocks G_v (and the flow's Darcy operator, whose own assembly equals
scikit-fem's to 1e-13) are integrated on the current geometry with scikit-fem forms
(``newton.assembly = "scikit-fem"``) or with the same Gauss points in numpy (default,
shared with D; equal to round-off). The
system is solved directly (SuperLU) or, above ``direct_max_dofs``, by GMRES with a
block-triangular preconditioner: AMG on K and AMG on the approximate Schur complement
A + D diag(K)⁻¹ G / Δt.

After convergence the flow submodel takes the step on the converged geometry (its own
bookkeeping of resin, vents and fill), which reproduces p; the difference is checked.
This is the reference the split schemes must converge to (DESIGN §3.3).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from wcm_core.errors import RunError, SceneError
from wcm_core.plugins import coupling_schemes
from wcm_core.reproducible import fixed_seed
from wcm_core.schema import Bool, Choice, Float, Int, Regions, Section

from .fluid_force import _N, _grad_n
from .log import CouplingLog
from .schemes import _Coupled

_CORNERS = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
_Q2 = _CORNERS / np.sqrt(3.0)


def volume_coupling_matrix(mesh, x):
    """G_v (3n × n): G_v[3a + i, b] = ∫ ∂N_a/∂x_i N_b dv on positions x (scikit-fem,
    trilinear hexahedra, 2 × 2 × 2 Gauss points)."""
    from skfem import BilinearForm, ElementHex1, ElementVector, asm
    from skfem.assembly import Basis
    from skfem.helpers import div

    m = mesh.to_skfem(x)
    ub = Basis(m, ElementVector(ElementHex1()), intorder=3)
    pb = ub.with_element(ElementHex1())

    @BilinearForm
    def coupling(p, v, w):
        return p * div(v)

    return asm(coupling, pb, ub).tocsr()


def face_coupling_matrix(x, faces, n_nodes):
    """F (3n × n): F[3a + i, b] = ∮ N_a N_b n_i da over outward quads (2 × 2 Gauss)."""
    if faces is None or not len(faces):
        return sp.csr_matrix((3 * n_nodes, n_nodes))
    xf = x[faces]
    s, t = _Q2[:, 0], _Q2[:, 1]
    N = 0.25 * (1 + s[:, None] * _CORNERS[:, 0]) * (1 + t[:, None] * _CORNERS[:, 1])
    dNs = 0.25 * _CORNERS[:, 0] * (1 + t[:, None] * _CORNERS[:, 1])
    dNt = 0.25 * _CORNERS[:, 1] * (1 + s[:, None] * _CORNERS[:, 0])
    nda = np.cross(np.einsum("qa,kai->kqi", dNs, xf), np.einsum("qa,kai->kqi", dNt, xf))
    fe = np.einsum("qa,qb,kqi->kaib", N, N, nda)             # (k, 4, 3, 4)
    rows = (3 * faces[:, :, None, None] + np.arange(3)[None, None, :, None])
    rows = np.broadcast_to(rows, fe.shape)
    cols = np.broadcast_to(faces[:, None, None, :], fe.shape)
    return sp.csr_matrix((fe.ravel(), (rows.ravel(), cols.ravel())),
                         shape=(3 * n_nodes, n_nodes))


def element_volume_gradients(x, cells):
    """ge (m, 8, 8, 3) = ∫_e N_a ∇N_b dv and V_ea (m, 8) = ∫_e N_a dv on positions x
    (2 × 2 × 2 Gauss points, exact for trilinear hexahedra)."""
    g, det = _grad_n(x[cells])                                # (m, q, 8, 3), (m, q)
    return np.einsum("qa,mq,mqbi->mabi", _N, det, g), det @ _N


def volume_coupling_from(ge, cells, n_nodes):
    """G_v (3n × n) from the element integrals of :func:`element_volume_gradients`:
    G_v[3b + i, a] = Σ_e ∫_e N_a ∂N_b/∂x_i dv (the same as
    :func:`volume_coupling_matrix`, without building a scikit-fem basis)."""
    m = len(cells)
    rows = np.broadcast_to(3 * cells[:, None, :, None] + np.arange(3), (m, 8, 8, 3))
    cols = np.broadcast_to(cells[:, :, None, None], (m, 8, 8, 3))
    return sp.csr_matrix((ge.ravel(), (rows.ravel(), cols.ravel())),
                         shape=(3 * n_nodes, n_nodes))


def source_jacobian(x, cells, phi, pore=True, element_integrals=None):
    """Δt ∂s/∂x (n × 3n) of the skeleton source: the nodal pore volumes
    P_a = Σ_e (1 − φ_e) V_ea (``pore``) or the nodal volumes V_a = Σ_e V_ea, with
    V_ea = ∫_e N_a dv and φ_e = φ0 V0_e / V_e (fibers conserved per element):

        ∂P_a/∂x_b = Σ_e [(1 − φ_e) ∫_e N_a ∇N_b dv + φ_e (V_ea/V_e) ∫_e ∇N_b dv].
    """
    ge, vea = (element_volume_gradients(x, cells) if element_integrals is None
               else element_integrals)
    if pore:
        ve = vea.sum(axis=1)
        dve = ge.sum(axis=1)                                  # (m, 8, 3) ∫_e ∇N_b dv
        ge = ((1.0 - phi)[:, None, None, None] * ge
              + (phi[:, None] * vea / ve[:, None])[:, :, None, None] * dve[:, None])
    m = len(cells)
    rows = np.broadcast_to(cells[:, :, None, None], (m, 8, 8, 3))
    cols = np.broadcast_to(3 * cells[:, None, :, None] + np.arange(3), (m, 8, 8, 3))
    n = int(x.shape[0])
    return sp.csr_matrix((ge.ravel(), (rows.ravel(), cols.ravel())), shape=(n, 3 * n))


def _direct_solve(J, rhs):
    """SuperLU on the coupled Jacobian. Both diagonal blocks (K, A) are positive, so the
    static diagonal pivots of ``SymmetricMode`` work and keep the structurally symmetric
    fill small (strip, 3.5k unknowns: 18 ms instead of 29 ms per factorisation, 592k
    instead of 829k entries); if the solve's residual says otherwise, partial pivoting."""
    try:
        x = spla.splu(J, diag_pivot_thresh=0.0, options={"SymmetricMode": True}).solve(rhs)
        if np.linalg.norm(J @ x - rhs) <= 1e-8 * max(float(np.linalg.norm(rhs)), 1e-300):
            return x
    except RuntimeError:
        pass
    return spla.splu(J).solve(rhs)


@coupling_schemes.register("monolithic")
class MonolithicCoupling(_Coupled):
    """Coupled u–p Newton for the implicit forming integrator (module doc)."""

    parameters = Section({
        "newton": Section({
            "max_iterations": Int(30, "Newton iterations per coupling step.", ge=1),
            "rtol": Float(1e-8, "Converged when both residuals are below rtol times their "
                          "scale (forces: |f_int| + |f_con| + |f_ext| + |G p|; resin: "
                          "|A p| + |ΔV/Δt| + |b|) plus atol.", "1", gt=0),
            "atol_force": Float(1e-10, "Absolute part for the skeleton residual.", "N", ge=0),
            "atol_flow": Float(1e-12, "Absolute part for the resin residual.", "mm^3/s",
                               ge=0),
            "line_search": Int(8, "Largest number of step halvings.", ge=0),
            "direct_max_dofs": Int(30000, "Largest coupled system solved directly; above, "
                                   "GMRES with a block AMG preconditioner.", ge=1),
            "krylov_rtol": Float(1e-10, "Relative tolerance of the GMRES solve.", gt=0),
            "assembly": Choice(("numpy", "scikit-fem"), "numpy", "Assembly of the coupling "
                               "block G_v: scikit-fem forms (a basis per iteration, ~30 ms "
                               "for 1k nodes), or the same 2 × 2 × 2-point integrals with "
                               "numpy, shared with the source derivative (equal to "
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
        }, "Coupling-step control."),
        "pressure_stabilisation": Float(1.0, "Factor of the pressure stabilisation of the "
                                        "flow (as the strong scheme; 0 switches it off).",
                                        ge=0),
        "immersed": Regions([], "Faces where the stack is immersed in resin at the pore "
                            "pressure (the resin's traction acts on them)."),
    })

    def setup(self):
        super().setup()
        self.setup_force_controlled_tools(supported=True)
        if self.solid.params.get("integrator") != "implicit":
            raise SceneError([("coupling.scheme", "\"monolithic\" needs forming.integrator "
                               "= \"implicit\" (the coupled Newton system uses its tangent)")])
        if not hasattr(self.fluid, "saturated_system"):
            raise SceneError([("coupling.scheme", f"the flow submodel "
                               f"'{self.fluid.section}' has no saturated_system()")])
        self.setup_two_way()
        self.log = CouplingLog(self.out_dir)
        self.step_index = 0
        self.stats = {"iterations": 0, "max_iterations": 0, "steps": 0, "cutbacks": 0,
                      "flow_mismatch": 0.0}
        self._last = {}
        self.dt_next = None
        self.last_residuals = []

    # -- one coupling step --------------------------------------------------------------
    def advance(self, t, dt):
        self.step_index += 1
        taken = self._interval(t, dt)
        for m in self.others:
            m.advance(t, taken)
        self._publish_split()
        return taken

    def max_time_step(self, t):
        return self.dt_next if self.params["step"]["adaptive"] else None

    def _interval(self, t, dt):
        """Step from t by dt; on failure repeat with cut-back (sub-steps) down to step.min.
        Returns the step taken (dt, or its first part with an adaptive step)."""
        st = self.params["step"]
        states = (self.solid.snapshot(), self.fluid.snapshot())
        ok, k, why = self._newton(t, dt)
        if ok:
            self._after(dt, k)
            return dt
        self.solid.restore(states[0])
        self.fluid.restore(states[1])
        h = dt * st["cutback"]
        if h < st["min"]:
            seq = ", ".join(f"{a:.3e}/{b:.3e}" for a, b in self.last_residuals[-6:])
            raise RunError(
                f"monolithic coupling: Newton did not converge at coupling step "
                f"{self.step_index} (t = {t + dt:g} s, dt = {dt:g} s, below step.min = "
                f"{st['min']:g} s after cut-backs): {why}; last relative residuals "
                f"(skeleton/resin): {seq}",
                {"scheme": "monolithic", "step": self.step_index, "t": t + dt,
                 "residuals": [list(r) for r in self.last_residuals]})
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
        solid, fluid, reg = self.solid, self.fluid, self.registry
        it = solid.implicit
        nn = self.mesh.n_nodes
        stab = self.params["pressure_stabilisation"]
        reg.publish("external_force", np.zeros((nn, 3)), "coupling")
        if stab > 0:    # τ of the step-start geometry, as the strong scheme's first iterate
            self._publish_stabilisation(stab)
        fext = solid.begin_implicit_step(t, dt)
        it.begin(t, dt, fext)
        loaded = self.loaded_faces()        # contact faces at the step start
        tool_faces = list(self.contact_faces().values())
        x = it.guess()
        p = np.array(reg.read("pressure"), dtype=float)
        free_u = it.free
        self.last_residuals = []

        def residuals(x, p):
            r_u, ok = it.evaluate(x)      # loads of the step end (incl. boundary forces)
            if not ok:
                return None
            solid.publish_iterate(x, dt)
            elem = element_volume_gradients(x, self.mesh.cells)
            if prm["assembly"] == "scikit-fem":
                Gv = volume_coupling_matrix(self.mesh, x)
            else:
                Gv = volume_coupling_from(elem[0], self.mesh.cells, nn)
            G = Gv - face_coupling_matrix(x, loaded, nn)
            try:
                A, b, fixed, p_fix, s = fluid.saturated_system(t, dt)
            except RunError:   # e.g. a Gauss point inverted that the one-point
                return None    # element does not see: an unusable iterate
            p = np.where(fixed, p_fix, p)
            fp = G @ p
            r_u = r_u.ravel() - fp
            r_T, W = self._tool_terms(x, p, tool_faces)
            Ap = A @ p
            r_p = np.where(fixed, 0.0, Ap + s - b)
            su = (it.reference_force(r_u.reshape(-1, 3)) + float(np.linalg.norm(fp)))
            sp_ = (float(np.linalg.norm(Ap[~fixed])) + float(np.linalg.norm(s[~fixed]))
                   + float(np.linalg.norm(b[~fixed])))
            ru = math.hypot(float(np.linalg.norm(r_u[free_u])), float(np.linalg.norm(r_T)))
            eu = ru / (prm["rtol"] * su + prm["atol_force"])
            ep = float(np.linalg.norm(r_p[~fixed])) / (prm["rtol"] * sp_ + prm["atol_flow"])
            # the source derivative D is built only for a correction (_correction), not for
            # line-search trials or the converged iterate
            phi = np.asarray(reg.read("fiber_volume_content"), dtype=float)
            return {"r_u": r_u, "r_p": r_p, "G": G, "elem": elem, "phi": phi, "A": A,
                    "fixed": fixed,
                    "p": p, "fp": fp, "eu": eu, "ep": ep, "merit": math.hypot(eu, ep),
                    "r_T": r_T, "W": W,
                    "rel": (ru / max(su, 1e-300),
                            float(np.linalg.norm(r_p[~fixed])) / max(sp_, 1e-300))}

        cur = residuals(x, p)
        if cur is None:
            return False, 0, "an element inverted at the first iterate (forming or flow)"
        p = cur["p"]
        for k in range(prm["max_iterations"] + 1):
            self.last_residuals.append(cur["rel"])
            self.log.append(step=self.step_index, t=t + dt, dt=dt, iteration=k,
                            residual_abs=cur["merit"], residual_rel=max(cur["rel"]),
                            displacement_rel=None, relaxation=1.0,
                            converged=cur["eu"] <= 1 and cur["ep"] <= 1)
            if cur["eu"] <= 1.0 and cur["ep"] <= 1.0:
                self._commit(t, dt, x, cur, fext)
                return True, k, ""
            if k == prm["max_iterations"] or not math.isfinite(cur["merit"]):
                break
            dx, ds, dp = self._correction(it.tangent(x), cur, free_u, dt, x)
            s = 1.0
            s_start = it.s.copy()
            for _ in range(prm["line_search"] + 1):
                xt, pt = x + s * dx.reshape(-1, 3), p + s * dp
                it.s = s_start + s * ds
                trial = residuals(xt, pt)
                if trial is not None and trial["merit"] <= (1 - 1e-4 * s) * cur["merit"]:
                    break
                s *= 0.5
            if trial is None:
                return False, k + 1, ("an element inverted (forming or flow) all along the "
                                      "line search")
            x, p, cur = xt, trial["p"], trial
        return False, prm["max_iterations"], (f"no convergence in "
                                              f"{prm['max_iterations']} Newton iterations")

    def _correction(self, K, cur, free_u, dt, x):
        """Solve the coupled Jacobian system for (Δx, Δp) on the free unknowns."""
        prm = self.params["newton"]
        fu = np.flatnonzero(free_u)
        fp = np.flatnonzero(~cur["fixed"])
        Kff = K[fu][:, fu]
        G = cur["G"].tocsr()[fu][:, fp]
        D = source_jacobian(x, self.mesh.cells, cur["phi"],
                            pore=self.fluid.params.get("source") != "volume_rate",
                            element_integrals=cur["elem"])
        Gt = D[fp][:, fu] / dt
        App = cur["A"].tocsr()[fp][:, fp]
        r_u = cur["r_u"][fu]
        nt = len(cur["r_T"])
        if nt:   # force-controlled tools: their travels join the skeleton unknowns
            Kus, Ksu, Kss = self.solid.implicit.tool_blocks()
            Kff = sp.bmat([[Kff, Kus[fu]], [Ksu[:, fu], Kss]], format="csr")
            G = sp.vstack([G, -cur["W"][:, fp]]).tocsr()
            Gt = sp.hstack([Gt, sp.csr_matrix((len(fp), nt))]).tocsr()
            r_u = np.concatenate([r_u, cur["r_T"]])
        J = sp.bmat([[Kff, -G], [Gt, App]], format="csc")
        rhs = -np.concatenate([r_u, cur["r_p"][fp]])
        n = J.shape[0]
        if n <= prm["direct_max_dofs"]:
            d = np.abs(J.diagonal())
            J = (J + sp.diags(1e-13 * d.max() * np.ones(n))).tocsc()  # as the forming's
            sol = _direct_solve(J, rhs)
        else:
            sol = self._block_gmres(Kff, G, Gt, App, J.tocsr(), rhs, x, fu, nt)
        dx = np.zeros(3 * self.mesh.n_nodes)
        dx[fu] = sol[:len(fu)]
        dp = np.zeros(self.mesh.n_nodes)
        dp[fp] = sol[len(fu) + nt:]
        return dx, sol[len(fu):len(fu) + nt], dp

    def _tool_terms(self, x, p, tool_faces):
        """Residuals of the force-controlled tools (contact + resin along n − F) and their
        derivative W (k × n) with respect to p; the resin part −∮ p n da is also handed
        to the integrator (``tool_fluid``) and published."""
        it = self.solid.implicit
        nn = self.mesh.n_nodes
        if not self.force_tools:
            return np.zeros(0), None
        fluid = np.zeros((len(tool_faces), 3))
        rows = []
        for T, faces in enumerate(tool_faces):
            F = face_coupling_matrix(x, faces, nn)
            fluid[T] = -(F @ p).reshape(-1, 3).sum(axis=0)
            if T in self.force_tools:
                nrm = self.solid.tools_arr[1][T]
                rows.append(-(F.T @ np.tile(nrm, nn)))
        it.tool_fluid = fluid
        self.registry.publish("tool_fluid_force", fluid, "coupling")
        return it.tool_residual(), sp.csr_matrix(np.array(rows))

    def _block_gmres(self, Kff, G, Gt, App, J, rhs, x, fu, nt=0):
        """GMRES with the block lower-triangular preconditioner
        [[K̂, 0], [Gᵀ/Δt, Ŝ]] (K̂, Ŝ one AMG V-cycle each, Ŝ ≈ A + Gᵀ diag(K)⁻¹ G/Δt)."""
        import pyamg

        from wcm_forming.implicit import rigid_modes

        prm = self.params["newton"]
        nu = Kff.shape[0]
        S = (App + Gt @ sp.diags(1.0 / Kff.diagonal()) @ G).tocsr()
        with fixed_seed():      # reproducible hierarchies (wcm_core.reproducible)
            B = np.vstack([rigid_modes(x)[fu], np.zeros((nt, 6))])
            mk = pyamg.smoothed_aggregation_solver(Kff.tocsr(), B=B,
                                                   symmetry="nonsymmetric", max_coarse=500,
                                                   coarse_solver="splu")
            ms = pyamg.smoothed_aggregation_solver(S, max_coarse=500, coarse_solver="splu")
        Mk, Ms = mk.aspreconditioner(), ms.aspreconditioner()

        def apply(r):
            yu = Mk @ r[:nu]
            yp = Ms @ (r[nu:] - Gt @ yu)
            return np.concatenate([yu, yp])

        M = spla.LinearOperator(J.shape, matvec=apply)
        count = [0]

        def cb(_):
            count[0] += 1

        sol, info = spla.gmres(J, rhs, M=M, rtol=prm["krylov_rtol"], restart=100,
                               maxiter=20, callback=cb, callback_type="pr_norm")
        rel = float(np.linalg.norm(J @ sol - rhs)) / max(float(np.linalg.norm(rhs)), 1e-300)
        if not rel <= 10 * prm["krylov_rtol"]:
            raise RunError(f"monolithic coupling: block-preconditioned GMRES stopped at "
                           f"relative residual {rel:.3g} after {count[0]} iterations",
                           {"scheme": "monolithic"})
        self.stats["krylov_iterations"] = self.stats.get("krylov_iterations", 0) + count[0]
        return sol

    def _commit(self, t, dt, x, cur, fext):
        """Accept the converged iterate: skeleton state, then the flow's own step."""
        solid, fluid, reg = self.solid, self.fluid, self.registry
        it = solid.implicit
        it.fload = it.fload + cur["fp"].reshape(-1, 3)   # the load the skeleton carried
        it.accept(x)
        k = len(self.last_residuals) - 1
        it.stats["newton_iterations"] += k
        it.stats["max_iterations"] = max(it.stats["max_iterations"], k)
        it.step_stats = {"newton_iterations": k, "load_steps": 1, "cutbacks": 0,
                         "residual": float(np.linalg.norm(cur["r_u"][it.free]))}
        solid.finish_implicit_step(t, dt)
        reg.publish("external_force", cur["fp"].reshape(-1, 3), "coupling")
        fluid.advance(t, dt)
        pf = np.asarray(reg.read("pressure"))
        p = cur["p"]
        mismatch = float(np.abs(pf - p).max()) / max(float(np.abs(p).max()), 1e-300)
        self.stats["flow_mismatch"] = max(self.stats["flow_mismatch"], mismatch)
        self._last = {"iterations": len(self.last_residuals) - 1,
                      "residual_skeleton": cur["rel"][0], "residual_resin": cur["rel"][1],
                      "dt": dt}

    def diagnostics(self, row=None):
        return {**self._last, **self.tool_forces(row or {})}

    def summary(self):
        s = dict(self.stats)
        s["mean_iterations"] = s["iterations"] / max(s["steps"], 1)
        return s

    def snapshot(self):
        return {"step_index": self.step_index, "stats": dict(self.stats),
                "dt_next": self.dt_next}

    def restore(self, state):
        self.step_index = state["step_index"]
        self.stats = dict(state["stats"])
        self.dt_next = state["dt_next"]

    def close(self):
        self.log.close()


__all__ = ["MonolithicCoupling", "element_volume_gradients", "face_coupling_matrix",
           "source_jacobian", "volume_coupling_from", "volume_coupling_matrix"]
