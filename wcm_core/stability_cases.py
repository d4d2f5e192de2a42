"""The cases and the schemes of the stability matrix, as edits of a scene dict.

A *case* is a stiff or extreme variation of a scene (permeability × 1e-4, a coupling step
of 1 s, ...): a function that takes a deep copy of the scene dict and edits it, or raises
:class:`NotApplicable` with the reason when the scene lacks the ingredient (no tool to
close, no applied force, no friction). A *scheme* is a label of
:mod:`wcm_core.study_schemes` (the labels and ``[coupling]`` tables ``wcm study`` uses);
the hidden reference of an explicit-integrator scene also switches the forming integrator
to implicit. :mod:`wcm_core.stability` runs every case with every scheme.
"""

from __future__ import annotations

import copy

from .study_schemes import ALL_SCHEMES, TITLES, canonical, coupling_for

# Defaults of the "exponential" permeability law (wcm_flow), used to scale it.
_EXP_DEFAULTS = {"A1": 0.0278, "B1": 14.28, "A2": 0.008, "B2": 14.28, "A3": 0.00015,
                 "B3": 12.0}
_EXPLICIT_ONLY = ("damping", "mass_scaling", "subcycles", "explicit")


class NotApplicable(Exception):
    """The scene lacks what a case varies (the message says what)."""


def _flow(sc):
    if "flow" not in sc:
        raise NotApplicable("the scene has no [flow] section")
    return sc["flow"]


def _permeability(sc):
    """The permeability law table (a string law name becomes a table)."""
    fl = _flow(sc)
    k = fl.get("permeability", "exponential")
    if isinstance(k, str):
        k = {"law": k}
    fl["permeability"] = k
    return k


def scale_permeability(factor):
    def case(sc):
        k = _permeability(sc)
        if k["law"] == "constant":
            for key in ("K1", "K2", "K3"):
                if key in k:
                    k[key] *= factor
        elif k["law"] == "exponential":
            for key in ("A1", "A2", "A3"):
                k[key] = k.get(key, _EXP_DEFAULTS[key]) * factor
        else:
            raise NotApplicable(f"flow.permeability law '{k['law']}' has no prefactor to scale")
        return sc
    return case


def scale_viscosity(factor):
    def case(sc):
        fl = _flow(sc)
        if "viscosity" not in fl:
            raise NotApplicable("flow.viscosity is not set")
        fl["viscosity"] *= factor
        return sc
    return case


def anisotropy(ratio):
    """K1/K3 = ratio (through-thickness permeability ratio × smaller than along the fibers)."""
    def case(sc):
        k = _permeability(sc)
        if k["law"] == "constant":
            k["K3"] = k["K1"] / ratio
        elif k["law"] == "exponential":
            k["A3"] = k.get("A1", _EXP_DEFAULTS["A1"]) / ratio
            k["B3"] = k.get("B1", _EXP_DEFAULTS["B1"])
        else:
            raise NotApplicable(f"flow.permeability law '{k['law']}' has no K1/K3 to set")
        return sc
    return case


def _moving_tools(sc):
    tools = [t for t in sc.get("tools", []) if any(abs(v) > 0 for v in t.get("velocity", []))]
    if not tools or any(not isinstance(v, (int, float)) for t in tools for v in t["velocity"]):
        raise NotApplicable("no tool with a constant closing velocity")
    return tools


def _n_steps(sc):
    return max(1, round(sc["time"]["end"] / sc["time"]["step"]))


def closing_speed(speed):
    """Closing speed |v| = speed mm/s over the same travel in the same number of steps."""
    def case(sc):
        tools = _moving_tools(sc)
        v0 = max(abs(v) for t in tools for v in t["velocity"])
        f = speed / v0
        for t in tools:
            t["velocity"] = [v * f for v in t["velocity"]]
        sc["time"]["end"] /= f
        sc["time"]["step"] /= f
        return sc
    return case


def _thickness(sc):
    pl = sc.get("mesh", {}).get("plies")
    if not isinstance(pl, dict) or "count" not in pl or "thickness" not in pl:
        raise NotApplicable("mesh.plies is not a uniform {count, thickness} stack")
    return pl["count"] * pl["thickness"], pl


def compaction_to(phi):
    """Close the tools until the fiber volume content reaches phi (same number of steps)."""
    def case(sc):
        tools = _moving_tools(sc)
        h0, _ = _thickness(sc)
        phi0 = sc.get("preform", {}).get("fiber_volume_content", 0.5)
        if phi <= phi0:
            raise NotApplicable(f"the stack starts at φ = {phi0} ≥ {phi}")
        v = max(abs(v) for t in tools for v in t["velocity"])
        n = _n_steps(sc)
        sc["time"]["end"] = h0 * (1.0 - phi0 / phi) / v
        sc["time"]["step"] = sc["time"]["end"] / n
        return sc
    return case


def tau_max(value):
    def case(sc):
        fr = [t["friction"] for t in sc.get("tools", []) if isinstance(t.get("friction"), dict)]
        if not fr:
            raise NotApplicable("no tool with a friction law")
        for f in fr:
            f["tau_max"] = value
        return sc
    return case


def aspect_ratio(ratio):
    """In-plane element size = ratio × element thickness (coarser in x and y)."""
    def case(sc):
        h0, pl = _thickness(sc)
        dz = pl["thickness"] / pl.get("elements_through", 1)
        m = sc["mesh"]
        if "size" not in m or "elements" not in m:
            raise NotApplicable("the mesh is not a generated box (mesh.size, mesh.elements)")
        n = [max(1, round(L / (ratio * dz))) for L in m["size"]]
        got = max(L / k for L, k in zip(m["size"], n)) / dz
        if got < ratio / 2:
            raise NotApplicable(f"the stack is {max(m['size'])} mm wide: elements of "
                                f"{ratio} × {dz:g} mm do not fit")
        m["elements"] = n
        return sc
    return case


