"""Outputs of a work–precision study: ``study.csv``, ``orders.csv``, ``study.png``, ``study.md``.

:func:`observed_orders` gives the order in time (pairs of coupling steps at one mesh)
and in space (pairs of refinements at one step) of each scheme and integrator;
:func:`cheapest` the run of least wall time whose error is below a target.
"""

from __future__ import annotations

import csv
import math
import os

COLUMNS = ("scheme", "integrator", "step", "refinement", "error", "wall_s", "cpu_s",
           "iterations", "status", "diagnostic", "load_avg")


def _ok(r):
    return r["status"] == "converged" and r["error"] > 0 and math.isfinite(r["error"])


def observed_orders(rows):
    """Observed orders p = log(e_a/e_b)/log(h_a/h_b) between neighbouring levels."""
    out = []
    groups = {}
    for r in rows:
        if r.get("role", "study") == "study" and _ok(r):
            groups.setdefault((r["scheme"], r["integrator"]), []).append(r)
    for (scheme, integ), rs in groups.items():
        for axis, fixed, size in (("time", "refinement", "step"),
                                  ("space", "step", "refinement")):
            by = {}
            for r in rs:
                by.setdefault(r[fixed], []).append(r)
            for at, line in by.items():
                line = sorted(line, key=lambda r: r[size], reverse=axis == "time")
                for a, b in zip(line, line[1:]):
                    ha = a["step"] if axis == "time" else 1.0 / a["refinement"]
                    hb = b["step"] if axis == "time" else 1.0 / b["refinement"]
                    if ha == hb:
                        continue
                    out.append({"scheme": scheme, "integrator": integ, "axis": axis,
                                fixed: at, "from": a[size], "to": b[size],
                                "order": math.log(a["error"] / b["error"]) / math.log(ha / hb)})
    return out


def cheapest(rows, target):
    """The converged study run of least wall time with error ≤ target (or None)."""
    ok = [r for r in rows if r.get("role", "study") == "study" and _ok(r)
          and r["error"] <= target]
    return min(ok, key=lambda r: r["wall_s"]) if ok else None


def write_csv(path, rows, columns=COLUMNS):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({c: (f"{r[c]:.6g}" if isinstance(r.get(c), float) else r.get(c, ""))
                        for c in columns})
    return path


def write_plot(path, rows, title):
    """Log–log error against CPU time, one line (and colour) per scheme and integrator."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    groups = {}
    for r in rows:
        if r.get("role", "study") == "study" and _ok(r):
            groups.setdefault(f"{r['scheme']} ({r['integrator']})", []).append(r)
    from matplotlib.ticker import FuncFormatter, LogLocator

    from .study_schemes import ALL_SCHEMES

    for name, rs in sorted(groups.items()):
        # along the resolution (coarse to fine), not the measured time: timing noise of
        # parallel runs would make the line zigzag; CPU time is the less noisy measure
        rs = sorted(rs, key=lambda r: (-r["step"], r["refinement"]))
        # one colour per scheme in every study plot; the explicit integrator dashed
        c = ALL_SCHEMES.index(rs[0]["scheme"]) if rs[0]["scheme"] in ALL_SCHEMES else 9
        ax.loglog([r["cpu_s"] for r in rs], [r["error"] for r in rs],
                  "o-" if rs[0]["integrator"] == "implicit" else "s--", color=f"C{c}",
                  label=name)
    for axis in (ax.xaxis, ax.yaxis):   # labels at 1, 2, 5 of each decade (readable on
        axis.set_major_formatter(FuncFormatter(_tick))      # short and long ranges alike)
        axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
        axis.set_minor_formatter(FuncFormatter(_tick))
    ax.set_xlabel("CPU time per run [s]")
    ax.set_ylabel("error [1] (relative, see study.md)")
    ax.grid(alpha=0.3, which="both")
    if groups:
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _tick(v, _pos=None):
    return f"{v:g}"


def _fmt(v, spec=".3g"):
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else format(v, spec)
    return str(v)


def write_markdown(path, rows, orders, info):
    """The short report: setup, error measure, reference, cheapest run, table, orders."""
    lines = [f"# Work–precision study of `{info['scene']}`", ""]
    lines += [f"- error measure: {info['measure']}", f"- reference: {info['reference']}",
              f"- probe times [s]: {', '.join(f'{t:g}' for t in info['times'])}",
              f"- {info['n_runs']} runs on {info['workers']} worker processes, "
              f"{info['wall_s']:.1f} s wall"
              + (f", load average {info['load']}" if info.get("load") else ""), ""]
    target = info.get("target")
    if target is not None:
        best = cheapest(rows, target)
        if best is None:
            lines += [f"**No converged run reaches the target error {target:g}.**", ""]
        else:
            lines += [f"**Cheapest run under the target error {target:g}:** {best['scheme']} "
                      f"({best['integrator']}), coupling step {best['step']:g} s, refinement "
                      f"{best['refinement']}: error {best['error']:.3g}, {best['wall_s']:.2f} s "
                      f"wall, {best['cpu_s']:.2f} s CPU.", ""]
    lines += ["| scheme | integrator | step [s] | refinement | error | wall [s] | CPU [s] | "
              "iterations | status | diagnostic |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("role", "study") != "study":
            continue
        lines.append(f"| {r['scheme']} | {r['integrator']} | {r['step']:g} | {r['refinement']} "
                     f"| {_fmt(r['error'])} | {_fmt(r['wall_s'], '.2f')} | "
                     f"{_fmt(r['cpu_s'], '.2f')} | {_fmt(r['iterations'], '.2f')} | "
                     f"{r['status']} | {r['diagnostic'][:120]} |")
    lines += ["", "## Observed orders", ""]
    if orders:
        lines += ["| scheme | integrator | axis | at | from → to | order |",
                  "|---|---|---|---|---|---|"]
        for o in orders:
            at = (f"refinement {o['refinement']}" if o["axis"] == "time"
                  else f"step {o['step']:g} s")
            lines.append(f"| {o['scheme']} | {o['integrator']} | {o['axis']} | {at} | "
                         f"{o['from']:g} → {o['to']:g} | {o['order']:.2f} |")
    else:
        lines.append("(fewer than two converged levels on every axis)")
    if info.get("fine"):
        lines += ["", "## Fine reference run", "", info["fine"]]
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return path
