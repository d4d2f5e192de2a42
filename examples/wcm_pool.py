"""WCM with a resin pool (examples/wcm_pool.toml): the film front, the porous fronts, the
film pressure on the punch.

Runs the scene and plots, from its history,

- wcm_pool_fronts.png: the film front on the top surface (the farthest wetted film node
  from the pool's centre), the porous front's depth below the top at the pool centre and
  at x = 20 mm, and the filled fraction of the stack's pores (film excluded), against
  time;
- wcm_pool_pressure.png: the peak film pressure and where it sits, and the resin force
  on the punch (the film's ∫ p da).

``--fast K`` adds the same scene closed K times faster (times scaled to the closing).
``--shape disc`` (or ``strip3d``) runs the 3D quarter model instead (25 × 25 mm,
symmetry at x = 0 and y = 0, vents along the bottom edges of both walls, 12 × 12 × 6
elements, Δt = 0.2 s): a disc pool of the strip's volume (625 mm³ in the quarter) and
thickness (5 mm), radius 12.6 mm, or the strip over x ≤ 5 mm across the full width.
Prints the numbers docs/flow.md quotes: time to impregnation (stack filled fraction
≥ 0.999), peak film pressure and its position, the resin balance, the run time.

    python examples/wcm_pool.py [--out out/wcm_pool] [--quick] [--fast K] [--shape S]
    python examples/wcm_pool.py --out OUT --compare disc=D/base.npz strip=S/base.npz ...

Each run writes OUT/base.npz (OUT/fast.npz) with its history; ``--only-fast`` skips the
base closing; ``--compare`` plots earlier runs' fronts together (OUT/wcm_pool_compare.png).

``--quick``: a coarse mesh (12 elements along x; 3D: 6 × 6) and the first 12 s (what the
tests run).
ParaView: OUT/base/result.pvd, colour by ``fill_factor``, ``pressure`` or
``film_thickness``.
"""

import argparse
import copy
import math
import os
import time

import numpy as np

import wcm_core
from wcm_core.errors import RunError
from wcm_core.scene import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
COLORS = {"base": "tab:blue", "fast": "tab:red"}


TOP = 3.3            # stack top (mm)
#: the 3D quarter model's disc: the strip's 625 mm³ (5 mm over x ≤ 5 mm, y ≤ 25 mm) laid
#: 5 mm thick
DISC_RADIUS = math.sqrt(4 * 625.0 / 5.0 / math.pi)


def quarter(sc, shape, quick=False):
    """Turn the plane-strain scene ``sc`` into the 3D quarter model (module doc) with a
    ``"disc"`` or ``"strip3d"`` pool (in place; returns sc)."""
    sc["mesh"]["size"] = [25.0, 25.0]
    sc["mesh"]["elements"] = [6, 6] if quick else [12, 12]
    sc["mesh"]["sets"] = {"outlet": {"box": [24.9, -0.1, -0.1, 25.1, 25.1, 0.1]},
                          "outlet2": {"box": [-0.1, 24.9, -0.1, 25.1, 25.1, 0.1]}}
    sc["flow"]["vents"] = ["outlet", "outlet2"]
    sc["flow"]["front_probes"] = []
    sc["time"]["step"] = 0.2
    film = sc["flow"]["film"]
    if shape == "disc":
        film["pools"] = [{"centre": [0.0, 0.0, TOP], "radius": DISC_RADIUS,
                          "volume": 625.0}]
    else:
        film["pools"] = [{"centre": [0.0, 0.0, TOP], "half_size": [5.0, 25.0],
                          "volume": 625.0}]
    return sc


def load(quick=False, fast=1.0, shape="strip"):
    """The scene of examples/wcm_pool.toml (coarse with ``quick``, closed ``fast``× faster,
    ``shape`` "disc" or "strip3d": the 3D quarter model)."""
    with open(os.path.join(HERE, "wcm_pool.toml"), "rb") as fh:
        sc = tomllib.load(fh)
    if quick:
        sc["mesh"]["elements"] = [12, 1]
        sc["time"]["end"] = 12.0
        sc["time"]["step"] = 0.2
        sc["flow"]["front_probes"] = [dict(p, n=101) for p in sc["flow"]["front_probes"]]
    if shape != "strip":
        quarter(sc, shape, quick)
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


