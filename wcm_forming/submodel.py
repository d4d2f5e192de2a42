"""The forming submodel: declaration, set-up, the coupling step of either integrator,
snapshots.

The pieces it assembles live in their own modules: the scene schema and its checks
(:mod:`~wcm_forming.schema`), the named kernel state and its builders
(:mod:`~wcm_forming.state`), the laws as kernel tables (:mod:`~wcm_forming.law_kernels`),
mass scaling (:mod:`~wcm_forming.mass_scaling`), the published fields
(:mod:`~wcm_forming.fields`), the explicit kernels (:mod:`~wcm_forming.explicit`), the
implicit integrator (:mod:`~wcm_forming.implicit`), the methods a monolithic coupling
uses (:mod:`~wcm_forming.coupled_step`) and the reports (:mod:`~wcm_forming.reports`).
"""

from __future__ import annotations

import numpy as np

from wcm_core import Submodel, register_submodel, threads
from wcm_core.errors import RunError, SceneError
from wcm_core.scene import setup_warning
from wcm_core.schema import SectionList, SectionMap, validate

from . import explicit as ex
from . import ply_contact, reactions, reports
from .contact import preload_tools, tool_bands, update_tool_wet
from .contact_search import SURFACE_STATE
from .coupled_step import ImplicitSkeletonMethods
from .element import element_geometry
from .fields import GAUSS_DN, GAUSS_N, declare_fields, gauss_volumes, publish_fields
from .histories import HistoryTable
from .implicit import QuasiStatic
from .law_kernels import make_laws, material_of_elements, pack_laws
from .mass_scaling import density_factors, lump_masses
from .schema import BOUNDARY, MATERIAL, SCHEMA, TOOL, scene_problems
from .setup_checks import setup_checks
from .state import CONTACT_STATE, TOOL_STATE, build_boundary, build_elements, build_tools
from .tool_output import write_tool_frames
from .tool_shapes import tool_surfaces

#: explicit steps between two updates of the contact penalty and the hourglass stiffness
#: inside a coupling step (50 made the penalty a delayed stiffness that blew up)
PENALTY_UPDATE_STEPS = 1000


