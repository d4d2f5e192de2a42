"""Flow-induced fiber displacement at the rim of the resin pool (examples/wcm_pool.toml).

The in-plane displacement of the top plies at the pool's rim over time, with and without
the film's wall shear as a load of the forming (``flow.film.shear_load``), for the base
closing and a closing K times faster (the plane-strain strip of wcm_pool.toml), and a
strip against a disc pool of the same volume and thickness on a 3D quarter model.

    python examples/wcm_pool_rim.py --case NAME [--out out/wcm_pool_rim] [--quick]
    python examples/wcm_pool_rim.py --plot [--out out/wcm_pool_rim]

Cases: ``strip`` / ``strip_noshear`` (plane strain, the scene as given), ``fast`` /
``fast_noshear`` (closed ``--fast`` = 3 × faster), ``q_strip`` / ``q_disc`` (3D quarter
model 25 × 25 mm, 12 × 12 elements: a strip over x ≤ 5 mm, full width, and a disc
of the same volume and 5 mm thickness, radius 12.6 mm). Each case writes OUT/NAME.npz;
``--plot`` reads them and writes OUT/wcm_pool_rim.png and prints the numbers
docs/flow.md quotes (largest rim displacement and when, the shear's share).
"""

import argparse
import copy
import importlib.util
import math
import os
import time

import numpy as np

import wcm_core
from wcm_core.errors import RunError

HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location("wcm_pool", os.path.join(HERE, "wcm_pool.py"))
wcm_pool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(wcm_pool)

TOP = 3.3            # stack top (mm)
PLY = 0.55           # ply thickness (mm)
T_CLOSE = 22.7       # the base scene's closing time (s)
COLORS = {"strip": "tab:blue", "strip_noshear": "tab:blue", "fast": "tab:red",
          "fast_noshear": "tab:red", "q_strip": "tab:green", "q_disc": "tab:purple",
          "q_strip_noshear": "tab:green", "q_disc_noshear": "tab:purple"}


def scene(case, quick=False, fast=3.0):
    sc = wcm_pool.load(quick, fast if case.startswith("fast") else 1.0)
    sc = copy.deepcopy(sc)
    sc["output"] = {"vtu": False, "plots": False}
    film = sc["flow"]["film"]
    film["shear_load"] = not case.endswith("noshear")
    rim = 5.0
    if case.startswith("q_"):        # a 3D quarter model: symmetry at x = 0 and y = 0
        sc["mesh"]["size"] = [25.0, 25.0]
        sc["mesh"]["elements"] = [12, 12] if not quick else [6, 6]
        sc["mesh"]["sets"] = {"outlet": {"box": [24.9, -0.1, -0.1, 25.1, 25.1, 0.1]},
                              "outlet2": {"box": [-0.1, 24.9, -0.1, 25.1, 25.1, 0.1]}}
        sc["flow"]["vents"] = ["outlet", "outlet2"]
        sc["flow"]["front_probes"] = []
        sc["time"]["step"] = 0.2
        vol = 25.0 * 25.0            # the strip's 5 mm over x ≤ 5, all of y ≤ 25
        if case.startswith("q_strip"):
            film["pools"] = [{"centre": [0.0, 0.0, TOP], "half_size": [5.0, 25.0],
                              "volume": vol}]
        else:
            rim = math.sqrt(4 * vol / 5.0 / math.pi)
            film["pools"] = [{"centre": [0.0, 0.0, TOP], "radius": rim, "volume": vol}]
    return sc, rim


def rim_nodes(mesh, rim):
    """Top surface node and the node at the top ply's bottom nearest (rim, 0)."""
    X = mesh.points
    out = []
    for z in (TOP, TOP - PLY):
        d = np.hypot(X[:, 0] - rim, X[:, 1]) + 1e3 * np.abs(X[:, 2] - z)
        out.append(int(np.argmin(d)))
    return out