def bottom_front(sim, radial=False):
    """Porous front on the bottom face: the farthest bottom node (in x; ``radial``: from
    the z axis) with f ≥ 1/2 (−1: none yet)."""
    x = sim.mesh.points
    f = np.asarray(sim.registry.read("fill_factor"))
    wet = np.isclose(x[:, 2], x[:, 2].min()) & (f >= 0.5)
    r = np.hypot(x[:, 0], x[:, 1]) if radial else x[:, 0]
    return float(r[wet].max()) if wet.any() else -1.0


def depth_front(sim, x0):
    """Depth (mm, current geometry) of the porous front below the top at x = x0 (the
    node column at y = 0 nearest to it): the lowest node of that column with f ≥ 1/2."""
    X = sim.mesh.points
    xs = X[np.isclose(X[:, 1], 0.0), 0]
    col = np.isclose(X[:, 0], xs[np.argmin(np.abs(xs - x0))]) & np.isclose(X[:, 1], 0.0)
    x = np.asarray(sim.registry.read("coordinates"))[col]
    f = np.asarray(sim.registry.read("fill_factor"))[col]
    wet = f >= 0.5
    return float(x[:, 2].max() - x[wet, 2].min()) if wet.any() else 0.0


def run(sc, out, radial=False):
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
        rows.append((sim.t, d["film.front0"], bottom_front(sim, radial),
                     depth_front(sim, 0.0),
                     depth_front(sim, 20.0),
                     stack_fill(sim), d["film.pressure_max"], d["film.peak_x"],
                     d["film.force"], d["film.thickness_min"], d["balance_error"]))
    wall = time.perf_counter() - t0
    if failed is None:       # a failed step has written its summary and closed the run
        sim.finish()
    names = ("t", "film_front", "bottom_front", "depth0", "depth20", "stack_fill", "p_max",
             "p_max_x", "force", "h_min", "balance")
    return {k: np.array(v) for k, v in zip(names, zip(*rows))} | {"wall": wall,
                                                                 "failed": failed}


