"""Time and memory of examples/dry_compaction_large.toml: 101 400 elements, implicit forming.

Runs the scene (all of its 1 s of process, or up to ``--end`` and extrapolated linearly
in the process time to 1 s: the load steps are alike once the stack is in contact) and
prints wall and CPU time (the CPU time of this process tells the cost on a shared
machine), Newton and Krylov iterations, AMG builds, peak resident memory and
the machine's load. BLAS single-threaded as in benchmarks/implicit_scaling.py.

With ``--sizes 30 65 130`` every size runs in its own process (``--solvers`` each) and
the growth exponent of the CPU time per Newton iteration and per second of process with
the unknowns is printed per solver (least squares on log–log).

Usage: python benchmarks/dry_compaction_large.py [--end 0.3] [--elements 130]
       [--solver auto] [--smoother line_gauss_seidel]
       [--sizes 30 65 130 [--solvers auto superlu]] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

SCENE = os.path.join(os.path.dirname(__file__), "..", "examples", "dry_compaction_large.toml")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--end", type=float, default=1.0, help="process time to run, s")
    ap.add_argument("--elements", type=int, default=None, help="elements per side")
    ap.add_argument("--solver", default=None, help="forming.implicit.solver")
    ap.add_argument("--smoother", default=None, help="forming.implicit.amg.smoother")
    ap.add_argument("--quick", action="store_true", help="12 x 12 elements, 0.2 s (CI)")
    ap.add_argument("--sizes", type=int, nargs="+", help="elements per side, one process each")
    ap.add_argument("--solvers", nargs="+", default=["auto"], help="with --sizes")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.sizes:
        return growth(args)
    if args.child:
        args.elements, args.solver = int(args.child[0]), args.child[1]
    import tomllib

    from wcm_core import Simulation

    with open(SCENE, "rb") as fh:
        sc = tomllib.load(fh)
    if args.quick:
        args.elements, args.end = 12, 0.2
    if args.elements:
        sc["mesh"]["elements"] = [args.elements, args.elements]
    if args.solver:
        sc["forming"]["implicit"]["solver"] = args.solver
    if args.smoother:
        sc["forming"]["implicit"]["amg"] = {"smoother": args.smoother}
    sc["time"]["end"] = args.end
    t0 = time.perf_counter()
    sim = Simulation(sc)
    setup = time.perf_counter() - t0
    f = next(m for m in sim.submodels if m.section == "forming")
    it = f.implicit
    print(f"{sim.mesh.n_elements} elements, {sim.mesh.n_nodes} nodes, "
          f"{int(it.free.sum())} unknowns; set-up {setup:.1f} s; load "
          f"{os.getloadavg()[0]:.1f}", flush=True)
    t0, c0 = time.perf_counter(), time.process_time()
    while not sim.done:
        sim.step()
        s = it.summary()
        print(f"  t = {sim.t:.3f} s: {time.perf_counter() - t0:8.1f} s wall, "
              f"{time.process_time() - c0:8.1f} s CPU, Newton "
              f"{s['newton_iterations']}, Krylov {s['krylov_iterations']}, builds "
              f"{s['amg_builds']}, load {os.getloadavg()[0]:.1f}", flush=True)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    res = sim.finish()
    s = res.summary["submodels"]["forming"]
    mem = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    its = s["newton_iterations"]
    print(f"process {args.end:g} s in {wall:.1f} s wall, {cpu:.1f} s CPU (1 s of process ≈ "
          f"{wall / args.end:.0f} s wall, {cpu / args.end:.0f} s CPU), {s['load_steps']} load "
          f"steps, {its} Newton iterations ({wall / max(its, 1):.2f} s wall, "
          f"{cpu / max(its, 1):.2f} s CPU each), "
          f"{s['krylov_iterations']} Krylov iterations in {s['linear_solves']} solves "
          f"(max {s['max_krylov_iterations']}), {s['amg_builds']} AMG builds, peak memory "
          f"{mem:.0f} MB, load {os.getloadavg()[0]:.1f}")
    d = f.diagnostics()
    print(f"punch force {d['punch.force_normal']:.4g} N at t = {sim.t:g} s")
    if args.child:
        print(json.dumps({"unknowns": int(it.free.sum()), "cpu": cpu, "newton": its,
                          "krylov": s["krylov_iterations"], "solves": s["linear_solves"],
                          "mem": mem, "force": float(d["punch.force_normal"])}))


def growth(args):
    """Run every size and solver in its own process; print a table and the exponents."""
    import child_runs  # benchmarks/child_runs.py, next to this script
    import numpy as np

    print(f"{'elements':>8} {'unknowns':>8} {'solver':>8} {'Newton':>6} {'CPU s/it':>8} "
          f"{'CPU s/1 s':>9} {'Kry/sol':>7} {'MB':>6} {'load':>5} {'force N':>8}", flush=True)
    rows = {s: [] for s in args.solvers}
    for n in args.sizes:
        for solver in args.solvers:
            r = child_runs.run_child(__file__, [n, solver, "--end", args.end])
            if r is None:
                print(f"{n:>8} {solver:>8} failed", flush=True)
                continue
            r["per_it"] = r["cpu"] / max(r["newton"], 1)
            r["per_s"] = r["cpu"] / args.end
            rows[solver].append(r)
            print(f"{n * n * 6:>8} {r['unknowns']:>8} {solver:>8} {r['newton']:>6} "
                  f"{r['per_it']:>8.2f} {r['per_s']:>9.1f} "
                  f"{r['krylov'] / max(r['solves'], 1):>7.1f} {r['mem']:>6.0f} "
                  f"{r['load']:>5.1f} {r['force']:>8.4g}", flush=True)
    for solver, rs in rows.items():
        if len(rs) >= 2:
            x = np.log([r["unknowns"] for r in rs])
            e1 = np.polyfit(x, np.log([r["per_it"] for r in rs]), 1)[0]
            e2 = np.polyfit(x, np.log([r["per_s"] for r in rs]), 1)[0]
            print(f"growth exponent with unknowns, {solver}: CPU per Newton iteration "
                  f"{e1:.2f}, CPU per second of process {e2:.2f}", flush=True)


if __name__ == "__main__":
    main()
