"""The forming sections of a scene: their schema and the checks of their input.

``[forming]`` (:data:`SCHEMA`), ``[materials.NAME]`` (:data:`MATERIAL`), ``[[tools]]``
(:data:`TOOL`) and ``[[boundary]]`` (:data:`BOUNDARY`), with the checks that need
only the section (``check=`` of each schema) and :func:`scene_problems`, the checks
that need the mesh (regions, tool planes, contradictory boundary conditions).
"""

from __future__ import annotations

import numpy as np

from wcm_core.errors import SceneError
from wcm_core.plugins import compaction_laws, friction_laws, membrane_laws
from wcm_core.schema import Bool, Choice, Float, History, Int, Named, Region, Section, Str, Vector

from .contact import tool_plane, tool_region
from .law_kernels import make_laws, material_of_elements
from .ply_contact import PLIES
from .tool_shapes import shape_problems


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
    return problems + _shape_check(t, path)


_SHAPE_KEYS = {"plane": ("point",), "sphere": ("origin", "radius"),
               "cylinder": ("origin", "axis", "radius"), "mesh": ("mesh",),
               "die": ("origin", "axis", "radius", "edge_radius")}


def _shape_check(t, path):
    """The keys each tool kind needs, and those it does not use."""
    kind = t["kind"]
    problems = [(f"{path}.{k}", f"required for a kind = \"{kind}\" tool")
                for k in _SHAPE_KEYS[kind] if k != "point" and t[k] is None]
    used = set(_SHAPE_KEYS[kind]) | ({"origin"} if kind == "mesh" else set())
    for k in ("point", "origin", "axis", "radius", "edge_radius", "mesh", "search_distance"):
        if t[k] is not None and k not in used and not (k == "search_distance"
                                                        and kind == "mesh"):
            problems.append((f"{path}.{k}", f"not used by a kind = \"{kind}\" tool"))
    if t["inside"] and kind not in ("sphere", "cylinder"):
        problems.append((f"{path}.inside", "only for a sphere or cylinder"))
    if t["axis"] is not None and np.linalg.norm(t["axis"]) == 0:
        problems.append((f"{path}.axis", "the axis must not be zero"))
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
    "density": Float(1.8e-9, "Density of the dry fabric skeleton.", "t/mm^3", gt=0),
    "membrane": Named(membrane_laws, "udncf", "Membrane (in-plane, shear, fiber) law: "
                      "\"udncf\", \"udncf-hyperelastic\" (draping), \"linear-elastic\", "
                      "\"orthotropic-elastic\"."),
    "compaction": Named(compaction_laws, None, "Transverse compaction law: "
                        "\"kit-exponential\", \"power-law\", \"table\"; absent: none for the "
                        "elastic laws, kit-exponential with the UD-NCF values of "
                        "Table 1 of the KIT publication for udncf and udncf-hyperelastic."),
}, "A skeleton material.")

TOOL = Section({
    "name": Str(doc="Name of the tool (history columns forming.NAME.*)."),
    "kind": Choice(("plane", "sphere", "cylinder", "die", "mesh"), "plane", "Tool shape: "
                   "an analytic plane (point, normal), sphere (origin = centre, radius), "
                   "cylinder (origin on the axis, axis, radius), die opening (origin = "
                   "centre of the opening on the die face, axis = face normal towards the "
                   "stack, radius of the opening, edge_radius of its rounded edge) or a "
                   "triangle surface mesh (mesh = file, normals pointing from the tool to "
                   "the stack)."),
    "origin": Vector(3, None, "Sphere centre, a point of the cylinder's axis, or the "
                     "translation of a tool mesh, at t = 0.", "mm"),
    "axis": Vector(3, None, "Axis direction of a cylinder; normal of a die's face, from "
                   "the die towards the stack."),
    "radius": Float(None, "Radius of a sphere, cylinder or die opening.", "mm", gt=0),
    "edge_radius": Float(None, "Radius of the rounded edge of a die opening.", "mm", gt=0),
    "inside": Bool(False, "The stack is inside the sphere or cylinder (a die cavity); "
                   "false: outside (a punch)."),
    "mesh": Str(None, "Surface mesh file of a kind = \"mesh\" tool (any format meshio "
                "reads: .stl, .obj, .msh, .vtu, .inp; relative to the scene's folder)."),
    "search_distance": Float(None, "Search band of a mesh tool: its closest point is exact "
                             "within this distance of the surface, approximate up to about "
                             "a grid cell (the mean edge length) beyond, and a node farther "
                             "than that is out of contact (inside the tool: lost); default "
                             "half the mean edge length.", "mm", gt=0),
    "side": Region(None, "Stack surface (face region) the tool touches."),
    "region": Region(None, "Same as side: the region whose nodes may touch the tool."),
    "point": Vector(3, None, "A point of the plane at t = 0; absent: touching the surface.",
                    "mm"),
    "normal": Vector(3, None, "Plane normal pointing from the tool into the stack; absent: "
                     "opposite to the surface's outward normal. Shaped tools: the press "
                     "direction of a force-controlled tool and of the reported "
                     "force_normal."),
    "velocity": History(3, None, "Prescribed tool velocity.", "mm/s"),
    "displacement": History(3, None, "Prescribed tool displacement from its t = 0 position.",
                            "mm"),
    "force": History(1, None, "Press force along the normal (force control).", "N"),
    "mass": Float(None, "Mass of a force-controlled tool.", "t", gt=0),
    "friction": Named(friction_laws, "frictionless", "Friction law of the tool: \"coulomb\" "
                      "{coefficient, tau_max}, \"frictionless\", \"viscous\" (resin film) "
                      "or \"wet-dry\" (switched by the fill factor at the contact node)."),
}, "A rigid tool.", check=_tool_check)

