"""Cost of the monolithic u–p solve against mesh size: block-AMG GMRES, reused or fresh.

The squeeze strip (`wcm_coupling.cases.squeeze_strip_scene`, in-plane blocked) refined in
both directions, nx × nx/4 × 2 hexahedra (100 mm × 25 mm), two coupling steps of the
monolithic scheme with the implicit forming integrator. Every case runs in its own
Python process (its peak resident memory ``ru_maxrss`` and CPU time are its own); the
1-minute load average is printed with every row (the machine is shared: compare within
a table). Per case: Newton iterations, wall and CPU time per Newton iteration, GMRES
iterations per solve (mean and largest), AMG builds, the preconditioner's set-up
(Schur matrix + both hierarchies) and GMRES time per iteration (wall/CPU), peak memory, and the
largest pressure difference to the direct solve (or to the fresh block solve above
``--direct-max``). Solvers:

- ``direct``  SuperLU with static pivots on the cached pattern (below ``--direct-max``),
- ``old``     block-AMG GMRES as before this study: both hierarchies built for every
              Newton iteration (``MonolithicCoupling.reuse_block_hierarchy = False``), the
              Schur AMG with pyamg's symmetric strength (``block_schur_strength =
              "symmetric"``),
- ``fresh``   both hierarchies built for every Newton iteration, the Schur AMG with the
              evolution strength (the new default),
- ``reuse``   block-AMG GMRES, the hierarchies kept across Newton iterations and coupling
              steps (``wcm_coupling.block_solve.BlockSolver``, the default).

``--geometry`` adds a table of Newton iterations with and without the flow's geometry
Jacobian H = ∂(A p − b)/∂x (``newton.geometry_jacobian``) on the direct solve.

Usage: python benchmarks/monolithic_scaling.py [--sizes 56 112 224 460] [--direct-max 30000]
       [--geometry 40 80] [--flow-solver direct|amg] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import child_runs  # noqa: E402  (benchmarks/child_runs.py, next to this script)
import numpy as np  # noqa: E402


def strip_scene(nx, solver, geometry=True, flow_solver="direct"):
    """The nx × nx/4 × 2 squeeze strip, monolithic, with the linear solver ``solver``
    (and ``flow_solver`` for the flow's own step after each converged coupling step)."""
    from wcm_coupling.cases import squeeze_strip_scene

    sc = squeeze_strip_scene("blocked", nx=nx, end=0.1, dt=0.05)
    sc["flow"]["solver"] = {"kind": flow_solver}
    sc["mesh"]["elements"] = [nx, nx // 4]
    sc["mesh"]["size"] = [100.0, 100.0 * (nx // 4) / nx]
    sc["forming"] = {"integrator": "implicit"}
    sc["coupling"] = {"scheme": "monolithic",
                      "newton": {"direct_max_dofs": 10**9 if solver == "direct" else 1,
                                 "geometry_jacobian": geometry}}
    sc["output"] = {"vtu": False, "plots": False}
    return sc


def case(nx, solver, geometry=True, flow_solver="direct"):
    """One run in this process; returns its measurements."""
    import resource

    from wcm_core import Simulation
    from wcm_coupling.monolithic import MonolithicCoupling

    MonolithicCoupling.reuse_block_hierarchy = solver not in ("fresh", "old")
    MonolithicCoupling.block_schur_strength = "symmetric" if solver == "old" else "evolution"
    sim = Simulation(strip_scene(nx, solver, geometry, flow_solver))
    t0, c0 = time.perf_counter(), time.process_time()
    while not sim.done:
        sim.step()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    c = sim.finish().summary["coupling"]
    p = np.asarray(sim.registry.read("pressure"))
    np.save(f"/tmp/monolithic_scaling_p_{nx}_{solver}_{int(geometry)}.npy", p)
    f = next(m for m in sim.submodels if m.section == "forming")
    its = max(c["iterations"], 1)
    return {"nodes": sim.mesh.n_nodes, "unknowns": int(f.implicit.free.sum()) + sim.mesh.n_nodes,
            "iterations": c["iterations"], "wall": wall, "cpu": cpu, "per_it": wall / its,
            "cpu_it": cpu / its, "krylov": c.get("krylov_iterations", 0),
            "kmax": c.get("max_krylov_iterations", 0), "builds": c.get("amg_builds", 0),
            "setup": c.get("block_setup_time", 0.0) / its,
            "gmres": c.get("block_solve_time", 0.0) / its,
            "setup_cpu": c.get("block_setup_cpu", 0.0) / its,
            "gmres_cpu": c.get("block_solve_cpu", 0.0) / its,
            "mem": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def run_child(args):
    """Run one case in a fresh process; its result dict (or None when it failed)."""
    return child_runs.run_child(__file__, args)


def exponent(rows, key="per_it"):
    """Least-squares slope of log(rows[key]) on log(unknowns)."""
    if len(rows) < 2:
        return float("nan")
    return float(np.polyfit(np.log([r["unknowns"] for r in rows]),
                            np.log([r[key] for r in rows]), 1)[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[56, 112, 224, 460])
    ap.add_argument("--solvers", nargs="+", default=["direct", "old", "fresh", "reuse"],
                    choices=("direct", "old", "fresh", "reuse"))
    ap.add_argument("--direct-max", type=int, default=30000,
                    help="skip the direct solve above this many unknowns")
    ap.add_argument("--geometry", type=int, nargs="*", default=[40, 80],
                    help="sizes of the table with/without the geometry Jacobian")
    ap.add_argument("--quick", action="store_true", help="sizes 16 24, geometry 16 (CI)")
    ap.add_argument("--flow-solver", default="direct", choices=("direct", "amg"),
                    help="the flow's pressure solver (its own step after each coupling "
                         "step after each coupling step; the strip's default: direct)")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        nx, solver, geo, flow = (args.child + ["direct"])[:4]
        print(json.dumps(case(int(nx), solver, geo == "1", flow)))
        return
    if args.quick:
        args.sizes, args.geometry = [16, 24], [16]
    run_child([8, "reuse", 1])                     # compile (numba caches) outside timings
    print("monolithic u-p, squeeze strip nx x nx/4 x 2, two coupling steps "
          f"(OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}); times per Newton "
          "iteration", flush=True)
    print(f"{'nx':>4} {'unknowns':>8} {'solver':>6} {'Newton':>6} {'wall s':>7} {'cpu s':>7} "
          f"{'setup':>13} {'gmres':>13} {'Kry/sol':>7} {'Kry max':>7} {'builds':>6} "
          f"{'MB':>6} {'load':>5} {'|dp|/|p|':>8}", flush=True)
    rows = {s: [] for s in args.solvers}
    for nx in args.sizes:
        ref = None
        for s in args.solvers:
            unknowns = 2 * 3 * (nx + 1) * (nx // 4 + 1)   # u_z and p
            if s == "direct" and unknowns > args.direct_max:
                continue
            r = run_child([nx, s, 1, args.flow_solver])
            if r is None:
                print(f"{nx:>4} {'':>8} {s:>6} failed", flush=True)
                continue
            rows[s].append(r)
            p = np.load(f"/tmp/monolithic_scaling_p_{nx}_{s}_1.npy")
            ref = p if ref is None else ref
            dp = float(np.abs(p - ref).max() / np.abs(ref).max())
            kps = r["krylov"] / max(r["iterations"], 1)
            print(f"{nx:>4} {r['unknowns']:>8} {s:>6} {r['iterations']:>6} "
                  f"{r['per_it']:>7.3f} {r['cpu_it']:>7.3f} "
                  f"{r['setup']:>6.3f}/{r['setup_cpu']:<6.3f} "
                  f"{r['gmres']:>6.3f}/{r['gmres_cpu']:<6.3f} {kps:>7.1f} "
                  f"{r['kmax']:>7} {r['builds']:>6} {r['mem']:>6.0f} {r['load']:>5.1f} "
                  f"{dp:>8.1e}", flush=True)
    print("growth exponent with unknowns (wall per Newton iteration / set-up + GMRES): "
          + ", ".join(f"{s} {exponent(v):.2f}"
                      + (f" / {exponent(v, 'setup'):.2f} + {exponent(v, 'gmres'):.2f}"
                         if s != "direct" else "")
                      for s, v in rows.items() if len(v) >= 2), flush=True)
    if args.geometry:
        print("\nNewton iterations with / without the geometry Jacobian dA/dx (direct)",
              flush=True)
        print(f"{'nx':>4} {'unknowns':>8} {'with':>5} {'without':>7} {'wall with':>9} "
              f"{'without':>7} {'|dp|/|p|':>8}", flush=True)
        for nx in args.geometry:
            a, b = run_child([nx, "direct", 1]), run_child([nx, "direct", 0])
            if a is None or b is None:
                print(f"{nx:>4} failed", flush=True)
                continue
            pa = np.load(f"/tmp/monolithic_scaling_p_{nx}_direct_1.npy")
            pb = np.load(f"/tmp/monolithic_scaling_p_{nx}_direct_0.npy")
            print(f"{nx:>4} {a['unknowns']:>8} {a['iterations']:>5} {b['iterations']:>7} "
                  f"{a['wall']:>9.2f} {b['wall']:>7.2f} "
                  f"{float(np.abs(pa - pb).max() / np.abs(pa).max()):>8.1e}", flush=True)


if __name__ == "__main__":
    main()
