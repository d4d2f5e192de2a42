"""Work–precision studies: error against run time at several resolutions.

Every verification case reports its error, its cost and its observed convergence order,
so that a method is judged by the error it buys per second. :func:`convergence_table`
computes the orders, :func:`write_study` writes the table (CSV) and a log–log plot (PNG)
of error vs resolution and vs run time. :func:`run_study` is ``wcm study``: a scene run
across schemes × integrators × steps × refinements in worker processes
(:mod:`wcm_core.study_schemes` maps a scheme label to its ``[coupling]`` table,
:mod:`wcm_core.study_runs` makes and runs each variant, :mod:`wcm_core.study_pool` the
worker processes, :mod:`wcm_core.study_error`
measures its error, :mod:`wcm_core.study_report` writes the outputs).

Examples
--------
>>> rows = [{"n": 10, "error": 1e-2, "time_s": 0.1}, {"n": 20, "error": 2.5e-3, "time_s": 0.3}]
>>> [round(r["order"], 3) if r["order"] else None for r in convergence_table(rows)]
[None, 2.0]
"""

from __future__ import annotations

import csv
import math
import os


def convergence_table(rows, size="n"):
    """Add the observed order p = log(e_i−1/e_i) / log(n_i/n_i−1) to each row (a copy)."""
    out = []
    for i, r in enumerate(rows):
        r = dict(r)
        r["order"] = None
        if i > 0:
            a, b = rows[i - 1], rows[i]
            if a["error"] > 0 and b["error"] > 0 and b[size] != a[size]:
                r["order"] = math.log(a["error"] / b["error"]) / math.log(b[size] / a[size])
        out.append(r)
    return out


def format_table(rows, columns=None):
    """A plain-text table for printing."""
    columns = columns or list(rows[0])
    head = " ".join(f"{c:>14s}" for c in columns)
    lines = [head]
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c)
            cells.append(f"{'-':>14s}" if v is None else
                         f"{v:14.4e}" if isinstance(v, float) else f"{v!s:>14s}")
        lines.append(" ".join(cells))
    return "\n".join(lines)


def write_study(path_stem, rows, title="", size="n"):
    """Write ``STEM.csv`` and ``STEM.png`` (error vs size and error vs run time)."""
    os.makedirs(os.path.dirname(os.path.abspath(path_stem)), exist_ok=True)
    cols = list(rows[0])
    with open(path_stem + ".csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, cols)
        w.writeheader()
        w.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    n = [r[size] for r in rows]
    e = [r["error"] for r in rows]
    t = [r["time_s"] for r in rows]
    ax[0].loglog(n, e, "o-")
    ax[0].set_xlabel(size)
    ax[0].set_ylabel("error")
    ax[1].loglog(t, e, "s-")
    ax[1].set_xlabel("run time [s]")
    ax[1].set_ylabel("error")
    for a in ax:
        a.grid(alpha=0.3, which="both")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path_stem + ".png", dpi=110)
    plt.close(fig)
    return path_stem + ".csv", path_stem + ".png"


DEFAULT_SCHEMES = ("weak", "strong-iqn-ils", "strong-iqn-ils+fs", "monolithic")


