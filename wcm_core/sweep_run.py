"""Running a sweep (:mod:`wcm_core.sweep`): the variants on a local process pool or a
Dask cluster, the table ``sweep.csv`` and the plot ``sweep.png``.

The local pool is the default (``workers`` processes, started with ``spawn``: numba's
threads do not survive a fork). With ``dask`` (a scheduler address such as
``tcp://HOST:PORT``, or a ``distributed.Client``) the variants are submitted to that
cluster instead; every worker must reach the scene file and the output folder (a shared
file system), as a local cluster does.
"""

from __future__ import annotations

import copy
import csv
import math
import os
import sys
import time
import warnings
from fnmatch import fnmatchcase

from .errors import SceneError
from .sweep import run_case, set_key, variants

#: history columns (glob patterns) tabulated and plotted when none are asked for: the
#: first two the runs have (a tool's normal force, the peak pressure, the filled share)
DEFAULT_OUTPUTS = ("forming.*.force_normal", "flow.pressure_max", "flow.filled_fraction",
                   "forming.fiber_volume_content_mean")


def _tasks(scene_path, sets, out, zip_, outputs, checkpoint_every, names=None):
    from .scene import _read_toml, load_scene

    if isinstance(scene_path, dict):      # a scene built in Python (relative to the cwd)
        raw, scene_path = copy.deepcopy(scene_path), None
    else:
        raw = _read_toml(scene_path)
    cases = variants(sets, zip_)
    if names is not None and len(names) != len(cases):
        raise SceneError([("", f"{len(names)} case names for {len(cases)} variants")])
    names = names or [f"case_{i:03d}" for i in range(len(cases))]
    problems = []
    with warnings.catch_warnings():       # every variant is checked before any runs
        warnings.simplefilter("ignore")
        for i, values in enumerate(cases):
            try:
                v = copy.deepcopy(raw)
                for k, val in values.items():
                    set_key(v, k, val)
                load_scene(v)
            except SceneError as exc:
                problems.append(f"{names[i]} ({_label(values)}): "
                                f"{str(exc).splitlines()[0]}")
    if len(problems) == len(cases):
        raise SceneError([("", "every variant is refused: " + "; ".join(problems[:3]))])
    return [{"case": names[i], "values": values, "scene": raw,
             "path": scene_path and os.path.abspath(scene_path),
             "out": os.path.join(out, names[i]),
             "outputs": list(outputs or []), "checkpoint_every": checkpoint_every}
            for i, values in enumerate(cases)]


def _label(values):
    return ", ".join(f"{k} = {v}" for k, v in values.items())


def _local(tasks, workers, report):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if workers <= 1:
        for t in tasks:
            report(run_case(t))
        return
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(run_case, t) for t in tasks]
        for f in as_completed(futures):
            report(f.result())


def _dask(tasks, dask, report):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SceneError([("", "--dask needs Dask: pip install -e '.[dask]'")]) from None
    client = dask if isinstance(dask, Client) else Client(dask)
    try:
        futures = client.map(run_case, tasks, pure=False)
        for f in as_completed(futures):
            report(f.result())
    finally:
        if client is not dask:
            client.close()


def run_sweep(scene_path, sets, out, zip_=False, workers=2, dask=None, outputs=None,
              checkpoint_every=None, progress=True, names=None):
    """Run every variant of ``scene_path`` with ``sets``; return the rows (case order).

    Parameters
    ----------
    scene_path : str or dict
        The scene file, or a scene as a dict (relative paths then from the cwd).
    sets : list of (str, list)
        Key paths and their values (:func:`~wcm_core.sweep.parse_set`).
    out : str
        Sweep folder: ``case_NNN/`` per variant, ``sweep.csv``, ``sweep.png``.
    zip_ : bool
        Pair the values (the i-th of each) instead of their cartesian product.
    workers : int
        Local worker processes (1: in this process).
    dask : str or distributed.Client, optional
        Run on this Dask cluster instead.
    outputs : list of str, optional
        History columns whose last value goes into the table and the plot (default: the
        first of :data:`DEFAULT_OUTPUTS` the runs have).
    checkpoint_every : int or str, optional
        Passed to each run (a sweep stopped and run again continues from there).
    progress : bool
        One line on stderr per finished variant.
    names : list of str, optional
        Folder names of the variants (default ``case_000``, ``case_001``, …).

    Raises
    ------
    SceneError
        Every variant is refused (nothing runs), or a ``--set`` is malformed.
    """
    os.makedirs(out, exist_ok=True)
    tasks = _tasks(scene_path, sets, out, zip_, outputs, checkpoint_every, names)
    rows = {}
    t0 = time.perf_counter()

    def report(row):
        rows[row["case"]] = row
        if progress:
            vals = _label({k: row[k] for k, _ in sets})
            msg = f": {row['message'][:120]}" if row["status"] != "completed" else ""
            msg += f" ({row['resumed']})" if row.get("resumed") else ""
            print(f"[{len(rows)}/{len(tasks)}] {row['case']} ({vals}): {row['status']}{msg}",
                  file=sys.stderr)

    keys = [k for k, _ in sets]
    try:
        if dask is not None:
            _dask(tasks, dask, report)
        else:
            _local(tasks, workers, report)
    except KeyboardInterrupt:      # Ctrl-C: the table of what finished, then stop
        left = [{"case": t["case"], **t["values"], "status": "interrupted",
                 "message": "the sweep was interrupted; run it again to continue"}
                for t in tasks if t["case"] not in rows]
        done = [rows[t["case"]] for t in tasks if t["case"] in rows]
        write_table(os.path.join(out, "sweep.csv"), done + left, keys, list(outputs or []))
        raise
    ordered = [rows[t["case"]] for t in tasks]
    outputs = list(outputs or []) or _default_outputs(ordered, tasks)
    if outputs and not tasks[0]["outputs"]:       # read the default columns afterwards
        ordered = [_with_outputs(r, t, outputs) for r, t in zip(ordered, tasks)]
    write_table(os.path.join(out, "sweep.csv"), ordered, keys, outputs)
    plot_sweep(os.path.join(out, "sweep.png"), ordered, keys, outputs)
    if progress:
        ok = sum(r["status"] == "completed" for r in ordered)
        print(f"sweep: {ok}/{len(ordered)} variants completed in "
              f"{time.perf_counter() - t0:.1f} s; sweep.csv in {out}/", file=sys.stderr)
    return ordered


