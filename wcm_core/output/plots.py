"""PNG plots of history.csv and the probes (matplotlib, no screen needed)."""

from __future__ import annotations

import os

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_history(history, path, title=""):
    """One panel per history column against time; returns the file written or None."""
    cols = [c for c in history if c not in ("step", "t", "dt")
            and np.any(np.isfinite(history[c]))]
    if "t" not in history or not cols:
        return None
    plt = _plt()
    n = len(cols)
    ncol = min(3, n)
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 2.6 * nrow), squeeze=False)
    for ax, c in zip(axes.ravel(), cols):
        ax.plot(history["t"], history[c], lw=1.2)
        ax.set_title(c, fontsize=9)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / (2.6 * nrow)))   # room for the title
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_probe(probe, path):
    """Each sampled component along the probe (line: against arc length), one curve per time."""
    data = probe.arrays()
    if not data:
        return None
    comps = [c for c in probe.columns if c not in ("t", "x", "y", "z")]
    if not comps:
        return None
    plt = _plt()
    t = data["t"]
    times = np.unique(t)
    n = len(comps)
    ncol = min(3, n)
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 2.8 * nrow), squeeze=False)
    line = probe.spec["line"] is not None
    for ax, c in zip(axes.ravel(), comps):
        if line:
            pick = np.linspace(0, len(times) - 1, min(8, len(times))).astype(int)
            show = times[pick]
            for s in show:
                m = t == s
                xyz = np.column_stack([data["x"][m], data["y"][m], data["z"][m]])
                a = np.asarray(probe.spec["line"][0])
                b = np.asarray(probe.spec["line"][1])
                arc = (xyz - a) @ (b - a) / max(np.linalg.norm(b - a), 1e-300)
                ax.plot(arc, data[c][m], label=f"t={s:g}s", lw=1.1)
            ax.set_xlabel("position along line [mm]", fontsize=8)
            ax.legend(fontsize=6)
        else:
            ax.plot(t, data[c], lw=1.2)
            ax.set_xlabel("t [s]", fontsize=8)
        ax.set_title(c, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(f"probe {probe.name}")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / (2.8 * nrow)))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_plots(out_dir, history, probes, title=""):
    """history.png and probes/NAME.png; returns the files written."""
    files = [plot_history(history, os.path.join(out_dir, "history.png"), title)]
    for p in probes:
        d = os.path.join(out_dir, "probes")
        os.makedirs(d, exist_ok=True)
        files.append(plot_probe(p, os.path.join(d, f"{p.name}.png")))
    return [f for f in files if f]
