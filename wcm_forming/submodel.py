"""The forming submodel: scene schema, set-up, explicit sub-cycling, fields, diagnostics."""

from __future__ import annotations

import contextlib

import numba
import numpy as np

from wcm_core import Submodel, hexgeom, register_submodel
from wcm_core.errors import RunError, SceneError
from wcm_core.plugins import compaction_laws, friction_laws, membrane_laws
from wcm_core.schema import (
    Bool,
    Choice,
    Float,
    History,
    Int,
    Named,
    Region,
    Section,
    SectionList,
    SectionMap,
    Str,
    Vector,
    evaluate_history,
    validate,
)

from . import explicit as ex
from .compaction import KitExponential, make_compaction_law
from .contact import HistoryTable, face_normal, make_friction, nodal_areas
from .element import GAUSS_DN, GAUSS_N, element_geometry, gauss_volumes, node_element_map
from .implicit import QuasiStatic
from .materials import N_PARAMS as N_MEM
from .materials import make_membrane_law

_COMPONENTS = {"x": 0, "y": 1, "z": 2}


def _forming_check(p, path):
    ms = p["mass_scaling"]
    if ms["type"] != "none" and ms["target_dt"] is None:
        return [(f"{path}.mass_scaling.target_dt", f"required with type = \"{ms['type']}\"")]
    return []


def _tool_check(t, path):
    problems = []
    given = [k for k in ("velocity", "displacement", "force") if t[k] is not None]
    if len(given) > 1:
        problems.append((path, f"give at most one of velocity, displacement, force; got "
                               f"{', '.join(given)}"))
    if t["force"] is not None and t["mass"] is None:
        problems.append((f"{path}.mass", "required for a force-controlled tool (the tool "
                                         "moves as a rigid body with this mass)"))
    if (t["side"] is None) == (t["region"] is None):
        problems.append((path, "give exactly one of 'side' or 'region' (the stack surface "
                               "the tool touches)"))
    if t["normal"] is not None and np.linalg.norm(t["normal"]) == 0:
        problems.append((f"{path}.normal", "the normal must not be zero"))
    return problems


def _boundary_check(b, path):
    problems = []
    moving = [k for k in ("velocity", "displacement") if b[k] is not None]
    if len(moving) > 1:
        problems.append((path, "give at most one of velocity or displacement"))
    if (b["fix"] or b["pin"]) and moving:
        problems.append((path, "a region cannot be both held (fix/pin) and moved: use "
                               "two [[boundary]] entries on different components"))
    if not (b["fix"] or b["pin"] or moving or b["force"] is not None):
        problems.append((path, "nothing to do: give fix, pin, velocity, displacement or "
                               "force"))
    return problems


_COMP = Choice(("x", "y", "z"), doc="component")

MATERIAL = Section({
    "region": Region("all", "Element set (or region) the material applies to; later "
                     "materials win where regions overlap."),
    "density": Float(1.8e-9, "Density of the dry fabric skeleton.", "t/mm³", gt=0),
    "membrane": Named(membrane_laws, "udncf", "Membrane (in-plane, shear, fiber) law: "
                      "\"udncf\", \"linear-elastic\", \"orthotropic-elastic\"."),
    "compaction": Named(compaction_laws, None, "Transverse compaction law: "
                        "\"kit-exponential\", \"power-law\", \"table\"; absent: none for the "
                        "elastic laws, kit-exponential (Table 1) for udncf."),
}, "A skeleton material.")

TOOL = Section({
    "name": Str(doc="Name of the tool (history columns forming.NAME.*)."),
    "kind": Choice(("plane",), "plane", "Tool shape: an analytic rigid plane."),
    "side": Region(None, "Stack surface (face region) the tool touches."),
    "region": Region(None, "Same as side: the region whose nodes may touch the tool."),
    "point": Vector(3, None, "A point of the plane at t = 0; absent: touching the surface.",
                    "mm"),
    "normal": Vector(3, None, "Plane normal pointing from the tool into the stack; absent: "
                     "opposite to the surface's outward normal."),
    "velocity": History(3, None, "Prescribed tool velocity.", "mm/s"),
    "displacement": History(3, None, "Prescribed tool displacement from its t = 0 position.",
                            "mm"),
    "force": History(1, None, "Press force along the normal (force control).", "N"),
    "mass": Float(None, "Mass of a force-controlled tool.", "t", gt=0),
    "friction": Named(friction_laws, "frictionless", "Friction law: \"coulomb\" "
                      "{coefficient, tau_max} or \"frictionless\"."),
}, "A rigid tool.", check=_tool_check)

BOUNDARY = Section({
    "region": Region(doc="Region (face, node set, element set) the condition applies to."),
    "fix": Bool(False, "Hold all three components at their reference position."),
    "pin": Vector(None, [], "Components held at their reference position.", item=_COMP,
                  min_length=0),
    "components": Vector(None, ["x", "y", "z"], "Components a velocity or displacement "
                         "history prescribes.", item=_COMP),
    "velocity": History(3, None, "Prescribed velocity.", "mm/s"),
    "displacement": History(3, None, "Prescribed displacement.", "mm"),
    "force": History(3, None, "Total force on the region, shared equally by its nodes.", "N"),
}, "A boundary condition.", check=_boundary_check)