@register_submodel
class FormingSubmodel(ImplicitSkeletonMethods, Submodel):
    """Forming of the fabric skeleton: solid-shell hexahedra, penalty tools, explicit
    central differences or implicit quasi-static Newton (``forming.integrator``).

    Fields published: see :data:`wcm_forming.fields.FIELDS`. Fields read:
    ``initial_fiber_volume_content`` (required), and when declared ``gravity``,
    ``external_force`` (a coupling's force on the skeleton) and ``applied_force`` (a
    user load, e.g. from a plugin), all added to the external force of both
    integrators.
    """

    section = "forming"
    order = 10
    schema = SCHEMA
    extra_sections = {
        "materials": SectionMap(MATERIAL, "Skeleton materials by name."),
        "tools": SectionList(TOOL, "Rigid tools."),
        "boundary": SectionList(BOUNDARY, "Boundary conditions on regions."),
    }

    def __init__(self, params, scene):
        if not params:  # [forming] absent but materials/tools present: its defaults
            params = validate(SCHEMA, {})
        super().__init__(params, scene)
        self.materials = scene.get("materials") or {}
        self.tools = scene.get("tools") or []
        self.boundary = scene.get("boundary") or []
        self.implicit = None

    def check_scene(self, mesh):
        problems, notes = setup_checks(self.scene, self.tools, self.boundary, self.materials,
                                       mesh)
        for note in notes:
            setup_warning(self.scene, note)
        return (scene_problems(self.materials, self.tools, self.boundary, mesh,
                               self.scene.base_dir) + problems
                + ply_contact.scene_problems(self.scene, mesh))

    # -- declaration and set-up ------------------------------------------------------
    def declare(self, registry, mesh):
        super().declare(registry, mesh)
        declare_fields(registry, self.section)
        registry.require("initial_fiber_volume_content", by=self.section)
        ply_contact.require_fields(registry, self.params["plies"], self.section)
        ply_contact.declare_fields(registry, mesh, self.params["plies"], self.section)
        if tool_bands(self.tools):       # a wet-dry tool reads the flow's fill factor
            registry.require("fill_factor", by=self.section)
        # the laws once, for the declarations and the set-up
        self.membrane, self.compaction = make_laws(self.materials)
        if self.materials and all(c is not None for c in self.compaction):
            registry.declare("compaction_limit", "element", (), "MPa", self.section,
                             "Largest stress the element's compaction law carries below "
                             "φ = 1 (a load above it has no equilibrium state)")

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        p = self.params
        self.X = mesh.points.copy()
        nn, ne = mesh.n_nodes, mesh.n_elements
        try:
            geometry = element_geometry(mesh.points, mesh.cells, mesh.frames)
        except ValueError as exc:
            raise SceneError([("mesh", str(exc))]) from None
        self.bbar, self.vol0 = geometry[0], geometry[1]
        frames = np.ascontiguousarray(mesh.frames, dtype=float)
        if not np.allclose(np.einsum("mij,mkj->mik", frames, frames), np.eye(3), atol=1e-9) \
                or np.any(np.linalg.det(frames) <= 0):
            raise SceneError([("mesh", "material frames must be right-handed orthonormal "
                                       "(rows fiber a, perpendicular b, normal n = a × b)")])
        self.phi0 = np.array(registry.read("initial_fiber_volume_content"), dtype=float)
        mat = material_of_elements(self.materials, mesh)
        diag = np.array([np.diag(law.small_strain_stiffness())[:3] for law in self.membrane])
        self.hg_moduli = diag[mat]
        dens = np.array([m["density"] for m in self.materials.values()])
        self.rho_phys = dens[mat]
        self.rho = self.rho_phys.copy()
        self.el = build_elements(mesh, geometry, frames, self.phi0,
                                 pack_laws(self.membrane, self.compaction), mat,
                                 p["hourglass"]["stiffness"], self.rho)
        el = self.el
        self.fe, self.sig, self.ehg = el.corner_force, el.stress, el.hourglass_energy
        self.kdir, self.jac = el.tangent, el.jacobian
        self._masses()
        table = HistoryTable()
        self.bc = build_boundary(mesh, self.boundary, table)
        self.tools_arr, self.ct = build_tools(mesh, self.tools, table, p["contact"]["penalty"])
        self.surf = tool_surfaces(self.tools, mesh, self.scene.base_dir, self.tools_arr,
                                  len(self.ct.pair_node))
        self.hist = table.arrays()
        self.tool_bands = tool_bands(self.tools)
        self.plies = ply_contact.PlyContact(mesh, p["plies"])   # sliding ply interfaces
        self.held = reactions.held_masks(mesh, self.boundary)
        # state
        self.x = self.X.copy()
        self.vhalf = np.zeros((nn, 3))
        self.fint = np.zeros((nn, 3))
        self.fcon = np.zeros((nn, 3))
        self.omega2 = np.zeros(ne)
        self.omega2_pairs = np.zeros(len(self.ct.pair_node))
        self.tool_pos = np.zeros((len(self.tools), 3))
        self.tool_vel = np.zeros((len(self.tools), 3))
        self.st = np.zeros(ex.N_STATE)
        self.st[ex.S_DT_MIN] = np.inf
        self.t = 0.0
        self.n_steps_total = 0
        self.added_mass = 0.0
        # loads of the last step (all, and the coupling's part): the supports' reactions
        self.step_loads = np.zeros((nn, 3))
        self.coupling_load = np.zeros((nn, 3))
        # the reference state's tangents (for the hourglass and penalty stiffnesses) and
        # internal force (the pre-strain the tools' pre-load balances)
        self._forces(0.0)
        self._update_hourglass()
        self._update_penalty(start=True)
        # a stack at φ0 > φ_ref carries p(φ0) at t = 0 (the preform is compacted beyond
        # the law's loose-stack reference): touching tools start pressed in to balance it
        self.preload = preload_tools(self.ct, self.tools_arr, self.X, self.fint,
                                     self.surf.kind)
        # contact forces, tool forces and spring ω² with the pre-loaded tools (the
        # hourglass springs stay unloaded: x has not moved); mass scaling updates ω² itself
        self._forces(0.0)
        self.jac_check()
        self._update_mass_scaling()
        self.volumes_prev = self._nodal_volumes(self.x)
        self.volume_rate = np.zeros(nn)
        if p["integrator"] == "implicit":
            self.implicit = QuasiStatic(self, p["implicit"])
        if registry.has("compaction_limit"):
            limit = np.array([float(law.pressure(1.0 - 1e-9)) for law in self.compaction])
            registry.publish("compaction_limit", limit[mat], self.section)
        publish_fields(self)
        self._external()     # the loads of the state at t = 0, for its reactions

    def _masses(self):
        self.m_node = lump_masses(self.mesh.cells, self.rho, self.vol0, self.mesh.n_nodes)
        self.m_phys = lump_masses(self.mesh.cells, self.rho_phys, self.vol0, self.mesh.n_nodes)

    def jac_check(self):
        """Raise a RunError naming the first inverted element."""
        bad = np.flatnonzero(~(self.jac > 0))
        if bad.size:
            e = int(bad[0])
            raise RunError(f"forming: element {e} is inverted (J = {self.jac[e]:.3g}) at t = "
                           f"{self.t:g} s", {"element": e, "t": self.t})

    def _threads(self, kernel="forming.explicit"):
        """numba threads for an element kernel (``kernel`` a key of
        :data:`wcm_core.threads.THRESHOLDS`): the configured count for meshes at or above
        the kernel's threshold with ``parallel = true``, one otherwise."""
        return threads.region(kernel, self.mesh.n_elements, self.params["parallel"])

    def _forces(self, t):
        with self._threads():
            ex.compute_forces(t, 0.0, False, self.x, self.vhalf, self.m_node, self.el,
                              self.ct, self.tools_arr, self.hist, self.fint, self.fcon,
                              self.omega2, self.omega2_pairs, self.tool_pos, self.tool_vel,
                              self.plies.pp, self.surf)

    def evaluate_forces(self, t=0.0):
        """Element and contact forces at the current positions ``x`` and time t, then
        publish the fields of that state (for tests and benchmarks that set ``x``)."""
        self._forces(t)
        self._nodal_volumes(self.x)
        publish_fields(self)

    def _update_mass_scaling(self):
        ms = self.params["mass_scaling"]
        if ms["type"] == "none":
            return
        om2_pairs, pair_node = self.plies.springs(self.omega2_pairs, self.ct.pair_node)
        fac = density_factors(ms["type"], ms["target_dt"], self.params["safety_factor"],
                              self.omega2, om2_pairs, pair_node,
                              self.mesh.cells, self.rho, self.vol0, self.m_node)
        if fac is None:
            return
        m_old = self.m_node.copy()
        self.rho *= fac            # in place: the element kernel holds this array
        self.omega2 /= fac
        self._masses()
        dm = self.m_node - m_old
        # adding mass at the current velocity adds kinetic energy: counted as artificial work
        self.st[ex.S_WMS] += 0.5 * np.sum(dm[:, None] * self.vhalf ** 2)
        self.added_mass = float(self.m_node.sum() - self.m_phys.sum())
        pairs = self.ct.pair_node
        self.omega2_pairs *= m_old[pairs] / self.m_node[pairs]

    # -- the coupling step ------------------------------------------------------------
    def _external(self):
        """External nodal force (n, 3): gravity, the coupling's ``external_force`` and a
        user's ``applied_force``, each when declared and published. Kept, with the
        coupling's part, as the step's loads for the reactions (:mod:`.reactions`)."""
        reg = self.registry
        f = np.zeros((self.mesh.n_nodes, 3))
        g = reg.get("gravity") if reg.has("gravity") else None
        if g is not None:
            f += self.m_phys[:, None] * np.asarray(g)[None, :]
        self.coupling_load = np.zeros((self.mesh.n_nodes, 3))
        for name in ("external_force", "applied_force"):
            load = reg.get(name) if reg.has(name) else None
            if load is not None:
                f += load
                if name == "external_force":
                    self.coupling_load = np.array(load, dtype=float)
        self.step_loads = f.copy()
        return f

    def _update_penalty(self, t0=0.0, t1=0.0, start=False):
        """Penalty per area of every contact node for the coupling step [t0, t1]: from
        its current value to factor K_d / L_d of the element under it (see
        :func:`wcm_forming.explicit_contact.contact_forces`)."""
        ct = self.ct
        e, d = ct.pair_elem, ct.pair_dir
        target = ct.pair_penalty_factor * self.kdir[e, d] * np.sqrt(2.0 * self.el.grad_norms[e, d])
        ct.pair_penalty_start[:] = target if start else ct.pair_penalty
        ct.pair_penalty_end[:] = target
        ct.penalty_span[:] = t0, t1
        self.plies.update_penalty(self.kdir, self.el.grad_norms, start)

    def _penalty_parts(self, dt):
        """Parts of the coupling step between two updates of the stiffnesses that follow
        the compaction (contact penalty, hourglass K_3): about
        :data:`PENALTY_UPDATE_STEPS` explicit steps each, so that they lag that many
        explicit steps behind whatever the coupling step. (Updated once per coupling
        step, the punch force of dry_compaction.toml at 1 s was 382 N with time.step =
        0.02 s and 73 N with 1 s: the hourglass stiffness of the uncompacted stack let
        the stack ripple under the punch; docs/reliability.md.) A coupling step shorter
        than that is one part: nothing changes there."""
        h = self.params["time_step"] or self.st[ex.S_DT_BASE]
        if not h > 0:
            om2 = max(float(self.omega2.max(initial=0.0)),
                      float(self.omega2_pairs.max(initial=0.0)))
            h = self.params["safety_factor"] * 2.0 / np.sqrt(om2) if om2 > 0 else dt
        return max(1, int(np.ceil(dt / (PENALTY_UPDATE_STEPS * h) - 1e-9)))

    def _update_hourglass(self):
        """Hourglass stiffness k_i = c_hg K_i V0 Σ|B̄|², frozen for the next coupling step
        (explicit: for the next part of it, :meth:`_penalty_parts`).

        K_1, K_2: the membrane law's small-strain moduli (constant: the udncf fiber
        tangent jumps 2000× between tension and compression, and a hourglass stiffness
        following it pumps energy into the mesh); K_3: the current thickness tangent
        (compaction stiffening, smooth), updated between coupling steps (and their parts).
        """
        el = self.el
        k = self.hg_moduli.copy()
        k[:, 2] = np.maximum(k[:, 2], self.kdir[:, 2])
        el.hg_stiffness[:] = el.hourglass_coef * (el.volume * el.grad_sq)[:, None] * k

    def _begin_step(self, t, dt):
        """Hourglass and penalty stiffnesses of [t, t + dt], forces and step bounds."""
        self.t = t
        self._update_hourglass()
        self._update_penalty(t, t + dt)
        self._update_held()
        self.plies.update_wet(self.registry)
        update_tool_wet(self.registry, self.tool_bands, self.ct)
        self._forces(t)

    def _update_held(self):
        """Contact pairs that also pull in [t, t + dt]: where the coupling publishes
        ``contact_held`` (nodes whose tool face the resin seals, node () 0/1)."""
        reg = self.registry
        held = reg.get("contact_held") if reg.has("contact_held") else None
        self.ct.pair_held[:] = 0.0 if held is None else np.asarray(held)[self.ct.pair_node]

    def advance(self, t, dt):
        if self.implicit is not None:   # quasi-static load steps (wcm_forming.implicit)
            self.implicit.advance(t, dt, self._begin_implicit_step(t, dt))
            self._finish_implicit_step(t, dt)
            return
        self._begin_step(t, dt)
        self._update_mass_scaling()
        p = self.params
        ctrl = np.array([p["safety_factor"], p["time_step"] or 0.0, p["damping"],
                         p["energy_tolerance"], 1e-12 * max(dt, 1e-300)])
        out_int = np.zeros(1, dtype=np.int64)
        steps0 = self.st[ex.S_STEPS]
        fext = self._external()
        n = self._penalty_parts(dt)
        with self._threads() as region:
            for k in range(n):     # the stiffnesses follow the compaction inside the step
                a, b = t + dt * k / n, (t + dt * (k + 1) / n if k < n - 1 else t + dt)
                if k:
                    self._update_hourglass()
                    self._update_penalty(a, b)
                left = p["max_steps_per_coupling_step"] - int(self.st[ex.S_STEPS] - steps0)
                status, t_new = ex.run_explicit(
                    a, b, left, ctrl, self.X, self.x, self.vhalf, self.m_node, fext, self.el,
                    self.ct, self.tools_arr, self.hist, self.bc, self.fint, self.fcon,
                    self.omega2, self.omega2_pairs, self.tool_pos, self.tool_vel, self.st,
                    out_int, self.plies.pp, self.surf)
                if status != ex.OK:
                    break
            # the time per element-step decides between one thread and several
            region.work *= max(1, int(self.st[ex.S_STEPS] - steps0))
        if status != ex.OK:
            raise reports.explicit_failure(self, status, t_new, int(self.st[ex.S_STEPS] - steps0),
                                           int(out_int[0]))
        self.t = t + dt
        self.n_steps_total += int(self.st[ex.S_STEPS] - steps0)
        self._end_step(dt)

    def _begin_implicit_step(self, t, dt):
        """Freeze the hourglass and penalty stiffnesses for [t, t + dt]; returns the
        external force (n, 3) at the step end."""
        if self.implicit is None:
            raise RunError("forming: a monolithic coupling needs forming.integrator = "
                           "\"implicit\"", {})
        self._begin_step(t, dt)
        # the implicit contact uses the penalty at the step end throughout the step
        self.ct.pair_penalty[:] = self.ct.pair_penalty_end
        return self._external()

    def _finish_implicit_step(self, t, dt):
        self.jac_check()
        self.t = t + dt
        self._end_step(dt)

    def _end_step(self, dt):
        self.plies.check_slip(self.x, self.t)
        vols = self._nodal_volumes(self.x)
        self.volume_rate = (vols - self.volumes_prev) / dt
        self.volumes_prev = vols
        publish_fields(self)

    def max_time_step(self, t):
        return None

    # -- fields -----------------------------------------------------------------------
    def _nodal_volumes(self, x):
        """∫ N_a dv on positions x (2×2×2 Gauss, exact for trilinear hexes); also keeps
        the element volumes in ``self.vol_e``."""
        vol_n = np.empty(self.mesh.n_nodes)
        self.vol_e = np.empty(self.mesh.n_elements)
        gauss_volumes(x, self.mesh.cells, GAUSS_N, GAUSS_DN, self.vol_e, vol_n)
        return vol_n

    # -- snapshot / restore ------------------------------------------------------------
    def _state_arrays(self):
        el = self.el
        return [self.x, self.vhalf, self.fint, self.fcon, self.omega2, self.omega2_pairs,
                self.st, self.rho, self.m_node, self.sig, self.ehg, self.kdir, self.jac,
                self.fe, el.hg_amplitude, el.hg_force, el.hg_stiffness,
                *(getattr(self.ct, k) for k in CONTACT_STATE),
                *(getattr(self.tools_arr, k) for k in TOOL_STATE), self.tool_pos,
                self.tool_vel, self.volumes_prev, self.volume_rate,
                *self.plies.state_arrays(),
                *(getattr(self.surf, k) for k in SURFACE_STATE)]

    def snapshot(self):
        s = {"t": self.t, "arrays": [a.copy() for a in self._state_arrays()],
             "n_steps_total": self.n_steps_total, "added_mass": self.added_mass,
             "m_phys": self.m_phys.copy(), "step_loads": self.step_loads.copy(),
             "coupling_load": self.coupling_load.copy()}
        if self.implicit is not None:
            s["implicit"] = self.implicit.snapshot()
        return s

    def restore(self, state):
        self.t = state["t"]
        for a, b in zip(self._state_arrays(), state["arrays"]):
            a[...] = b
        self.n_steps_total = state["n_steps_total"]
        self.added_mass = state["added_mass"]
        zero = np.zeros_like(self.x)      # a checkpoint written before the reactions
        self.step_loads = state.get("step_loads", zero).copy()
        self.coupling_load = state.get("coupling_load", zero).copy()
        if self.implicit is not None:
            self.implicit.restore(state["implicit"])
        self._nodal_volumes(self.x)
        publish_fields(self)

    def warm_state(self):
        """The implicit solver's reused AMG hierarchy (a bitwise restart rebuilds it)."""
        return None if self.implicit is None else self.implicit.solver.amg.warm_state()

    def restore_warm_state(self, state):
        if state is not None and self.implicit is not None:
            self.implicit.solver.amg.restore_warm_state(state)

    # -- reports ----------------------------------------------------------------------
    def energies(self):
        """Energies and works so far (see :func:`wcm_forming.reports.energies`)."""
        return reports.energies(self)

    def energy_balance_error(self):
        """(absolute, relative to the external work) energy balance error."""
        return reports.energy_balance_error(self)

    def diagnostics(self):
        return {**reports.diagnostics(self), **reactions.columns(self),
                **self.plies.columns(self.x)}

    def history_units(self):
        return {**reports.HISTORY_UNITS, **ply_contact.HISTORY_UNITS}

    def held_dofs(self):
        """Region -> boolean mask (n, 3) of its prescribed components
        (:class:`wcm_core.protocols.HeldRegions`)."""
        return self.held

    def summary(self):
        return reports.summary(self)

    def write_vtk_frame(self, out_dir, entries):
        """The tools' surfaces for the stack's newest ParaView frame
        (:func:`wcm_forming.tool_output.write_tool_frames`)."""
        write_tool_frames(self, out_dir, entries)
