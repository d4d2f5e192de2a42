"""The stability matrix: stiff and extreme variations of a scene, each run with every scheme.

:func:`run_stability` runs each cell (case × scheme, :mod:`wcm_core.stability_cases`) in
its own worker process with a wall-clock timeout and classifies it:

- ``converged``: completed; error against the case's monolithic run (the reference
  column), wall time, coupling iterations;
- ``diverged``: the run stopped with a :class:`~wcm_core.errors.RunError` (its message);
- ``refused``: the scene was rejected with a :class:`~wcm_core.errors.SceneError`;
- ``timeout``: the cell ran longer than the limit and was killed;
- ``n/a``: the scene lacks what the case varies (the reason);
- ``non-finite`` / ``error``: a library bug (a completed run with a NaN in its history, an
  exception that is neither) — never hidden.

It writes ``stability.md`` (a Markdown table) and ``stability.png`` (a colour table).
"""

from __future__ import annotations

import json
import math
import os
import time

import numpy as np

from .stability_cases import (
    CASES,
    COLUMNS,
    REFERENCE_SCHEME,
    SCHEMES,
    NotApplicable,
    cell_scene,
    is_implicit,
)
from .study_pool import load_range, run_cases
from .study_schemes import canonical

REFERENCE = "monolithic"
INACCURATE = 0.1   # a converged cell this far from the reference is drawn as "inaccurate"
COLOURS = {"converged": "#9fd89f", "inaccurate": "#ece38a", "diverged": "#f5b26b",
           "refused": "#c8c8c8",
           "timeout": "#e07070", "n/a": "#ffffff", "non-finite": "#d04040",
           "error": "#d04040"}


def _short(msg, n=160):
    line = " ".join(str(msg).split())
    return line if len(line) <= n else line[:n - 1] + "…"


def _iterations(history):
    for key in ("coupling.iterations", "coupling.newton_iterations",
                "coupling.subiterations"):
        if key in history:
            return int(np.nansum(history[key]))
    keys = [k for k in history if k.startswith("coupling.") and "iteration" in k]
    return int(np.nansum(history[keys[0]])) if keys else None


def run_cell(sc):
    """Run one cell's scene (in a worker process); its result dict (never raises)."""
    from .driver import run
    from .errors import RunError, SceneError

    t0 = time.perf_counter()
    out = {}
    try:
        res = run(sc)
        hist = {k: np.asarray(v) for k, v in res.history.items()}
        # row 0 is the initial state: its per-step columns (iterations, residuals) are NaN
        bad = [k for k, v in hist.items()
               if v.dtype.kind == "f" and not np.all(np.isfinite(v[1:]))]
        out["iterations"] = _iterations(hist)
        out["steps"] = int(res.summary.get("coupling_steps", 0))
        if bad:
            out.update(status="non-finite",
                       message=f"non-finite values in history columns {bad[:4]}")
        else:
            out.update(status="converged", message="",
                       fields={k: np.asarray(res.fields[k], float)
                               for k in ("pressure", "displacement") if k in res.fields})
    except SceneError as exc:
        out.update(status="refused", message=str(exc))
    except RunError as exc:
        out.update(status="diverged", message=str(exc))
    # any other exception is a library bug: the worker reports it as status "error"
    out["time_s"] = time.perf_counter() - t0
    return out


def _error(fields, ref):
    """max over pressure and displacement of ‖a − b‖∞ / ‖b‖∞ (final fields)."""
    errs = []
    for k in ("pressure", "displacement"):
        if k in fields and k in ref and fields[k].shape == ref[k].shape:
            scale = float(np.max(np.abs(ref[k])))
            if scale > 0:
                errs.append(float(np.max(np.abs(fields[k] - ref[k]))) / scale)
    return max(errs) if errs else None


def _load(scene):
    if isinstance(scene, (str, os.PathLike)):
        import tomllib

        with open(scene, "rb") as fh:
            return tomllib.load(fh)
    return dict(scene)


def _cells(scene, cases, schemes):
    order = list(COLUMNS) + [k for k, _, _ in SCHEMES if k not in COLUMNS]
    cols = sorted((s for s in SCHEMES if s[0] in schemes), key=lambda s: order.index(s[0]))
    if not is_implicit(scene):
        cols.append(REFERENCE_SCHEME)
    cells = []
    for ck, clabel, _ in CASES:
        if cases is not None and ck not in cases:
            continue
        for sk, slabel, _ in cols:
            cell = {"case": ck, "case_label": clabel, "scheme": sk, "scheme_label": slabel,
                    "status": None, "message": "", "error": None, "time_s": None,
                    "iterations": None}
            try:
                cell["scene"] = cell_scene(scene, ck, sk)
            except NotApplicable as exc:
                cell.update(status="n/a", message=str(exc))
            cells.append(cell)
    return cells


