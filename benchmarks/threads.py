"""Threads that never hurt: 1 against 2 threads, small and large, quiet or busy (issue 14).

Prints wall times on one and on two threads, their ratio and the machine load for

0. ``layers``: the price of a parallel launch for numba's threading layers and
   libgomp's wait policies (fresh processes);
1. ``launch``: an empty ``prange`` region with the settings of :mod:`wcm_core.threads`;
2. ``kernels``: the explicit forming element kernel and the Darcy assembly (element
   matrices + CSR gather) at a small and a large size, each forced onto 1 and 2
   threads, and the thread count the dispatch of :mod:`wcm_core.threads` chooses;
3. ``column``: the strong-coupling Terzaghi column (nz = 80, Δt = 0.0125 s; shortened to
   ``--column-end``) in fresh processes: the defaults of :mod:`wcm_core.threads` on 1
   and on 2 threads, and the previous defaults (libgomp's spinning wait, two OpenBLAS
   threads, the flow kernels always parallel) on 2 threads, and the old settings one at
   a time.

``--busy N`` starts N busy-loop processes for the run (killed at the end), the
artificial load of a shared machine.

    python benchmarks/threads.py [--parts layers launch kernels column] [--busy 3]
                                 [--forming-sizes 80 2000 8000 20000]
                                 [--flow-sizes 80 1000 4000 50000] [--column-end 0.1]

Measured numbers: docs/performance.md, "Threads".
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def load():
    return os.getloadavg()[0]


def busy(n):
    """Start n busy-loop processes (the caller kills them)."""
    return [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(n)]


def timed(fn, reps):
    """Wall time of ``reps`` calls, per call (s)."""
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps


def on_threads(n, fn):
    import numba

    def run():
        before = numba.get_num_threads()
        numba.set_num_threads(n)
        try:
            fn()
        finally:
            numba.set_num_threads(before)
    return run


def row(case, size, fn, repeat, reps, kernel=None):
    """1 thread, 2 threads and the dispatch of :func:`wcm_core.threads.region` (``auto``)
    interleaved ``repeat`` times (the load changes alike for all); the means (what a run
    pays, spikes included)."""
    from wcm_core import threads

    def auto():
        with threads.region(kernel, size):
            fn()

    l0 = load()
    runs = {"1": on_threads(1, fn), "2": on_threads(2, fn)}
    if kernel is not None:
        threads.timings.pop(kernel, None)
        runs["auto"] = auto
    t = dict.fromkeys(runs, 0.0)
    for _ in range(repeat):
        for k, run in runs.items():
            t[k] += timed(run, reps) / repeat
    a = f"{t['auto'] * 1e3:>10.3f} {t['auto'] / t['1']:>7.2f}" if "auto" in t else " " * 18
    print(f"{case:<18} {size:>8} {t['1'] * 1e3:>10.3f} {t['2'] * 1e3:>10.3f} "
          f"{t['2'] / t['1']:>7.2f} {a} {l0:>6.2f}", flush=True)


def header():
    print(f"{'case':<18} {'elements':>8} {'1 thr ms':>10} {'2 thr ms':>10} {'2/1':>7} "
          f"{'auto ms':>10} {'auto/1':>7} {'load':>6}")


def empty_region():
    """A compiled, already-called empty prange region over 64 items and its array: the
    launch cost alone (numba imported here, after the environment is set)."""
    import numba
    import numpy as np

    @numba.njit(parallel=True)
    def empty(a):
        for i in numba.prange(a.size):
            a[i] += 1.0

    a = np.zeros(64)
    empty(a)
    return empty, a


def part_launch(args):
    empty, a = empty_region()
    print("\nlaunch: an empty prange region (64 items) per call")
    header()
    row("empty prange", 64, lambda: empty(a), args.repeat, 200)


#: (name, environment) of the ``layers`` part
LAYERS = [("omp, spin (libgomp default)", {"NUMBA_THREADING_LAYER": "omp",
                                           "GOMP_SPINCOUNT": "300000"}),
          ("omp, passive (wcm default)", {"NUMBA_THREADING_LAYER": "omp",
                                          "OMP_WAIT_POLICY": "PASSIVE"}),
          ("workqueue", {"NUMBA_THREADING_LAYER": "workqueue"})]


def launch_child():
    """Per-launch wall time of an empty region with ~5 µs of Python between launches,
    on 1 and on 2 threads; prints a JSON line."""
    import numba

    empty, a = empty_region()
    out = {"layer": numba.threading_layer()}
    for n in (1, 2):
        numba.set_num_threads(n)
        empty(a)
        t0 = time.perf_counter()
        for _ in range(2000):
            empty(a)
            s = 0
            for k in range(200):    # the serial Python a solver runs between kernels
                s += k
        out[n] = (time.perf_counter() - t0) / 2000
    print(json.dumps(out))


def part_layers(args):
    print("\nlayers: one empty prange launch + ~5 us of Python, per launch (fresh processes)")
    print(f"{'layer, wait':<30} {'1 thr us':>9} {'2 thr us':>9} {'load':>6}")
    for name, env in LAYERS:
        e = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
        for v in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "NUMBA_THREADING_LAYER"):
            e.pop(v, None)
        e.update(env)
        l0 = load()
        out = subprocess.run([sys.executable, os.path.abspath(__file__), "--launch-child"],
                             env=e, capture_output=True, text=True)
        line = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
        if out.returncode or not line:
            print(f"{name:<30} failed: {out.stderr.strip().splitlines()[-1:]}")
            continue
        r = json.loads(line[-1])
        print(f"{name:<30} {r['1'] * 1e6:>9.1f} {r['2'] * 1e6:>9.1f} {l0:>6.2f}", flush=True)


def forming_case(n_elements):
    """A compacted 8-ply stack of about ``n_elements`` hexahedra: (forming submodel)."""
    import math

    import numpy as np

    from wcm_core import Simulation

    n = max(1, round(math.sqrt(n_elements / 8)))
    sim = Simulation({
        "time": {"end": 1.0, "step": 1.0},
        "mesh": {"size": [float(n), float(n)], "elements": [n, n],
                 "plies": {"count": 8, "thickness": 0.3,
                           "angle": [0.0, 90.0, 45.0, -45.0, -45.0, 45.0, 90.0, 0.0]}},
        "preform": {"fiber_volume_content": 0.42},
        "materials": {"ncf": {"membrane": "udncf",
                              "compaction": {"law": "kit-exponential", "phi_ref": 0.12}}},
        "boundary": [{"region": "bottom", "pin": ["x", "y", "z"]}],
        "output": {"vtu": False, "plots": False},
    })
    f = next(m for m in sim.submodels if m.section == "forming")
    rng = np.random.default_rng(0)
    f.x[...] = f.X * np.array([1.0, 1.0, 0.9]) + 1e-3 * rng.standard_normal(f.X.shape)
    return f


def flow_case(n_elements):
    """A Darcy pattern on a stack mesh of about ``n_elements`` hexahedra and its inputs."""
    import math

    import numpy as np

    from wcm_core.mesh import stack_mesh
    from wcm_flow.assembly import DarcyPattern

    n = max(1, round(math.sqrt(n_elements / 4)))
    mesh = stack_mesh((float(n), float(n)), (n, n), [0.5] * 4)
    pat = DarcyPattern(mesh.cells, mesh.n_nodes)
    kmu = np.broadcast_to(np.diag([1.0, 2.0, 0.5]), (mesh.n_elements, 3, 3)).copy()
    phi = np.full(mesh.n_elements, 0.5)
    return pat, mesh.points.copy(), kmu, phi


def part_kernels(args):
    from wcm_forming import explicit as ex

    print("\nkernels (auto: inside wcm_core.threads.region, which picks 1 or 2 threads)")
    header()
    for n in args.forming_sizes:
        f = forming_case(n)
        m = f.mesh.n_elements

        def run(f=f):
            ex.element_forces(f.x, f.el, f.omega2, f.fint)
        run()
        reps = max(1, int(1e5 / m))
        row("forming explicit", m, run, args.repeat, reps, "forming.explicit")
    for n in args.flow_sizes:
        pat, x, kmu, phi = flow_case(n)
        m = pat.m
        from wcm_flow import assembly

        def run(pat=pat, x=x, kmu=kmu, phi=phi, m=m):
            # the two kernels of DarcyPattern.assemble, without its region
            import numpy as np
            ke = np.empty((m, 64))
            vol, pore, grav = np.empty((m, 8)), np.empty((m, 8)), np.empty((m, 8))
            detmin = np.empty(m)
            assembly._element_kernel(x, pat.cells, kmu, phi, np.zeros(3), assembly._DN,
                                     assembly._N, ke, vol, pore, grav, detmin)
            data = np.empty(pat.nnz)
            assembly._gather(ke.ravel(), pat.order, pat.starts, data)
        run()
        reps = max(1, int(2e4 / m))
        row("flow assembly", m, run, args.repeat, reps, "flow.assembly")


#: the dispatch before wcm_core.threads: the flow kernels always on all threads, the
#: forming kernels from 4000 elements on (its submodel's PARALLEL_MIN_ELEMENTS)
OLD_THRESHOLDS = {"flow.assembly": 0, "flow.gradients": 0, "flow.geometry_jacobian": 0,
                  "forming.explicit": 4000, "forming.stiffness": 4000}

#: environments of the column runs: (name, environment, the previous dispatch)
COLUMN_CONFIGS = [
    ("new, 1 thread", {"WCM_THREADS": "1"}, False),
    ("new, 2 threads", {"WCM_THREADS": "2"}, False),
    # libgomp's default wait (spin 300 000 times, then sleep), OpenBLAS on 2 threads
    ("old, 2 threads", {"WCM_THREADS": "2", "GOMP_SPINCOUNT": "300000",
                        "OPENBLAS_NUM_THREADS": "2"}, True),
    ("old, 1 thread", {"WCM_THREADS": "1", "GOMP_SPINCOUNT": "300000",
                       "OPENBLAS_NUM_THREADS": "2"}, True),
    # one cause at a time
    ("spin wait + old dispatch", {"WCM_THREADS": "2", "GOMP_SPINCOUNT": "300000"}, True),
    ("2 BLAS thr only", {"WCM_THREADS": "2", "OPENBLAS_NUM_THREADS": "2"}, False),
    ("old dispatch only", {"WCM_THREADS": "2"}, True),   # passive wait, 1 BLAS thread
]


def column_child(end, all_parallel):
    """One strong Terzaghi column run in this process; prints a JSON line."""
    t0 = time.perf_counter()
    from wcm_core import Simulation, threads
    from wcm_coupling.cases import terzaghi_scene

    if all_parallel:        # the previous dispatch: flow always parallel, forming from 4000
        threads.THRESHOLDS.update(OLD_THRESHOLDS)
        threads.Timings.choose = lambda self, n: n
    sim = Simulation(terzaghi_scene("iqn-ils", nz=80, dt=0.0125, end=end))
    t1 = time.perf_counter()
    l0 = load()
    c0 = time.process_time()
    while not sim.done:
        sim.step()
    res = sim.finish()
    import numba
    print(json.dumps({"run_s": time.perf_counter() - t1, "cpu_s": time.process_time() - c0,
                      "setup_s": t1 - t0, "load": l0, "layer": numba.threading_layer(),
                      "threads": threads.count(), "decisions": threads.decisions,
                      "iterations": res.summary["coupling"]["mean_iterations"]}))


def part_column(args):
    print(f"\ncolumn: strong Terzaghi, nz = 80, dt = 0.0125 s, end {args.column_end} s "
          "(fresh process each; run time without set-up)")
    print(f"{'config':<24} {'run s':>8} {'cpu s':>8} {'vs new 1':>8} {'layer':>6} "
          f"{'load':>6}  dispatch")
    base = None
    configs = [("warm-up", {}, False)] + [c for c in COLUMN_CONFIGS   # warm-up: compiles
                                          if args.configs is None or c[0] in args.configs]
    for name, env, allpar in configs:
        e = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
        for v in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "OPENBLAS_NUM_THREADS",
                  "MKL_NUM_THREADS", "BLIS_NUM_THREADS", "WCM_THREADS"):
            e.pop(v, None)
        e.update(env)
        cmd = [sys.executable, os.path.abspath(__file__), "--column-child",
               str(args.column_end)] + (["--all-parallel"] if allpar else [])
        out = subprocess.run(cmd, env=e, capture_output=True, text=True)
        line = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
        if out.returncode or not line:
            print(f"{name:<24} failed: {out.stderr.strip().splitlines()[-1:]}")
            continue
        r = json.loads(line[-1])
        if name == "warm-up":
            continue
        base = base or r["run_s"]
        dec = ", ".join(f"{k} {v}" for k, v in sorted(r["decisions"].items()))
        print(f"{name:<24} {r['run_s']:>8.2f} {r['cpu_s']:>8.2f} {r['run_s'] / base:>8.2f} "
              f"{r['layer']:>6} {r['load']:>6.2f}  {dec}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=["layers", "launch", "kernels", "column"],
                    choices=["layers", "launch", "kernels", "column"])
    ap.add_argument("--busy", type=int, default=0, help="busy-loop processes to start")
    ap.add_argument("--forming-sizes", type=int, nargs="+", default=[80, 2000, 8000, 20000],
                    help="elements of the explicit forming cases")
    ap.add_argument("--flow-sizes", type=int, nargs="+", default=[80, 1000, 4000, 50000],
                    help="elements of the Darcy assembly cases")
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--column-end", type=float, default=0.1, help="end time of the column (s)")
    ap.add_argument("--configs", nargs="+", default=None,
                    help="names of the column configurations to run (default: all)")
    ap.add_argument("--column-child", type=float, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--all-parallel", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--launch-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.launch_child:
        return launch_child()
    if args.column_child is not None:
        return column_child(args.column_child, args.all_parallel)
    import numba

    import wcm_core  # noqa: F401  (its thread settings, before the kernels load)

    procs = busy(args.busy)
    try:
        time.sleep(1.0 if procs else 0.0)
        print(f"numba {numba.__version__}, pool {numba.config.NUMBA_NUM_THREADS} threads, "
              f"{os.cpu_count()} cores, busy loops {args.busy}, load {load():.2f}, "
              f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY')}, "
              f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
        for part in args.parts:
            globals()[f"part_{part}"](args)
        from wcm_core import threads
        print(f"threading layer: {threads.report()['layer']}")
    finally:
        for p in procs:
            p.kill()
            p.wait()


if __name__ == "__main__":
    main()
