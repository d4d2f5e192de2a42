"""Time and memory of examples/dry_compaction_large.toml: 101 400 elements, implicit forming.

Runs the scene (all of its 1 s of process, or up to ``--end`` and extrapolated linearly
in the process time to 1 s: the load steps are alike once the stack is in contact) and
prints wall time, Newton and Krylov iterations, AMG builds, peak resident memory and
the machine's load. BLAS single-threaded as in benchmarks/implicit_scaling.py.

Usage: python benchmarks/dry_compaction_large.py [--end 0.3] [--elements 130]
       [--solver auto] [--quick]
"""

from __future__ import annotations

import argparse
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
    ap.add_argument("--quick", action="store_true", help="12 x 12 elements, 0.2 s (CI)")
    args = ap.parse_args(argv)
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
    sc["time"]["end"] = args.end
    t0 = time.perf_counter()
    sim = Simulation(sc)
    setup = time.perf_counter() - t0
    f = next(m for m in sim.submodels if m.section == "forming")
    it = f.implicit
    print(f"{sim.mesh.n_elements} elements, {sim.mesh.n_nodes} nodes, "
          f"{int(it.free.sum())} unknowns; set-up {setup:.1f} s; load "
          f"{os.getloadavg()[0]:.1f}", flush=True)
    t0 = time.perf_counter()
    while not sim.done:
        sim.step()
        s = it.summary()
        print(f"  t = {sim.t:.3f} s: {time.perf_counter() - t0:8.1f} s, Newton "
              f"{s['newton_iterations']}, Krylov {s['krylov_iterations']}, builds "
              f"{s['amg_builds']}, load {os.getloadavg()[0]:.1f}", flush=True)
    wall = time.perf_counter() - t0
    res = sim.finish()
    s = res.summary["submodels"]["forming"]
    mem = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    its = s["newton_iterations"]
    print(f"process {args.end:g} s in {wall:.1f} s wall ({wall / args.end:.0f} s per s of "
          f"process: 1 s of process ≈ {wall / args.end:.0f} s), {s['load_steps']} load steps, "
          f"{its} Newton iterations ({wall / max(its, 1):.2f} s each), "
          f"{s['krylov_iterations']} Krylov iterations in {s['linear_solves']} solves "
          f"(max {s['max_krylov_iterations']}), {s['amg_builds']} AMG builds, peak memory "
          f"{mem:.0f} MB, load {os.getloadavg()[0]:.1f}")
    d = f.diagnostics()
    print(f"punch force {d['punch.force_normal']:.4g} N at t = {sim.t:g} s")


if __name__ == "__main__":
    main()