def run(case, out, quick=False, fast=3.0):
    sc, rim = scene(case, quick, fast)
    sim = wcm_core.Simulation(sc, progress=True)
    flow = next(s for s in sim.submodels if s.section == "flow")
    X = sim.mesh.points
    nodes = rim_nodes(sim.mesh, rim)
    top = np.isclose(X[:, 2], TOP)
    rows, t0, failed = [], time.perf_counter(), None
    while not sim.done:
        try:
            sim.step()
        except RunError as exc:
            failed = str(exc)
            break
        x = np.asarray(sim.registry.read("coordinates"))
        u = x - X
        ur = [float(u[a, 0]) for a in nodes]        # along x = radial at y = 0
        k = int(np.argmax(np.abs(u[top, 0])))
        d = flow.diagnostics()
        shear = np.asarray(sim.registry.read("film_shear"))
        rows.append((sim.t, ur[0], ur[1], float(u[top, 0][k]), float(X[top, 0][k]),
                     float(np.abs(shear[:, 0]).max()), d["film.pressure_max"],
                     wcm_pool.stack_fill(sim), d["film.front0"]))
    wall = time.perf_counter() - t0
    sim.close()
    names = ("t", "u_top", "u_ply", "u_max", "u_max_x", "tau_max", "p_max", "stack_fill",
             "front")
    data = {k: np.array(v) for k, v in zip(names, zip(*rows))}
    np.savez(os.path.join(out, f"{case}.npz"), wall=wall, rim=rim,
             failed="" if failed is None else failed, **data)
    print(f"{case}: {len(rows)} steps, {wall:.0f} s, failed: {failed}")


def plot(out, fast=3.0):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = {}
    for c in COLORS:
        f = os.path.join(out, f"{c}.npz")
        if os.path.exists(f):
            cases[c] = dict(np.load(f))
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for c, h in cases.items():
        ls = "--" if c.endswith("noshear") else "-"
        t_close = h["t"][-1] if str(h["failed"]) == "" else None
        lab = c.replace("_noshear", ", no shear load")
        ax = b if c.startswith("q_") else a
        s = T_CLOSE / (fast if c.startswith("fast") else 1.0)
        ax.plot(h["t"] / s, 1e3 * h["u_top"], color=COLORS[c], ls=ls, label=f"{lab}: top")
        ax.plot(h["t"] / s, 1e3 * h["u_ply"], color=COLORS[c], ls=ls, lw=0.8,
                label=f"{lab}: bottom of the top ply")
        i = int(np.argmax(np.abs(h["u_top"])))
        print(f"{c}: rim r = {float(h['rim']):.2f} mm; top u_r at the rim max "
              f"{1e3 * h['u_top'][i]:+.2f} µm at t = {h['t'][i]:.2f} s, end "
              f"{1e3 * h['u_top'][-1]:+.2f} µm; bottom of the top ply end "
              f"{1e3 * h['u_ply'][-1]:+.2f} µm; largest top |u_x| "
              f"{1e3 * np.abs(h['u_max']).max():.2f} µm; max |τ_x| "
              f"{h['tau_max'].max():.3g} MPa; p_max {h['p_max'].max():.3g} MPa; stack "
              f"fill end {h['stack_fill'][-1]:.4f}; run {float(h['wall']):.0f} s"
              + ("" if t_close else f"; STOPPED: {str(h['failed'])[:160]}"))
    for c in ("strip", "fast"):
        if c in cases and f"{c}_noshear" in cases:
            h, g = cases[c], cases[f"{c}_noshear"]
            n = min(len(h["t"]), len(g["t"]))
            d = h["u_top"][:n] - g["u_top"][:n]
            i = int(np.argmax(np.abs(d)))
            print(f"{c}: the shear load moves the rim's top by at most {1e3 * d[i]:+.3f} µm "
                  f"(t = {h['t'][i]:.2f} s); run time with/without {float(h['wall']):.0f} / "
                  f"{float(g['wall']):.0f} s")
    for ax, what in ((a, "plane strain strip: base and 3× faster closing"),
                     (b, "3D quarter model, no shear load: strip and disc pool")):
        ax.set_xlabel("t / closing time (1)")
        ax.set_ylabel("in-plane (radial) displacement at the pool rim (µm)")
        ax.set_title(what)
        ax.legend(fontsize=7)
    fig.suptitle("Flow-induced fiber displacement at the rim of the resin pool")
    fig.savefig(os.path.join(out, "wcm_pool_rim.png"), dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join("out", "wcm_pool_rim"))
    ap.add_argument("--case", choices=list(COLORS))
    ap.add_argument("--quick", action="store_true", help="coarse mesh, first 12 s")
    ap.add_argument("--fast", type=float, default=3.0)
    ap.add_argument("--plot", action="store_true")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    if args.case:
        run(args.case, args.out, args.quick, args.fast)
    if args.plot:
        plot(args.out, args.fast)


if __name__ == "__main__":
    main()
