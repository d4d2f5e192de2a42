"""One run of a work–precision study: the scene variant, the run, its samples and error.

A study run is a dict *task* (scheme label, integrator, coupling step, refinement and the
varied scene); :func:`run_task` runs it in a worker process and returns a result row with
the wall and CPU time, the coupling iterations, the status (``converged``, ``diverged``,
``refused``) and, at the probe times, the node fields that the error is measured on.
Nothing here imports the physics packages at module level: the scene is run through
:class:`wcm_core.Simulation`, which finds forming, flow and the coupling schemes through
the plugin registry.

The scheme labels and their ``[coupling]`` tables are :mod:`wcm_core.study_schemes`
(shared with the stability matrix); the worker processes are
:mod:`wcm_core.study_pool`.
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

from .study_schemes import ALL_SCHEMES, coupling_for, expand_schemes, plain_copy

__all__ = ["ALL_SCHEMES", "coupling_for", "expand_schemes", "failed_row", "refine_mesh",
           "run_task", "variant"]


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


def variant(scene, label, integrator, step, refine, fine=False):
    """The scene of one run (output switched off); raises ``ValueError`` when refused."""
    s = plain_copy(scene)  # a plain dict, validated again by load_scene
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
            s["coupling"].setdefault("subiterations", {})["rtol"] = 1e-8
        if "forming" in s:
            s["forming"].setdefault("implicit", {})["rtol"] = 1e-10
    s["output"] = {"vtu": False, "plots": False}
    return s


def failed_row(task, status, diagnostic, wall_s=math.nan):
    """The row of a task that produced none: ``refused`` before the run, or a worker that
    ran over the time limit (``timeout``) or died (``error``, :mod:`wcm_core.study_pool`)."""
    row = {k: task[k] for k in ("scheme", "integrator", "step", "refinement")}
    row.update(error=math.nan, wall_s=wall_s, cpu_s=math.nan, iterations=math.nan,
               status=status, diagnostic=diagnostic, samples=[],
               role=task.get("role", "study"))
    return row


def run_task(task):
    """Run one study task; return its row (never raises for a failing run)."""
    from . import Simulation
    from .errors import RunError, WcmError
    from .scene import load_scene

    row = failed_row(task, "refused", "")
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