def _default_outputs(rows, tasks):
    for t in tasks:
        path = os.path.join(t["out"], "history.csv")
        if os.path.exists(path):
            with open(path) as fh:
                head = fh.readline().strip().split(",")
            found = [next(c for c in head if fnmatchcase(c, pat)) for pat in DEFAULT_OUTPUTS
                     if any(fnmatchcase(c, pat) for c in head)]
            return found[:2]
    return []


def _with_outputs(row, task, outputs):
    from .output.history import read_csv

    path = os.path.join(task["out"], "history.csv")
    hist = read_csv(path) if os.path.exists(path) and row["status"] == "completed" else {}
    for c in outputs:
        v = hist.get(c)
        row[c] = float(v[-1]) if v is not None and len(v) else math.nan
    return row


def key_unit(key):
    """The unit of a scene key path (``tools[0].friction.tau_max`` -> ``MPa``) from the
    schema; for a law's parameter, the unit if every law that has it agrees; else ""."""
    import re

    from .scene import scene_schema
    from .schema import Named, Section, SectionList, SectionMap

    nodes = [scene_schema()]
    for part in re.sub(r"\[\d+\]", "", key).split("."):
        found = []
        for node in nodes:
            if isinstance(node, (SectionList, SectionMap)):
                node = node.item
            if isinstance(node, Named):
                fields = [getattr(c, "parameters", Section({})).fields
                          for _, c in node.registry.items()]
            elif isinstance(node, Section):
                fields = [node.fields]
            else:
                continue
            found += [f[part] for f in fields if part in f]
        nodes = found
    units = {getattr(n, "units", None) for n in nodes}
    return units.pop() or "" if len(units) == 1 else ""


def write_table(path, rows, keys, outputs):
    """sweep.csv: case, the swept keys, status, resumed (``kept``: completed before,
    ``restarted``: continued from its checkpoint), t, steps, wall time, outputs,
    message."""
    cols = ["case", *keys, "status", "resumed", "t", "coupling_steps", "wall_s", *outputs,
            "message"]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([r.get(c, "") for c in cols])


def plot_sweep(path, rows, keys, outputs):
    """sweep.png: each output against the first swept key, one line per value of the
    others (completed variants only); nothing when no output or no numeric key."""
    done = [r for r in rows if r["status"] == "completed"]
    if not outputs or not done or not all(isinstance(r[keys[0]], (int, float))
                                          for r in done):
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .output.units import UNKNOWN, lookup

    fig, axes = plt.subplots(1, len(outputs), figsize=(4.5 * len(outputs), 3.6),
                             squeeze=False, constrained_layout=True)
    groups = {}
    for r in done:
        groups.setdefault(tuple((k, r[k]) for k in keys[1:]), []).append(r)
    xs = [r[keys[0]] for r in done]
    logx = min(xs) > 0 and max(xs) / min(xs) >= 100
    for ax, c in zip(axes[0], outputs):
        for i, (g, rs) in enumerate(sorted(groups.items(), key=lambda kv: str(kv[0]))):
            rs = sorted(rs, key=lambda r: r[keys[0]])
            ax.plot([r[keys[0]] for r in rs], [r[c] for r in rs], "o-", color=f"C{i}",
                    label=_label(dict(g)) or None)
        xu = key_unit(keys[0])
        ax.set_xlabel(keys[0] + (f" ({xu})" if xu and xu != "1" else ""))
        u = lookup(c.split(".", 1)[-1])
        ax.set_ylabel(c + (f" ({u})" if u not in (UNKNOWN, "1") else ""))
        if logx:
            ax.set_xscale("log")
        if len(groups) > 1:
            ax.legend(fontsize=7)
    fig.suptitle("last value of each variant's history.csv", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