def _failed(scene, status, message, wall_s):
    return {"status": status, "message": message, "time_s": wall_s}


def _execute(cells, workers, timeout, progress):
    """Run the pending cells, each in a fresh process (:mod:`wcm_core.study_pool`)."""
    todo = [c for c in cells if c["status"] is None]

    def done(k, i, row):
        c = todo[i]
        c.update(row)
        if progress:
            print(f"[stability] {k}/{len(todo)} "
                  f"{c['case']:>11s} × {c['scheme']:<17s} {c['status']:<10s} "
                  f"{c['time_s'] or 0:7.1f} s  load {c['load_avg']:4.1f}  "
                  f"{_short(c['message'], 60)}", flush=True)

    run_cases(run_cell, [c["scene"] for c in todo], _failed, workers=max(1, workers),
              timeout=timeout, on_done=done)


def run_stability(scene, out_dir, schemes=None, workers=2, progress=True, *, cases=None,
                  timeout=300.0, title=None):
    """Run the stability matrix of a scene and write stability.md and stability.png.

    Parameters
    ----------
    scene : str, path-like or dict
        The scene (TOML file or scene dict); each case edits a copy.
    out_dir : str or None
        Where stability.md / stability.png go (None: nothing written).
    schemes : list of str, optional
        Scheme labels of the columns (:data:`wcm_core.study_schemes.ALL_SCHEMES`, the
        labels of ``wcm study``; the short keys ``iqn-ils+fs`` … are accepted); default
        :data:`wcm_core.stability_cases.COLUMNS`. The ``"monolithic"`` column is the
        reference of the errors.
    workers : int
        Cells run at the same time (each in its own process).
    progress : bool
        Print one line per finished cell.
    cases : list of str, optional
        Row keys of :data:`wcm_core.stability_cases.CASES` (default: all).
    timeout : float
        Wall-clock limit of one cell [s]; a cell over it is killed, status "timeout".
    title : str, optional
        Heading of the outputs.

    Returns
    -------
    list of dict
        One per cell: case, scheme, status, message, error (relative, against the
        monolithic cell of the case), time_s, iterations, load_avg (of the run cells).
    """
    scene = _load(scene)
    keys = [k for k, _, _ in SCHEMES]
    unknown = [c for c in (cases or []) if c not in {k for k, _, _ in CASES}]
    labels = []
    for s in (COLUMNS if schemes is None else schemes):
        try:
            labels.append(canonical(s))
        except ValueError:
            unknown.append(s)
    if unknown:
        from .errors import SceneError

        raise SceneError([("", f"unknown stability scheme/case {unknown}: schemes {keys}, "
                               f"cases {[k for k, _, _ in CASES]}")])
    schemes = labels
    cells = _cells(scene, cases, schemes)
    t0 = time.perf_counter()
    _execute(cells, workers, timeout, progress)
    wall = time.perf_counter() - t0
    ref_key = REFERENCE if is_implicit(scene) else REFERENCE_SCHEME[0]
    refs = {c["case"]: c.get("fields") for c in cells
            if c["scheme"] == ref_key and c["status"] == "converged"}
    for c in cells:
        c.pop("scene", None)
        f = c.pop("fields", None)
        if c["status"] == "converged" and c["scheme"] != ref_key and refs.get(c["case"]):
            c["error"] = _error(f, refs[c["case"]])
        for k in ("error", "time_s"):
            if c[k] is not None and not math.isfinite(c[k]):
                c.update(status="non-finite", message=f"non-finite {k}")
    hidden = [c for c in cells if c["scheme"] == REFERENCE_SCHEME[0]]
    cells = [c for c in cells if c["scheme"] != REFERENCE_SCHEME[0]]
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        name = title or scene.get("scene", {}).get("name", "scene")
        write_markdown(os.path.join(out_dir, "stability.md"), cells, name, wall, workers,
                       hidden, load=load_range([c for c in cells + hidden if "load_avg" in c]))
        write_png(os.path.join(out_dir, "stability.png"), cells, name)
        with open(os.path.join(out_dir, "stability.json"), "w") as fh:
            json.dump(cells, fh, indent=1)
    return cells


