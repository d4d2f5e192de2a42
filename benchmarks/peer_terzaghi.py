"""Terzaghi column and squeeze strip against the previous code and OpenGeoSys: error and time.

The monolithic u–p scheme (implicit forming, backward Euler) on the Terzaghi column of
wcm_coupling.cases.terzaghi_scene (H = 10 mm, c_v = 10 mm²/s, end 5 s = T_v 0.5) at
four resolutions, mesh and step refined together (nz doubles, Δt quarters: the error is
first order in Δt and second order in h, so it drops fourfold per level), and the
squeeze strip (cases.squeeze_strip_scene, in-plane blocked, monolithic) at four
resolutions (nx doubles, Δt halves). Per run, each in its own Python process:

- the error: Terzaghi max |p − p_ref|/p0 over T_v = 0.05, 0.2, 0.5 (the series of
  tests/refs/terzaghi, as benchmarks/coupling_terzaghi.py); strip max |p − p_exact| /
  p_exact(0) on the bottom line at t = 2 s, p_exact = μ v (L² − x²)/(2 K(φ) h) with the
  uniform compaction φ = φ0 h0/h (tests/refs/squeeze);
- the whole-process wall time (start of Python to exit: imports, numba cache loads,
  set-up, run) and the solve time (the time-step loop alone), the time per step;
- the CPU time of both (the machine's 2 cores are shared with other jobs: the wall time
  scales with the load average, printed next to it; the CPU time much less);
- with ``--base``, the ratios previous/now of the same run (wall, CPU per step).

``--base DIR`` runs the code before issue 14 (a source tree of it) in the same run,
``--old`` the sliced-and-``bmat`` assembly of the coupled Jacobian
(``MonolithicCoupling.cached_pattern = False``) in the same run; the numbers of the code
before issue 14 (all of its changes) are recorded below with their date, with those of
OpenGeoSys 6.5.9 (HydroMechanics, same machine, same error measure and ladder).

    python benchmarks/peer_terzaghi.py            # both cases, 4 resolutions each
    python benchmarks/peer_terzaghi.py --quick    # the two coarsest Terzaghi levels
    python benchmarks/peer_terzaghi.py --base /tmp/wcm_base    # and the previous code
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

#: Terzaghi ladder (nz, Δt s)
TERZAGHI = [(10, 0.1), (20, 0.025), (40, 0.00625), (80, 0.0015625)]
#: Terzaghi ladder of ``--bdf2`` (nz, Δt s): second order in time, Δt halves
TERZAGHI_BDF2 = [(10, 0.2), (20, 0.1), (40, 0.05), (80, 0.025)]
#: squeeze-strip ladder (nx, Δt s)
STRIP = [(12, 0.2), (25, 0.1), (50, 0.05), (100, 0.025)]

#: whole-process wall time (s) and error of the code before issue 14 and of OpenGeoSys
#: 6.5.9 on the Terzaghi ladder, recorded 2026-12-17 (issue 14, same machine)
RECORDED = {
    "date": "2026-12-17",
    "wcm_wall": [2.0, 3.5, 10.7, 48.8],
    "wcm_error": [2.8e-2, 7.0e-3, 1.8e-3, 4.4e-4],
    "ogs_wall": [0.22, 0.68, 4.4, 29.7],
    "ogs_error": [2.7e-2, 6.7e-3, 1.7e-3, 4.2e-4],
}


def one_terzaghi(nz, dt, old, scheme="backward-euler"):
    from wcm_coupling.cases import run_terzaghi, terzaghi_scene
    from wcm_coupling.monolithic import MonolithicCoupling

    MonolithicCoupling.cached_pattern = not old
    s = terzaghi_scene(scheme="monolithic", nz=nz, dt=dt, end=5.0)
    s["forming"] = {"integrator": "implicit"}
    s["coupling"]["time_scheme"] = scheme
    t0, c0 = time.perf_counter(), time.process_time()
    out, res = run_terzaghi(s)
    solve = time.perf_counter() - t0
    c = res.summary["coupling"]
    return {"error": float(max(v[0] for v in out.values())), "solve_s": solve,
            "solve_cpu_s": time.process_time() - c0,
            "steps": int(c["steps"]), "newton_mean": float(c["mean_iterations"])}


def one_strip(nx, dt, old):
    import numpy as np

    from wcm_core import Simulation
    from wcm_coupling.cases import bottom_line, ref, squeeze_strip_scene
    from wcm_coupling.monolithic import MonolithicCoupling

    MonolithicCoupling.cached_pattern = not old
    s = squeeze_strip_scene("blocked", nx=nx, dt=dt)
    s["coupling"] = {"scheme": "monolithic"}
    s["forming"] = {"integrator": "implicit"}
    t0, c0 = time.perf_counter(), time.process_time()
    sim = Simulation(s)
    line = bottom_line(sim.mesh)
    x = sim.mesh.points[line, 0]
    while not sim.done:
        sim.step()
    p = np.asarray(sim.registry.read("pressure"))[line]
    c = sim.finish().summary["coupling"]
    solve, solve_cpu = time.perf_counter() - t0, time.process_time() - c0
    r = ref("squeeze")["inputs"]
    h = r["h0"] - r["v"] * sim.t
    phi = r["phi0"] * r["h0"] / h
    k = 0.008 * np.exp(-14.28 * phi)          # K_law of the reference
    pex = r["mu"] * r["v"] * (r["L"] ** 2 - x**2) / (2.0 * k * h)
    return {"error": float(np.abs(p - pex).max() / pex[0]), "solve_s": solve,
            "solve_cpu_s": solve_cpu,
            "steps": int(c["steps"]), "newton_mean": float(c["mean_iterations"])}


def run_case(case, n, dt, old, base=None, tag=None):
    """One resolution in a fresh Python process; adds the whole-process wall time.
    ``base``: the source tree of an earlier version to import instead of this one."""
    cmd = [sys.executable, os.path.abspath(__file__), "--one", case, str(n), str(dt)]
    if old:
        cmd.append("--old")
    if tag == "bdf2":
        cmd.append("--bdf2")
    env = dict(os.environ)
    env["PYTHONPATH"] = (base or ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = ru1.ru_utime + ru1.ru_stime - ru.ru_utime - ru.ru_stime
    if out.returncode:
        raise SystemExit(f"{case} n = {n}: failed\n{out.stderr[-2000:]}")
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row.update({"case": case, "n": n, "dt": dt, "wall_s": wall, "cpu_s": cpu,
                "load": os.getloadavg()[0],
                "path": tag or ("base" if base else "sliced" if old else "cached")})
    return row


def table(rows, recorded=False):
    head = (f"{'path':>7} {'n':>4} {'dt_s':>10} {'steps':>6} {'error':>9} {'wall_s':>7} "
            f"{'cpu_s':>7} {'solve_s':>8} {'solve_cpu':>9} {'ms/step':>8} {'cpu_ms/st':>9} "
            f"{'newton':>6} {'load':>5}")
    if recorded:
        head += f" {'old_wall':>8} {'ratio':>6} {'old_ms/step':>11} {'step_ratio':>10} " \
                f"{'OGS_wall':>8} {'vs_OGS':>6}"
    print(head)
    for r in rows:
        ms = 1e3 * r["solve_s"] / max(r["steps"], 1)
        cms = 1e3 * r["solve_cpu_s"] / max(r["steps"], 1)
        line = (f"{r['path']:>7} {r['n']:>4} {r['dt']:>10.6g} {r['steps']:>6} "
                f"{r['error']:>9.2e} {r['wall_s']:>7.2f} {r['cpu_s']:>7.2f} "
                f"{r['solve_s']:>8.2f} {r['solve_cpu_s']:>9.2f} {ms:>8.2f} {cms:>9.2f} "
                f"{r['newton_mean']:>6.2f} {r['load']:>5.1f}")
        if recorded and r.get("level") is not None:
            i = r["level"]
            ow, og = RECORDED["wcm_wall"][i], RECORDED["ogs_wall"][i]
            # the recorded wall includes ~1.3 s of imports: per step from wall − 1.3 s
            oms = 1e3 * max(ow - 1.3, 0.0) / max(r["steps"], 1)
            line += (f" {ow:>8.2f} {ow / r['wall_s']:>6.2f} {oms:>11.2f} "
                     f"{oms / ms:>10.2f} {og:>8.2f} {og / r['wall_s']:>6.2f}")
        print(line, flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the two coarsest Terzaghi levels")
    ap.add_argument("--old", action="store_true", help="also the sliced-assembly path")
    ap.add_argument("--no-strip", action="store_true", help="only the Terzaghi column")
    ap.add_argument("--bdf2", action="store_true", help="also the BDF2 ladder of the column "
                    "(fewer steps at equal error)")
    ap.add_argument("--base", default=None, help="source tree of the previous code (e.g. "
                    "`git archive 4169960 wcm_core wcm_flow wcm_forming wcm_coupling "
                    "tests/refs | tar -x -C DIR`): run it too, in the same run")
    ap.add_argument("--out", default=None, help="JSON of all rows (optional)")
    ap.add_argument("--one", nargs=3, metavar=("CASE", "N", "DT"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        case, n, dt = a.one[0], int(a.one[1]), float(a.one[2])
        if case == "terzaghi":
            row = one_terzaghi(n, dt, a.old, "bdf2" if a.bdf2 else "backward-euler")
        else:
            row = one_strip(n, dt, a.old)
        print(json.dumps(row))
        return
    ladder = TERZAGHI[:2] if a.quick else TERZAGHI
    paths = [(False, None)] + ([(True, None)] if a.old else []) + (
        [(False, a.base)] if a.base else [])
    for old, base in paths:    # warm-up: numba caches compiled and loaded once
        run_case("terzaghi", *ladder[0], old, base)
    print(f"Terzaghi column, monolithic, backward Euler, end 5 s; load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; recorded (before issue 14, "
          f"{RECORDED['date']}) wcm and OpenGeoSys 6.5.9 walls for the ratios", flush=True)
    rows = []
    for old, base in paths:
        for i, (nz, dt) in enumerate(ladder):
            r = run_case("terzaghi", nz, dt, old, base)
            r["level"] = i
            rows.append(r)
            table([r], recorded=True)
    if a.bdf2:
        for i, (nz, dt) in enumerate(TERZAGHI_BDF2[:len(ladder)]):
            r = run_case("terzaghi", nz, dt, False, tag="bdf2")
            r["level"] = i
            rows.append(r)
            table([r], recorded=True)
    if not (a.no_strip or a.quick):
        print(f"\nSqueeze strip (in-plane blocked), monolithic, end 2 s; load average "
              f"{os.getloadavg()[0]:.2f}", flush=True)
        for old, base in paths:
            for nx, dt in STRIP:
                r = run_case("strip", nx, dt, old, base)
                rows.append(r)
                table([r])
    base = {(r["case"], r["n"]): r for r in rows if r["path"] == "base"}
    if base:
        print("\nprevious code / now, same run (whole-process wall, CPU per step):")
        for r in rows:
            b = base.get((r["case"], r["n"]))
            if r["path"] == "cached" and b:
                print(f"  {r['case']:>8} n = {r['n']:>3}: wall {b['wall_s']:.1f} / "
                      f"{r['wall_s']:.1f} s = {b['wall_s'] / r['wall_s']:.2f}; CPU per step "
                      f"{1e3 * b['solve_cpu_s'] / b['steps']:.2f} / "
                      f"{1e3 * r['solve_cpu_s'] / r['steps']:.2f} ms = "
                      f"{(b['solve_cpu_s'] / b['steps']) / (r['solve_cpu_s'] / r['steps']):.2f}"
                      f"; errors {b['error']:.2e} / {r['error']:.2e}")
    print("\nAll rows:")
    table([r for r in rows if r["case"] == "terzaghi"], recorded=True)
    table([r for r in rows if r["case"] == "strip"])
    if a.out:
        os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
        with open(a.out, "w") as fh:
            json.dump({"recorded": RECORDED, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