def run_study(scene, out_dir, schemes=None, integrators=None, steps=None, step_factors=None,
              refine=(1,), target=None, workers=2, reference=None, norm="max", fields=None,
              quick=False, progress=True, timeout=None):
    """Run a scene across schemes × integrators × coupling steps × refinements.

    Parameters
    ----------
    scene : dict
        A validated scene (:func:`wcm_core.scene.load_scene`) with forming and flow.
    out_dir : str
        Where ``study.csv``, ``orders.csv``, ``study.png`` and ``study.md`` go.
    schemes, integrators : list of str, optional
        Scheme labels (:data:`wcm_core.study_schemes.ALL_SCHEMES`, or ``"all"``) and forming
        integrators; default :data:`DEFAULT_SCHEMES` (``--quick``: weak and strong
        IQN-ILS) and the scene's integrator.
    steps, step_factors : list of float, optional
        Coupling steps [s], or factors of the scene's ``time.step`` (default 1, 0.5).
    refine : list of int
        Mesh refinement factors (element counts above 1 multiplied).
    target : float, optional
        Error the report's cheapest run must reach.
    workers : int
        Worker processes at a time, a fresh one per run (0: in this process, no time
        limit).
    reference : {"exact", "fine", None}
        ``exact``: the scene's ``study.reference`` (``terzaghi``, ``mandel``, ``squeeze``:
        :func:`wcm_core.study_exact.exact_reference`, a ``SceneError`` on
        ``study.reference`` when the scene is not that set-up); ``fine``: a fine run made
        by the study; None: the scene's choice (default fine).
    norm : {"max", "l2"}
    fields : list of str, optional
        ``pressure`` and/or ``displacement`` (default pressure for an exact reference,
        both against a fine run).
    quick, progress : bool
        Two schemes only (see ``schemes``); one line per finished run.
    timeout : float, optional
        Wall-clock limit of one run [s]; a run over it is killed, a ``timeout`` row.

    Returns
    -------
    dict
        ``rows`` (one per run), ``orders``, ``paths`` and ``cheapest``.
    """
    import time as _time

    from .study_error import error_fine
    from .study_exact import exact_reference
    from .study_pool import load_range
    from .study_report import cheapest, observed_orders, write_csv, write_markdown, write_plot
    from .study_runs import expand_schemes

    given = getattr(scene, "raw", None) or scene  # the sections the user wrote
    if "flow" not in given or not any(k in given for k in ("forming", "materials")):
        raise ValueError("a study needs a coupled scene: a skeleton ([forming]/[materials]) "
                         "and a [flow] section")
    named = (scene.get("study") or {}).get("reference", "fine")
    if reference == "exact" and named == "fine":
        raise ValueError("--reference exact: the scene names no exact reference "
                         "(set [study] reference = \"terzaghi\", \"mandel\" or \"squeeze\")")
    ref = "fine" if reference == "fine" else named
    exact = exact_reference(scene, ref, fields) if ref != "fine" else None
    fields = exact["fields"] if exact else (fields or ["pressure", "displacement"])
    schemes = expand_schemes(schemes or (("weak", "strong-iqn-ils") if quick
                                         else DEFAULT_SCHEMES))
    integrators = integrators or [scene["forming"]["integrator"]]
    dt0 = scene["time"]["step"]
    steps = sorted(steps or [dt0 * f for f in (step_factors or (1.0, 0.5))], reverse=True)
    refine = sorted(int(r) for r in refine)
    end = scene["time"]["end"]
    given_times = (scene.get("study") or {}).get("times")
    times = (sorted(t for t in given_times if t <= end * (1 + 1e-9)) if given_times
             else exact["times"] if exact else [end])
    tasks = [{"scheme": s, "integrator": i, "step": dt, "refinement": r}
             for s in schemes for i in integrators for dt in steps for r in refine]
    fine_levels = []
    if ref == "fine":
        rf = refine[-1] * (2 if len(refine) > 1 else 1)
        sf = steps[-1] / (2 if len(steps) > 1 else 1)
        fine_levels = [(sf, rf)]
        if len(refine) > 1 or len(steps) > 1:  # the next coarser level, for Richardson
            fine_levels.append((steps[-1] if len(steps) > 1 else sf,
                                refine[-1] if len(refine) > 1 else rf))
        fine_label = "monolithic"
        for k, (dt, r) in enumerate(fine_levels):
            tasks.append({"scheme": fine_label, "integrator": "implicit", "step": dt,
                          "refinement": r, "role": "reference" if k == 0 else "reference-2"})
    for t in tasks:
        t.update(scene=scene, times=times)
        t.setdefault("role", "study")
    os.makedirs(out_dir, exist_ok=True)
    t0 = _time.perf_counter()
    rows = _execute(tasks, workers, progress, exact, fields, norm, timeout)
    if ref == "fine":
        fine = next(r for r in rows if r["role"] == "reference")
        if fine["status"] != "converged":  # the finest available scheme instead
            if progress:
                print(f"monolithic reference {fine['status']}: {fine['diagnostic'][:100]}; "
                      f"falling back to strong-iqn-ils+fs", flush=True)
            alt = [{**t, "scheme": "strong-iqn-ils+fs",
                    "integrator": scene["forming"]["integrator"]}
                   for t in tasks if t["role"] != "study"]
            rows = [r for r in rows if r["role"] == "study"] + _execute(
                alt, workers, progress, None, fields, norm, timeout)
        fine_info = _fine_reference(rows, fields, norm, error_fine, fine_levels)
        for r in rows:
            if r["role"] == "study" and r["status"] == "converged" and fine_info["row"]:
                r["error"] = error_fine(r, fine_info["row"], fields, norm)
    else:
        fine_info = {"text": None}
        for r in rows:
            if r["status"] == "converged":
                r["error"] = exact["error"](r, fields, norm)
    study_rows = [r for r in rows if r["role"] == "study"]
    orders = observed_orders(study_rows)
    paths = {"csv": write_csv(os.path.join(out_dir, "study.csv"), study_rows),
             "png": write_plot(os.path.join(out_dir, "study.png"), study_rows,
                               f"Work–precision: {scene['scene']['name']}")}
    paths["orders"] = write_csv(os.path.join(out_dir, "orders.csv"), orders,
                                ("scheme", "integrator", "axis", "step", "refinement", "from",
                                 "to", "order"))
    measure = (f"{norm} norm over the nodes of "
               + (" and ".join(f"{f} / {exact['scale']}" if f == "pressure" and exact else
                               f"{f} (relative)" for f in fields))
               + ", largest over the probe times")
    ref_text = exact["text"] if exact else "fine run (see below)"
    info = {"scene": scene["scene"]["name"], "measure": measure, "reference": ref_text,
            "times": times, "n_runs": len(rows), "workers": workers,
            "wall_s": _time.perf_counter() - t0, "target": target, "fine": fine_info["text"],
            "load": load_range(rows)}
    paths["md"] = write_markdown(os.path.join(out_dir, "study.md"), study_rows, orders, info)
    return {"rows": study_rows, "orders": orders, "paths": paths,
            "cheapest": cheapest(study_rows, target) if target is not None else None,
            "reference": fine_info}


