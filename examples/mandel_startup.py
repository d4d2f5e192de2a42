"""BDF2 on Mandel's problem: does a graded start-up restore second order in time?

Mandel's plate (examples/mandel.toml) is loaded by a step force: at t = 0+ the pressure
is undrained everywhere except at the drained edge, a boundary layer of width √(c t)
that the first coupling step cannot resolve. The monolithic BDF2 (``coupling.time_scheme
= "bdf2"``) starts with one backward-Euler step. This script compares, for backward
Euler and BDF2, the plain start (equal steps Δt) with a graded one: the first step Δt
split into ``--grade`` sub-steps Δt/2^k, Δt/2^k, Δt/2^(k−1), …, Δt/2 (step ratios ≤ 2,
inside BDF2's zero-stability bound 1 + √2), then equal steps.

Printed per scheme, start-up and Δt: the pressure error against the series, max over
the bottom line in units of p0 = σ/2, at each probe time, and the time error alone,
|p(Δt) − p(Δt/2)| / p0, with its observed order. docs/coupling.md ("Work–precision
studies") quotes the numbers.

    python examples/mandel_startup.py --out out/mandel_startup [--quick]
"""

import argparse
import json
import math
import os
import time

import numpy as np

from wcm_core import Simulation
from wcm_core.scene import load_scene
from wcm_core.study_exact import mandel_parameters, mandel_pressure

HERE = os.path.dirname(os.path.abspath(__file__))


def scene(time_scheme, nx, nz):
    s = load_scene(os.path.join(HERE, "mandel.toml")).raw
    s = json.loads(json.dumps(s))
    s["mesh"]["elements"] = [nx, 1]
    s["mesh"]["plies"] = {"count": nz, "thickness": 1.0 / nz}
    s["coupling"]["time_scheme"] = time_scheme
    s["output"] = {"vtu": False, "plots": False}
    s.pop("study", None)
    return s


def schedule(dt, end, grade):
    """Steps: the first Δt split into ``grade`` geometric sub-steps, then Δt."""
    first = [dt / 2 ** grade] + [dt / 2 ** k for k in range(grade, 0, -1)] if grade else [dt]
    n = int(round(end / dt))
    return first + [dt] * (n - 1)


def run(time_scheme, dt, grade, times, nx, nz):
    s = scene(time_scheme, nx, nz)
    par = mandel_parameters(load_scene(s))
    sim = Simulation(s)
    pts = sim.mesh.points
    line = np.flatnonzero((np.abs(pts[:, 1]) < 1e-12) & (np.abs(pts[:, 2]) < 1e-12))
    line = line[np.argsort(pts[line, 0])]
    out, c0 = {}, time.process_time()
    for h in schedule(dt, max(times), grade):
        sim.step(h)
        for T in times:
            if abs(sim.t - T) < 1e-9:
                out[T] = np.asarray(sim.registry.read("pressure"))[line].copy()
    sim.finish()
    x = pts[line, 0]
    err = {T: float(np.abs(out[T] - mandel_pressure(x, T, par["a"], par["c"], par["sigma"],
                                                    par["nu"], par["alpha"])).max()
                    / par["p0"]) for T in times}
    return out, err, time.process_time() - c0, par["p0"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/mandel_startup")
    ap.add_argument("--quick", action="store_true", help="coarse mesh, two steps")
    ap.add_argument("--grade", type=int, default=4, help="sub-steps of the graded start")
    args = ap.parse_args(argv)
    nx, nz = (10, 5) if args.quick else (20, 10)
    steps = (0.01, 0.005) if args.quick else (0.01, 0.005, 0.0025, 0.00125)
    times = (0.01, 0.03, 0.05)
    os.makedirs(args.out, exist_ok=True)
    rows = []
    for ts in ("backward-euler", "bdf2"):
        for grade in (0, args.grade):
            prev = None
            for dt in steps:
                p, err, cpu, p0 = run(ts, dt, grade, times, nx, nz)
                diff = ({T: float(np.abs(p[T] - prev[T]).max() / p0) for T in times}
                        if prev is not None else None)
                row = {"time_scheme": ts, "grade": grade, "dt": dt, "cpu_s": cpu,
                       "error": err, "self_diff": diff}
                rows.append(row)
                prev = p
                print(f"{ts:>14s} grade {grade} dt {dt:<8g} cpu {cpu:6.1f} s  error/p0 "
                      + " ".join(f"{err[T]:.3g}" for T in times)
                      + ("" if diff is None else "  |p(2dt)-p(dt)|/p0 "
                         + " ".join(f"{diff[T]:.3g}" for T in times)), flush=True)
    print("observed orders of |p(2Δt) − p(Δt)| (time error alone), per probe time:")
    for ts in ("backward-euler", "bdf2"):
        for grade in (0, args.grade):
            d = [r["self_diff"] for r in rows if r["time_scheme"] == ts
                 and r["grade"] == grade and r["self_diff"]]
            for T in times:
                orders = [math.log(a[T] / b[T]) / math.log(2) for a, b in zip(d, d[1:])]
                print(f"{ts:>14s} grade {grade} t = {T:g} s: "
                      + " / ".join(f"{o:.2f}" for o in orders))
    with open(os.path.join(args.out, "mandel_startup.json"), "w") as fh:
        json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