def coupling_step(dt, min_steps=20):
    """Coupling step dt; the end time is cut to min_steps steps when dt is short."""
    def case(sc):
        t = sc["time"]
        short = dt < t["step"]
        t["step"] = dt
        t["end"] = min(t["end"], min_steps * dt) if short else max(t["end"], 2 * dt)
        return sc
    return case


def partial_fill(sc):
    """Only the lower half (along the longest axis) filled: a front moves through the rest."""
    fl = _flow(sc)
    if fl.get("initial_fill") != ["all"]:
        raise NotApplicable("the stack is not saturated at t = 0 (its own front case)")
    h0, _ = _thickness(sc)
    m = sc["mesh"]
    if "size" not in m:
        raise NotApplicable("the mesh is not a generated box (mesh.size)")
    ext = list(m["size"][:2]) + [h0]
    ax = max(range(3), key=lambda i: ext[i])
    hi = [1e9] * 3
    hi[ax] = ext[ax] / 2
    m.setdefault("sets", {})["stability_wet"] = {"kind": "elements",
                                                "box": [-1e9, -1e9, -1e9] + hi}
    fl["initial_fill"] = ["stability_wet"]
    return sc


def scale_load(factor):
    def case(sc):
        forces = [b for b in sc.get("boundary", []) if "force" in b]
        if not forces:
            raise NotApplicable("no applied force (the scene is displacement driven: "
                                "see the closing-speed cases)")
        for b in forces:
            f = b["force"]
            if f and isinstance(f[0], (list, tuple)):
                b["force"] = [[r[0]] + [v * factor for v in r[1:]] for r in f]
            else:
                b["force"] = [v * factor for v in f]
        return sc
    return case


def base(sc):
    return sc


# (key, label, edit); the order of the matrix rows.
CASES = [
    ("base", "the scene as given", base),
    ("perm_1e-4", "permeability × 1e-4", scale_permeability(1e-4)),
    ("perm_1e+2", "permeability × 1e+2", scale_permeability(1e2)),
    ("visc_1e+2", "viscosity × 100", scale_viscosity(1e2)),
    ("visc_1e+4", "viscosity × 1e4", scale_viscosity(1e4)),
    ("phi_0.65", "compaction to φ = 0.65", compaction_to(0.65)),
    ("tau_0", "τ_max → 0 (1e-9 MPa)", tau_max(1e-9)),
    ("tau_0.1", "τ_max = 0.1 MPa", tau_max(0.1)),
    ("speed_1", "closing speed 1 mm/s", closing_speed(1.0)),
    ("speed_1e-3", "closing speed 0.001 mm/s", closing_speed(1e-3)),
    ("aspect_20", "element aspect ratio 20", aspect_ratio(20.0)),
    ("dt_1e-4", "coupling step 1e-4 s (20 steps)", coupling_step(1e-4)),
    ("dt_1", "coupling step 1 s", coupling_step(1.0)),
    ("aniso_1e4", "anisotropy K1/K3 = 1e4", anisotropy(1e4)),
    ("front", "partially filled, moving front", partial_fill),
    ("load_1e-5", "load × 1e-5", scale_load(1e-5)),
    ("load_1e+3", "load × 1e3", scale_load(1e3)),
]


def scheme_edit(label):
    """The edit that gives the scene the ``[coupling]`` table of scheme ``label``
    (:func:`wcm_core.study_schemes.coupling_for`, the same table ``wcm study`` runs)."""
    def scheme(sc):
        sc["coupling"] = coupling_for(label, sc.get("coupling"))
        return sc
    return scheme


def is_implicit(sc):
    return sc.get("forming", {}).get("integrator", "explicit") == "implicit"


def _reference(sc):
    """The monolithic scheme with the implicit integrator: the errors' reference when the
    scene's integrator is explicit (a hidden cell)."""
    sc = scheme_edit("monolithic")(sc)
    fo = sc.setdefault("forming", {})
    if not is_implicit(sc):
        for k in _EXPLICIT_ONLY:
            fo.pop(k, None)
        fo["integrator"] = "implicit"
    return sc


# The default columns, in order (any label of ALL_SCHEMES can be asked for). The monolithic
# column is the reference of the errors when the scene's integrator is implicit; with the
# explicit one it is refused (the coupled u–p Newton has no explicit form).
COLUMNS = ("weak", "strong-constant", "strong-aitken", "strong-iqn-ils", "strong-constant+fs",
           "strong-aitken+fs", "strong-iqn-ils+fs", "monolithic")
# (key, label, edit) of every scheme a matrix can have
SCHEMES = [(k, TITLES[k], scheme_edit(k)) for k in ALL_SCHEMES]
# Not a column: run where the scene's own integrator is explicit, as the reference.
REFERENCE_SCHEME = ("reference", "monolithic, implicit forming (reference)", _reference)


def cell_scene(scene, case, scheme):
    """A deep copy of scene with the case and the scheme applied (may raise NotApplicable)."""
    sc = copy.deepcopy(scene)
    sc = dict(CASE_BY_KEY[case][1](sc))
    sc = dict(SCHEME_BY_KEY[scheme if scheme == "reference" else canonical(scheme)][1](sc))
    sc.setdefault("output", {})
    sc["output"] = {**sc["output"], "vtu": False, "plots": False}
    sc["output"].pop("probes", None)
    return sc


CASE_BY_KEY = {k: (lab, f) for k, lab, f in CASES}
SCHEME_BY_KEY = {k: (lab, f) for k, lab, f in SCHEMES + [REFERENCE_SCHEME]}