def _line(r):
    err = f"error {r['error']:.3g}" if math.isfinite(r["error"]) else "error –"
    extra = f" ({r['diagnostic'][:100]})" if r["status"] != "converged" else ""
    return (f"{r['role'] if r['role'] != 'study' else 'run':>11s} {r['scheme']:<18s} "
            f"{r['integrator']:<8s} step {r['step']:<8g} refine {r['refinement']}: "
            f"{r['status']}, {err}, {_fmt_s(r['wall_s'])}{extra}")


def _fmt_s(v):
    return f"{v:.2f} s" if math.isfinite(v) else "not run"


def _execute(tasks, workers, progress, exact, fields, norm, timeout=None):
    """Run the tasks, each in a fresh worker process (:mod:`wcm_core.study_pool`)."""
    from .study_pool import run_cases
    from .study_runs import failed_row, run_task

    def done(k, i, r):
        if exact is not None and r["status"] == "converged":
            r["error"] = exact["error"](r, fields, norm)
        if progress:
            print(f"[{k:>3d}/{len(tasks)}] {_line(r)}", flush=True)

    return run_cases(run_task, tasks, failed_row, workers=workers, timeout=timeout,
                     on_done=done)


def _fine_reference(rows, fields, norm, error_fine, levels):
    """The fine run, its own error by Richardson (first order: e ≈ |F2 − F1| / (2 − 1))."""
    fine = next(r for r in rows if r["role"] == "reference")
    coarse = next((r for r in rows if r["role"] == "reference-2"), None)
    if fine["status"] != "converged":
        return {"row": None, "text": f"The fine reference run failed ({fine['status']}: "
                                     f"{fine['diagnostic']}); no errors are measured."}
    own = (error_fine(coarse, fine, fields, norm) if coarse and coarse["status"] == "converged"
           else math.nan)
    dt, r = levels[0]
    how = ("monolithic u–p Newton, Newton rtol 1e-10" if fine["scheme"] == "monolithic" else
           f"{fine['scheme']} (the monolithic run failed), sub-iteration rtol 1e-8")
    text = (f"{how}, {fine['integrator']} integrator (forming rtol 1e-10), coupling step "
            f"{dt:g} s, refinement {r}, {fine['wall_s']:.1f} s wall. "
            + (f"Its own error, by Richardson from the level above (step {levels[1][0]:g} s, "
               f"refinement {levels[1][1]}) assuming first order: {own:.3g}."
               if math.isfinite(own) else "Its own error is not estimated (one level)."))
    return {"row": fine, "text": text, "own_error": own}
