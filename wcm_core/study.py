"""Work–precision studies: error against run time at several resolutions.

Every verification case reports its error, its cost and its observed convergence order,
so that a method is judged by the error it buys per second. :func:`convergence_table`
computes the orders, :func:`write_study` writes the table (CSV) and a log–log plot (PNG)
of error vs resolution and vs run time.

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
