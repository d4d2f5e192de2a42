"""The ``strong`` scheme: two-way coupling by sub-iterations of the split.

Per coupling step, sub-iterate skeleton ↔ flow until the pressure change is below
tolerance: the pressure acts on the skeleton as the nodal force f = ∫ Bᵀ p m dv
(:meth:`~wcm_coupling.base.TwoWayCoupling.fluid_force`), published as
``external_force``, and an accelerator (:mod:`wcm_coupling.accelerators`) proposes the
next pressure. Sub-iterations restore both submodels to the start of the step
(snapshot/restore). Optional: fixed-stress stabilisation of the split, an adaptive
coupling step with cut-back.

Residual normalisation (logged in coupling.csv): r_abs = |p̃ − p|₂ / √n (an RMS
pressure change, MPa); r_rel = |p̃ − p|₂ / max(|p̃|₂, √n · atol); convergence when
r_abs ≤ atol or r_rel ≤ rtol (and the displacement criterion, when set). The default
atol scales with the run's pressure (:class:`wcm_core.tolerance.ScaledTolerance`).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from wcm_core.errors import RunError, SceneError
from wcm_core.plugins import coupling_schemes
from wcm_core.schema import Bool, Choice, Float, Int, Named, Regions, Section
from wcm_core.tolerance import ScaledTolerance

from .accelerators import relaxations
from .base import TIME_SCHEME, TwoWayCoupling
from .log import CouplingLog


@coupling_schemes.register("strong")
class StrongCoupling(TwoWayCoupling):
    """Two-way Terzaghi coupling with sub-iterations and an accelerator."""

    parameters = Section({
        "subiterations": Section({
            "max": Int(30, "Largest number of sub-iterations per coupling step.", ge=1),
            "min": Int(1, "Smallest number of sub-iterations per coupling step.", ge=1),
            "rtol": Float(1e-6, "Relative tolerance on the pressure change (see r_rel).",
                          ge=0),
            "atol": Float(None, "Absolute tolerance on the RMS pressure change; default "
                          "(absent) 1e-3·rtol·P_max, P_max the largest RMS pressure |p̃|₂/√n "
                          "of the run's iterates so far (scales with the load).", "MPa",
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
                                        "per element axis (Aguilar, Gaspar, Lisbona and "
                                        "Rodrigo 2008, \"Numerical stabilization of Biot's "
                                        "consolidation model by a perturbation on the flow "
                                        "equation\"; 1 is the "
                                        "published value, 0 switches it off).", ge=0),
        "on_divergence": Choice(("stop", "continue"), "stop", "When a step runs out of "
                                "sub-iterations (subiterations.max): stop the run with a "
                                "diagnostic, or continue with the last iterate (flagged in "
                                "summary.json). Non-finite values, a failing submodel and "
                                "growth beyond divergence_growth always stop."),
        "immersed": Regions([], "Faces where the stack is immersed in resin at the pore "
                            "pressure (the resin's traction acts on them)."),
        "time_scheme": TIME_SCHEME,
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
        self.atol = ScaledTolerance(sub["atol"], sub["rtol"])
        self.log = CouplingLog(self.out_dir)
        self.step_index = 0
        self.stats = {"iterations": 0, "max_iterations": 0, "unconverged_steps": 0,
                      "steps": 0, "cutbacks": 0}
        self._last = {}
        self.dt_next = self.params["step"]["initial"]
        self._fill_prev = None

    def advance(self, t, dt):
        """One coupling step; with an adaptive step, cut back and retry on failure."""
        self.publish_held()            # the wetted tool faces of the step start
        self.reset_densest()
        states = (self.skeleton.snapshot(), self.flow.snapshot())
        acc_state = self.acc.snapshot()
        p_start = np.array(self.registry.read("pressure"))
        step = self.params["step"]
        self.step_index += 1
        while True:
            ok, k, history, why = self._iterate(t, dt, states)
            if ok or not step["adaptive"] or dt * step["cutback"] < step["min"]:
                break
            self.stats["cutbacks"] += 1
            self.skeleton.restore(states[0])
            self.flow.restore(states[1])
            self.acc.restore(acc_state)
            dt *= step["cutback"]
        for m in self.others:
            m.advance(t, dt)
        self.stats["steps"] += 1
        self.stats["iterations"] += k
        self.stats["max_iterations"] = max(self.stats["max_iterations"], k)
        self.last_history = [a for a, _ in history]     # RMS pressure changes of the step
        self._last = {"iterations": k, "residual_abs": history[-1][0],
                      "residual_rel": history[-1][1], "dt": dt}
        if not ok:
            self.stats["unconverged_steps"] += 1
            if self.params["on_divergence"] == "stop" or why != "max":
                self._diverged(t, dt, k, history, why if why != "max" else
                               f"no convergence in {k} sub-iterations")
        if step["adaptive"]:
            self._next_step(dt, k, p_start)
        self.publish_split()
        return dt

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
        shear = self.film_shear_force()   # a film's shear load: of the latest flow iterate
        for k in range(1, sub["max"] + 1):
            if k > 1:
                self.skeleton.restore(states[0])
                self.flow.restore(states[1])
            # on the geometry of the latest iterate (the step start for the first): at
            # convergence the force acts on the step-end geometry, as in the monolithic
            # scheme (on the step start it left an O(Δx) splitting error)
            f = self.fluid_force(p, x_iter)
            reg.publish("external_force", f if shear is None else f + shear, "coupling")
            if sub["fixed_stress"] is not None:
                self._publish_fixed_stress(p, sub["fixed_stress"])
            if self.params["pressure_stabilisation"] > 0:
                self.publish_stabilisation(self.params["pressure_stabilisation"])
            try:
                self.skeleton.advance(t, dt)
                self.note_densest()
                self.flow.advance(t, dt)
            except RunError as exc:
                # an iterate far from the solution may be unphysical (inverted elements,
                # resin drawn out of a vent): a symptom of divergence, reported as such
                history.append((math.inf, math.inf))
                return False, k, history, f"a submodel failed on iterate {k}: {exc}"
            pt = np.array(reg.read("pressure"))
            shear = self.film_shear_force()   # (the restore above republishes the start's)
            res = pt - p
            r_abs = float(np.linalg.norm(res)) / math.sqrt(n)
            atol = self.atol(float(np.linalg.norm(pt)) / math.sqrt(n))
            r_rel = float(np.linalg.norm(res)) / max(float(np.linalg.norm(pt)),
                                                     math.sqrt(n) * max(atol, 1e-300))
            x_iter = np.array(reg.read("coordinates"))
            u = x_iter - x0
            d_rel = None
            if u_prev is not None:
                d_rel = float(np.linalg.norm(u - u_prev)) / max(float(np.linalg.norm(u)),
                                                                1e-300)
            u_prev = u
            ok = (r_abs <= atol or r_rel <= sub["rtol"])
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
                self.atol.note(float(np.linalg.norm(pt)) / math.sqrt(n))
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
            f"changes [MPa]: {last}{self.infeasibility()}",
            {"scheme": "strong", "relaxation": relax, "step": self.step_index, "t": t + dt,
             "iteration": k, "residuals_abs": [a for a, _ in history],
             "residuals_rel": [b for _, b in history]})

    def diagnostics(self, row=None):
        return {**self._last, **self.reactions(row or {})}

    def history_units(self):
        return {**super().history_units(), "iterations": "1", "residual_abs": "MPa",
                "residual_rel": "1", "dt": "s"}

    def summary(self):
        s = dict(self.stats)
        s["mean_iterations"] = s["iterations"] / max(s["steps"], 1)
        s["continued_after_divergence"] = bool(s["unconverged_steps"])
        return s

    def snapshot(self):
        return {"acc": self.acc.snapshot(), "step_index": self.step_index,
                "stats": dict(self.stats), "dt_next": self.dt_next,
                "fill_prev": self._fill_prev, "atol_scale": self.atol.scale}

    def restore(self, state):
        self.acc.restore(state["acc"])
        self.step_index = state["step_index"]
        self.stats = dict(state["stats"])
        self.dt_next, self._fill_prev = state["dt_next"], state["fill_prev"]
        self.atol.scale = state.get("atol_scale", 0.0)   # the tolerance's running scale

    def close(self):
        self.log.close()


__all__ = ["StrongCoupling"]