SCHEMA = Section({
    "integrator": Choice(("explicit", "implicit"), "explicit", "Time integrator: "
                         "\"explicit\" central differences (sub-cycling inside each "
                         "coupling step) or \"implicit\" quasi-static Newton (load steps "
                         "set by accuracy; no inertia, damping or mass scaling)."),
    "implicit": Section({
        "rtol": Float(1e-8, "Newton converges when |r| ≤ rtol·F + atol on the free "
                      "components, F = |f_int| + |f_contact| + |f_ext| + |reactions|.",
                      "1", gt=0),
        "atol": Float(1e-10, "Absolute part of the Newton tolerance.", "N", ge=0),
        "max_iterations": Int(25, "Newton iterations per load step before a cut-back.",
                              ge=1),
        "line_search": Int(8, "Largest number of step halvings of the backtracking line "
                           "search.", ge=0),
        "solver": Choice(("auto", "direct", "amg"), "auto", "Newton correction: sparse "
                         "direct (SuperLU), AMG-preconditioned CG/GMRES (pyamg smoothed "
                         "aggregation), or direct up to direct_max_dofs unknowns."),
        "direct_max_dofs": Int(30000, "Largest system solved directly with solver = "
                               "\"auto\".", ge=1),
        "krylov_rtol": Float(1e-10, "Relative tolerance of the AMG-Krylov solve.", "1", gt=0),
        "step": Section({
            "initial": Float(None, "First load step (default: the coupling step).", "s",
                             gt=0),
            "min": Float(1e-8, "Smallest load step; a Newton failure below it stops the "
                         "run.", "s", gt=0),
            "growth": Float(1.5, "Growth of the load step after easy convergence.", gt=1),
            "target_iterations": Int(6, "The load step grows after at most this many "
                                     "Newton iterations.", ge=1),
            "cutback": Float(0.25, "Cut-back factor when Newton fails (the load step is "
                             "repeated).", gt=0, lt=1),
        }, "Adaptive load steps inside a coupling step."),
    }, "Implicit quasi-static integrator (integrator = \"implicit\")."),
    "safety_factor": Float(0.8, "Fraction of the computed stable step used (> 1 only to "
                           "demonstrate instability).", "1", gt=0, le=2),
    "time_step": Float(None, "Fixed explicit step instead of the stable limit "
                       "(verification only).", "s", gt=0),
    "mass_scaling": Section({
        "type": Choice(("none", "uniform", "selective"), "none", "Uniform: one density "
                       "factor for all; selective: only elements below the target step."),
        "target_dt": Float(None, "Target explicit step.", "s", gt=0),
    }, "Mass scaling, updated at every coupling step (mass is only added; reported)."),
    "hourglass": Section({
        "stiffness": Float(0.05, "Hourglass stiffness coefficient c_hg (Flanagan–Belytschko "
                           "stiffness form, relative to the element's tangent).", "1",
                           ge=0, le=1),
    }, "Hourglass control of the one-point element."),
    "contact": Section({
        "penalty": Float(10.0, "Penalty factor: contact stiffness per area = penalty × "
                         "tangent / element length of the touching element.", "1", gt=0),
    }, "Penalty contact."),
    "damping": Float(0.0, "Mass-proportional damping α (quasi-static runs).", "1/s", ge=0),
    "energy_tolerance": Float(0.5, "Stop when the energy balance error exceeds this fraction "
                              "of the largest energy (the signature of instability).", "1",
                              gt=0),
    "parallel": Bool(True, "Run the element kernel on numba's threads for meshes of 4000 "
                     "elements or more (NUMBA_NUM_THREADS sets their number); false on a "
                     "busy machine, where a parallel launch can cost milliseconds."),
    "max_steps_per_coupling_step": Int(20_000_000, "Explicit steps allowed per coupling "
                                       "step.", ge=1),
}, "Forming: explicit solid mechanics of the fabric stack.", check=_forming_check)


