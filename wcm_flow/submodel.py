"""The ``[flow]`` submodel: Darcy pressure, fill factor and resin balance.

Per coupling step [t, t + Δt] (DESIGN §2.3, §3.2):

1. read the current geometry from the registry (``coordinates``, ``fiber_volume_content``,
   ``material_frame``; the reference/initial values when nothing deforms), evaluate the
   permeability law and assemble A, g and the pore volumes P on it (once for a rigid
   preform);
2. the pore-volume rate s = (P(t+Δt) - P(t))/Δt is the source (or ``volume_rate`` when
   ``source = "volume_rate"``): on filled nodes A p = g - s + q_inlet;
3. sub-cycle: solve p on the filled nodes (p = 0 at vents and at front and empty nodes,
   p = p_in at pressure inlets), move resin by the nodal net fluxes, end the sub-step
   when the next control volume fills (:mod:`wcm_flow.fill`), repeat to t + Δt.

Resin balance (published as global fields and in the summary):
``resin_volume + resin_volume_vented - resin_volume_injected - resin_volume_initial = 0``
to round-off.
"""

from __future__ import annotations

import time

import numpy as np

from wcm_core import Submodel, register_submodel
from wcm_core.errors import RunError
from wcm_core.plugins import permeability_laws
from wcm_core.schema import (
    REQUIRED,
    Choice,
    Float,
    History,
    Int,
    Named,
    Region,
    Regions,
    Section,
    SectionList,
    Str,
    Vector,
    evaluate_history,
)

from . import solver as _solver
from .assembly import DarcyPattern
from .fill import (
    FrontProbe,
    face_weights,
    fill_step_limit,
    limit_front_outflow,
    positive_couplings,
)
from .permeability import make_law, permeability_tensors


def _inlet_check(v, path):
    if (v["pressure"] is None) == (v["flow_rate"] is None):
        return [(path, "give exactly one of 'pressure' or 'flow_rate'")]
    return []


INLET = Section({
    "region": Region(doc="Region (face, node set or element set) where resin enters."),
    "pressure": History(1, None, "Prescribed resin pressure (constant or [[t, p], ...]).",
                        "MPa"),
    "flow_rate": History(1, None, "Prescribed total volume flow rate into the region "
                         "(constant or [[t, Q], ...]); spread over the region's boundary "
                         "faces by area, or over its nodes by volume for interior sets.",
                         "mm³/s"),
}, "An inlet.", check=_inlet_check)

FRONT_PROBE = Section({
    "name": Str(doc="Column name in history.csv: flow.front.NAME."),
    "start": Vector(3, doc="Start point (reference geometry).", units="mm"),
    "end": Vector(3, doc="End point (reference geometry).", units="mm"),
    "n": Int(201, "Samples along the line.", ge=2),
})

SCHEMA = Section({
    "viscosity": Float(REQUIRED, "Resin viscosity μ (100 mPa·s = 1e-7 MPa·s).", "MPa·s",
                       gt=0),
    "resin_density": Float(1.1e-9, "Resin density ρ_f (gravity term only).", "t/mm³", gt=0),
    "permeability": Named(permeability_laws, "exponential", "Permeability law K(φ) in the "
                          "material frame: \"constant\", \"exponential\" (source UD-NCF "
                          "law, default), \"kozeny-carman\", \"gebart\"."),
    "vents": Regions([], "Regions at p = 0 where resin leaves the part (outlets, vents)."),
    "inlets": SectionList(INLET, "Inlets with prescribed pressure or flow rate."),
    "initial_fill": Regions([], "Regions filled with resin at t = 0 (\"all\": saturated)."),
    "source": Choice(("pore_volume_change", "volume_rate"), "pore_volume_change",
                     "Skeleton source term: the change of the nodal pore volumes over the "
                     "coupling step (conserves resin to round-off), or the registry field "
                     "'volume_rate' (instantaneous ∫ N_a div v_s dv)."),
    "fill_tolerance": Float(1e-9, "A control volume with R ≥ (1 - tol) P counts as filled.",
                            "1", gt=0, lt=1e-3),
    "max_substeps": Int(1_000_000, "Stop with an error after this many fill sub-steps in "
                        "one coupling step.", ge=1),
    "solver": _solver.SCHEMA,
    "front_probes": SectionList(FRONT_PROBE, "Lines along which the flow-front position "
                                "is reported (history.csv)."),
}, "Resin flow (Darcy) and filling. Present: the flow submodel runs.")


