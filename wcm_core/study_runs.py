"""One run of a work–precision study: the scene variant, the run, its samples and error.

A study run is a dict *task* (scheme label, integrator, coupling step, refinement and the
varied scene); :func:`run_task` runs it in a worker process and returns a result row with
the wall and CPU time, the coupling iterations, the status (``converged``, ``diverged``,
``refused``) and, at the probe times, the node fields that the error is measured on.
Nothing here imports the physics packages at module level: the scene is run through
:class:`wcm_core.Simulation`, which finds forming, flow and the coupling schemes through
the plugin registry.

Scheme labels: ``weak``, ``strong-constant``, ``strong-aitken``, ``strong-iqn-ils``, each
strong one with ``+fs`` for the fixed-stress split (factor 1), ``monolithic`` (backward
Euler) and ``monolithic-bdf2`` (``coupling.time_scheme = "bdf2"``).
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

ACCELERATORS = ("constant", "aitken", "iqn-ils")
ALL_SCHEMES = ("weak",) + tuple(f"strong-{a}{fs}" for a in ACCELERATORS
                                for fs in ("", "+fs")) + ("monolithic", "monolithic-bdf2")
# Keys a scheme table of the source scene may share with the varied one.
_SHARED = {"weak": (), "strong": ("pressure_stabilisation", "immersed", "on_divergence",
                                  "step"),
           "monolithic": ("pressure_stabilisation", "immersed", "newton", "step")}


def expand_schemes(names):
    """Scheme labels from the command line (``all`` expands to every scheme)."""
    out = []
    for n in names:
        for s in (ALL_SCHEMES if n == "all" else (n,)):
            if s not in ALL_SCHEMES:
                raise ValueError(f"unknown scheme {s!r}; choose from {', '.join(ALL_SCHEMES)}"
                                 f" or 'all'")
            if s not in out:
                out.append(s)
    return out


def coupling_for(label, base):
    """The ``[coupling]`` table of scheme ``label``, keeping the shared keys of ``base``."""
    kind = label.split("-")[0]
    keep = {k: copy.deepcopy(base[k]) for k in _SHARED[kind]
            if k in base and base.get("scheme") == kind and base[k] is not None}
    if kind == "weak":
        return {"scheme": "weak"}
    if "pressure_stabilisation" in base and "pressure_stabilisation" not in keep:
        keep["pressure_stabilisation"] = base["pressure_stabilisation"]
    if kind == "monolithic":
        if label.endswith("-bdf2"):
            keep["time_scheme"] = "bdf2"
        return {"scheme": "monolithic", **keep}
    acc = label[len("strong-"):]
    fs = acc.endswith("+fs")
    acc = acc.removesuffix("+fs")
    sub = copy.deepcopy(base.get("subiterations") or {}) if base.get("scheme") == "strong" \
        else {"max": 60, "rtol": 1e-6}
    sub = {k: v for k, v in sub.items() if v is not None}
    sub["relaxation"] = {"name": acc}
    if acc == "aitken":
        sub["relaxation"]["omega"] = 0.1
    sub.pop("fixed_stress", None)
    if fs:
        sub["fixed_stress"] = 1.0
    return {"scheme": "strong", "subiterations": sub, **keep}


def refine_mesh(mesh, factor):
    """The ``[mesh]`` table with every element count above 1 multiplied by ``factor``.

    A direction meshed with one element (the in-plane directions of a column) is
    uniform and stays one element. A mesh file cannot be refined (``ValueError``).
    """
    mesh = copy.deepcopy(mesh)
    if factor == 1:
        return mesh
    if mesh.get("file"):
        raise ValueError(f"a mesh file ({mesh['file']}) cannot be refined: use --refine 1")
    if mesh.get("elements") is None:
        raise ValueError("the mesh is given by element_size: refinement needs mesh.elements")
    mesh["elements"] = [n * factor if n > 1 else n for n in mesh["elements"]]
    plies = mesh.get("plies")
    if plies and plies.get("elements_through"):
        plies["elements_through"] *= factor
    elif plies and int(plies.get("count", 1)) > 1:
        plies["elements_through"] = factor
    return mesh


def _plain(v):
    """A deep copy without the ``None`` values (absent keys) of a validated scene."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items() if x is not None}
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return copy.deepcopy(v)