@register_submodel
class FormingSubmodel(Submodel):
    """Explicit forming of the fabric skeleton (DESIGN §2.1, §2.2, §2.5, §3.1).

    Fields published: coordinates, displacement, velocity, fiber_volume_content,
    material_frame, volume_rate, strain_fiber, strain_perpendicular, strain_shear,
    strain_thickness, stress, contact_pressure, contact_shear.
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

    # -- checks -------------------------------------------------------------------
    def _laws(self):
        mem, comp = [], []
        for name, m in self.materials.items():
            path = f"materials.{name}"
            mem.append(make_membrane_law(m["membrane"], path))
            spec = m["compaction"]
            if spec is None and m["membrane"]["law"] == "udncf":
                spec = {"law": "kit-exponential",
                        **validate(KitExponential.parameters, {})}
            comp.append(make_compaction_law(spec))
        return mem, comp

    def _material_of_elements(self, mesh):
        mat = -np.ones(mesh.n_elements, dtype=np.int64)
        for k, m in enumerate(self.materials.values()):
            mat[mesh.region_elements(m["region"])] = k
        return mat

    def _tool_region(self, tool):
        return tool["side"] if tool["side"] is not None else tool["region"]

    def _tool_plane(self, mesh, tool):
        """Point and normal of a tool at t = 0 (before any pre-load offset)."""
        region = self._tool_region(tool)
        quads = mesh.region_faces(region)
        nodes = mesh.region_nodes(region)
        if tool["normal"] is not None:
            n = np.asarray(tool["normal"], float)
            n = n / np.linalg.norm(n)
        else:
            n = -face_normal(mesh.points, quads)
        if tool["point"] is not None:
            p = np.asarray(tool["point"], float)
        else:
            g = mesh.points[nodes] @ n
            p = mesh.points[nodes[np.argmin(g)]]
        if tool["displacement"] is not None:
            p = p + evaluate_history(tool["displacement"], 0.0)
        return p, n

    def check_scene(self, mesh):
        problems = []
        try:
            self._laws()
        except SceneError as exc:
            problems += exc.problems
        if not self.materials:
            problems.append(("materials", "forming needs at least one [materials.NAME]"))
        else:
            mat = self._material_of_elements(mesh)
            if np.any(mat < 0):
                e = np.flatnonzero(mat < 0)
                problems.append(("materials", f"{e.size} element(s) have no material (first: "
                                              f"element {e[0]}); give a material with "
                                              f"region = \"all\" or cover every element"))
        size = np.ptp(mesh.points, axis=0).max()
        for i, tool in enumerate(self.tools):
            path = f"tools[{i}]"
            region = self._tool_region(tool)
            if not mesh.has_region(region):
                continue        # reported by the core's region check
            if len(mesh.region_faces(region)) == 0:
                problems.append((f"{path}.side", f"region '{region}' has no boundary faces "
                                                 "for the tool to touch"))
                continue
            if tool["normal"] is None:
                q = mesh.points[mesh.region_faces(region)]
                mean = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1]).sum(axis=0)
                total = np.linalg.norm(np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1]),
                                       axis=1).sum()
                if np.linalg.norm(mean) < 0.5 * total:
                    problems.append((f"{path}.normal", f"region '{region}' is not a flat side "
                                                       "of the stack: give the tool's normal"))
                    continue
            p, n = self._tool_plane(mesh, tool)
            gap = (mesh.points - p) @ n
            if gap.min() < -1e-9 * size:
                problems.append((path, f"tool '{tool['name']}' is inside the stack at t = 0 "
                                       f"(penetration {-gap.min():.4g} mm at node "
                                       f"{int(np.argmin(gap))}); place its plane on or "
                                       f"outside the stack surface"))
        names = [t["name"] for t in self.tools]
        for name in {n for n in names if names.count(n) > 1}:
            problems.append(("tools", f"tool name '{name}' is used twice"))
        # holding a component twice is fine; moving it and anything else is contradictory
        held = {}
        for i, b in enumerate(self.boundary):
            if not mesh.has_region(b["region"]):
                continue
            hold = set(b["pin"]) | ({"x", "y", "z"} if b["fix"] else set())
            move = set(b["components"]) if (b["velocity"] is not None
                                            or b["displacement"] is not None) else set()
            clash = None
            for node in mesh.region_nodes(b["region"]):
                for c, moving in [(c, False) for c in hold] + [(c, True) for c in move]:
                    key = (int(node), c)
                    old = held.get(key)
                    if old is not None and old[0] != i and (moving or old[1]):
                        clash = (c, int(node), old[0])
                    held[key] = (i, moving or (old is not None and old[1]))
                if clash:
                    break
            if clash:
                c, node, j = clash
                problems.append((f"boundary[{i}]", f"component {c} of node {node} is also "
                                 f"prescribed by boundary[{j}] and one of them moves it "
                                 "(contradictory conditions)"))
        return problems

    # -- set-up ---------------------------------------------------------------------
    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        problems = self.check_scene(mesh)
        if problems:
            raise SceneError(problems)
        p = self.params
        self._declare(registry)
        registry.require("initial_fiber_volume_content", by=self.section)
        self.X = mesh.points.copy()
        nn, ne = mesh.n_nodes, mesh.n_elements
        try:
            bbar, vol, gamma, gdir, bsq = element_geometry(mesh.points, mesh.cells,
                                                           mesh.frames)
        except ValueError as exc:
            raise SceneError([("mesh", str(exc))]) from None
        self.vol0 = vol
        frames = np.ascontiguousarray(mesh.frames, dtype=float)
        if not np.allclose(np.einsum("mij,mkj->mik", frames, frames), np.eye(3), atol=1e-9) \
                or np.any(np.linalg.det(frames) <= 0):
            raise SceneError([("mesh", "material frames must be right-handed orthonormal "
                                       "(rows fiber a, perpendicular b, normal n = a × b)")])
        self.bbar = bbar
        # the kernel works in the material frame: B̃_a = R0 B̄_a
        bmat = np.ascontiguousarray(np.einsum("mai,mdi->mad", bbar, frames))
        phi0 = np.array(registry.read("initial_fiber_volume_content"), dtype=float)
        self.phi0 = phi0
        # materials
        mem, comp = self._laws()
        mat = self._material_of_elements(mesh)
        nm = len(mem)
        mem_kind = np.zeros(nm, dtype=np.int64)
        mem_row = np.zeros((nm, N_MEM))
        comp_kind = np.zeros(nm, dtype=np.int64)
        comp_row = np.zeros((nm, 10))
        tx, ty, tm, tptr = [], [], [], [0]
        for k in range(nm):
            mem_kind[k], mem_row[k] = mem[k].kernel_row()
            if comp[k] is not None:
                kind, row, x_, y_, m_ = comp[k].kernel_data()
                comp_kind[k], comp_row[k] = kind, row
                tx.append(x_)
                ty.append(y_)
                tm.append(m_)
            else:
                tx.append(np.zeros(1))
                ty.append(np.zeros(1))
                tm.append(np.zeros(1))
            tptr.append(tptr[-1] + len(tx[-1]))
        self.compaction = comp
        self.membrane = mem
        diag = np.array([np.diag(law.small_strain_stiffness())[:3] for law in mem])
        self.hg_moduli = diag[mat]
        dens = np.array([m["density"] for m in self.materials.values()])
        self.rho_phys = dens[mat]
        self.rho = self.rho_phys.copy()
        node_ptr, node_ent = node_element_map(mesh.cells, nn)
        self.node_ptr, self.node_ent = node_ptr, node_ent
        self.fe = np.zeros((ne, 8, 3))
        self.sig = np.zeros((ne, 3, 3))
        self.ehg = np.zeros(ne)
        self.kdir = np.zeros((ne, 3))
        self.jac = np.ones(ne)
        self.work = np.zeros((ne, 42))   # material scratch, hourglass q, Q and k
        self.el = (mesh.cells, bmat, vol, gamma, gdir, bsq, frames,
                   mat, phi0, mem_kind, mem_row, comp_kind, comp_row,
                   np.asarray(tptr, dtype=np.int64), np.concatenate(tx), np.concatenate(ty),
                   np.concatenate(tm), float(p["hourglass"]["stiffness"]), self.rho, self.fe,
                   self.sig, self.ehg, self.kdir, self.jac, self.work, node_ptr, node_ent)
        self.gdir = gdir
        self._masses()
        # histories, boundary conditions
        hist = HistoryTable()
        bc_node, bc_comp, bc_hist, bc_hkind = [], [], [], []
        bcf_node, bcf_hist, bcf_share = [], [], []
        for b in self.boundary:
            nodes = mesh.region_nodes(b["region"])
            held = set(b["pin"]) | ({"x", "y", "z"} if b["fix"] else set())
            for c in sorted(held):
                bc_node += list(nodes)
                bc_comp += [_COMPONENTS[c]] * len(nodes)
                bc_hist += [-1] * len(nodes)
                bc_hkind += [0] * len(nodes)
            for key, kind in (("displacement", 0), ("velocity", 1)):
                if b[key] is not None:
                    h = hist.add(b[key])
                    for c in b["components"]:
                        bc_node += list(nodes)
                        bc_comp += [_COMPONENTS[c]] * len(nodes)
                        bc_hist += [h] * len(nodes)
                        bc_hkind += [kind] * len(nodes)
            if b["force"] is not None:
                h = hist.add(b["force"])
                bcf_node += list(nodes)
                bcf_hist += [h] * len(nodes)
                bcf_share += [1.0 / len(nodes)] * len(nodes)
        i64 = np.int64
        self.bc = (np.asarray(bc_node, i64), np.asarray(bc_comp, i64), np.asarray(bc_hist, i64),
                   np.asarray(bc_hkind, i64), np.asarray(bcf_node, i64),
                   np.asarray(bcf_hist, i64), np.asarray(bcf_share, float))
        self._setup_tools(mesh, hist)
        self.hist = hist.arrays()
        # state
        self.x = self.X.copy()
        self.vhalf = np.zeros((nn, 3))
        self.fint = np.zeros((nn, 3))
        self.fcon = np.zeros((nn, 3))
        self.omega2 = np.zeros(ne)
        self.omega2_pairs = np.zeros(len(self.ct[0]))
        self.tool_pos = np.zeros((len(self.tools), 3))
        self.tool_vel = np.zeros((len(self.tools), 3))
        self.st = np.zeros(ex.N_STATE)
        self.st[ex.S_DT_MIN] = np.inf
        self.t = 0.0
        self.fext = np.zeros((nn, 3))
        self._forces(0.0)
        self._update_hourglass()
        self._update_penalty(start=True)
        self._forces(0.0)
        self._preload(mesh)
        self._forces(0.0)
        self.jac_check()
        self.n_steps_total = 0
        self.added_mass = 0.0
        self._update_mass_scaling()
        self._forces(0.0)
        self.volumes_prev = self._nodal_volumes(self.x)
        self.volume_rate = np.zeros(nn)
        self.implicit = (QuasiStatic(self, p["implicit"]) if p["integrator"] == "implicit"
                         else None)
        self._publish()

    def _declare(self, reg):
        s = self.section
        reg.declare("coordinates", "node", (3,), "mm", s, "Current node positions")
        reg.declare("displacement", "node", (3,), "mm", s, "Skeleton displacement")
        reg.declare("velocity", "node", (3,), "mm/s", s, "Skeleton velocity")
        reg.declare("fiber_volume_content", "element", (), "1", s, "φ = φ0 V0/V")
        reg.declare("material_frame", "element", (3, 3), "1", s,
                    "Current material frame: rows fiber a, perpendicular b, normal n")
        reg.declare("volume_rate", "node", (), "mm^3/s", s,
                    "d/dt ∫ N_a dv over the last coupling step (flow source)")
        reg.declare("strain_fiber", "element", (), "1", s, "Log strain along the fiber, ln|F a0|")
        reg.declare("strain_perpendicular", "element", (), "1", s,
                    "Log strain along the in-plane perpendicular, ln|F b0|")
        reg.declare("strain_shear", "element", (), "rad", s,
                    "In-plane shear angle: π/2 − angle(F a0, F b0)")
        reg.declare("strain_thickness", "element", (), "1", s,
                    "Log thickness strain ln λ3, λ3 = 1/|F⁻ᵀ n0|")
        reg.declare("stress", "element", (3, 3), "MPa", s, "Cauchy (effective) stress")
        reg.declare("tangent_modulus", "element", (3,), "MPa", s,
                    "Current tangent stiffness along the material axes a, b, n (the "
                    "drained stiffness a fixed-stress coupling needs)")
        reg.declare("contact_pressure", "node", (), "MPa", s, "Tool contact pressure")
        reg.declare("contact_shear", "node", (3,), "MPa", s, "Tool tangential traction")

    def _masses(self):
        self.m_node = self._lump(self.rho)
        self.m_phys = self._lump(self.rho_phys)

    def _lump(self, rho):
        """Lumped nodal masses: an eighth of each element's mass per corner."""
        return np.bincount(self.mesh.cells.ravel(), np.repeat(rho * self.vol0 / 8.0, 8),
                           minlength=self.mesh.n_nodes)

    def _setup_tools(self, mesh, hist):
        nt = len(self.tools)
        p0 = np.zeros((nt, 3))
        nrm = np.zeros((nt, 3))
        mode = np.zeros(nt, dtype=np.int64)
        th = -np.ones(nt, dtype=np.int64)
        thk = np.zeros(nt, dtype=np.int64)
        mass = np.ones(nt)
        fh = np.zeros(nt, dtype=np.int64)
        mu = np.zeros(nt)
        tau = np.full(nt, np.inf)
        ktr = np.ones(nt)
        pr_node, pr_tool, pr_area, pr_elem, pr_dir = [], [], [], [], []
        frames = mesh.frames
        for T, tool in enumerate(self.tools):
            p, n = self._tool_plane(mesh, tool)
            if tool["displacement"] is not None:
                p = p - evaluate_history(tool["displacement"], 0.0)   # d(0) added in kernel
            p0[T], nrm[T] = p, n
            if tool["force"] is not None:
                mode[T] = 1
                mass[T] = tool["mass"]
                fh[T] = hist.add(tool["force"])
            elif tool["velocity"] is not None:
                th[T], thk[T] = hist.add(tool["velocity"]), 1
            elif tool["displacement"] is not None:
                th[T], thk[T] = hist.add(tool["displacement"]), 0
            fr = make_friction(tool["friction"])
            mu[T], tau[T], ktr[T] = fr.coefficient, fr.tau_max, fr.stiffness_ratio
            region = self._tool_region(tool)
            quads = mesh.region_faces(region)
            area = nodal_areas(mesh.points, quads, mesh.n_nodes)
            nodes = np.flatnonzero(area > 0)
            # the element under each node: the element owning one of its quads
            owner = np.zeros(mesh.n_nodes, dtype=np.int64)
            owner[quads.ravel()] = np.repeat(self._quad_owners(mesh, quads), 4)
            for i in nodes:
                e = owner[i]
                pr_node.append(i)
                pr_tool.append(T)
                pr_area.append(area[i])
                pr_elem.append(e)
                pr_dir.append(int(np.argmax(np.abs(frames[e] @ n))))
        i64 = np.int64
        npairs = len(pr_node)
        kfac = np.full(npairs, float(self.params["contact"]["penalty"]))
        self.ct = (np.asarray(pr_node, i64), np.asarray(pr_tool, i64),
                   np.asarray(pr_area, float), np.asarray(pr_elem, i64), np.asarray(pr_dir, i64),
                   kfac, np.zeros(npairs), np.zeros((npairs, 3)), np.zeros(npairs),
                   np.zeros((npairs, 3)), np.zeros(npairs), np.zeros(npairs), np.zeros(2))
        self.tools_arr = (p0, nrm, mode, th, thk, mass, np.zeros(nt), np.zeros(nt), mu, tau,
                          ktr, fh, np.zeros((nt, 3)))

    @staticmethod
    def _quad_owners(mesh, quads):
        """Element of each boundary quad (matched on its sorted node ids)."""
        faces = np.sort(mesh.cells[:, hexgeom.FACES].reshape(-1, 4), axis=1)
        keys = np.concatenate([np.sort(quads, axis=1), faces])
        _, inv = np.unique(keys, axis=0, return_inverse=True)
        inv = inv.ravel()
        owner_of = np.empty(inv.max() + 1, dtype=np.int64)
        owner_of[inv[len(quads):]] = np.repeat(np.arange(mesh.n_elements), 6)
        return owner_of[inv[:len(quads)]]

    def _preload(self, mesh):
        """Move touching tools into the stack so the pre-strained stack starts in equilibrium.

        A stack at φ0 > φ_ref carries p(φ0) at t = 0 (DESIGN §2.2); each tool whose plane
        touches the surface gets the penetration that makes its penalty force balance the
        internal force of its nodes.
        """
        pr_node, pr_tool, pr_area, pr_elem, pr_dir, _, pr_k = self.ct[:7]
        pr_k = self.ct[11]
        p0, nrm = self.tools_arr[0], self.tools_arr[1]
        size = np.ptp(self.X, axis=0).max()
        self.preload = np.zeros(len(self.tools))
        for T in range(len(self.tools)):
            sel = pr_tool == T
            if not np.any(sel):
                continue
            nodes = pr_node[sel]
            gap = (self.X[nodes] - p0[T]) @ nrm[T]
            if gap.min() > 1e-9 * size:
                continue
            k = pr_k[sel]
            fn = self.fint[nodes] @ nrm[T]          # internal force the tool must balance
            pen = fn / (k * pr_area[sel])
            pen = pen[np.isfinite(pen)]
            if pen.size and np.median(pen) > 0:
                self.preload[T] = float(np.median(pen))
                p0[T] += self.preload[T] * nrm[T]

    def jac_check(self):
        bad = np.flatnonzero(~(self.jac > 0))
        if bad.size:
            e = int(bad[0])
            raise RunError(f"forming: element {e} is inverted (J = {self.jac[e]:.3g}) at t = "
                           f"{self.t:g} s", {"element": e, "t": self.t})

    @contextlib.contextmanager
    def _threads(self):
        """numba threads for the element kernel: all of them for large meshes with
        ``parallel = true``, one otherwise (a launch costs more than a small step)."""
        threads = numba.get_num_threads()
        one = (not self.params["parallel"]
               or self.mesh.n_elements < ex.PARALLEL_MIN_ELEMENTS)
        if one:
            numba.set_num_threads(1)
        try:
            yield
        finally:
            if one:
                numba.set_num_threads(threads)

    def _forces(self, t):
        with self._threads():
            self._compute_forces(t)

    def _compute_forces(self, t):
        ex.compute_forces(t, 0.0, False, self.params["parallel"], self.x, self.vhalf,
                          self.m_node, self.el, self.ct, self.tools_arr, self.hist, self.fint,
                          self.fcon, self.omega2, self.omega2_pairs, self.tool_pos,
                          self.tool_vel)

    # -- mass scaling -----------------------------------------------------------------
    def _dt_elements(self):
        with np.errstate(divide="ignore"):
            return 2.0 / np.sqrt(self.omega2)

    def _update_mass_scaling(self):
        ms = self.params["mass_scaling"]
        if ms["type"] == "none":
            return
        sf = self.params["safety_factor"]
        # ω² budget of the target step; with contact, half for elements, half for springs
        budget = (2.0 * sf / ms["target_dt"]) ** 2
        pairs = self.ct[0]
        share = 0.5 * budget if len(pairs) else budget
        if ms["type"] == "uniform":
            fac = np.full(self.mesh.n_elements, max(1.0, self.omega2.max() / share))
        else:
            fac = np.maximum(1.0, self.omega2 / share)
        for _ in range(5):
            if not len(pairs):
                break
            m_new = self._lump(self.rho * fac)
            om2c = self.omega2_pairs * self.m_node[pairs] / m_new[pairs]
            ratio = om2c.max() / share
            if ratio <= 1.0 + 1e-12:
                break
            if ms["type"] == "uniform":
                fac *= ratio
            else:   # the elements around the offending surface nodes
                bad = np.unique(pairs[om2c > share])
                around = np.isin(self.mesh.cells, bad).any(axis=1)
                fac[around] *= np.maximum(1.0, om2c.max() / share)
        if np.all(fac <= 1.0 + 1e-12):
            return
        m_old = self.m_node.copy()
        self.rho *= fac
        self.omega2 /= fac
        self._masses()
        dm = self.m_node - m_old
        # adding mass at the current velocity adds kinetic energy: counted as artificial work
        self.st[ex.S_WMS] += 0.5 * np.sum(dm[:, None] * self.vhalf ** 2)
        self.added_mass = float(self.m_node.sum() - self.m_phys.sum())
        self.omega2_pairs *= m_old[self.ct[0]] / self.m_node[self.ct[0]]

    # -- stepping -------------------------------------------------------------------
    def _external(self):
        f = np.zeros((self.mesh.n_nodes, 3))
        if self.registry.has("gravity"):
            g = self.registry.get("gravity")
            if g is not None:
                f += self.m_phys[:, None] * np.asarray(g)[None, :]
        if self.registry.has("external_force"):
            fe = self.registry.get("external_force")
            if fe is not None:
                f += fe
        return f

    def _update_penalty(self, t0=0.0, t1=0.0, start=False):
        """Penalty per area of every contact node for the coupling step [t0, t1]: from
        its current value to factor K_d / L_d of the element under it (see
        :func:`wcm_forming.explicit.contact_forces`)."""
        e, d, kfac, k, k0, k1, ct_t = (self.ct[3], self.ct[4], self.ct[5], self.ct[6],
                                       self.ct[10], self.ct[11], self.ct[12])
        target = kfac * self.kdir[e, d] * np.sqrt(2.0 * self.gdir[e, d])
        k0[:] = target if start else k
        k1[:] = target
        ct_t[:] = t0, t1

    def _update_hourglass(self):
        """Hourglass stiffness k_i = c_hg K_i V0 Σ|B̄|², frozen for the next coupling step.

        K_1, K_2: the membrane law's small-strain moduli (constant: the udncf fiber
        tangent jumps 2000× between tension and compression, and a hourglass stiffness
        following it pumps energy into the mesh); K_3: the current thickness tangent
        (compaction stiffening, smooth), updated between coupling steps.
        """
        bsq, vol = self.el[5], self.el[2]
        c = self.params["hourglass"]["stiffness"]
        k = self.hg_moduli.copy()
        k[:, 2] = np.maximum(k[:, 2], self.kdir[:, 2])
        self.work[:, 39:42] = c * (vol * bsq)[:, None] * k

    def _begin_step(self, t, dt):
        """Hourglass and penalty stiffnesses of [t, t + dt], forces and step bounds."""
        self.t = t
        self._update_hourglass()
        self._update_penalty(t, t + dt)
        self._forces(t)

    def advance(self, t, dt):
        if self.implicit is not None:   # quasi-static load steps (wcm_forming.implicit)
            self.implicit.advance(t, dt, self.begin_implicit_step(t, dt))
            self.finish_implicit_step(t, dt)
            return
        self._begin_step(t, dt)
        self._update_mass_scaling()
        self.fext = self._external()
        p = self.params
        ctrl = np.array([p["safety_factor"], p["time_step"] or 0.0, p["damping"],
                         p["energy_tolerance"], 1e-12 * max(dt, 1e-300),
                         1.0 if p["parallel"] else 0.0])
        out_int = np.zeros(1, dtype=np.int64)
        steps0 = self.st[ex.S_STEPS]
        with self._threads():
            status, t_new = ex.run_explicit(
                t, t + dt, p["max_steps_per_coupling_step"], ctrl, self.X, self.x, self.vhalf,
                self.m_node, self.fext, self.el, self.ct, self.tools_arr, self.hist, self.bc,
                self.fint, self.fcon, self.omega2, self.omega2_pairs, self.tool_pos,
                self.tool_vel, self.st, out_int)
        nsteps = int(self.st[ex.S_STEPS] - steps0)
        diag = {"t": t_new, "explicit_steps": nsteps, "dt": self.st[ex.S_DT],
                "dt_stable": self.st[ex.S_DT_CRIT], "safety_factor": p["safety_factor"]}
        if status == ex.INVERTED:
            e = int(out_int[0])
            raise RunError(f"forming: element {e} inverted (J = {self.jac[e]:.3g}) at t = "
                           f"{t_new:.6g} s after {nsteps} explicit steps", {**diag, "element": e})
        if status == ex.NONFINITE:
            raise RunError(f"forming: non-finite values at t = {t_new:.6g} s (the explicit "
                           "integration blew up)", diag)
        if status == ex.UNSTABLE:
            raise RunError(
                f"forming: explicit integration unstable at t = {t_new:.6g} s: the energy "
                f"balance error exceeds {p['energy_tolerance']:g} of the largest energy. Step "
                f"{self.st[ex.S_DT]:.4g} s vs stable limit {self.st[ex.S_DT_CRIT]:.4g} s "
                f"(safety_factor = {p['safety_factor']:g}"
                + (f", fixed time_step = {p['time_step']:g} s" if p["time_step"] else "")
                + "); lower the step or the safety factor", diag)
        if status == ex.MAX_STEPS:
            raise RunError(f"forming: more than {p['max_steps_per_coupling_step']} explicit "
                           f"steps in one coupling step at t = {t_new:.6g} s (stable step "
                           f"{self.st[ex.S_DT_CRIT]:.3g} s); use mass scaling or a shorter "
                           "coupling step", diag)
        self.t = t + dt
        self.n_steps_total += nsteps
        self._end_step(dt)

    # -- the implicit step as building blocks of a monolithic coupling --------------------
    def begin_implicit_step(self, t, dt):
        """Freeze the hourglass and penalty stiffnesses for [t, t + dt] and return the
        external force (n, 3) at the step end; then use ``self.implicit`` (begin,
        evaluate, tangent, accept) and :meth:`finish_implicit_step`."""
        if self.implicit is None:
            raise RunError("forming: a monolithic coupling needs forming.integrator = "
                           "\"implicit\"", {})
        self._begin_step(t, dt)
        # the implicit contact uses the penalty at the step end throughout the step
        self.ct[6][:] = self.ct[11]
        return self._external()

    def publish_iterate(self, x, dt):
        """Publish the fields of positions x (a Newton iterate of the step of length dt,
        after evaluate(x)); the volume rate is the change since the step start over dt."""
        self.x[:] = x
        self.volume_rate = (self._nodal_volumes(self.x) - self.volumes_prev) / dt
        self._publish()

    # -- wcm_core.protocols.ImplicitSkeleton --------------------------------------------
    @property
    def integrator(self):
        """``"explicit"`` or ``"implicit"`` (``forming.integrator``)."""
        return self.params["integrator"]

    @property
    def free_dofs(self):
        """Boolean mask (3n,) of the components not prescribed."""
        return self.implicit.free

    def begin_coupled_step(self, t, dt):
        """Start a coupled Newton step [t, t + dt]; returns the external force at its end."""
        fext = self.begin_implicit_step(t, dt)
        self.implicit.begin(t, dt, fext)
        return fext

    def initial_guess(self):
        """Positions (n, 3) to start Newton from."""
        return self.implicit.guess()

    def residual(self, x):
        """Out-of-balance force (3n,) at x and whether every element is valid."""
        r, ok = self.implicit.evaluate(x)
        return r.ravel(), ok

    def tangent(self, x):
        """Tangent stiffness (3n × 3n CSR) at x (after :meth:`residual`)."""
        return self.implicit.tangent(x)

    def reference_force(self, r):
        """Force scale of the residual r (n, 3)."""
        return self.implicit.reference_force(np.asarray(r).reshape(-1, 3))

    def tool_normals(self):
        """Unit normals (n_tools, 3), from each tool into the stack."""
        return self.tools_arr[1].copy()

    def tool_travel(self):
        """Travel (k,) of the force-controlled tools along their normals."""
        return self.implicit.s.copy()

    def set_tool_travel(self, s):
        """Set the travel of the force-controlled tools."""
        self.implicit.s = np.array(s, dtype=float)

    def set_tool_fluid_force(self, force):
        """Resin part (n_tools, 3) of the force each tool exerts on the stack."""
        self.implicit.tool_fluid = np.array(force, dtype=float)

    def tool_residual(self):
        """Equilibrium residual (k,) of the force-controlled tools."""
        return self.implicit.tool_residual()

    def tool_blocks(self):
        """(K_us, K_su, K_ss) couplings of the tool travels with the positions."""
        return self.implicit.tool_blocks()

    def accept_coupled_step(self, t, dt, x, load, iterations, residual):
        """Accept x (balanced with the coupling's nodal ``load``) as the step end."""
        it = self.implicit
        if load is not None:
            it.fload = it.fload + np.asarray(load).reshape(-1, 3)
        it.accept(x)
        it.stats["newton_iterations"] += iterations
        it.stats["max_iterations"] = max(it.stats["max_iterations"], iterations)
        it.step_stats = {"newton_iterations": iterations, "load_steps": 1, "cutbacks": 0,
                         "residual": float(residual)}
        self.finish_implicit_step(t, dt)

    def finish_implicit_step(self, t, dt):
        self.jac_check()
        self.t = t + dt
        self._end_step(dt)

    def _end_step(self, dt):
        vols = self._nodal_volumes(self.x)
        self.volume_rate = (vols - self.volumes_prev) / dt
        self.volumes_prev = vols
        self._publish()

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

    def deformation_gradients(self):
        return np.einsum("mai,maj->mij", self.x[self.mesh.cells], self.bbar)

    def _publish(self):
        reg, s = self.registry, self.section
        F = self.deformation_gradients()
        fr = self.mesh.frames
        a = np.einsum("mij,mj->mi", F, fr[:, 0])
        b = np.einsum("mij,mj->mi", F, fr[:, 1])
        cof = np.linalg.det(F)[:, None, None] * np.linalg.inv(F).transpose(0, 2, 1)
        nvec = np.einsum("mij,mj->mi", cof, fr[:, 2])
        la, lb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
        J = np.linalg.det(F)
        lam3 = J / np.linalg.norm(nvec, axis=1)
        an = a / la[:, None]
        nn = nvec / np.linalg.norm(nvec, axis=1)[:, None]
        frame = np.stack([an, np.cross(nn, an), nn], axis=1)
        cosg = np.einsum("mi,mi->m", a, b) / (la * lb)
        vols = self.vol_e
        reg.publish("coordinates", self.x.copy(), s)
        reg.publish("displacement", self.x - self.X, s)
        reg.publish("velocity", self.vhalf.copy(), s)
        reg.publish("fiber_volume_content", self.phi0 * self.vol0 / vols, s)
        reg.publish("material_frame", frame, s)
        reg.publish("volume_rate", self.volume_rate.copy(), s)
        reg.publish("strain_fiber", np.log(la), s)
        reg.publish("strain_perpendicular", np.log(lb), s)
        reg.publish("strain_shear", np.pi / 2 - np.arccos(np.clip(cosg, -1, 1)), s)
        reg.publish("strain_thickness", np.log(lam3), s)
        reg.publish("stress", self.sig.copy(), s)
        reg.publish("tangent_modulus", self.kdir.copy(), s)
        pr_node, pr_area = self.ct[0], self.ct[2]
        pres = np.zeros(self.mesh.n_nodes)
        shear = np.zeros((self.mesh.n_nodes, 3))
        np.add.at(pres, pr_node, self.ct[8])
        nrm = self.tools_arr[1][self.ct[1]]
        tt = self.ct[9] / pr_area[:, None] - self.ct[8][:, None] * nrm
        np.add.at(shear, pr_node, tt)
        reg.publish("contact_pressure", pres, s)
        reg.publish("contact_shear", shear, s)

    # -- snapshot / restore ------------------------------------------------------------
    def _state_arrays(self):
        return [self.x, self.vhalf, self.fint, self.fcon, self.omega2, self.omega2_pairs,
                self.st, self.rho, self.m_node, self.sig, self.ehg, self.kdir, self.jac,
                self.fe, self.work, *self.ct[6:], self.tools_arr[6], self.tools_arr[7],
                self.tools_arr[12], self.tool_pos, self.tool_vel, self.volumes_prev,
                self.volume_rate]

    def snapshot(self):
        s = {"t": self.t, "arrays": [a.copy() for a in self._state_arrays()],
             "n_steps_total": self.n_steps_total, "added_mass": self.added_mass,
             "m_phys": self.m_phys.copy()}
        if self.implicit is not None:
            s["implicit"] = self.implicit.snapshot()
        return s

    def restore(self, state):
        self.t = state["t"]
        for a, b in zip(self._state_arrays(), state["arrays"]):
            a[...] = b
        self.n_steps_total = state["n_steps_total"]
        self.added_mass = state["added_mass"]
        if self.implicit is not None:
            self.implicit.restore(state["implicit"])
        self._nodal_volumes(self.x)
        self._publish()

    # -- reports ----------------------------------------------------------------------
    def energies(self):
        st = self.st
        ehg = float(self.ehg.sum())
        return {"kinetic": st[ex.S_KE], "internal": st[ex.S_WINT] - ehg, "hourglass": ehg,
                "contact": st[ex.S_ECON], "damping": st[ex.S_EDAMP],
                "external_work": st[ex.S_WEXT], "mass_scaling_work": st[ex.S_WMS]}

    def energy_balance_error(self):
        e = self.energies()
        bal = float(ex.energy_balance(self.st))
        ref = max(abs(e["external_work"]), 1e-300)
        return bal, bal / ref

    def diagnostics(self):
        d = {f"energy_{k}": v for k, v in self.energies().items()}
        bal, rel = self.energy_balance_error()
        d["energy_balance"] = bal
        d["dt"] = self.st[ex.S_DT]
        if self.implicit is None:
            d["dt_stable"] = self.st[ex.S_DT_CRIT]
            d["explicit_steps"] = float(self.st[ex.S_STEPS])
            d["added_mass"] = self.added_mass
        else:
            s = self.implicit.step_stats
            d["newton_iterations"] = float(s["newton_iterations"])
            d["newton_residual"] = float(s["residual"])
            d["load_steps"] = float(s["load_steps"])
            d["cutbacks"] = float(s["cutbacks"])
        # fiber volume over current volume: the mean φ the compaction law sees
        d["fiber_volume_content_mean"] = float(
            (self.phi0 * self.vol0).sum() / self.vol_e.sum())
        for T, tool in enumerate(self.tools):
            f = self.tools_arr[12][T]
            nme = tool["name"]
            d[f"{nme}.force_x"], d[f"{nme}.force_y"], d[f"{nme}.force_z"] = f
            d[f"{nme}.force_normal"] = float(f @ self.tools_arr[1][T])
            # along the normal, from the t = 0 (pre-loaded) plane; > 0 when pressing
            d[f"{nme}.displacement"] = float((self.tool_pos[T] - self.tools_arr[0][T])
                                             @ self.tools_arr[1][T])
        return d

    def summary(self):
        e = self.energies()
        bal, rel = self.energy_balance_error()
        ke, ie = e["kinetic"], e["internal"]
        if self.implicit is not None:
            return {
                "integrator": "implicit",
                "element": "hex8, one-point integration, Flanagan-Belytschko hourglass "
                           "control",
                **self.implicit.summary(),
                "dt_min": float(self.st[ex.S_DT_MIN]) if np.isfinite(self.st[ex.S_DT_MIN])
                else None,
                "dt_max": float(self.st[ex.S_DT_MAX]),
                "energies": e,
                "energy_balance_error": bal,
                "energy_balance_error_relative": rel,
                "tool_preload_penetration": {t["name"]: float(self.preload[T])
                                             for T, t in enumerate(self.tools)},
            }
        return {
            "integrator": "explicit",
            "element": "hex8, one-point integration, Flanagan-Belytschko hourglass control",
            "explicit_steps": int(self.st[ex.S_STEPS]),
            "dt_min": float(self.st[ex.S_DT_MIN]) if np.isfinite(self.st[ex.S_DT_MIN]) else None,
            "dt_max": float(self.st[ex.S_DT_MAX]),
            "dt_stable_last": float(self.st[ex.S_DT_CRIT]),
            "energies": e,
            "energy_balance_error": bal,
            "energy_balance_error_relative": rel,
            "kinetic_internal_ratio": ke / ie if ie > 0 else None,
            "added_mass": self.added_mass,
            "added_mass_ratio": self.added_mass / float(self.m_phys.sum()),
            "physical_mass": float(self.m_phys.sum()),
            "tool_preload_penetration": {t["name"]: float(self.preload[T])
                                         for T, t in enumerate(self.tools)},
        }