BOUNDARY = Section({
    "region": Region(doc="Region (face, node set, element set) the condition applies to; "
                     "a held region's reaction is in history.csv as "
                     "forming.REGION.reaction_x|y|z (its prescribed components)."),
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
        "atol": Float(None, "Absolute part of the Newton tolerance; default (absent) "
                      "1e-3·rtol·F_max, F_max the largest F of the run's iterates so far "
                      "(scales with the load: docs/coupling.md, \"Scales, tolerances and "
                      "regime warnings\").", "N", ge=0),
        "max_iterations": Int(25, "Newton iterations per load step before a cut-back.",
                              ge=1),
        "line_search": Int(8, "Largest number of step halvings of the backtracking line "
                           "search.", ge=0),
        "solver": Choice(("auto", "direct", "superlu", "pardiso", "amg"), "auto",
                         "Newton correction: \"superlu\" (scipy's sparse LU; \"direct\" is "
                         "its old name), \"pardiso\" (MKL PARDISO, the optional extra "
                         "pip install wcm[pardiso]), \"amg\" (CG/GMRES preconditioned by "
                         "pyamg smoothed aggregation, hierarchy reused), or \"auto\": "
                         "direct up to direct_max_dofs unknowns (PARDISO when installed, "
                         "else SuperLU), AMG above (docs/performance.md)."),
        "direct_max_dofs": Int(None, "Largest system solved directly with solver = "
                               "\"auto\"; default the measured crossover: 4000 unknowns "
                               "with SuperLU, 6000 with PARDISO.", ge=1),
        "krylov_rtol": Float(1e-10, "Relative tolerance of the AMG-Krylov solve (inexact "
                             "Newton with looser tolerances was measured: 2-25x more "
                             "Newton iterations on the compaction stack).", "1", gt=0),
        "amg": Section({
            "strength": Choice(("symmetric", "evolution"), "symmetric", "Strength of "
                               "connection of the aggregation."),
            "theta": Float(0.0, "Drop tolerance of the symmetric strength (0: every "
                           "coupling is strong; measured best on thin plies).", "1", ge=0,
                           lt=1),
            "smoother": Choice(("gauss_seidel", "gauss_seidel_fb", "jacobi",
                                "line_gauss_seidel"),
                               "gauss_seidel", "Smoother: symmetric Gauss–Seidel sweeps "
                               "before and after, a forward sweep before and a backward "
                               "one after, two weighted Jacobi sweeps, or symmetric line "
                               "Gauss–Seidel on the finest level (lines of strongly "
                               "coupled unknowns, e.g. along the fibres: fewer CG "
                               "iterations on fine in-plane meshes, docs/performance.md)."),
            "max_coarse": Int(50, "Coarsest level size, in nodes (rigid-mode blocks).",
                              ge=1),
            "rebuild_factor": Float(1.5, "Rebuild the hierarchy when a solve needs more "
                                    "than this factor times the iterations of the first "
                                    "solve after the last rebuild.", "1", gt=1),
            "maxiter": Int(400, "Krylov iterations allowed per solve.", ge=1),
            "precision": Choice(("single", "double"), "single", "Arithmetic of the "
                                "hierarchy (the Krylov iteration is double): single moves "
                                "half the bytes per V-cycle, same iteration counts "
                                "measured."),
            "drop": Float(1e-3, "The hierarchy is built on the tangent without its "
                          "couplings below drop · √(|K_ii| |K_jj|) (their magnitude added "
                          "to the diagonal; the Krylov iteration keeps them): sparser "
                          "V-cycles, fewer iterations on the ply stacks (0: off).", "1",
                          ge=0, lt=1),
            "prolongator": Choice(("unsmoothed", "smoothed"), "unsmoothed", "Plain "
                                  "aggregation (the rigid modes on each aggregate) or "
                                  "smoothed aggregation (one Jacobi step on it): smoothing "
                                  "took 10x the set-up for the same iterations on the ply "
                                  "stacks."),
        }, "AMG preconditioner of the Newton correction (solver = \"amg\" or \"auto\" "
           "above the crossover)."),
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
                         "tangent / element length of the touching element, so a tool "
                         "sinks into the stack by about 1/penalty of the touching "
                         "element's compression (history NAME.penetration, summary "
                         "contact_compliance).", "1", gt=0),
        "augmented_iterations": Int(0, "Implicit integrator: Uzawa updates of an "
                                    "augmented-Lagrangian pressure per load step (p = λ − "
                                    "k g, λ ← p after each converged Newton) until the "
                                    "penetration is below augmented_tolerance; 0: plain "
                                    "penalty.", ge=0),
        "augmented_tolerance": Float(1e-4, "Penetration the augmented updates may leave, "
                                     "as a fraction of the touching elements' compression "
                                     "under the same pressure (plain penalty: 1/penalty).",
                                     "1", gt=0),
    }, "Penalty contact."),
    "plies": PLIES,
    "damping": Float(0.0, "Mass-proportional damping α (quasi-static runs).", "1/s", ge=0),
    "energy_tolerance": Float(0.5, "Stop when the energy balance error exceeds this fraction "
                              "of the largest energy (the signature of instability).", "1",
                              gt=0),
    "parallel": Bool(True, "Run the element kernels on the threads of [threads] count for "
                     "meshes at or above their size threshold (8000 elements explicit, 250 "
                     "for the implicit tangent); false: always one thread."),
    "max_steps_per_coupling_step": Int(20_000_000, "Explicit steps allowed per coupling "
                                       "step.", ge=1),
}, "Forming: solid mechanics of the fabric stack (explicit or quasi-static implicit).",
   check=_forming_check)