def _cell_text(c, sep=" · "):
    s = c["status"]
    if s == "converged":
        parts = ["reference" if c["scheme"] == REFERENCE and c["error"] is None else
                 ("err –" if c["error"] is None else f"err {c['error']:.1e}"),
                 f"{c['time_s']:.1f} s"]
        if c["iterations"] is not None:
            parts.append(f"{c['iterations']} it")
        return sep.join(parts)
    return s


def write_markdown(path, cells, name, wall, workers, hidden=(), load=""):
    """The matrix as a Markdown table, then one line per non-converged cell (``load``:
    the range of the load average while the cells ran)."""
    cases = list(dict.fromkeys((c["case"], c["case_label"]) for c in cells))
    schemes = list(dict.fromkeys((c["scheme"], c["scheme_label"]) for c in cells))
    by = {(c["case"], c["scheme"]): c for c in cells}
    lines = [f"# Stability matrix: {name}", "",
             f"{len(cells)} cells in {wall:.0f} s wall time ({workers} worker processes"
             + (f", load average {load}" if load else "") + "). "
             "Cell: status; converged cells give the error (max of ‖Δp‖∞/‖p‖∞ and "
             "‖Δu‖∞/‖u‖∞ of the final fields against the case's monolithic run"
             + (" with implicit forming, run separately: the scene's integrator is explicit"
                if hidden else "") + "), the wall "
             "time of the run and the coupling iterations (sub-iterations or Newton "
             "iterations, summed over the steps).", "",
             "| case | " + " | ".join(lab for _, lab in schemes) + " |",
             "|---|" + "---|" * len(schemes)]
    for ck, clab in cases:
        lines.append(f"| {clab} | " + " | ".join(_cell_text(by[ck, sk]) for sk, _ in schemes
                                                  if (ck, sk) in by) + " |")
    for c in hidden:
        if c["status"] not in ("converged", "n/a"):
            lines.append(f"\nReference of '{c['case_label']}' {c['status']}: "
                         f"{_short(c['message'], 200)} (no errors in that row).")
    lines += ["", "## Why a cell did not converge", ""]
    seen = set()
    for c in cells:
        if c["status"] == "converged":
            continue
        msg = _short(c["message"], 200)
        key = (c["case"], c["status"], msg)
        if c["status"] == "n/a" and (c["case"], "n/a") in seen:
            continue
        seen.add((c["case"], c["status"]) if c["status"] == "n/a" else key)
        who = "all schemes" if c["status"] == "n/a" else c["scheme_label"]
        lines.append(f"- {c['case_label']} — {who}: **{c['status']}** {msg}")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return path


def _look(c):
    """Status for the colour: a converged run far from the reference is marked."""
    if c["status"] == "converged" and c["error"] is not None and c["error"] > INACCURATE:
        return "inaccurate"
    return c["status"]


def write_png(path, cells, name):
    """The matrix as a colour table (rows = cases, columns = schemes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Rectangle

    cases = list(dict.fromkeys((c["case"], c["case_label"]) for c in cells))
    schemes = list(dict.fromkeys((c["scheme"], c["scheme_label"]) for c in cells))
    by = {(c["case"], c["scheme"]): c for c in cells}
    fig, ax = plt.subplots(figsize=(1.55 * len(schemes) + 2.6, 0.42 * len(cases) + 1.6),
                           constrained_layout=True)
    for i, (ck, _) in enumerate(cases):
        for j, (sk, _) in enumerate(schemes):
            c = by.get((ck, sk))
            if c is None:
                continue
            ax.add_patch(Rectangle((j, i), 1, 1, facecolor=COLOURS.get(_look(c), "#fff"),
                                   edgecolor="white", lw=1.5))
            ax.text(j + 0.5, i + 0.5, _cell_text(c, "\n") if c["status"] == "converged"
                    else c["status"], ha="center", va="center", fontsize=6.5)
    ax.set_xlim(0, len(schemes))
    ax.set_ylim(len(cases), 0)
    ax.set_xticks(np.arange(len(schemes)) + 0.5, [lab for _, lab in schemes], rotation=30,
                  ha="right", fontsize=8)
    ax.set_yticks(np.arange(len(cases)) + 0.5, [lab for _, lab in cases], fontsize=8)
    ax.tick_params(length=0)
    for s in ax.spines.values():
        s.set_visible(False)
    used = sorted({_look(c) for c in cells}, key=list(COLOURS).index)
    names = {"inaccurate": f"converged, error > {INACCURATE:g}"}
    ax.legend(handles=[Patch(facecolor=COLOURS[s], edgecolor="0.6", label=names.get(s, s))
                       for s in used],
              loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.suptitle(f"Stability matrix: {name} (error vs monolithic · wall time · iterations)",
                 fontsize=9)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