def report(name, h):
    full = np.flatnonzero(h["stack_fill"] >= 0.999)
    k = int(np.argmax(h["p_max"]))
    print(f"{name}: run time {h['wall']:.1f} s; stack filled fraction at the end "
          f"{h['stack_fill'][-1]:.4f}"
          + (f", >= 0.999 at t = {h['t'][full[0]]:.2f} s" if full.size else "")
          + f"; film reaches the wall at t = {first(h, 'film_front', 24.9):.2f} s; the "
          f"porous front first reaches the bottom at t = {first(h, 'bottom_front', 0.0):.2f} s "
          f"and the bottom at the wall at t = {first(h, 'bottom_front', 24.9):.2f} s; "
          f"front depth at x = 0 / 20 mm at half the closing "
          f"{np.interp(0.5 * h['t'][-1], h['t'], h['depth0']):.2f} / "
          f"{np.interp(0.5 * h['t'][-1], h['t'], h['depth20']):.2f} mm; peak film "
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

    fig, (a, b, c3) = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    for name, h in cases.items():
        c, s = COLORS[name], t_close[name]
        lw = 3.0 if name == "base" else 1.5      # the cases overlap in scaled time
        a.plot(h["t"] / s, h["film_front"], color=c, lw=lw, label=name)
        b.plot(h["t"] / s, h["depth0"], color=c, lw=lw, label=f"{name}: x = 0 (pool centre)")
        b.plot(h["t"] / s, h["depth20"], color=c, lw=lw, ls="--", label=f"{name}: x = 20 mm")
        c3.plot(h["t"] / s, h["stack_fill"], color=c, lw=lw, label=name)
    a.set_xlabel("t / closing time (1)")
    a.set_ylabel("film front on the top surface, from the pool centre (mm)")
    a.legend(fontsize=8)
    b.set_xlabel("t / closing time (1)")
    b.set_ylabel("porous front depth below the top (mm)")
    b.legend(fontsize=8)
    c3.set_xlabel("t / closing time (1)")
    c3.set_ylabel("filled fraction of the stack's pores (1)")
    c3.legend(fontsize=8)
    fig.suptitle("Resin pool under a closing punch: the film front and the porous front")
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
    b.set_ylabel("resin force on the punch (N per mm width)")
    b.legend(fontsize=8)
    fig.suptitle("Film pressure on the punch")
    fig.savefig(os.path.join(out, "wcm_pool_pressure.png"), dpi=120)
    plt.close(fig)


def compare(files, out):
    """Film front, porous front on the bottom and the filled fraction of several runs
    against t / closing time (``files``: label → npz of :func:`main`)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
    for (label, path), c in zip(files.items(), plt.rcParams["axes.prop_cycle"].by_key()["color"]):
        h = dict(np.load(path))
        s = float(h["t_close"]) if "t_close" in h else float(h["t"][-1])
        axes[0].plot(h["t"] / s, h["film_front"], color=c, label=f"{label}: film (top)")
        axes[0].plot(h["t"] / s, np.where(h["bottom_front"] < 0, np.nan, h["bottom_front"]),
                     color=c, ls="--", label=f"{label}: porous front on the bottom")
        axes[1].plot(h["t"] / s, h["stack_fill"], color=c, label=label)
        axes[2].semilogy(h["t"] / s, np.maximum(h["p_max"], 1e-9), color=c, label=label)
    axes[0].set_ylabel("front, distance from the pool centre (mm)")
    axes[1].set_ylabel("filled fraction of the stack's pores (1)")
    axes[2].set_ylabel("peak film pressure (MPa)")
    for ax in axes:
        ax.set_xlabel("t / closing time (1)")
        ax.legend(fontsize=7)
    fig.suptitle("Resin pool under a closing punch: film front and porous front")
    fig.savefig(os.path.join(out, "wcm_pool_compare.png"), dpi=120)
    plt.close(fig)
    return files


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join("out", "wcm_pool"))
    ap.add_argument("--quick", action="store_true", help="coarse mesh, first 12 s")
    ap.add_argument("--fast", type=float, default=None, help="also close K times faster")
    ap.add_argument("--shape", choices=("strip", "disc", "strip3d"), default="strip",
                    help="the plane-strain strip, or the 3D quarter model's disc or strip")
    ap.add_argument("--only-fast", action="store_true", help="run the faster closing only")
    ap.add_argument("--compare", nargs="+", metavar="LABEL=NPZ",
                    help="plot the fronts of earlier runs (OUT/base.npz, OUT/fast.npz) "
                    "together into OUT/wcm_pool_compare.png and stop")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    if args.compare:
        return compare(dict(c.split("=", 1) for c in args.compare), args.out)
    cases, t_close = {}, {}
    variants = {"base": 1.0} | ({"fast": args.fast} if args.fast else {})
    if args.only_fast:
        variants.pop("base")
    for name, k in variants.items():
        sc = load(args.quick, k, args.shape)
        if args.quick:
            sc["output"] = {"vtu": False, "plots": False}
        cases[name] = run(copy.deepcopy(sc), os.path.join(args.out, name),
                          radial=args.shape == "disc")
        np.savez(os.path.join(args.out, f"{name}.npz"), **{
            k: v for k, v in cases[name].items() if k != "failed"},
            failed="" if cases[name]["failed"] is None else cases[name]["failed"],
            t_close=22.7 / k)
        t_close[name] = 22.7 / k
        report(name, cases[name])
    plot(cases, args.out, t_close)
    return cases


if __name__ == "__main__":
    main()