@register_submodel
class FlowSubmodel(Submodel):
    """Darcy flow with FE/CV fill factor on the current geometry."""

    section = "flow"
    order = 20
    schema = SCHEMA

    # -- set-up ---------------------------------------------------------------------
    def check_scene(self, mesh):
        p = self.params
        problems = []
        for i, name in enumerate(p["vents"]):
            if mesh.has_region(name) and mesh.region_nodes(name).size == 0:
                problems.append((f"flow.vents[{i}]", f"vent region '{name}' has no nodes"))
        for i, inlet in enumerate(p["inlets"]):
            name = inlet["region"]
            if mesh.has_region(name) and mesh.region_nodes(name).size == 0:
                problems.append((f"flow.inlets[{i}].region",
                                 f"inlet region '{name}' has no nodes"))
        for i, name in enumerate(p["initial_fill"]):
            if mesh.has_region(name) and mesh.region_nodes(name).size == 0:
                problems.append((f"flow.initial_fill[{i}]", f"region '{name}' has no nodes"))
        if problems:
            return problems
        filled = self._initial_nodes(mesh)
        pressure_inlets = [i for i in p["inlets"] if i["pressure"] is not None]
        if filled.all() and not p["vents"] and not pressure_inlets:
            problems.append(("flow.vents", "the part is saturated (initial_fill covers every "
                             "node) and has no vent and no pressure inlet: incompressible "
                             "resin cannot move and the pressure is undetermined (singular); "
                             "add a vent region or a pressure inlet"))
        return problems

    def _initial_nodes(self, mesh):
        mask = np.zeros(mesh.n_nodes, dtype=bool)
        for name in self.params["initial_fill"]:
            mask[mesh.region_nodes(name)] = True
        return mask

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        p = self.params
        sec = self.section
        for name, loc, shape, units, doc in (
                ("pressure", "node", (), "MPa", "Resin pore pressure"),
                ("fill_factor", "node", (), "1", "Fill factor of the nodal control volumes"),
                ("darcy_velocity", "element", (3,), "mm/s",
                 "Darcy flux q = -(K/μ)(∇p - ρ_f g) relative to the skeleton, element centre"),
                ("pressure_gradient", "element", (3,), "MPa/mm",
                 "Pressure gradient at the element centre"),
                ("resin_volume", "global", (), "mm³", "Resin volume in the part"),
                ("resin_volume_vented", "global", (), "mm³", "Resin volume out of the vents"),
                ("resin_volume_injected", "global", (), "mm³",
                 "Resin volume in through the inlets"),
                ("resin_volume_initial", "global", (), "mm³", "Resin volume at t = 0")):
            registry.declare(name, loc, shape, units, sec, doc)
        for name in ("reference_coordinates", "initial_fiber_volume_content",
                     "material_frame_reference"):
            registry.require(name, by=sec)
        if p["source"] == "volume_rate":
            registry.require("volume_rate", by=sec)
        self.law = make_law(p["permeability"])
        self.pattern = DarcyPattern(mesh.cells, mesh.n_nodes)
        self.solver = _solver.make_solver(p["solver"])
        self.vent = np.zeros(mesh.n_nodes, dtype=bool)
        for name in p["vents"]:
            self.vent[mesh.region_nodes(name)] = True
        self.inlets = []
        for inlet in p["inlets"]:
            nodes = mesh.region_nodes(inlet["region"])
            self.inlets.append({"spec": inlet, "nodes": nodes,
                                "faces": mesh.region_faces(inlet["region"])})
        self.pin = np.zeros(mesh.n_nodes, dtype=bool)   # pressure-inlet nodes
        for inl in self.inlets:
            if inl["spec"]["pressure"] is not None:
                self.pin[inl["nodes"]] = True
        self.vent &= ~self.pin
        self.probes = [FrontProbe(s, mesh) for s in p["front_probes"]]
        self.rho_g = None
        if registry.has("gravity"):
            self.rho_g = p["resin_density"] * np.asarray(registry.read("gravity"), dtype=float)
        # rigid preform: nothing publishes a geometry, so one assembly serves the whole run
        self._fs = None        # fixed-stress term, set per coupling step (see _fixed_stress)
        self._stab = None      # pressure stabilisation, per coupling step (_stabilisation)
        self._rigid = not any(registry.has(f) for f in
                              ("coordinates", "fiber_volume_content", "material_frame"))
        self._cache = None
        self._last = None      # (system key, pressure) of the last solve on a rigid preform
        self._history = []      # (t, p) at the last step ends: the extrapolated CG start
        self.stats = {"substeps": 0, "solves": 0, "cg_iterations": 0, "cg_iterations_max": 0,
                      "amg_rebuilds": 0, "residual": 0.0}
        self._reset_timings()
        geo = self._geo = self._assemble()
        n = mesh.n_nodes
        self.t = 0.0
        self.pore_old = geo["asm"].pore_volume.copy()
        self.resin = np.where(self._initial_nodes(mesh), self.pore_old, 0.0)
        self.initial = float(self.resin.sum())
        self.injected = float((self.pore_old - self.resin)[self.pin].sum())
        self.resin[self.pin] = self.pore_old[self.pin]   # inlets hold resin from t = 0+
        self.filled = self.resin >= (1.0 - p["fill_tolerance"]) * self.pore_old
        self.vented = 0.0
        self.p = np.zeros(n)
        self.p[self.pin] = self._inlet_pressure(0.0)[self.pin]
        self.grad = np.zeros((mesh.n_elements, 3))
        self.q = np.zeros((mesh.n_elements, 3))
        self.totals = {"coupling_steps": 0, "substeps": 0, "solves": 0, "cg_iterations": 0}
        self._publish()

    # -- geometry and assembly --------------------------------------------------------
    def _geometry(self):
        r = self.registry
        x = r.get("coordinates", None)
        x = r.read("reference_coordinates") if x is None else x
        phi = r.get("fiber_volume_content", None)
        phi = r.read("initial_fiber_volume_content") if phi is None else phi
        frames = r.get("material_frame", None)
        frames = r.read("material_frame_reference") if frames is None else frames
        return x, phi, frames

    def _assemble(self):
        """Assemble on the current geometry (cached for a rigid preform)."""
        if self._rigid and self._cache is not None:
            return self._cache
        t0 = time.perf_counter()
        x, phi, frames = self._geometry()
        kmu = permeability_tensors(self.law, phi, frames) / self.params["viscosity"]
        t1 = time.perf_counter()
        asm = self.pattern.assemble(x, kmu, phi, self.rho_g)
        self.timings["geometry"] += t1 - t0
        self.timings["assembly"] += time.perf_counter() - t1
        geo = {"x": x, "kmu": kmu, "asm": asm}
        geo["q_dist"] = self._inlet_distribution(x, asm)
        if self._rigid:
            self._cache = geo
        return geo

    def _reset_timings(self):
        """Wall-clock breakdown of the last coupling step (s); read by benchmarks, never
        written to history.csv (outputs stay deterministic)."""
        self.timings = dict.fromkeys(("geometry", "assembly", "boundary", "amg_setup",
                                      "solve", "update"), 0.0)

    def _inlet_distribution(self, x, asm):
        """Per flow-rate inlet: nodal weights summing to one (face area or node volume)."""
        out = []
        for inl in self.inlets:
            w = np.zeros(self.mesh.n_nodes)
            if inl["spec"]["flow_rate"] is not None:
                if len(inl["faces"]):
                    ids, fw = face_weights(x, inl["faces"])
                    np.add.at(w, ids, fw)
                else:
                    w[inl["nodes"]] = asm.volume[inl["nodes"]]
                w /= w.sum()
            out.append(w)
        return out

    def _inlet_pressure(self, t):
        v = np.zeros(self.mesh.n_nodes)
        for inl in self.inlets:
            if inl["spec"]["pressure"] is not None:
                v[inl["nodes"]] = evaluate_history(inl["spec"]["pressure"], t)
        return v

    def _inlet_flow(self, geo, t):
        q = np.zeros(self.mesh.n_nodes)
        for inl, w in zip(self.inlets, geo["q_dist"]):
            if inl["spec"]["flow_rate"] is not None:
                q += evaluate_history(inl["spec"]["flow_rate"], t) * w
        return q

    def _pressure(self, asm, fixed, p_in, b, dt, tau, st, t):
        """Pressure with p = p_in on ``fixed`` nodes and A p = b on the others."""
        free = ~fixed
        if not free.any():
            return np.where(self.pin, p_in, 0.0)
        if not fixed.any():
            raise RunError(f"flow: the part is full at t = {t + tau:g} s and has no vent and no "
                           f"pressure inlet: the pressure is undetermined (singular system)",
                           {"t": t + tau})
        key = (fixed, p_in, b)
        if self._rigid and self._last is not None and all(
                np.array_equal(u, v) for u, v in zip(key, self._last[0])):
            return self._last[1].copy()      # same system as the last solve
        tb = time.perf_counter()
        data = asm.data
        if self._fs is not None:   # fixed-stress term of a split coupling
            data = data.copy()
            data[self.pattern.diag] += self._fs[0]
            b = b + self._fs[0] * self._fs[1]
        if self._stab is not None:  # pressure stabilisation (τ/Δt) L (p − p(t))
            data = data + self._stab[0]
            b = b + self._stab[1] @ self._stab[2]
        data, rhs = _solver.apply_dirichlet(self.pattern, data, b, fixed, p_in)
        x0 = np.where(fixed, p_in, self._guess(dt, tau))
        self.timings["boundary"] += time.perf_counter() - tb
        p = self.solver.solve(self.pattern.matrix(data), rhs, x0, free=free)
        ss = self.solver.stats
        self.timings["amg_setup"] += ss["setup_time"]
        self.timings["solve"] += ss["solve_time"]
        p[fixed] = p_in[fixed]
        st["solves"] += 1
        st["cg_iterations"] += ss["iterations"]
        st["cg_iterations_max"] = max(st["cg_iterations_max"], ss["iterations"])
        st["amg_rebuilds"] += int(ss.get("rebuilt", False))
        st["residual"] = max(st["residual"], ss["residual"])
        self._last = ((fixed.copy(), p_in.copy(), np.array(b, copy=True)), p.copy())
        return p

    def _stabilisation(self, geo, dt):
        """Pressure stabilisation of the undrained limit, when the coupling publishes the
        element tensor ``pressure_stabilisation`` τ (mm²/MPa): the term
        (1/Δt) ∫ ∇w · τ ∇(p − p(t)) dv added to the balance (Aguilar, Gaspar, Lisbona and
        Rodrigo 2008, τ = h²/(4M) for trilinear elements) removes the checkerboard of
        equal-order pressure; it is O(h²) consistent and conserves resin (rows of the
        operator sum to zero). Returns ``(data/Δt, L/Δt, p(t))`` or None."""
        r = self.registry
        tau = r.get("pressure_stabilisation") if r.has("pressure_stabilisation") else None
        if tau is None or not np.any(tau):
            return None
        phi = self._geometry()[1]
        lap = self.pattern.assemble(geo["x"], np.asarray(tau), phi, None).data / dt
        return lap, self.pattern.matrix(lap), self.p.copy()

    def _fixed_stress(self, dt):
        """``(S/Δt, p^(k−1))`` of the fixed-stress term (S_a/Δt)(p_a − p_a^(k−1)) that a
        split coupling adds to the nodal balance (DESIGN §3.3), when it publishes
        ``fixed_stress_storage`` S (mm³/MPa) and ``fixed_stress_pressure`` p^(k−1);
        the term vanishes when the sub-iterations converge. None otherwise."""
        r = self.registry
        if not (r.has("fixed_stress_storage") and r.has("fixed_stress_pressure")):
            return None
        S, pk = r.get("fixed_stress_storage"), r.get("fixed_stress_pressure")
        if S is None or pk is None or not np.any(S):
            return None
        return np.asarray(S) / dt, np.asarray(pk)

    def _guess(self, dt, tau):
        """Initial CG guess: on a moving mesh, the pressure extrapolated (quadratically)
        from the last step ends for the first sub-step of a step; else the last pressure."""
        if tau > 0.0 or self._rigid or len(self._history) < 2:
            return self.p
        # Lagrange extrapolation through the last (up to three) step-end pressures
        ts = [h[0] for h in self._history]
        t1 = self.t + dt
        guess = np.zeros_like(self.p)
        for i, (ti, pi) in enumerate(self._history):
            w = np.prod([(t1 - tj) / (ti - tj) for j, tj in enumerate(ts) if j != i])
            guess += w * pi
        return guess

    def _gravity_load(self, asm, filled):
        """Nodal gravity load of the wet elements (all eight nodes filled)."""
        if asm.gravity is None:
            return 0.0
        wet = filled[self.mesh.cells].all(axis=1)
        return np.bincount(self.mesh.cells[wet].ravel(), asm.gravity[wet].ravel(),
                           self.mesh.n_nodes)

    @property
    def source_is_pore_volume(self):
        """True when the skeleton source is the pore-volume change (``flow.source``)."""
        return self.params["source"] != "volume_rate"

    def saturated_system(self, t, dt):
        """The nodal balance of the step [t, t + Δt] on the registry's current geometry:
        ``(A, b, fixed, p_fixed, s)`` with

            A p + s = b  on the free nodes,   p = p_fixed on ``fixed``,

        A the Darcy operator (plus the pressure stabilisation when the coupling publishes
        it), b = gravity + inlet flow (+ stabilisation of p(t)), s the skeleton's volume
        source of this geometry (the pore-volume change over the step, or the published
        ``volume_rate``, as ``source`` says). This is the system :meth:`advance` solves
        when the part is saturated; a monolithic coupling adds the skeleton's equilibrium.
        """
        geo = self._assemble()
        asm = geo["asm"]
        data = asm.data
        t1 = t + dt
        b = self._gravity_load(asm, self.filled) + self._inlet_flow(geo, t1)
        stab = self._stabilisation(geo, dt)
        if stab is not None:
            data = data + stab[0]
            b = b + stab[1] @ stab[2]
        fixed = ~self.filled | self.vent | self.pin
        return self.pattern.matrix(data), b, fixed, self._inlet_pressure(t1), \
            self._source(asm, dt)

    def _source(self, asm, dt):
        """Skeleton source of the step (mm³/s per node), as ``flow.source`` says."""
        if self.params["source"] == "volume_rate":
            return np.asarray(self.registry.read("volume_rate"), dtype=float)
        return (asm.pore_volume - self.pore_old) / dt

    # -- time stepping ------------------------------------------------------------------
    def advance(self, t, dt):
        self._reset_timings()
        geo = self._assemble()
        tu = time.perf_counter()
        asm = geo["asm"]
        A = self.pattern.matrix(asm.data)
        if "couplings" not in geo:   # positive off-diagonals of A (cached with geo)
            geo["couplings"] = positive_couplings(self.pattern, asm.data)
        self._fs = self._fixed_stress(dt)
        self._stab = self._stabilisation(geo, dt)
        pore_new = asm.pore_volume
        s = self._source(asm, dt)
        t1 = t + dt
        p_in = self._inlet_pressure(t1)       # backward Euler: boundary data at t + Δt
        q_in = self._inlet_flow(geo, t1)
        tol = self.params["fill_tolerance"]
        tau = 0.0
        st = {"substeps": 0, "solves": 0, "cg_iterations": 0, "cg_iterations_max": 0,
              "amg_rebuilds": 0, "residual": 0.0, "dropped": 0.0}
        while True:
            pore = self.pore_old + s * tau
            # once filled, a control volume stays filled (desaturation is not modelled): a
            # solver residual that leaves R a hair below P must not reopen a front
            self.filled |= self.resin >= (1.0 - tol) * pore
            filled = self.filled
            g = self._gravity_load(asm, filled)
            active = ~filled & ~self.vent & ~self.pin
            fixed = ~filled | self.vent | self.pin
            b = g + q_in - s
            p = self._pressure(asm, fixed, p_in, b, dt, tau, st, t)
            inflow = g - A @ p + q_in           # net resin inflow per node (mm³/s)
            # no open control volume drained along positive couplings (edge fluxes scaled
            # down at both ends: conservative; see fill.limit_front_outflow)
            inflow, dropped = limit_front_outflow(inflow, p, geo["couplings"], ~filled, A)
            st["dropped"] = max(st["dropped"], dropped)
            if self._stab is not None:          # the stabilisation flux (rows sum to 0)
                inflow -= self._stab[1] @ (p - self._stab[2])
            h = fill_step_limit(self.resin, pore, s, inflow, active, dt - tau)
            if dt - tau - h <= 1e-12 * dt:
                h = dt - tau
            self.resin += inflow * h
            tau_new = tau + h if h < dt - tau else dt
            pore1 = self.pore_old + s * tau_new
            # pressure inlets stay full: what they hold beyond their inflow came in from outside
            self.injected += float((pore1 - self.resin)[self.pin].sum())
            self.injected += float(q_in.sum()) * h
            self.resin[self.pin] = pore1[self.pin]
            # a vent passes on what its control volume cannot hold; once filled it is an
            # outlet reservoir at p = 0, and resin drawn back in counts as negative venting
            over = self.vent & (self.filled | (self.resin > pore1))
            self.vented += float((self.resin - pore1)[over].sum())
            self.resin[over] = pore1[over]
            if np.any(self.resin < -tol * pore1):
                a = int(np.argmin(self.resin / pore1))
                raise RunError(
                    f"flow: resin is drawn out of the empty control volume of node {a} at "
                    f"t = {t + tau_new:g} s (net inflow {inflow[a]:.3g} mm³/s): the pressure "
                    f"is negative nearby (e.g. pores opening faster than resin can follow; "
                    f"cavitation and drainage are not modelled)",
                    {"node": a, "t": t + tau_new, "inflow": float(inflow[a])})
            self.p = p
            tau = tau_new
            st["substeps"] += 1
            if st["substeps"] > self.params["max_substeps"]:
                raise RunError(f"flow: more than flow.max_substeps = "
                               f"{self.params['max_substeps']} fill sub-steps in the coupling "
                               f"step at t = {t:g} s", {"t": t})
            if tau >= dt:
                break
        self.pore_old = pore_new.copy()
        self._history = [*self._history[-2:], (t1, self.p.copy())]
        self.t = t1
        self.stats = st
        for k in ("substeps", "solves", "cg_iterations"):
            self.totals[k] += st[k]
        self.totals["coupling_steps"] += 1
        self._geo = geo
        self._publish(geo)
        spent = sum(v for k, v in self.timings.items() if k not in ("geometry", "assembly"))
        self.timings["update"] = time.perf_counter() - tu - spent

    # -- output -------------------------------------------------------------------------
    def _publish(self, geo=None):
        geo = self._geo if geo is None else geo
        r, sec = self.registry, self.section
        self.grad, self.q = self.pattern.gradients(geo["x"], self.p, geo["kmu"], self.rho_g)
        if self.rho_g is not None:   # no gravity-driven flux where there is no resin
            dry = ~self.filled[self.mesh.cells].all(axis=1)
            self.q[dry] = -np.einsum("mij,mj->mi", geo["kmu"][dry], self.grad[dry])
        r.publish("pressure", self.p.copy(), sec)
        r.publish("fill_factor", self.fill_factor(), sec)
        r.publish("darcy_velocity", self.q, sec)
        r.publish("pressure_gradient", self.grad, sec)
        r.publish("resin_volume", np.asarray(float(self.resin.sum())), sec)
        r.publish("resin_volume_vented", np.asarray(self.vented), sec)
        r.publish("resin_volume_injected", np.asarray(self.injected), sec)
        r.publish("resin_volume_initial", np.asarray(self.initial), sec)

    def fill_factor(self):
        """f = R / P clipped to [0, 1] (nodal)."""
        return np.clip(self.resin / self.pore_old, 0.0, 1.0)

    def balance_error(self):
        """Relative resin balance error (part + vented - injected - initial) / scale."""
        part = float(self.resin.sum())
        scale = max(part, self.injected, self.initial, self.vented, 1e-300)
        return (part + self.vented - self.injected - self.initial) / scale

    def diagnostics(self):
        d = {
            "resin_volume": float(self.resin.sum()),
            "resin_volume_vented": self.vented,
            "resin_volume_injected": self.injected,
            "balance_error": self.balance_error(),
            "filled_fraction": float(self.resin.sum() / self.pore_old.sum()),
            "pressure_max": float(self.p.max()),
            "substeps": self.stats["substeps"],
            "solves": self.stats["solves"],
            "cg_iterations": self.stats["cg_iterations"],
            "cg_iterations_max": self.stats["cg_iterations_max"],
            "amg_rebuilds": self.stats["amg_rebuilds"],
            "solver_residual": self.stats["residual"],
        }
        if self.pin.any():
            d["inlet_pressure"] = float(self.p[self.pin].mean())
        for i, inl in enumerate(self.inlets):
            if inl["spec"]["flow_rate"] is not None:
                d[f"inlet{i}_pressure"] = float(self.p[inl["nodes"]].mean())
        f = self.fill_factor()
        for pr in self.probes:
            d[f"front.{pr.name}"] = pr.position(f)
        return d

    def summary(self):
        return {
            "resin_balance": {
                "part_mm3": float(self.resin.sum()), "vented_mm3": self.vented,
                "injected_mm3": self.injected, "initial_mm3": self.initial,
                "relative_error": self.balance_error()},
            "permeability_law": self.params["permeability"]["law"],
            "solver": self.params["solver"]["kind"],
            **self.totals,
        }

    def max_time_step(self, t):
        return None

    # -- sub-iterations and restart -----------------------------------------------------
    def snapshot(self):
        return {"t": self.t, "resin": self.resin.copy(), "p": self.p.copy(),
                "filled": self.filled.copy(), "geo": self._geo,
                "pore_old": self.pore_old.copy(), "vented": self.vented,
                "injected": self.injected, "totals": dict(self.totals)}

    def restore(self, state):
        self.t = state["t"]
        self.resin = state["resin"].copy()
        self.filled = state["filled"].copy()
        self._geo = state["geo"]      # assembled data are never modified in place
        self.p = state["p"].copy()
        self.pore_old = state["pore_old"].copy()
        self.vented = state["vented"]
        self.injected = state["injected"]
        self.totals = dict(state["totals"])
        self._history = []
        self._publish()
