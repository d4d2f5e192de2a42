"""Parameter sweeps: one scene, some keys set to lists of values, every variant run.

``wcm sweep SCENE.toml --set tools[0].friction.tau_max=1e-5,1e-4 --set
flow.viscosity=1e-7,1e-6`` runs the cartesian product of the values (``--zip`` pairs
them instead) in parallel local processes, or on a Dask cluster with ``--dask
tcp://HOST:PORT`` (``pip install -e '.[dask]'``). Each variant runs in its own folder
``OUT/case_NNN/`` (the usual outputs of a run); ``OUT/sweep.csv`` has one row per variant
(its values, status, message, steps, wall time and the last value of the chosen
history columns) and ``OUT/sweep.png`` plots those against the first swept key. A
failed or refused variant is reported in its row and the others finish. A sweep run
again into the same folder keeps the variants that completed and continues interrupted
ones from their checkpoint (docs/reliability.md, "Sweeps").
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
import re
import time

from .errors import SceneError
from .scene import tomllib  # tomllib, or tomli before Python 3.11

_INDEX = re.compile(r"^([A-Za-z_][\w-]*)((?:\[\d+\])*)$")


def split_values(text):
    """Split ``1e-5,1e-4,[1, 2]`` on the commas outside brackets and quotes."""
    out, depth, quote, cur = [], 0, None, ""
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur)
            cur = ""
            continue
        cur += ch
    out.append(cur)
    return [v.strip() for v in out]


def _value(text):
    """A TOML value (``1e-5``, ``"implicit"``, ``[0, 1]``); a bare word is a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set(spec):
    """``KEY=V1,V2,...`` of ``--set``: returns (key, [values]).

    >>> parse_set("tools[0].friction.tau_max=1e-5,1e-4")
    ('tools[0].friction.tau_max', [1e-05, 0.0001])
    >>> parse_set('forming.integrator=explicit,"implicit"')
    ('forming.integrator', ['explicit', 'implicit'])
    """
    key, sep, values = spec.partition("=")
    key = key.strip()
    if not sep or not key or not values.strip():
        raise SceneError([("", f"--set {spec!r}: expected KEY=VALUE[,VALUE...], e.g. "
                               f"flow.viscosity=1e-7,1e-6")])
    for part in key.split("."):
        if not _INDEX.match(part):
            raise SceneError([("", f"--set {spec!r}: '{key}' is not a key path like "
                                   f"tools[0].friction.tau_max")])
    return key, [_value(v) for v in split_values(values)]


def set_key(scene, key, value):
    """Set ``key`` (``a.b[0].c``) in the raw scene dict ``scene`` (missing tables made).

    Raises
    ------
    SceneError
        A list index beyond the list, or a key path through a value that is no table.
    """
    node = scene
    parts = key.split(".")
    for n, part in enumerate(parts):
        name, idx = _INDEX.match(part).groups()
        last = n == len(parts) - 1 and not idx
        if not isinstance(node, dict):
            raise SceneError([(key, "the key path runs through a value that is not a table")])
        if last:
            node[name] = value
            return scene
        node = node.setdefault(name, [] if idx else {})
        for j, i in enumerate(int(i) for i in re.findall(r"\d+", idx)):
            if not isinstance(node, list) or i >= len(node):
                raise SceneError([(key, f"index {i} is beyond the list "
                                        f"({len(node) if isinstance(node, list) else 0} "
                                        f"entries in the scene)")])
            if j == len(re.findall(r"\d+", idx)) - 1 and n == len(parts) - 1:
                node[i] = value
                return scene
            node = node[i]
    return scene


def variants(sets, zip_=False):
    """The variants of ``sets`` ([(key, values)]): a list of {key: value}.

    >>> variants([("a", [1, 2]), ("b", [3, 4])])
    [{'a': 1, 'b': 3}, {'a': 1, 'b': 4}, {'a': 2, 'b': 3}, {'a': 2, 'b': 4}]
    >>> variants([("a", [1, 2]), ("b", [3, 4])], zip_=True)
    [{'a': 1, 'b': 3}, {'a': 2, 'b': 4}]
    """
    keys = [k for k, _ in sets]
    if len(set(keys)) != len(keys):
        raise SceneError([("", f"--set names a key twice: {', '.join(keys)}")])
    if zip_:
        lengths = {len(v) for _, v in sets}
        if len(lengths) > 1:
            raise SceneError([("", "--zip pairs the values: every --set needs as many "
                                   f"values ({', '.join(f'{k}: {len(v)}' for k, v in sets)})")])
        combos = zip(*(v for _, v in sets))
    else:
        combos = itertools.product(*(v for _, v in sets))
    return [dict(zip(keys, c)) for c in combos]


def run_case(task):
    """Run one variant in ``task["out"]`` (in a worker process or on a Dask worker);
    return its row. Never raises: a refused or failed variant is a row that says so."""
    import warnings

    from .driver import Simulation
    from .errors import RunError, WcmError
    from .run_control import CHECKPOINT
    from .scene import load_scene

    out = task["out"]
    row = {"case": task["case"], **task["values"], "status": "", "message": "",
           "t": math.nan, "coupling_steps": 0, "wall_s": math.nan}
    summary = os.path.join(out, "summary.json")
    t0 = time.perf_counter()
    try:
        raw = copy.deepcopy(task["scene"])
        for k, v in task["values"].items():
            set_key(raw, k, v)
        earlier = _earlier_run(summary, raw)        # this variant's, in a resumed sweep
        if earlier is not None and earlier.get("status") == "completed":
            return {**row, **_row_of(earlier, out, task["outputs"]), "resumed": "kept"}
        ck = os.path.join(out, CHECKPOINT)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = load_scene(raw)
            scene.path = task["path"]        # relative mesh files: the scene's folder
            restart = ck if earlier is not None and os.path.exists(ck) else None
            sim = Simulation(scene, out_dir=out, restart=restart, overwrite=True,
                             checkpoint_every=task.get("checkpoint_every"))
            res = sim.run()
        return {**row, **_row_of(res.summary, out, task["outputs"]),
                "resumed": "restarted" if restart else ""}
    except SceneError as exc:
        return {**row, "status": "refused", "message": str(exc).replace("\n", "; ")}
    except (RunError, WcmError, OSError, MemoryError, ValueError, ArithmeticError) as exc:
        return {**row, "status": "failed", "message": str(exc).replace("\n", "; "),
                "wall_s": time.perf_counter() - t0}


def _earlier_run(summary, raw):
    """The summary in a variant's folder if it is of this very variant (its ``inputs``
    echo the same scene), else None: a folder of another sweep is run anew."""
    from .output.summary import _clean

    if not os.path.exists(summary):
        return None
    try:
        with open(summary) as fh:
            s = json.load(fh)
    except (OSError, ValueError):
        return None
    same = json.dumps(s.get("inputs"), sort_keys=True) == json.dumps(_clean(raw),
                                                                       sort_keys=True)
    return s if same else None


def _row_of(summary, out, outputs):
    from .output.history import read_csv

    row = {"status": summary["status"], "t": summary["t"],
           "coupling_steps": summary["coupling_steps"], "wall_s": summary["wall_time_s"],
           "message": (summary.get("diagnostic") or {}).get("error", "")}
    path = os.path.join(out, "history.csv")
    hist = read_csv(path) if os.path.exists(path) else {}
    for c in outputs or []:
        v = hist.get(c)
        row[c] = float(v[-1]) if v is not None and len(v) else math.nan
    return row


__all__ = ["parse_set", "run_case", "set_key", "split_values", "variants"]
