"""The ``[flow]`` submodel: Darcy pressure, fill factor and resin balance per step.

Per coupling step [t, t + Δt]:

1. read the current geometry from the registry (``coordinates``, ``fiber_volume_content``,
   ``material_frame``; the reference/initial values when nothing deforms), evaluate the
   permeability law and assemble A, g and the pore volumes P on it (once for a rigid
   preform, see :attr:`FlowSubmodel.rigid`);
2. the pore-volume rate s = (P(t+Δt) - P(t))/Δt is the volume source of the balance
   (or ``volume_rate`` when ``source = "volume_rate"``): on filled nodes A p = g - s + q_inlet;
   a monolithic coupling with ``time_scheme = "bdf2"`` makes s (and the pressure
   stabilisation's dp/dt) BDF2 on saturated steps (:mod:`wcm_flow.time_scheme`);
3. sub-cycle: solve p on the filled nodes (p = 0 at vents and at front and empty nodes,
   p = p_in at pressure inlets), move resin by the nodal net fluxes, end the sub-step
   when the next control volume fills (:mod:`wcm_flow.fill`), repeat to t + Δt.

The scene section is in :mod:`wcm_flow.schema`, inlets and vents in
:mod:`wcm_flow.inlets`, the resin bookkeeping in :mod:`wcm_flow.resin`, the pressure
solve with its coupling terms in :mod:`wcm_flow.pressure`.
"""

from __future__ import annotations

import time

import numpy as np

from wcm_core import Submodel, register_submodel, sparse_fast
from wcm_core.errors import RunError
from wcm_core.node_map import to_mesh_nodes

from . import solver as _solver
from .assembly import DarcyPattern
from .element_volumes import volumes as element_volumes
from .fill import FrontProbe, fill_step_limit, limit_front_outflow, positive_couplings
from .film_model import FilmModel
from .geometry_jacobian import GeometryJacobian
from .inlets import Boundary
from .permeability import make_law, permeability_tensors
from .pressure import PressureSolve, stabilisation
from .resin import ResinVolumes
from .schema import SCHEMA, initially_filled, scene_problems
from .time_scheme import SCHEMES, TimeScheme

#: fields whose declaration means the preform moves (the assembly cannot be cached)
GEOMETRY_FIELDS = ("coordinates", "fiber_volume_content", "material_frame")

#: fields the flow declares: (name, location, shape, units, doc)
FIELDS = (
    ("pressure", "node", (), "MPa", "Resin pore pressure"),
    ("fill_factor", "node", (), "1", "Fill factor of the nodal control volumes"),
    ("darcy_velocity", "element", (3,), "mm/s",
     "Darcy flux q = -(K/μ)(∇p - ρ_f g) relative to the skeleton, element centre"),
    ("pressure_gradient", "element", (3,), "MPa/mm", "Pressure gradient at the element centre"),
    ("resin_volume", "global", (), "mm^3", "Resin volume in the part"),
    ("resin_volume_vented", "global", (), "mm^3", "Resin volume out of the vents"),
    ("resin_volume_injected", "global", (), "mm^3", "Resin volume in through the inlets"),
    ("resin_volume_initial", "global", (), "mm^3", "Resin volume at t = 0"),
)


