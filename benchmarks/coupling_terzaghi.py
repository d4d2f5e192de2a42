"""Coupling-scheme comparison on Terzaghi consolidation: error against run time.

For each accelerator and mesh (elements through the height), runs the strong coupling
with the explicit forming integrator and the Darcy flow, and reports the largest
pressure error max|p − p_ref|/p0 and settlement error at T_v = 0.05, 0.2, 0.5, the run
time, the mean/max sub-iterations and the observed order in the mesh size. Writes
out/studies/terzaghi_<relaxation>.csv/.png.

    python benchmarks/coupling_terzaghi.py [--nz 5 10 20 40] [--dt 0.1 0.05 0.025]
                                          [--relaxations iqn-ils aitken]

Two sweeps per accelerator: the mesh at the first coupling step, and the coupling step
at the first mesh ("order" is then the order in 1/Δt). Measured (2026-12-16, with the
default pressure stabilisation, IQN-ILS; ``--nz 10 20 --dt 0.05 0.1 0.025``): at nz = 10,
Δt = 0.1 / 0.05 / 0.025 s gives pressure errors 2.80 / 1.45 / 0.78 % of p0 (order 0.94,
0.92: first order, the coupling step is backward Euler) and settlement errors 0.93 /
0.24 / 0.83 % (the stabilisation's O(h) extra settlement and the step's lag have
opposite signs and nearly cancel at 0.05 s); nz = 20 at Δt = 0.05 s gives 1.38 % and
0.75 %: the pressure error is the time step's. 2.3–2.9 sub-iterations per step.
"""

import argparse
import time

from wcm_core.study import convergence_table, format_table, write_study
from wcm_coupling.cases import run_terzaghi, terzaghi_scene

OMEGA = {"aitken": 0.1, "iqn-ils": None, "constant": 1.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nz", type=int, nargs="+", default=[5, 10, 20, 40])
    ap.add_argument("--relaxations", nargs="+", default=["iqn-ils", "aitken"])
    ap.add_argument("--dt", type=float, nargs="+", default=[0.05], help="coupling steps (s)")
    ap.add_argument("--out", default="out/studies")
    args = ap.parse_args()
    for relax in args.relaxations:
        sweeps = {"mesh": [(nz, args.dt[0]) for nz in args.nz]}
        if len(args.dt) > 1:
            sweeps["dt"] = [(args.nz[0], dt) for dt in args.dt]
        for sweep, cases in sweeps.items():
            rows = [run_case(relax, nz, dt) for nz, dt in cases]
            for r in rows:
                r["n"] = r["nz"] if sweep == "mesh" else 1.0 / r["dt"]
            rows = convergence_table(rows)
            print(f"\nTerzaghi, strong coupling, {relax}, {sweep} sweep (error = max |p - "
                  f"p_ref| / p0 over T_v = 0.05, 0.2, 0.5)")
            print(format_table(rows))
            write_study(f"{args.out}/terzaghi_{relax}_{sweep}", rows,
                        f"Terzaghi, strong, {relax}", size="n")


def run_case(relax, nz, dt):
    t0 = time.perf_counter()
    out, res = run_terzaghi(terzaghi_scene(relax, omega=OMEGA[relax], nz=nz, dt=dt))
    wall = time.perf_counter() - t0
    c = res.summary["coupling"]
    return {"nz": nz, "dt": dt, "error": max(v[0] for v in out.values()),
            "settlement_error": max(abs(v[1] - v[2]) / v[2] for v in out.values()),
            "time_s": wall, "mean_iterations": c["mean_iterations"],
            "max_iterations": c["max_iterations"]}

if __name__ == "__main__":
    main()