def scene_problems(materials, tools, boundary, mesh, base_dir=None):
    """Mesh-dependent checks of the forming input: ``[(key, message)]`` (``base_dir``:
    the scene's folder, for tool mesh files)."""
    problems = []
    try:
        make_laws(materials)
    except SceneError as exc:
        problems += exc.problems
    if not materials:
        problems.append(("materials", "forming needs at least one [materials.NAME]"))
    else:
        mat = material_of_elements(materials, mesh)
        if np.any(mat < 0):
            e = np.flatnonzero(mat < 0)
            problems.append(("materials", f"{e.size} element(s) have no material (first: "
                                          f"element {e[0]}); give a material with "
                                          f"region = \"all\" or cover every element"))
    size = np.ptp(mesh.points, axis=0).max()
    problems += shape_problems(tools, mesh, base_dir, size)[0]
    for i, tool in enumerate(tools):
        path = f"tools[{i}]"
        region = tool_region(tool)
        if not mesh.has_region(region):
            continue        # reported by the core's region check
        if len(mesh.region_faces(region)) == 0:
            problems.append((f"{path}.side", f"region '{region}' has no boundary faces "
                                             "for the tool to touch"))
            continue
        if tool["kind"] != "plane":
            continue        # shape_problems
        if tool["normal"] is None:
            q = mesh.points[mesh.region_faces(region)]
            mean = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1]).sum(axis=0)
            total = np.linalg.norm(np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1]),
                                   axis=1).sum()
            if np.linalg.norm(mean) < 0.5 * total:
                problems.append((f"{path}.normal", f"region '{region}' is not a flat side "
                                                   "of the stack: give the tool's normal"))
                continue
        p, n = tool_plane(mesh, tool)
        gap = (mesh.points - p) @ n
        if gap.min() < -1e-9 * size:
            problems.append((path, f"tool '{tool['name']}' is inside the stack at t = 0 "
                                   f"(penetration {-gap.min():.4g} mm at node "
                                   f"{int(np.argmin(gap))}); place its plane on or "
                                   f"outside the stack surface"))
    names = [t["name"] for t in tools]
    for name in {n for n in names if names.count(n) > 1}:
        problems.append(("tools", f"tool name '{name}' is used twice"))
    # holding a component twice is fine; moving it and anything else is contradictory
    held = {}
    for i, b in enumerate(boundary):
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
