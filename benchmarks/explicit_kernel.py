"""Benchmark of the explicit forming kernels (issue 4).

Measures, in one run:

1. the element internal-force kernel (udncf membrane + kit-exponential compaction +
   hourglass; the numba kernel also computes the stable-step bound and the tangents)
   against a numpy-vectorised implementation of the same element
   (:func:`wcm_forming.element.element_forces_numpy`) on 32,000 elements: time per
   element-step and the ratio;
2. how the element kernel and the whole explicit step (elements + nodal gather +
   contact with two tools + nodal update + energies) grow from 4k to 256k elements.

Run: ``python benchmarks/explicit_kernel.py [--sizes 4000 32000 256000] [--steps 50]``.
Single-threaded numbers are process CPU times (robust on a shared machine), parallel
ones wall times (numba threads as printed); the first call of each kernel (compilation,
or loading from numba's cache) is excluded. On a busy machine a parallel launch can
cost milliseconds, and the parallel columns show it.
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np

from wcm_core import Simulation
from wcm_forming import explicit as ex
from wcm_forming.element import element_forces_numpy


def scene(n_elements):
    """A 8-ply stack with about ``n_elements`` hexahedra, punch and plate, mass scaled."""
    n = max(1, round(math.sqrt(n_elements / 8)))
    return {
        "time": {"end": 1.0, "step": 1.0},
        "mesh": {"generator": "stack", "size": [float(n), float(n)], "elements": [n, n],
                 "plies": {"count": 8, "thickness": 0.3,
                           "angle": [0.0, 90.0, 45.0, -45.0, -45.0, 45.0, 90.0, 0.0]}},
        "preform": {"fiber_volume_content": 0.42},
        "materials": {"ncf": {"membrane": "udncf",
                              "compaction": {"law": "kit-exponential", "phi_ref": 0.12}}},
        "tools": [{"name": "punch", "side": "top", "velocity": [0.0, 0.0, -1.0],
                   "friction": {"law": "coulomb", "coefficient": 0.2, "tau_max": 1e-3}},
                  {"name": "plate", "side": "bottom",
                   "friction": {"law": "coulomb", "coefficient": 0.2, "tau_max": 1e-3}}],
        "forming": {"mass_scaling": {"type": "selective", "target_dt": 1e-5}},
        "output": {"vtu": False, "plots": False},
    }


def best_of(fn, repeat, cpu=False):
    """Best of ``repeat`` runs; ``cpu``: process CPU time (single-threaded code on a
    shared machine), else wall time (parallel code)."""
    clock = time.process_time if cpu else time.perf_counter
    times = []
    for _ in range(repeat):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return min(times)


def element_kernel_runner(f, parallel):
    """The element kernel on the current positions, on all threads or on one."""
    threads = numba.get_num_threads()

    def run():
        numba.set_num_threads(threads if parallel else 1)
        ex.element_forces(f.x, f.el, f.omega2, f.fint)
        numba.set_num_threads(threads)
    return run


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4000, 32000, 256000])
    ap.add_argument("--steps", type=int, default=100, help="explicit steps per timing")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"numba {numba.__version__}, threads {numba.get_num_threads()}, "
          f"numpy {np.__version__}")
    print(f"{'elements':>9} {'nodes':>8} {'numba 1-thr':>12} {'numba par':>10} "
          f"{'numpy':>9} {'np/1thr':>7} {'np/par':>7} {'step 1-thr':>10} {'step par':>10}"
          "   (ns per element-step; 1-thread: CPU time, parallel: wall time)")
    rows = []
    for target in args.sizes:
        t0 = time.perf_counter()
        sim = Simulation(scene(target))
        f = next(m for m in sim.submodels if m.section == "forming")
        setup = time.perf_counter() - t0
        m = sim.mesh.n_elements
        # a deformed, non-homogeneous state: compaction plus noise (hourglass active)
        rng = np.random.default_rng(0)
        f.x[...] = f.X * np.array([1.0, 1.0, 0.9]) + 1e-3 * rng.standard_normal(f.X.shape)
        serial = element_kernel_runner(f, parallel=False)
        par = element_kernel_runner(f, parallel=True)
        serial()
        par()
        reps = max(1, args.steps // 5)
        t_ser = best_of(lambda fn=serial, r=reps: [fn() for _ in range(r)], args.repeat,
                        cpu=True) / reps
        t_par = best_of(lambda fn=par, r=reps: [fn() for _ in range(r)], args.repeat) / reps
        el = f.el
        udncf = f.membrane[0].kernel_row()[1]
        kit = f.compaction[0].kernel_data()[1]
        kh = el.hg_stiffness.copy()

        def numpy_run(f=f, el=el, udncf=udncf, kit=kit, kh=kh):
            element_forces_numpy(f.x, el.cells, f.bbar, el.volume, el.hourglass_vectors,
                                 el.frames, el.phi0, udncf, kit, kh)
        numpy_run()
        t_np = (best_of(numpy_run, max(1, args.repeat // 2), cpu=True) if m <= 64000
                else math.nan)
        # whole explicit steps: elements + gather + contact + nodal update + energies
        f.x[...] = f.X
        f.evaluate_forces(0.0)
        f.params["time_step"] = 1e-6
        t_steps = {}
        overhead = {}
        t_sim = 0.0
        for parallel in (False, True):
            f.params["parallel"] = parallel
            f.advance(t_sim, 1e-6)                    # warm (compile / cache load)
            t_sim += 1e-6
            clock = time.perf_counter if parallel else time.process_time
            # one coupling step of 1 explicit step, then one of `steps`: the difference is
            # the explicit steps alone, the rest the per-coupling-step work (fields,
            # mass scaling, volumes)
            c0 = clock()
            f.advance(t_sim, 1e-6)
            one = clock() - c0
            t_sim += 1e-6
            c0 = clock()
            f.advance(t_sim, args.steps * 1e-6)
            many = clock() - c0
            t_sim += args.steps * 1e-6
            t_steps[parallel] = (many - one) / (args.steps - 1)
            overhead[parallel] = one - t_steps[parallel]
        f.params["time_step"] = None
        f.params["parallel"] = True
        per = 1e9 / m
        row = (m, sim.mesh.n_nodes, t_ser * per, t_par * per, t_np * per, t_np / t_ser,
               t_steps[False] * per, setup, t_steps[True] * per, t_np / t_par)
        rows.append(row)
        print(f"{row[0]:>9} {row[1]:>8} {row[2]:>12.1f} {row[3]:>10.1f} {row[4]:>9.1f} "
              f"{row[5]:>7.1f} {row[9]:>7.1f} {row[6]:>10.1f} {row[8]:>10.1f}   "
              f"(setup {setup:.1f} s; per coupling step +{overhead[False] * 1e3:.0f} ms "
              f"fields/volumes/mass scaling)")
    if len(rows) > 1:
        m0, ml = rows[0][0], rows[-1][0]
        print(f"growth {m0} -> {ml} elements ({ml / m0:.0f}x): element kernel 1-thread "
              f"{rows[-1][2] * ml / (rows[0][2] * m0):.1f}x, parallel "
              f"{rows[-1][3] * ml / (rows[0][3] * m0):.1f}x, whole step 1-thread "
              f"{rows[-1][6] * ml / (rows[0][6] * m0):.1f}x, parallel "
              f"{rows[-1][8] * ml / (rows[0][8] * m0):.1f}x")


if __name__ == "__main__":
    main()
