"""WCM with a resin pool (examples/wcm_pool.toml): the film front, the porous fronts, the
film pressure on the punch.

Runs the scene and plots, from its history,

- wcm_pool_fronts.png: the film front on the top surface (the farthest wetted film node
  from the pool's centre) and the porous front in plane at the bottom face, against
  time; the filled fraction of the stack's pores (film excluded);
- wcm_pool_pressure.png: the peak film pressure and where it sits, and the resin force
  on the punch (the film's ∫ p da).

``--fast K`` adds the same scene closed K times faster (times scaled to the closing).
Prints the numbers docs/flow.md quotes: time to impregnation (stack filled fraction
≥ 0.999), peak film pressure and its position, the resin balance, the run time.

    python examples/wcm_pool.py [--out out/wcm_pool] [--quick] [--fast K]

``--quick``: a coarse mesh (12 elements along x) and the first 12 s (what the tests run).
ParaView: OUT/base/result.pvd, colour by ``fill_factor``, ``pressure`` or
``film_thickness``.
"""

import argparse
import copy
import os
import time

import numpy as np

import wcm_core
from wcm_core.errors import RunError
from wcm_core.scene import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
COLORS = {"base": "tab:blue", "fast": "tab:red"}


def load(quick=False, fast=1.0):
    """The scene of examples/wcm_pool.toml (coarse with ``quick``, closed ``fast``× faster)."""
    with open(os.path.join(HERE, "wcm_pool.toml"), "rb") as fh:
        sc = tomllib.load(fh)
    if quick:
        sc["mesh"]["elements"] = [12, 1]
        sc["time"]["end"] = 12.0
        sc["time"]["step"] = 0.2
        sc["flow"]["front_probes"] = [dict(p, n=101) for p in sc["flow"]["front_probes"]]
    if fast != 1.0:
        punch = sc["tools"][0]
        punch["velocity"] = [[t / fast, [v * fast for v in vel]]
                             for t, vel in punch["velocity"]]
        sc["time"]["end"] /= fast
        sc["time"]["step"] /= fast
    return sc


def stack_fill(sim):
    """Filled fraction of the stack's pores, the film's volume left out."""
    flow = next(s for s in sim.submodels if s.section == "flow")
    pore = flow.resin.pore - flow.film.volume
    resin = np.minimum(flow.resin.volume, flow.resin.pore) * pore / flow.resin.pore
    return float(resin.sum() / pore.sum())


def bottom_front(sim):
    """Porous front on the bottom face: the farthest bottom node (in x) with f ≥ 1/2."""
    x = sim.mesh.points
    f = np.asarray(sim.registry.read("fill_factor"))
    wet = np.isclose(x[:, 2], x[:, 2].min()) & (f >= 0.5)
    return float(x[wet, 0].max()) if wet.any() else 0.0


def run(sc, out):
    """Run step by step; return the history columns the plots need (dict of arrays)."""
    sim = wcm_core.Simulation(sc, out_dir=out, progress=True)
    flow = next(s for s in sim.submodels if s.section == "flow")
    rows, t0, failed = [], time.perf_counter(), None
    while not sim.done:
        try:
            sim.step()
        except RunError as exc:   # the outputs up to here stay; summary.json says why
            failed = str(exc)
            break
        d = flow.diagnostics()
        rows.append((sim.t, d["film.front0"], bottom_front(sim), d["front.top"],
                     stack_fill(sim), d["film.pressure_max"], d["film.peak_x"],
                     d["film.force"], d["film.thickness_min"], d["balance_error"]))
    wall = time.perf_counter() - t0
    if failed is None:       # a failed step has written its summary and closed the run
        sim.finish()
    names = ("t", "film_front", "bottom_front", "top_front", "stack_fill", "p_max",
             "p_max_x", "force", "h_min", "balance")
    return {k: np.array(v) for k, v in zip(names, zip(*rows))} | {"wall": wall,
                                                                 "failed": failed}


def report(name, h):
    full = np.flatnonzero(h["stack_fill"] >= 0.999)
    k = int(np.argmax(h["p_max"]))
    print(f"{name}: run time {h['wall']:.1f} s; stack filled fraction at the end "
          f"{h['stack_fill'][-1]:.4f}"
          + (f", >= 0.999 at t = {h['t'][full[0]]:.2f} s" if full.size else "")
          + f"; film reaches the wall at t = {first(h, 'film_front', 24.9):.2f} s, the "
          f"bottom front at t = {first(h, 'bottom_front', 24.9):.2f} s; peak film "
          f"pressure {h['p_max'][k]:.4g} MPa at x = {h['p_max_x'][k]:.2f} mm, "
          f"t = {h['t'][k]:.2f} s; punch resin force max {h['force'].max():.4g} N; "
          f"worst |balance| {np.abs(h['balance']).max():.2e}"
          + ("" if h["failed"] is None else f"; STOPPED at t = {h['t'][-1]:.2f} s: "
             f"{h['failed'][:300]}"))


def first(h, key, level):
    hit = np.flatnonzero(h[key] >= level)
    return float(h["t"][hit[0]]) if hit.size else float("nan")


def plot(cases, out, t_close):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for name, h in cases.items():
        c, s = COLORS[name], t_close[name]
        a.plot(h["t"] / s, h["film_front"], color=c, label=f"{name}: film front (top)")
        a.plot(h["t"] / s, h["bottom_front"], color=c, ls="--",
               label=f"{name}: porous front (bottom)")
        b.plot(h["t"] / s, h["stack_fill"], color=c, label=name)
    a.set_xlabel("t / closing time (1)")
    a.set_ylabel("front position x (mm)")
    a.legend(fontsize=8)
    b.set_xlabel("t / closing time (1)")
    b.set_ylabel("filled fraction of the stack's pores (1)")
    b.legend(fontsize=8)
    fig.suptitle("Resin pool under a closing punch: film and porous fronts")
    fig.savefig(os.path.join(out, "wcm_pool_fronts.png"), dpi=120)
    plt.close(fig)

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for name, h in cases.items():
        c, s = COLORS[name], t_close[name]
        a.semilogy(h["t"] / s, np.maximum(h["p_max"], 1e-9), color=c, label=name)
        b.plot(h["t"] / s, h["force"], color=c, label=name)
    a.set_xlabel("t / closing time (1)")
    a.set_ylabel("peak film pressure (MPa)")
    a.legend(fontsize=8)
    b.set_xlabel("t / closing time (1)")
    b.set_ylabel("resin force on the punch, ∫ p da (N per mm width)")
    b.legend(fontsize=8)
    fig.suptitle("Film pressure on the punch")
    fig.savefig(os.path.join(out, "wcm_pool_pressure.png"), dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join("out", "wcm_pool"))
    ap.add_argument("--quick", action="store_true", help="coarse mesh, first 12 s")
    ap.add_argument("--fast", type=float, default=None, help="also close K times faster")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    cases, t_close = {}, {}
    variants = {"base": 1.0} | ({"fast": args.fast} if args.fast else {})
    for name, k in variants.items():
        sc = load(args.quick, k)
        if args.quick:
            sc["output"] = {"vtu": False, "plots": False}
        cases[name] = run(copy.deepcopy(sc), os.path.join(args.out, name))
        t_close[name] = 23.0 / k
        report(name, cases[name])
    plot(cases, args.out, t_close)
    return cases


if __name__ == "__main__":
    main()
