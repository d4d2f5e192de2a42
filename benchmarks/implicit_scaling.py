"""Cost of the implicit forming integrator and the monolithic coupling against mesh size.

Every case runs in its own Python process (its peak resident memory, ``ru_maxrss``, is
then its own), all cases of a table in one run of this script (the machine is shared:
compare within a table; the 1-minute load average is printed with every row).

1. Forming only — the dry compaction stack (6 plies of 0.4 mm, one element each,
   2.5 mm elements in plane) with n × n elements in plane, laterally confined, closed
   2 % in one coupling step of two load steps: time per Newton iteration, split into
   residual evaluation (element kernel + contact), tangent (element stiffness +
   assembly) and linear solve; Krylov iterations per solve; AMG builds; peak memory;
   for the solvers

   - ``superlu``       SuperLU, COLAMD column ordering (scipy's default),
   - ``superlu-mmd``   SuperLU, MMD on AᵀA + A (``permc_spec="MMD_AT_PLUS_A"``),
   - ``pardiso``       MKL PARDISO (nested dissection; the optional extra, skipped when
                       pypardiso is not installed),
   - ``amg``           smoothed-aggregation CG, the hierarchy reused across Newton
                       iterations and load steps (the default above the crossover),
   - ``amg-line``      the same with line Gauss–Seidel on the finest level
                       (``amg.smoother = "line_gauss_seidel"``),
   - ``amg-smoothed``  the same with pyamg's smoothed prolongator
                       (``amg.prolongator = "smoothed"``),
   - ``amg-keep``      smoothed, and neither weak couplings dropped from the hierarchy
                       (``amg.drop = 0``) nor round-off entries pruned: the default
                       before 2026-12-17 06:00, and
   - ``amg-fresh``     the solver before this study: a new hierarchy every Newton
                       iteration, pyamg's default 500-block coarse level;

   the growth exponent of the cost per Newton iteration with size (least squares on
   log–log) per solver.
2. Monolithic u–p — the squeeze strip (`wcm_coupling.cases.squeeze_strip_scene`,
   in-plane blocked) refined in both directions, nx × ny × 2 elements, two coupling
   steps: time per Newton iteration, GMRES iterations, peak memory with the coupling's
   SuperLU and block-AMG GMRES.

BLAS, MKL (PARDISO) and numba run single-threaded (OPENBLAS_NUM_THREADS,
MKL_NUM_THREADS, NUMBA_NUM_THREADS = 1 unless set): on the loaded two-core machine
pyamg's setup (spectral radii by BLAS vector operations) took 5x longer with two BLAS
threads, PARDISO 3x longer with two MKL threads, and a threaded element-stiffness
launch once 30x longer; this benchmark compares the solvers, not the threading.

Usage: python benchmarks/implicit_scaling.py [--sizes 16 32 64 130] [--strips 100 200 460]
       [--solvers superlu amg ...] [--direct-max 90000] [--superlu-max 30000]
       [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import child_runs  # noqa: E402  (benchmarks/child_runs.py, next to this script)
import numpy as np  # noqa: E402

SOLVERS = ("superlu", "superlu-mmd", "pardiso", "amg", "amg-line", "amg-smoothed",
           "amg-keep", "amg-fresh")


def compaction_scene(n, solver):
    """The n × n × 6 dry compaction stack with the forming solver ``solver``."""
    return {
        "time": {"end": 0.1, "step": 0.1},
        "mesh": {"size": [2.5 * n, 2.5 * n], "elements": [n, n],
                 "plies": {"count": 6, "thickness": 0.4}},
        "preform": {"fiber_volume_content": 0.42},
        "materials": {"ncf": {"membrane": "udncf",
                              "compaction": {"law": "kit-exponential", "phi_ref": 0.12}}},
        "tools": [{"name": "punch", "side": "top", "velocity": [0.0, 0.0, -0.48]},
                  {"name": "plate", "side": "bottom"}],
        "boundary": [{"region": "left", "pin": ["x"]}, {"region": "right", "pin": ["x"]},
                     {"region": "front", "pin": ["y"]}, {"region": "back", "pin": ["y"]}],
        "forming": {"integrator": "implicit",
                    "implicit": {"solver": solver, "step": {"initial": 0.05}}},
        "output": {"vtu": False, "plots": False},
    }


class Timer:
    """Wrap methods of an object and add up their wall time."""

    def __init__(self):
        self.t = {}

    def wrap(self, obj, name, key):
        f = getattr(obj, name)

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                self.t[key] = self.t.get(key, 0.0) + time.perf_counter() - t0

        setattr(obj, name, timed)


def peak_mb():
    """Peak resident memory of this process, MB."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _patch(variant, fs):
    """Set a FormingSolver to one of the benchmark's variants that are no scene choice."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from wcm_core import linalg

    if variant == "superlu-mmd":
        def solve(K, b, near_null=None, rtol=None):
            fs.stats["solves"] += 1
            n = K.shape[0]
            s = 1e-12 * float(np.abs(K.diagonal()).max())
            return spla.splu((K + sp.diags(np.full(n, s))).tocsc(),
                             permc_spec="MMD_AT_PLUS_A").solve(b)
        fs.solve = solve
    elif variant == "amg-smoothed":
        fs.amg.smooth = True
    elif variant == "amg-line":
        fs.amg.line = True
    elif variant == "amg-keep":
        fs.amg.drop = fs.amg.prune = 0.0
        fs.amg.smooth = True
    elif variant == "amg-fresh":
        amg = fs.amg
        amg.drop = amg.prune = 0.0
        amg.smooth = True
        amg.max_coarse = 500
        amg.pre = amg.post = ("block_gauss_seidel", {"sweep": "symmetric"})
        orig = amg.solve

        def fresh(K, b, near_null=None, rtol=None):
            amg.ml = None
            return orig(K, b, near_null, rtol)
        amg.solve = fresh
    del linalg


def forming_case(n, variant):
    """One dry compaction run; returns its measurements."""
    from wcm_core import Simulation

    solver = "amg" if variant.startswith("amg") else {"superlu-mmd": "superlu"}.get(variant,
                                                                                   variant)
    sim = Simulation(compaction_scene(n, solver))
    f = next(m for m in sim.submodels if m.section == "forming")
    it = f.implicit
    _patch(variant, it.solver)
    tm = Timer()
    tm.wrap(it, "evaluate", "evaluate")
    tm.wrap(it, "tangent", "tangent")
    tm.wrap(it.solver, "solve", "solve")
    t0, c0 = time.perf_counter(), time.process_time()
    while not sim.done:
        sim.step()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    s = sim.finish().summary["submodels"]["forming"]
    its = s["newton_iterations"]
    u = f.x[:, 2] - f.X[:, 2]
    np.save(f"/tmp/implicit_scaling_u_{n}_{variant}.npy", u)
    return {"nodes": sim.mesh.n_nodes, "dofs": int(it.free.sum()), "iterations": its,
            "wall": wall, "per_it": wall / its, "cpu_it": cpu / its,
            "krylov": s["krylov_iterations"],
            "solves": s["linear_solves"], "kmax": s.get("max_krylov_iterations", 0),
            "builds": s.get("amg_builds", 0), "mem": peak_mb(),
            **{k: v / its for k, v in tm.t.items()}}


def strip_scene(nx, ny, direct_max):
    from wcm_coupling.cases import squeeze_strip_scene

    sc = squeeze_strip_scene("blocked", nx=nx, end=0.1, dt=0.05)
    sc["mesh"]["elements"] = [nx, ny]
    sc["mesh"]["size"] = [100.0, 100.0 * ny / nx]
    sc["forming"] = {"integrator": "implicit"}
    sc["coupling"] = {"scheme": "monolithic", "newton": {"direct_max_dofs": direct_max}}
    return sc


def strip_case(nx, solver):
    """One monolithic squeeze-strip run; returns its measurements."""
    from wcm_core import Simulation

    sim = Simulation(strip_scene(nx, nx // 4, 10**9 if solver == "direct" else 1))
    t0 = time.perf_counter()
    while not sim.done:
        sim.step()
    wall = time.perf_counter() - t0
    c = sim.finish().summary["coupling"]
    p = np.asarray(sim.registry.read("pressure"))
    np.save(f"/tmp/implicit_scaling_p_{nx}_{solver}.npy", p)
    f = next(m for m in sim.submodels if m.section == "forming")
    unknowns = int(f.implicit.free.sum()) + sim.mesh.n_nodes
    return {"nodes": sim.mesh.n_nodes, "unknowns": unknowns, "iterations": c["iterations"],
            "wall": wall, "per_it": wall / c["iterations"],
            "krylov": c.get("krylov_iterations", 0), "mem": peak_mb()}


def run_child(args):
    """Run one case in a fresh process; its result dict (or None when it failed)."""
    return child_runs.run_child(__file__, args)


def exponent(rows, key="per_it"):
    """Least-squares slope of log(cost per Newton iteration) on log(dofs)."""
    if len(rows) < 2:
        return float("nan")
    d = np.log([r["dofs"] for r in rows])
    c = np.log([r[key] for r in rows])
    return float(np.polyfit(d, c, 1)[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[16, 32, 64, 130])
    ap.add_argument("--solvers", nargs="+", default=list(SOLVERS), choices=SOLVERS)
    ap.add_argument("--direct-max", type=int, default=90000,
                    help="skip PARDISO (and the coupling's SuperLU) above this many dofs")
    ap.add_argument("--superlu-max", type=int, default=30000,
                    help="skip the forming's SuperLU above this many dofs (at 87k: 59 s per "
                         "iteration on a quiet machine, 2026-12-17)")
    ap.add_argument("--fresh-max", type=int, default=90000,
                    help="skip amg-fresh above this many dofs")
    ap.add_argument("--strips", type=int, nargs="*", default=[100, 200, 460])
    ap.add_argument("--quick", action="store_true", help="sizes 4 8, strips 20 (CI)")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        kind, n, solver = args.child
        r = forming_case(int(n), solver) if kind == "forming" else strip_case(int(n), solver)
        print(json.dumps(r))
        return
    if args.quick:
        args.sizes, args.strips = [4, 8], [20]
    from wcm_forming.linear_solver import pardiso_available

    solvers = [s for s in args.solvers if s != "pardiso" or pardiso_available()]
    run_child(["forming", 2, "superlu"])       # compile (numba caches) outside the timings
    print("1. implicit forming, dry compaction stack n x n x 6, one coupling step; "
          f"{time.strftime('%Y-%m-%d %H:%M')}, threads: BLAS "
          f"{os.environ['OPENBLAS_NUM_THREADS']}, MKL {os.environ['MKL_NUM_THREADS']}, "
          f"numba {os.environ['NUMBA_NUM_THREADS']}", flush=True)
    print(f"{'n':>4} {'dofs':>7} {'solver':>11} {'Newton':>6} {'s/iter':>8} {'cpu/it':>7} "
          f"{'eval':>6} "
          f"{'tangent':>7} {'solve':>7} {'Kry/sol':>7} {'Kry max':>7} {'builds':>6} "
          f"{'MB':>6} {'load':>5} {'|du|/|u|':>8}", flush=True)
    rows = {s: [] for s in solvers}
    for n in args.sizes:
        ref = None
        for s in solvers:
            dofs = 3 * 7 * (n + 1) ** 2
            if s == "pardiso" and dofs > args.direct_max:
                continue
            if s.startswith("superlu") and dofs > args.superlu_max:
                continue
            if s == "amg-fresh" and dofs > args.fresh_max:
                continue
            r = run_child(["forming", n, s])
            if r is None:
                print(f"{n:>4} {'':>7} {s:>11} failed", flush=True)
                continue
            rows[s].append(r)
            u = np.load(f"/tmp/implicit_scaling_u_{n}_{s}.npy")
            if ref is None:
                ref = u
            du = float(np.abs(u - ref).max() / np.abs(ref).max())
            kps = r["krylov"] / max(r["solves"], 1)
            print(f"{n:>4} {r['dofs']:>7} {s:>11} {r['iterations']:>6} {r['per_it']:>8.3f} "
                  f"{r['cpu_it']:>7.3f} {r['evaluate']:>6.3f} {r['tangent']:>7.3f} "
                  f"{r['solve']:>7.3f} "
                  f"{kps:>7.1f} {r['kmax']:>7} {r['builds']:>6} {r['mem']:>6.0f} "
                  f"{r['load']:>5.1f} {du:>8.1e}", flush=True)
    print("growth exponent of s/iter with dofs: " + ", ".join(
        f"{s} {exponent(v):.2f}" for s, v in rows.items() if len(v) >= 2), flush=True)
    print("growth exponent of CPU s/iter with dofs: " + ", ".join(
        f"{s} {exponent(v, 'cpu_it'):.2f}" for s, v in rows.items() if len(v) >= 2), flush=True)

    print("\n2. monolithic u-p, squeeze strip nx x nx/4 x 2 (in-plane blocked), two "
          "coupling steps", flush=True)
    print(f"{'nx':>5} {'nodes':>7} {'unknowns':>8} {'solver':>9} {'Newton':>6} "
          f"{'s/iter':>8} {'GMRES/it':>8} {'MB':>6} {'load':>5} {'|dp|':>8}", flush=True)
    for nx in args.strips:
        res = {}
        for s in ("direct", "block-amg"):
            if s == "direct" and 6 * (nx + 1) * (nx // 4 + 1) > args.direct_max:
                continue
            res[s] = r = run_child(["strip", nx, s])
            if r is None:
                print(f"{nx:>5} {s:>9} failed", flush=True)
                continue
            p = np.load(f"/tmp/implicit_scaling_p_{nx}_{s}.npy")
            dp = (float(np.abs(p - np.load(f"/tmp/implicit_scaling_p_{nx}_direct.npy")).max())
                  if s != "direct" and res.get("direct") else 0.0)
            print(f"{nx:>5} {r['nodes']:>7} {r['unknowns']:>8} {s:>9} {r['iterations']:>6} "
                  f"{r['per_it']:>8.3f} {r['krylov'] / r['iterations']:>8.1f} "
                  f"{r['mem']:>6.0f} {r['load']:>5.1f} {dp:>8.1e}", flush=True)


if __name__ == "__main__":
    main()