def variant(scene, label, integrator, step, refine, fine=False):
    """The scene of one run (output switched off); raises ``ValueError`` when refused."""
    s = _plain(scene)  # a plain dict, validated again by load_scene
    s["mesh"] = refine_mesh(s["mesh"], refine)
    s["time"]["step"] = step
    s["coupling"] = coupling_for(label, s["coupling"])
    if "forming" in s:
        s["forming"]["integrator"] = integrator
    if label.startswith("monolithic") and integrator != "implicit":
        raise ValueError('monolithic needs forming.integrator = "implicit" (the coupled u–p '
                         'Newton has no explicit form)')
    if fine:  # the reference run: tolerances two decades below the defaults
        if label.startswith("monolithic"):
            s["coupling"].setdefault("newton", {})["rtol"] = 1e-10
        else:
            s["coupling"]["subiterations"]["rtol"] = 1e-8
        if "forming" in s:
            s["forming"].setdefault("implicit", {})["rtol"] = 1e-10
    s["output"] = {"vtu": False, "plots": False}
    return s


def run_task(task):
    """Run one study task; return its row (never raises for a failing run)."""
    from . import Simulation
    from .errors import RunError, WcmError
    from .scene import load_scene

    row = {k: task[k] for k in ("scheme", "integrator", "step", "refinement")}
    row.update(error=math.nan, wall_s=math.nan, cpu_s=math.nan, iterations=math.nan,
               status="refused", diagnostic="", samples=[], role=task.get("role", "study"))
    try:
        scene = variant(task["scene"], task["scheme"], task["integrator"], task["step"],
                        task["refinement"], fine=task.get("role") == "reference")
    except ValueError as exc:
        row["diagnostic"] = str(exc)
        return row
    w0, c0 = time.perf_counter(), time.process_time()
    try:
        valid = load_scene(scene)
        valid.path = getattr(task["scene"], "path", None)  # relative mesh files
        sim = Simulation(valid)
    except WcmError as exc:
        row["diagnostic"] = str(exc).replace("\n", " ")
        return row
    points = np.asarray(sim.mesh.points, dtype=float).copy()
    times = sorted(task["times"])
    tol = 1e-9 * max(scene["time"]["end"], 1.0)
    try:
        while not sim.done:
            sim.step()
            while times and sim.t >= times[0] - tol:
                p = np.asarray(sim.registry.read("pressure"), dtype=float).copy()
                u = np.asarray(sim.registry.read("displacement"), dtype=float).copy()
                if not (np.all(np.isfinite(p)) and np.all(np.isfinite(u))):
                    raise RunError(f"non-finite pressure or displacement at t = {sim.t:g} s")
                # "t" the probe time (matches the fine run's), "t_run" when it was taken
                row["samples"].append({"t": times.pop(0), "t_run": sim.t, "p": p, "u": u})
        res = sim.finish()
        row["status"] = "converged" if res.summary["status"] == "completed" else "diverged"
        c = res.summary.get("coupling") or {}
        row["iterations"] = float(c.get("mean_iterations", math.nan))
        if row["status"] != "converged":
            row["diagnostic"] = f"run ended with status {res.summary['status']}"
    except Exception as exc:  # noqa: BLE001 - every failure of a run is a row
        row["status"] = "diverged"
        kind = "" if isinstance(exc, RunError) else f"{type(exc).__name__}: "
        row["diagnostic"] = (kind + str(exc)).replace("\n", " ")[:300]
        try:
            sim.close()
        except Exception:  # noqa: BLE001 - the run has failed already; keep its row
            pass
    row["wall_s"] = time.perf_counter() - w0
    row["cpu_s"] = time.process_time() - c0
    row["points"] = points
    return row
