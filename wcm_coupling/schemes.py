"""Coupling schemes between the skeleton (forming) and the resin (flow).

Which side is which is read from the registry: the skeleton is the owner of
``coordinates``, the resin the owner of ``pressure``. Forming and flow never see each
other; this module decides what crosses (DESIGN §2.4, §3.3):

- ``weak``: skeleton step, then the flow on the new geometry; no force back.
- ``strong``: per coupling step, sub-iterate skeleton ↔ flow until the pressure change is
  below tolerance; the pressure acts on the skeleton as the nodal force
  f = ∫ Bᵀ p m dv (:mod:`wcm_coupling.fluid_force`), published as ``external_force``.
  Sub-iterations restore both submodels to the start of the step (snapshot/restore).

Residual normalisation (logged in coupling.csv): r_abs = |p̃ − p|₂ / √n (an RMS
pressure change, MPa); r_rel = |p̃ − p|₂ / max(|p̃|₂, √n · atol); convergence when
r_abs ≤ atol or r_rel ≤ rtol (and the displacement criterion, when set).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from wcm_core import hexgeom
from wcm_core.driver import CouplingScheme
from wcm_core.errors import RunError, SceneError
from wcm_core.plugins import coupling_schemes
from wcm_core.schema import Bool, Choice, Float, Int, Named, Regions, Section

from .accelerators import relaxations
from .fluid_force import face_pressure_force, force_split, nodal_fluid_force
from .log import CouplingLog

_DN0 = hexgeom.shape_gradients(np.zeros(3))   # dN/dξ at the element centre (8, 3)


def _owner(registry, field):
    return registry.spec(field).owner if registry.has(field) else None


class _Coupled(CouplingScheme):
    """Shared set-up of weak and strong: find the skeleton and the resin submodels."""

    def setup(self):
        by = {m.section: m for m in self.submodels}
        solid, fluid = _owner(self.registry, "coordinates"), _owner(self.registry, "pressure")
        name = self.params["scheme"]
        if solid not in by or fluid not in by:
            raise SceneError([("coupling.scheme", f"'{name}' couples a skeleton and a flow "
                               f"submodel; active: {', '.join(by) or 'none'}")])
        self.solid, self.fluid = by[solid], by[fluid]
        self.others = [m for m in self.submodels if m not in (self.solid, self.fluid)]
        # faces each tool presses on: the fluid part of its reaction is ∮ p n da there
        self.tool_faces = {t["name"]: self.mesh.region_faces(t["side"] or t["region"])
                           for t in (self.solid.scene.get("tools") or [])}
        reg = self.registry
        reg.declare("fluid_force_buoyancy", "element", (3,), "N/mm^3", "coupling",
                    "Buoyancy share −φ∇p of the fluid force density (output only)")
        reg.declare("fluid_force_drag", "element", (3,), "N/mm^3", "coupling",
                    "Drag share −(1−φ)∇p of the fluid force density (output only)")
        self._publish_split()

    def setup_two_way(self):
        """Fields a two-way scheme publishes: the fluid force on the skeleton and, when
        switched on, the pressure stabilisation tensor; the immersed faces."""
        faces = [self.mesh.region_faces(r) for r in self.params["immersed"]]
        self.immersed = np.concatenate(faces) if faces else None
        reg = self.registry
        reg.declare("external_force", "node", (3,), "N", "coupling",
                    "Nodal fluid force on the skeleton, ∫ Bᵀ p m dv")
        reg.publish("external_force", np.zeros((self.mesh.n_nodes, 3)), "coupling")
        if self.params["pressure_stabilisation"] > 0:
            if not reg.has("tangent_modulus"):
                raise SceneError([("coupling.pressure_stabilisation", "the skeleton "
                                   "submodel publishes no 'tangent_modulus' field")])
            reg.declare("pressure_stabilisation", "element", (3, 3), "mm^2/MPa", "coupling",
                        "Stabilisation tensor τ of the flow balance (undrained limit)")
            reg.publish("pressure_stabilisation", np.zeros((self.mesh.n_elements, 3, 3)),
                        "coupling")

    def setup_force_controlled_tools(self, supported):
        """Two-way schemes: the resin presses on the tools directly, so a force-controlled
        tool must balance its press force with contact *and* resin force. The implicit
        integrator takes the resin's part from the field ``tool_fluid_force``; a scheme
        that provides it passes ``supported`` True (monolithic). Elsewhere the tool would
        be silently wrong (explicit: it does not read the field) or have no equilibrium
        on a sub-iteration whose pressure lifts it off (strong + implicit: the Terzaghi
        column loaded by a press failed on the second step), so it is refused."""
        tools = self.solid.scene.get("tools") or []
        self.force_tools = [i for i, t in enumerate(tools) if t.get("force") is not None]
        if not self.force_tools:
            return
        if not supported or self.solid.params.get("integrator") != "implicit":
            i = self.force_tools[0]
            raise SceneError([(f"tools[{i}].force", f"coupling scheme "
                               f"'{self.params['scheme']}': a force-controlled tool must "
                               "balance the resin pressure on its face; use "
                               "coupling.scheme = \"monolithic\" with forming.integrator = "
                               "\"implicit\", or prescribe the tool's velocity or "
                               "displacement")])
        self.registry.declare("tool_fluid_force", "global", (len(tools), 3), "N", "coupling",
                              "Resin part of the force each tool exerts on the stack, "
                              "−∮ p n da over the faces it presses on")
        self.registry.publish("tool_fluid_force", np.zeros((len(tools), 3)), "coupling")

    def tool_fluid_forces(self, x, p):
        """(n_tools, 3): −∮ p n da over the faces each tool presses on (n outward)."""
        return np.array([-face_pressure_force(np.asarray(x), faces, np.asarray(p)).sum(axis=0)
                         for faces in self.contact_faces().values()]).reshape(-1, 3)

    def contact_faces(self):
        """Per tool, the faces it presses on: all of its side, or (when the skeleton
        publishes contact_pressure) those whose four nodes touch."""
        contact = self.registry.get("contact_pressure")
        if contact is None:
            return dict(self.tool_faces)
        c = np.asarray(contact) > 0.0
        return {n: f[np.all(c[f], axis=1)] for n, f in self.tool_faces.items()}

    def loaded_faces(self):
        """Faces where the resin presses on something outside the skeleton: the tool
        faces in contact and the immersed faces (None when there are none)."""
        faces = [f for f in self.contact_faces().values() if len(f)]
        if getattr(self, "immersed", None) is not None:
            faces.append(self.immersed)
        return np.concatenate(faces) if faces else None

    def tool_forces(self, effective):
        """History columns: effective, fluid and total reaction of each tool (N).

        Same convention as the forming's ``NAME.force_*``: the force the tool exerts on
        the stack. The resin presses on the tool directly, so its part is −∮ p n da over
        the faces the tool presses on (n outward from the stack); the effective part is
        the skeleton's contact force (``forming.NAME.force_*``, passed in ``effective``
        from the history row the driver already collected); the total is their sum.
        """
        reg = self.registry
        p, x = reg.get("pressure"), reg.get("coordinates")
        if p is None or x is None or not self.tool_faces:
            return {}
        out = {}
        for name, f in zip(self.contact_faces(), self.tool_fluid_forces(x, p)):
            for i, c in enumerate("xyz"):
                out[f"{name}.fluid_force_{c}"] = float(f[i])
                eff = effective.get(f"{self.solid.section}.{name}.force_{c}")
                if eff is not None:
                    out[f"{name}.total_force_{c}"] = float(eff) + float(f[i])
        return out

    def diagnostics(self, row=None):
        return self.tool_forces(row or {})

    def _publish_stabilisation(self, factor):
        """τ_e = factor J Jᵀ / M_e (mm²/MPa): J = dx/dξ at the element centre, so τ holds
        (h_i/2)² = h_i²/4 along each element axis i; M_e the softest current tangent."""
        reg = self.registry
        x = np.asarray(reg.read("coordinates"))[self.mesh.cells]
        J = np.einsum("mai,aj->mij", x, _DN0)
        k = np.asarray(reg.read("tangent_modulus")).min(axis=1)
        reg.publish("pressure_stabilisation",
                    factor * np.einsum("mij,mkj->mik", J, J) / k[:, None, None], "coupling")

    def _publish_split(self):
        reg = self.registry
        x = reg.get("coordinates")
        p = reg.get("pressure")
        phi = reg.get("fiber_volume_content", reg.read("initial_fiber_volume_content"))
        if x is None or p is None:
            z = np.zeros((self.mesh.n_elements, 3))
            b, d = z, z
        else:
            b, d = force_split(np.asarray(x), self.mesh.cells, np.asarray(p), phi)
        reg.publish("fluid_force_buoyancy", b, "coupling")
        reg.publish("fluid_force_drag", d, "coupling")


@coupling_schemes.register("weak")
class WeakCoupling(_Coupled):
    """Deformation → pressure only: skeleton step, then flow on the new geometry."""

    def advance(self, t, dt):
        self.solid.advance(t, dt)
        self.fluid.advance(t, dt)
        for m in self.others:
            m.advance(t, dt)
        self._publish_split()


@coupling_schemes.register("strong")
class StrongCoupling(_Coupled):
    """Two-way Terzaghi coupling with sub-iterations and an accelerator."""

    parameters = Section({
        "subiterations": Section({
            "max": Int(30, "Largest number of sub-iterations per coupling step.", ge=1),
            "min": Int(1, "Smallest number of sub-iterations per coupling step.", ge=1),
            "rtol": Float(1e-6, "Relative tolerance on the pressure change (see r_rel).",
                          ge=0),
            "atol": Float(1e-10, "Absolute tolerance on the RMS pressure change.", "MPa",
                          ge=0),
            "displacement_rtol": Float(None, "Also require |Δu|/|u| ≤ this between "
                                       "iterations (off when absent).", ge=0),
            "relaxation": Named(relaxations, "iqn-ils", "Accelerator: \"constant\", "
                                "\"aitken\" or \"iqn-ils\" with its parameters.", key="name"),
            "fixed_stress": Float(None, "Fixed-stress factor of the flow stabilisation "
                                  "(β/Δt)(p^k − p^(k−1)), β = factor/K_dr; [1/6, 1] advised.",
                                  gt=0),
            "divergence_growth": Float(1e3, "Stop when a residual exceeds this multiple of "
                                       "the first one of the step.", gt=1),
        }, "Sub-iterations of each coupling step."),
        "step": Section({
            "adaptive": Bool(False, "Adapt the coupling step (time.step is the largest). "
                             "A step that does not converge is repeated with cut-back; note "
                             "that for consolidation-type stiffness shorter steps converge "
                             "worse (the split's gain grows like 1/Δt), so cut-back helps "
                             "with nonlinear events (contact, fill), not with that."),
            "initial": Float(None, "First coupling step (default: time.step).", "s", gt=0),
            "min": Float(1e-9, "Smallest coupling step.", "s", gt=0),
            "target_iterations": Int(6, "The step grows while a step needs at most this "
                                     "many sub-iterations.", ge=1),
            "growth": Float(1.5, "Growth factor of the step.", gt=1),
            "cutback": Float(0.5, "Cut-back factor on non-convergence (the step is "
                             "repeated).", gt=0, lt=1),
            "max_pressure_change": Float(None, "Largest relative pressure change "
                                         "|p(t+Δt) − p(t)|/|p| per step.", gt=0),
            "max_fill_change": Float(None, "Largest change of any fill factor per step "
                                     "(front progress).", gt=0, le=1),
        }, "Coupling-step control."),
        "pressure_stabilisation": Float(1.0, "Factor of the pressure stabilisation of the "
                                        "flow in the undrained limit, τ = factor h²/(4M) "
                                        "per element axis (Aguilar et al. 2008; 1 is the "
                                        "published value, 0 switches it off).", ge=0),
        "on_divergence": Choice(("stop", "continue"), "stop", "Stop the run with a "
                                "diagnostic, or continue with the last iterate (flagged in "
                                "summary.json)."),
        "immersed": Regions([], "Faces where the stack is immersed in resin at the pore "
                            "pressure (the resin's traction acts on them)."),
    })

    def setup(self):
        super().setup()
        self.setup_force_controlled_tools(supported=False)
        sub = self.params["subiterations"]
        if sub["min"] > sub["max"]:
            raise SceneError([("coupling.subiterations.min", f"min = {sub['min']} exceeds "
                               f"max = {sub['max']}")])
        fs = sub["fixed_stress"]
        if fs is not None and not (1 / 6 - 1e-12 <= fs <= 1 + 1e-12):
            warnings.warn(f"coupling.subiterations.fixed_stress = {fs} is outside [1/6, 1]; "
                          f"the split may converge slowly or not at all", stacklevel=2)
        relax = sub["relaxation"]
        self.acc = relaxations.get(relax["name"])({k: v for k, v in relax.items()
                                                   if k != "name"})
        self.setup_two_way()
        reg = self.registry
        if fs is not None:
            reg.declare("fixed_stress_storage", "node", (), "mm^3/MPa", "coupling",
                        "Fixed-stress storage S_a = factor V_a / K_dr of the flow balance")
            reg.declare("fixed_stress_pressure", "node", (), "MPa", "coupling",
                        "Pressure of the previous sub-iteration p^(k-1) (fixed stress)")
            reg.publish("fixed_stress_storage", np.zeros(self.mesh.n_nodes), "coupling")
            reg.publish("fixed_stress_pressure", np.zeros(self.mesh.n_nodes), "coupling")
            if not reg.has("tangent_modulus"):
                raise SceneError([("coupling.subiterations.fixed_stress", "the skeleton "
                                   "submodel publishes no 'tangent_modulus' field")])
        self.log = CouplingLog(self.out_dir)
        self.step_index = 0
        self.stats = {"iterations": 0, "max_iterations": 0, "unconverged_steps": 0,
                      "steps": 0, "cutbacks": 0}
        self._last = {}
        self.dt_next = self.params["step"]["initial"]
        self._fill_prev = None

    def _force(self, p, x=None):
        """f_a = ∫ p ∇N_a dv − ∮ N_a p n da over immersed faces and tool contact faces.

        On a tool face the resin presses on the tool itself, so the penalty contact of the
        skeleton carries only the effective stress (its stiffness is scaled to the drained
        skeleton; carrying the undrained load through it would let the tool penetrate).
        """
        if x is None:
            x = np.asarray(self.registry.read("coordinates"))
        return nodal_fluid_force(x, self.mesh.cells, p, self.loaded_faces())

    def advance(self, t, dt):
        """One coupling step; with an adaptive step, cut back and retry on failure."""
        states = (self.solid.snapshot(), self.fluid.snapshot())
        acc_state = self.acc.snapshot()
        p_start = np.array(self.registry.read("pressure"))
        step = self.params["step"]
        self.step_index += 1
        while True:
            ok, k, history, why = self._iterate(t, dt, states)
            if ok or not step["adaptive"] or dt * step["cutback"] < self._dt_min():
                break
            self.stats["cutbacks"] += 1
            self.solid.restore(states[0])
            self.fluid.restore(states[1])
            self.acc.restore(acc_state)
            dt *= step["cutback"]
        for m in self.others:
            m.advance(t, dt)
        self.stats["steps"] += 1
        self.stats["iterations"] += k
        self.stats["max_iterations"] = max(self.stats["max_iterations"], k)
        self._last = {"iterations": k, "residual_abs": history[-1][0],
                      "residual_rel": history[-1][1], "dt": dt}
        if not ok:
            self.stats["unconverged_steps"] += 1
            if self.params["on_divergence"] == "stop" or why != "max":
                self._diverged(t, dt, k, history, why if why != "max" else
                               f"no convergence in {k} sub-iterations")
        if step["adaptive"]:
            self._next_step(dt, k, p_start)
        self._publish_split()
        return dt

    def _dt_min(self):
        return self.params["step"]["min"]

    def _next_step(self, dt, k, p_start):
        """Coupling-step control on sub-iterations, pressure change and front progress."""
        step = self.params["step"]
        p = np.asarray(self.registry.read("pressure"))
        # few sub-iterations: grow. Many do not shrink the step: for consolidation-type
        # stiffness the split's gain grows like 1/Δt, so a shorter step converges worse.
        factor = step["growth"] if k <= step["target_iterations"] else 1.0
        if step["max_pressure_change"] is not None:
            change = float(np.linalg.norm(p - p_start)) / max(float(np.linalg.norm(p)), 1e-300)
            if change > step["max_pressure_change"]:
                factor = min(factor, max(step["cutback"], step["max_pressure_change"] / change))
        fill = self.registry.get("fill_factor")
        if step["max_fill_change"] is not None and fill is not None:
            f = np.asarray(fill)
            moved = float(np.abs(f - self._fill_prev).max()) if self._fill_prev is not None \
                else 0.0
            if moved > step["max_fill_change"]:
                factor = min(factor, max(step["cutback"], step["max_fill_change"] / moved))
            self._fill_prev = f.copy()
        self.dt_next = max(dt * factor, step["min"])

    def _publish_fixed_stress(self, p, factor):
        """S_a = factor Σ_e V_e / (8 K_e), K_e the softest current tangent of element e (a
        conservative drained modulus: a larger storage damps more), and p^(k−1) = p."""
        reg = self.registry
        x = np.asarray(reg.read("coordinates"))
        k = np.asarray(reg.read("tangent_modulus")).min(axis=1)
        if not np.all(k > 0):
            raise RunError("fixed-stress coupling: a non-positive tangent modulus",
                           {"scheme": "strong"})
        v = self.mesh.volumes(x) / (8.0 * k)
        S = factor * np.bincount(self.mesh.cells.ravel(), np.repeat(v, 8), self.mesh.n_nodes)
        reg.publish("fixed_stress_storage", S, "coupling")
        reg.publish("fixed_stress_pressure", np.array(p, copy=True), "coupling")

    def max_time_step(self, t):
        return self.dt_next if self.params["step"]["adaptive"] else None

    def _iterate(self, t, dt, states):
        """Sub-iterate one coupling step; return (converged, iterations, residuals, why)."""
        sub = self.params["subiterations"]
        reg = self.registry
        x0 = np.array(reg.read("coordinates"))
        x_iter = x0
        p = np.array(reg.read("pressure"))
        n = max(p.size, 1)
        self.acc.start_step()
        r0 = None
        u_prev = None
        history = []
        for k in range(1, sub["max"] + 1):
            if k > 1:
                self.solid.restore(states[0])
                self.fluid.restore(states[1])
            # on the geometry of the latest iterate (the step start for the first): at
            # convergence the force acts on the step-end geometry, as in the monolithic
            # scheme (on the step start it left an O(Δx) splitting error)
            reg.publish("external_force", self._force(p, x_iter), "coupling")
            if sub["fixed_stress"] is not None:
                self._publish_fixed_stress(p, sub["fixed_stress"])
            if self.params["pressure_stabilisation"] > 0:
                self._publish_stabilisation(self.params["pressure_stabilisation"])
            try:
                self.solid.advance(t, dt)
                self.fluid.advance(t, dt)
            except RunError as exc:
                # an iterate far from the solution may be unphysical (inverted elements,
                # resin drawn out of a vent): a symptom of divergence, reported as such
                history.append((math.inf, math.inf))
                return False, k, history, f"a submodel failed on iterate {k}: {exc}"
            pt = np.array(reg.read("pressure"))
            res = pt - p
            r_abs = float(np.linalg.norm(res)) / math.sqrt(n)
            r_rel = float(np.linalg.norm(res)) / max(float(np.linalg.norm(pt)),
                                                     math.sqrt(n) * max(sub["atol"], 1e-300))
            x_iter = np.array(reg.read("coordinates"))
            u = x_iter - x0
            d_rel = None
            if u_prev is not None:
                d_rel = float(np.linalg.norm(u - u_prev)) / max(float(np.linalg.norm(u)),
                                                                1e-300)
            u_prev = u
            ok = (r_abs <= sub["atol"] or r_rel <= sub["rtol"])
            if sub["displacement_rtol"] is not None:
                ok = ok and d_rel is not None and d_rel <= sub["displacement_rtol"]
            ok = ok and k >= sub["min"]
            history.append((r_abs, r_rel))
            self.log.append(step=self.step_index, t=t + dt, dt=dt, iteration=k,
                            residual_abs=r_abs, residual_rel=r_rel, displacement_rel=d_rel,
                            relaxation=self.acc.omega, converged=ok)
            if not np.all(np.isfinite(pt)) or not math.isfinite(r_abs):
                return False, k, history, "non-finite pressure"
            r0 = r_abs if r0 is None else r0
            if ok:
                return True, k, history, ""
            if k >= 3 and r0 > 0 and r_abs > sub["divergence_growth"] * r0:
                return False, k, history, (f"residual grew by more than "
                                           f"{sub['divergence_growth']:g}x its first value")
            p = self.acc.update(p, pt)
        return False, k, history, "max"

    def _diverged(self, t, dt, k, history, why):
        relax = self.params["subiterations"]["relaxation"]["name"]
        last = ", ".join(f"{a:.3e}" for a, _ in history[-5:])
        raise RunError(
            f"strong coupling ({relax}) diverged at coupling step {self.step_index} "
            f"(t = {t + dt:g} s, dt = {dt:g} s, sub-iteration {k}): {why}; last RMS pressure "
            f"changes [MPa]: {last}",
            {"scheme": "strong", "relaxation": relax, "step": self.step_index, "t": t + dt,
             "iteration": k, "residuals_abs": [a for a, _ in history],
             "residuals_rel": [b for _, b in history]})

    def diagnostics(self, row=None):
        return {**self._last, **self.tool_forces(row or {})}

    def summary(self):
        s = dict(self.stats)
        s["mean_iterations"] = s["iterations"] / max(s["steps"], 1)
        s["continued_after_divergence"] = bool(s["unconverged_steps"])
        return s

    def snapshot(self):
        return {"acc": self.acc.snapshot(), "step_index": self.step_index,
                "stats": dict(self.stats), "dt_next": self.dt_next,
                "fill_prev": self._fill_prev}

    def restore(self, state):
        self.acc.restore(state["acc"])
        self.step_index = state["step_index"]
        self.stats = dict(state["stats"])
        self.dt_next, self._fill_prev = state["dt_next"], state["fill_prev"]

    def close(self):
        self.log.close()


__all__ = ["StrongCoupling", "WeakCoupling"]