@register_submodel
class FlowSubmodel(Submodel):
    """Darcy flow with FE/CV fill factor on the current geometry.

    Implements :class:`wcm_core.protocols.SaturatedFlow` (:meth:`saturated_system`,
    :attr:`source_is_pore_volume`) for the monolithic coupling.

    Attributes
    ----------
    rigid : bool
        True when no submodel declares a moving geometry (``coordinates``,
        ``fiber_volume_content`` or ``material_frame``): one assembly serves the run.
        Decided in :meth:`setup`, after every submodel's :meth:`declare`.
    resin : ResinVolumes
        Resin per control volume, filled flags and the balance totals.
    boundary : Boundary
        Vents and inlets.
    p : ndarray (n,)
        Pressure at the last step end (MPa).
    stats : dict
        Sub-steps, solves and CG iterations of the last coupling step; ``dropped`` is the
        largest limited front outflow (:func:`wcm_flow.fill.limit_front_outflow`).
    timings : dict
        Wall-clock breakdown of the last coupling step (s); read by benchmarks, never
        written to history.csv (outputs stay deterministic).
    """

    section = "flow"
    order = 20
    schema = SCHEMA
    #: one pressure through a stack with sliding plies: the driver gives the flow the
    #: bonded node numbering (:mod:`wcm_core.node_map`)
    merged_nodes = True

    # -- declaration and set-up ------------------------------------------------------
    def check_scene(self, mesh):
        return scene_problems(self.params, mesh)

    def declare(self, registry, mesh):
        super().declare(registry, mesh)
        for name, loc, shape, units, doc in FIELDS:
            registry.declare(name, loc, shape, units, self.section, doc)
        for name in ("reference_coordinates", "initial_fiber_volume_content",
                     "material_frame_reference"):
            registry.require(name, by=self.section)
        if self.params["source"] == "volume_rate":
            registry.require("volume_rate", by=self.section)
        if self.params.get("film") is not None:
            registry.declare("film_thickness", "node", (), "mm", self.section,
                             "Thickness of the superficial resin film (0 off the film)")
            registry.declare("film_shear", "node", (3,), "MPa", self.section,
                             "Wall shear of the film on the stack, −(h/2)∇p + μU/h")
            registry.declare("film_shear_force", "node", (3,), "N", self.section,
                             "Tangential load of the film's shear on the stack nodes, "
                             "τ_a A_a (the coupling adds it to the skeleton's load)")

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        p = self.params
        self.law = make_law(p["permeability"])
        self.pattern = DarcyPattern(mesh.cells, mesh.n_nodes)
        self.solver = _solver.make_solver(p["solver"])
        self.boundary = Boundary(p, mesh)
        self.probes = [FrontProbe(s, mesh) for s in p["front_probes"]]
        self.rho_g = None
        if registry.has("gravity"):
            self.rho_g = p["resin_density"] * np.asarray(registry.read("gravity"), dtype=float)
        # every submodel has declared its fields by now, whatever its order
        self.rigid = not any(registry.has(f) for f in GEOMETRY_FIELDS)
        self.film, self._t_geo = None, 0.0
        if p.get("film") is not None:   # the film's gap changes in time: never cached
            self.film = FilmModel(p["film"], self.scene, mesh, self.pattern, p["viscosity"])
            self.rigid = False
        self._cache = None
        self._jacobian = None   # GeometryJacobian, built on first use (monolithic)
        self._system = None     # (geometry it was assembled on, assembly) of saturated_system
        self._stab_cache = None  # (assembly, τ, Δt/α, p*, stabilisation) of the last one
        self.pressure_solve = PressureSolve(self.pattern, self.solver,
                                            self.boundary.pressure_nodes, self.rigid)
        self.stats = {"substeps": 0, "solves": 0, "cg_iterations": 0, "cg_iterations_max": 0,
                      "amg_rebuilds": 0, "residual": 0.0}
        self._reset_timings()
        geo = self._geo = self._assemble()
        self.t = 0.0
        self.resin = ResinVolumes(geo["asm"].pore_volume, initially_filled(p, mesh),
                                  self.boundary.pressure_nodes, p["fill_tolerance"])
        if self.film is not None:       # the pools laid on the surface
            pool = self.film.pool_resin(geo["x"], geo["asm"].pore_volume - self.resin.volume)
            self.resin.volume += pool
            self.resin.initial += float(pool.sum())
            self.resin.mark_filled(self.resin.pore)
        self.p = np.zeros(mesh.n_nodes)
        pin = self.boundary.pressure_nodes
        self.p[pin] = self.boundary.pressure(0.0)[pin]
        self.totals = {"coupling_steps": 0, "substeps": 0, "solves": 0, "cg_iterations": 0}
        self.time_scheme = TimeScheme()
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
        if self.rigid and any(self.registry.has(f) for f in GEOMETRY_FIELDS):
            # a submodel declared a geometry in its set-up, after ours, instead of in
            # declare(): the preform moves after all
            self.rigid = self.pressure_solve.rigid = False
            self._cache = None
        if self.rigid and self._cache is not None:
            return self._cache
        t0 = time.perf_counter()
        x, phi, frames = self._geometry()
        kmu = permeability_tensors(self.law, phi, frames) / self.params["viscosity"]
        t1 = time.perf_counter()
        asm = self.pattern.assemble(x, kmu, phi, self.rho_g)
        if self.film is not None:       # film conductance and volumes at the step end
            asm = self.film.augment(asm, x, self._t_geo)
        self.timings["geometry"] += t1 - t0
        self.timings["assembly"] += time.perf_counter() - t1
        geo = {"x": x, "phi": phi, "kmu": kmu, "asm": asm,
               "q_dist": self.boundary.distribution(x, asm.volume)}
        if self.rigid:
            self._cache = geo
        return geo

    # -- consolidation scales (wcm_core.protocols.DrainedFlow) --------------------------
    def mobility(self):
        """K/μ (m, 3, 3) per element in global axes on the current geometry, mm²/(MPa s)."""
        return self._assemble()["kmu"]

    def drained_nodes(self):
        """Boolean mask (n,) of the nodes whose pressure is prescribed (vents, pressure
        inlets): where the resin drains (on the run's mesh nodes)."""
        return to_mesh_nodes(self.mesh, self.boundary.pressure_nodes | self.boundary.vent)

    def _reset_timings(self):
        self.timings = dict.fromkeys(("geometry", "assembly", "boundary", "amg_setup",
                                      "solve", "update"), 0.0)

    def _gravity_load(self, asm, filled):
        """Nodal gravity load of the wet elements (all eight nodes filled)."""
        if asm.gravity is None:
            return 0.0
        wet = filled[self.mesh.cells].all(axis=1)
        return np.bincount(self.mesh.cells[wet].ravel(), asm.gravity[wet].ravel(),
                           self.mesh.n_nodes)

    def _source(self, asm, dt):
        """Skeleton source of the step (mm³/s per node), as ``flow.source`` says."""
        if self.params["source"] == "volume_rate":
            return np.asarray(self.registry.read("volume_rate"), dtype=float)
        h, pore_ref, _ = self._time_terms(dt)
        return (asm.pore_volume - pore_ref) / h

    def _time_terms(self, dt):
        """``(Δt/α, P*, p*)`` of the step's time derivatives (:mod:`wcm_flow.time_scheme`)."""
        b = self.boundary
        saturated = bool(np.all(self.resin.filled | b.vent | b.pressure_nodes))
        return self.time_scheme.terms(dt, saturated, self.resin.pore, self.p)

    def set_time_scheme(self, name):
        """Discretise the resin balance's time derivatives by ``name``.

        Parameters
        ----------
        name : str
            ``"backward-euler"`` or ``"bdf2"`` (:mod:`wcm_flow.time_scheme`).
        """
        if name not in SCHEMES:
            raise ValueError(f"flow: unknown time scheme {name!r} (one of {SCHEMES})")
        self.time_scheme.name = name

    def source_step(self, dt):
        """The step the source divides by, Δt/α (Δt for backward Euler): the monolithic
        Jacobian's source block is D/(Δt/α)."""
        return self._time_terms(dt)[0]

    # -- the SaturatedFlow protocol ----------------------------------------------------
    @property
    def source_is_pore_volume(self):
        """True when the skeleton source is the change of the nodal pore volumes.

        Returns
        -------
        bool
            ``flow.source = "pore_volume_change"`` (s_a = (P_a(x) − P_a(t))/Δt); False for
            ``"volume_rate"`` (the registry's ∫ N_a div v_s dv).
        """
        return self.params["source"] != "volume_rate"

    def saturated_system(self, t, dt):
        """The nodal resin balance of the step [t, t + Δt] on the registry's geometry.

        The system this submodel solves when the part is saturated; a monolithic coupling
        adds the skeleton's equilibrium to it::

            A p + s = b  on the free nodes,   p = p_fixed on ``fixed``.

        Parameters
        ----------
        t, dt : float
            Step start and length (s); boundary data are taken at t + Δt.

        Returns
        -------
        A : scipy.sparse.csr_matrix (n × n)
            Darcy operator (plus the pressure stabilisation when the coupling publishes
            ``pressure_stabilisation``), mm³/(MPa·s).
        b : ndarray (n,)
            Gravity load + inlet flow (+ the stabilisation of p(t)), mm³/s.
        fixed : ndarray of bool (n,)
            Nodes with prescribed pressure: vents, pressure inlets, unfilled nodes.
        p_fixed : ndarray (n,)
            Their pressure (MPa): p_in on pressure inlets, 0 elsewhere.
        s : ndarray (n,)
            The skeleton's volume source on this geometry (mm³/s): the pore-volume change
            over the step or the published ``volume_rate`` (:attr:`source_is_pore_volume`).
        """
        self._t_geo = t + dt
        geo = self._assemble()
        if not self.rigid:   # geometry_jacobian at the same iterate reuses this assembly
            self._system = ([np.array(a, copy=True) for a in self._geometry()], geo,
                            self._t_geo)
        asm = geo["asm"]
        data = asm.data
        t1 = t + dt
        filled = self.resin.filled
        b = self._gravity_load(asm, filled) + self.boundary.flow(geo["q_dist"], t1)
        # the limiter's deficits are drawn in again over the step, as advance() does
        b = b - self.resin.deficit(self.resin.pore, self.boundary.vent
                                   | self.boundary.pressure_nodes) / dt
        h, _, p_ref = self._time_terms(dt)
        stab = self._stabilisation(geo, h, p_ref)
        if stab is not None:
            data = data + stab[0]
            b = b + stab[1] @ stab[2]
        fixed = ~filled | self.boundary.vent | self.boundary.pressure_nodes
        return self.pattern.matrix(data), b, fixed, self.boundary.pressure(t1), \
            self._source(asm, dt)

    def _stabilisation(self, geo, h, p_ref):
        """:func:`~wcm_flow.pressure.stabilisation` on ``geo``, kept while the assembly,
        τ, the step and p* are those of the last call (a converged Newton iterate's
        system and the step that follows share it)."""
        r = self.registry
        tau = r.get("pressure_stabilisation") if r.has("pressure_stabilisation") else None
        c = self._stab_cache
        if (c is not None and c[0] is geo and c[2] == h and sparse_fast.same_array(c[3], p_ref)
                and (c[1] is None if tau is None else
                     c[1] is not None and sparse_fast.same_array(c[1], tau))):
            return c[4]
        stab = stabilisation(r, self.pattern, geo, h, p_ref)
        self._stab_cache = (geo, None if tau is None else np.array(tau, copy=True), h,
                            np.array(p_ref, copy=True), stab)
        return stab

    def _current_assembly(self):
        """The assembly of the last :meth:`saturated_system` if the geometry has not moved
        since (the converged Newton iterate), else a new one."""
        if self._system is not None and self._system[2] == self._t_geo and all(
                sparse_fast.same_array(a, b) for a, b in zip(self._system[0], self._geometry())):
            return self._system[1]
        return self._assemble()

    def geometry_jacobian(self, t, dt, p):
        """∂(A p − b)/∂x of :meth:`saturated_system` at the registry's geometry.

        The derivative of the Darcy, gravity and stabilisation terms with respect to the
        node positions, including the permeability's dependence on the fiber volume
        content φ = φ0 V0/V; the skeleton's source s is not in it (its derivative belongs
        to the skeleton's volume), nor the rotation of the material frame
        (:mod:`wcm_flow.geometry_jacobian`).

        Parameters
        ----------
        t, dt : float
            The step, as in :meth:`saturated_system`.
        p : ndarray (n,)
            Pressure (MPa) at which to differentiate, prescribed values included.

        Returns
        -------
        scipy.sparse.csr_matrix (n × 3n)
            mm³/(s·mm) per node and position component, node-major columns.
        """
        x, phi, frames = self._geometry()
        geo = self._current_assembly()     # that of saturated_system at this iterate
        phi = np.asarray(phi, dtype=float)
        mu = self.params["viscosity"]
        # ∂(K/μ)/∂φ by central differences of the law (its principal values are smooth)
        h = 1e-7 * np.minimum(phi, 1.0 - phi)
        dk = (permeability_tensors(self.law, phi + h, frames)
              - permeability_tensors(self.law, phi - h, frames)) / (2.0 * h * mu)[:, None, None]
        vol = element_volumes(x, self.mesh.cells)       # compiled hexgeom.volumes
        dkmu_dv = dk * (-phi / vol)[:, None, None]      # ∂φ_e/∂V_e = −φ_e/V_e
        tau = self.registry.get("pressure_stabilisation") if self.registry.has(
            "pressure_stabilisation") else None
        h, _, p_ref = self._time_terms(dt)
        tau_dt = None if tau is None or not np.any(tau) else np.asarray(tau) / h
        wet = self.resin.filled[self.mesh.cells].all(axis=1)
        if self._jacobian is None:
            self._jacobian = GeometryJacobian(self.mesh.cells, self.mesh.n_nodes)
        H = self._jacobian.matrix(x, p, geo["kmu"], dkmu_dv, tau=tau_dt,
                                  dp=np.asarray(p) - p_ref, rho_g=self.rho_g, wet=wet)
        if self.film is not None:   # the film's flux and volume through h(x)
            H = H + self.film.geometry_jacobian(np.asarray(x), self._t_geo, p, h)
        return H

    # -- time stepping ------------------------------------------------------------------
    def advance(self, t, dt):
        self._reset_timings()
        self._t_geo = t + dt
        geo = self._current_assembly()
        tu = time.perf_counter()
        asm = geo["asm"]
        A = self.pattern.matrix(asm.data)
        if "couplings" not in geo:   # positive off-diagonals of A (cached with geo)
            geo["couplings"] = positive_couplings(self.pattern, asm.data)
        ps = self.pressure_solve
        h_time, _, p_ref = self._time_terms(dt)
        ps.begin_step(self.registry, geo, dt, self.p, self.t + dt, stab_step=(h_time, p_ref),
                      stab=self._stabilisation(geo, h_time, p_ref))
        start = (self.resin.pore.copy(), self.p.copy())   # y^n of the next BDF2 step
        resin, bnd = self.resin, self.boundary
        pin, vent = bnd.pressure_nodes, bnd.vent
        pore_new = asm.pore_volume
        s = self._source(asm, dt)
        t1 = t + dt
        p_in = bnd.pressure(t1)       # backward Euler: boundary data at t + Δt
        q_in = bnd.flow(geo["q_dist"], t1)
        tau = 0.0
        st = {"substeps": 0, "solves": 0, "cg_iterations": 0, "cg_iterations_max": 0,
              "amg_rebuilds": 0, "residual": 0.0, "dropped": 0.0}
        while True:
            pore = resin.pore + s * tau
            resin.mark_filled(pore)
            filled = resin.filled
            g = self._gravity_load(asm, filled)
            active = ~filled & ~vent & ~pin
            fixed = ~filled | vent | pin
            # a filled CV left short by the front limiter draws the deficit back in at
            # the rate deficit/Δt (over about one step; never faster, so no spike)
            b = g + q_in - s - resin.deficit(pore, vent | pin) / dt
            p = ps.solve(asm, fixed, p_in, b, self.p, st, self.timings, t + tau,
                         first=tau == 0.0)
            inflow = g - A @ p + q_in           # net resin inflow per node (mm³/s)
            # no open control volume drained along positive couplings (edge fluxes scaled
            # down at both ends: conservative; see fill.limit_front_outflow)
            raw = inflow
            inflow, dropped = limit_front_outflow(inflow, p, geo["couplings"], ~filled, A)
            if dropped:
                resin.mark_short(raw, inflow)
            st["dropped"] = max(st["dropped"], dropped)
            inflow = ps.stabilisation_flux(inflow, p)
            h = fill_step_limit(resin.volume, pore, s, inflow, active, dt - tau)
            if dt - tau - h <= 1e-12 * dt:
                h = dt - tau
            tau_new = tau + h if h < dt - tau else dt
            resin.move(inflow, h, resin.pore + s * tau_new, float(q_in.sum()), pin, vent,
                       t + tau_new)
            self.p = p
            tau = tau_new
            st["substeps"] += 1
            if st["substeps"] > self.params["max_substeps"]:
                raise RunError(f"flow: more than flow.max_substeps = "
                               f"{self.params['max_substeps']} fill sub-steps in the coupling "
                               f"step at t = {t:g} s", {"t": t})
            if tau >= dt:
                break
        resin.pore = pore_new.copy()
        self.time_scheme.end_step(dt, *start)
        ps.end_step(t1, self.p)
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
        grad, q = self.pattern.gradients(geo["x"], self.p, geo["kmu"], self.rho_g)
        if self.rho_g is not None:   # no gravity-driven flux where there is no resin
            dry = ~self.resin.filled[self.mesh.cells].all(axis=1)
            q[dry] = -np.einsum("mij,mj->mi", geo["kmu"][dry], grad[dry])
        r.publish("pressure", self.p.copy(), sec)
        r.publish("fill_factor", self.resin.fill_factor(), sec)
        r.publish("darcy_velocity", q, sec)
        r.publish("pressure_gradient", grad, sec)
        r.publish("resin_volume", np.asarray(self.resin.total()), sec)
        r.publish("resin_volume_vented", np.asarray(self.resin.vented), sec)
        r.publish("resin_volume_injected", np.asarray(self.resin.injected), sec)
        r.publish("resin_volume_initial", np.asarray(self.resin.initial), sec)
        if self.film is not None:
            r.publish("film_thickness", self.film.h.copy(), sec)
            v = r.get("velocity") if r.has("velocity") else None
            tau, force = self.film.shear_and_force(geo["x"], self.p, self.t,
                                                   self.resin.fill_factor(), v)
            r.publish("film_shear", tau, sec)
            r.publish("film_shear_force", force, sec)

    def diagnostics(self):
        resin = self.resin
        d = {
            "resin_volume": resin.total(),
            "resin_volume_vented": resin.vented,
            "resin_volume_injected": resin.injected,
            "balance_error": resin.balance_error(),
            "filled_fraction": float(resin.volume.sum() / resin.pore.sum()),
            "pressure_max": float(self.p.max()),
            "substeps": self.stats["substeps"],
            "solves": self.stats["solves"],
            "cg_iterations": self.stats["cg_iterations"],
            "cg_iterations_max": self.stats["cg_iterations_max"],
            "amg_rebuilds": self.stats["amg_rebuilds"],
            "solver_residual": self.stats["residual"],
        }
        pin = self.boundary.pressure_nodes
        if pin.any():
            d["inlet_pressure"] = float(self.p[pin].mean())
        for i, inl in enumerate(self.boundary.inlets):
            if not inl.is_pressure:
                d[f"inlet{i}_pressure"] = float(self.p[inl.nodes].mean())
        f = resin.fill_factor()
        for pr in self.probes:
            d[f"front.{pr.name}"] = pr.position(f)
        if self.film is not None:
            d.update(self.film.diagnostics(self._geo["x"], self.p, f))
        return d

    def history_units(self):
        film = {} if self.film is None else self.film.history_units()
        return {**film, "resin_volume*": "mm^3", "balance_error": "1", "filled_fraction": "1",
                "pressure_max": "MPa", "inlet*_pressure": "MPa", "front.*": "mm",
                "substeps": "1", "solves": "1", "cg_iterations*": "1", "amg_rebuilds": "1",
                "solver_residual": "1"}

    def summary(self):
        return {
            "resin_balance": self.resin.balance(),
            "permeability_law": self.params["permeability"]["law"],
            "solver": self.params["solver"]["kind"],
            **self.totals,
        }

    # -- sub-iterations and restart -----------------------------------------------------
    def snapshot(self):
        return {"t": self.t, "p": self.p.copy(), "resin": self.resin.snapshot(),
                "geo": self._geo, "totals": dict(self.totals),
                "time_scheme": self.time_scheme.snapshot()}

    def restore(self, state):
        self.t = state["t"]
        self.resin.restore(state["resin"])
        self._geo = state["geo"]      # assembled data are never modified in place
        self.p = state["p"].copy()
        self.totals = dict(state["totals"])
        self.time_scheme.restore(state.get("time_scheme"))
        self.pressure_solve.forget_history()
        self._publish()

    def warm_state(self):
        """What a restart needs beyond :meth:`snapshot` to continue bit for bit: the CG
        starts' step-end pressures and the reused AMG hierarchy (a step's cut-back
        restore forgets them on purpose; a checkpoint keeps them)."""
        ps = self.pressure_solve
        solver = getattr(ps.solver, "warm_state", None)
        return {"history": [(t, p.copy()) for t, p in ps._history],
                "last": ps._last, "solver": None if solver is None else solver()}

    def restore_warm_state(self, state):
        """Undo what :meth:`restore` forgets (:meth:`warm_state`), after it."""
        ps = self.pressure_solve
        ps._history = [(t, p.copy()) for t, p in state["history"]]
        ps._last = state["last"]
        if state["solver"] is not None:
            ps.solver.restore_warm_state(state["solver"])
