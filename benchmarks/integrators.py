"""Implicit against explicit forming on the strip scene: error against run time.

The issue: on the strip scene at τ_max = 1e-4 MPa, the implicit run reaches 1 % error
against a documented fine reference at least 10× faster than the explicit run of equal
error. The scene is examples/strip.toml (pre-infiltrated strip, fibers at 90°, plates
closing at 0.05 mm/s for 1.8 s) without file outputs. Compared:

- **implicit**: ``forming.integrator = "implicit"`` with the monolithic u–p coupling
  (``coupling.scheme = "monolithic"``, as examples/strip_monolithic.toml) at coupling
  steps 0.1, 0.075, 0.05, 0.025, 0.0125 s with Newton rtol = 1e-6 in both Newtons
  (``IMPLICIT_RTOL``: the error is the time discretisation's), and once at 0.05 s with
  the library default 1e-8;
- **explicit**: the scene as it is (central differences, selective mass scaling to
  ``target_dt`` = 2e-5 s, mass-proportional damping α = 200/s, strong coupling IQN-ILS +
  fixed stress, coupling step 0.05 s), then with less damping and mass scaling (both
  numerical choices in this quasi-static problem) and up to 200 sub-iterations, down to
  an error below 1 %. With little damping the first coupling step from rest does not
  converge at a full step (the IQN-ILS residual stagnates); those runs use the coupling
  step h = 0.0125 s reached by a ramp h/4, h/2, h (``coupling.step`` adaptive, growth 2,
  always grow, cut back by 2: all steps commensurate with the 0.1 s sampling, see below).
  The strong scheme with the implicit integrator ("fixed-stress implicit") is not run:
  it does not converge on this strip (30 sub-iterations at 0.05 s stagnate at 3.8e-4
  MPa; with adaptive steps from 0.005 s and 100 sub-iterations it is cut back to 1.8e-4 s
  and diverges, the residual growing 1000×, at t = 7.6e-4 s).

Error measure
-------------
Sampled at the 51 nodes of the centreline y = 5 mm, z = 1.2 mm (mid-width, mid-thickness;
the same nodes in every run: the mesh is the same) at the probe times t = 0.6, 1.8 s::

    e_p   = max_t max_i |p_i(t) − p_ref,i(t)| / max_i |p_ref,i(t)|
    e_ux  = the same for the in-plane displacement u_x
    error = max(e_p, e_ux)

``e_win`` is the same maximum over every 0.1 s sample from 0.6 s on (it sees noise
between the probe times) and ``e_all`` over every 0.1 s sample (also the start-up).
The punch reaction (effective + fluid, ``coupling.punch.total_force_z``) is reported as
e_F = max_t |F − F_ref| / |F_ref|, not part of ``error``.

Reference
---------
The monolithic implicit run with coupling step 0.05/16 = 3.125e-3 s (576 steps) and
Newton tolerance rtol = 1e-10 in both the forming's and the coupled Newton
(``forming.implicit.rtol``, ``coupling.newton.rtol``); otherwise as the implicit runs.
Checked against the same run at 0.05/8 s: with the sweep's 0.05/4 s run the observed
order of the time discretisation is p = log2(d(h/4, h/8) / d(h/8, h/16)) (d: the error
measure between two runs) and the reference's own error is estimated (Richardson) as
d(h/8, h/16) / (2^p − 1). Both runs (centreline samples every 0.1 s, how and when they
were made, commit) are stored in benchmarks/data/strip_reference.json; ``--reference``
recomputes them (about 3 min CPU), otherwise the stored ones are used.

Costs are process CPU times (``time.process_time``; the script sets the BLAS and numba
thread counts to 1, so on a shared machine this is the work done) and wall times, of runs
made one after the other in one script run after a warm-up of both integrators.

    python benchmarks/integrators.py [--reference] [--quick] [--explicit LABEL ...]
                                     [--out out/studies/integrators]

``--quick`` runs to 0.3 s (errors at 0.1 and 0.3 s) with two implicit steps and the
scene's explicit run: a smoke test, not a measurement. ``--out`` receives
integrators.json and a work–precision plot integrators.png.

Measured (2026-12-12, benchmarks/integrators.out.txt; CPU seconds, one thread)
--------------------------------------------------------------------------------
- Reference: observed order 1.00 for p, u_x and F (0.05/4, /8, /16 s); its estimated
  error 4.8e-4 (p) and 3.4e-4 (u_x), 20× below the 1 % target.
- Implicit (Newton rtol 1e-6): first order in the coupling step (1.01–1.22), CPU time
  ∝ Δt^-(0.4…1.0) (Newton iterations per step fall from 2.3 to 1.4): 0.1 s 1.42 % in
  2.8 s, 0.075 s 1.06 % in 3.2 s, **0.05 s 0.70 % in 4.5 s**, 0.025 s 0.33 % in 9.1 s,
  0.0125 s 0.14 % in 13.4 s. At the default rtol 1e-8 the 0.05 s run gives the same
  errors to 4 digits in 6.4 s (3.1 instead of 2.1 iterations per step). Its error is
  largest at the start (u_x 2.1 % at t = 0.1 s with Δt = 0.05 s): e_all ≤ 1 % needs
  Δt = 0.0125 s (0.43 %, 13.4 s).
- Explicit as in the scene: e_p = 94 % at 0.6 s (the pressure twice the reference, u_x
  4 % short), 32 s. It is the damping: the error is proportional to α (α = 100/s: 47 %)
  and to the scaled mass (target_dt 1e-5 s, a quarter of the mass: 22 %, 84 s). The
  mass-proportional damping force α M v (M is 568× the physical mass) is ~0.5 N, more
  than the plates' friction capacity 2 τ_max A = 0.2 N; it holds back the in-plane
  spreading, and the pressure, set by the small difference between the compaction rate
  (0.021/s) and the in-plane stretching rate (~0.019/s), is very sensitive to that. At
  full mass with little damping inertia takes over and the solution oscillates:
  target_dt 2e-5 s, α = 2/s: 0.99 % at the probe times (1.15 %, 0.98 %, 1.32 % in
  earlier runs) but 7 % at other samples from 0.6 s, 14 % at the start (64 s);
  1.4e-5 s, α = 3/s: 0.56 % (e_win 2 %, 78 s); 1e-5 s, α = 5/s: 0.56 % (e_win 0.56 %,
  83 s) — all with the ramped 0.0125 s coupling step and ~5 sub-iterations per step (up
  to 89). Explicit cost ∝ (1/target_dt) × sub-iterations: ~150–190 µs CPU per explicit
  step and sub-iteration, whatever the coupling step.
- **Ratio explicit/implicit CPU time at ≤ 1 %: 14.2×** at the probe times (64.1 s at
  0.99 % vs 4.5 s at 0.70 %; without the oscillating α = 2/s run, which passes by
  chance, 17.3×: 78 s at 0.56 %); **18.4× at e_win** (83.3 s at 0.56 % vs 4.5 s at
  0.70 %); no explicit run reaches e_all ≤ 1 % (its start-up error at 0.1 s is 5.5 %).
  (Before the monolithic factorisation used static pivots and the sweep rtol 1e-6, the
  implicit 0.05 s run took 7.6 s and the ratio was 9.9× / 11.1×.)
- The explicit strong runs were not bit-reproducible (identical runs differed by 1e-10
  MPa after one coupling step, weakly damped ones by 2 % of p at 0.2 s): pyamg's
  unseeded spectral-radius estimate; fixed since (wcm_core/reproducible.py), the
  explicit numbers above were measured before that fix.
- Adaptive coupling steps (growth 1.5) are not commensurate with ``time.step``: the
  driver then cuts a sliver step to the next multiple of it (0.0005 s after 0.0297 s),
  the scheme grows the next step from the sliver, and the explicit pressure over a
  sliver step is spiky (e_p 143 % at 0.5 s in one such run); hence the ramp by 2. (Fixed
  since: the driver now reaches the next output time in equal steps.)
"""

from __future__ import annotations

import os

# single-threaded runs (set before numpy/numba load): CPU time is then the work done
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import wcm_core  # noqa: E402
from wcm_core.scene import tomllib  # noqa: E402
from wcm_core.study import format_table  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
STRIP = os.path.join(ROOT, "examples", "strip.toml")
REFERENCE = os.path.join(HERE, "data", "strip_reference.json")
END, TIMES = 1.8, (0.6, 1.8)
QUICK_END, QUICK_TIMES = 0.3, (0.1, 0.3)
BASE_DT = 0.05                  # the scene's coupling step
REF_DIVISIONS = (8, 16)         # reference BASE_DT / 16, checked against BASE_DT / 8
REF_RTOL = 1e-10                # Newton tolerance of the reference runs
TARGET = 0.01                   # the 1 %
IMPLICIT_STEPS = (0.1, 0.075, 0.05, 0.025, 0.0125)
# Newton tolerance of the implicit sweep (forming and coupled Newton): the error is the
# time discretisation's (0.7 % at 0.05 s); 1e-6 saves the third Newton iteration of a step
# and changes the answer by < 1e-7 (one run at the library default 1e-8 is printed too)
IMPLICIT_RTOL = 1e-6
QUICK_IMPLICIT_STEPS = (0.1, 0.05)
# explicit runs: (label, explicit_scene keyword arguments); the first is the scene as is.
# RAMP: coupling steps start at time.step/4 and double (commensurate with the 0.1 s
# sampling grid: no sliver steps), cut back on non-convergence; the first step from rest
# does not converge with little damping at a full step
_SUB = {"max": 200}


def _ramp(h):
    return {"adaptive": True, "initial": h / 4, "min": 1e-4, "growth": 2.0,
            "target_iterations": 200}


EXPLICIT_CASES = [
    ("scene", {}),
    ("a100", {"damping": 100.0, "subiterations": _SUB}),
    ("ms1e-5", {"target_dt": 1e-5, "subiterations": _SUB}),
    ("ms2e-5 a2 h.0125", {"dt": 0.0125, "damping": 2.0, "subiterations": _SUB,
                          "step": _ramp(0.0125)}),
    ("ms1.4e-5 a3 h.0125", {"dt": 0.0125, "target_dt": 1.4e-5, "damping": 3.0,
                            "subiterations": _SUB, "step": _ramp(0.0125)}),
    ("ms1e-5 a5 h.0125", {"dt": 0.0125, "target_dt": 1e-5, "damping": 5.0,
                          "subiterations": _SUB, "step": _ramp(0.0125)}),
]


# -- scenes -----------------------------------------------------------------------------
def base_scene(end=END):
    """examples/strip.toml without file outputs, ending at ``end``."""
    with open(STRIP, "rb") as fh:
        sc = tomllib.load(fh)
    sc["time"]["end"] = end
    sc["output"] = {"vtu": False, "plots": False, "probes": []}
    return sc


def implicit_scene(dt, end=END, rtol=None):
    """Monolithic u–p coupling with the implicit forming integrator, coupling step dt
    (rtol: Newton tolerance of both the forming and the coupled Newton; None: defaults)."""
    sc = base_scene(end)
    sc["time"]["step"] = dt
    sc["forming"] = {"integrator": "implicit"}
    sc["coupling"] = {"scheme": "monolithic"}
    if rtol is not None:
        sc["forming"]["implicit"] = {"rtol": rtol}
        sc["coupling"]["newton"] = {"rtol": rtol}
    return sc


def explicit_scene(dt=BASE_DT, end=END, target_dt=2e-5, damping=200.0, subiterations=None,
                   step=None):
    """The strip as in examples/strip.toml (explicit forming, strong IQN-ILS coupling with
    fixed stress), with coupling step dt, selective mass scaling to target_dt (None: no
    mass scaling), damping α and overrides of ``coupling.subiterations`` and
    ``coupling.step``."""
    sc = base_scene(end)
    sc["time"]["step"] = dt
    f = sc["forming"]
    f["damping"] = damping
    if target_dt is None:
        f.pop("mass_scaling", None)
    else:
        f["mass_scaling"] = {"type": "selective", "target_dt": target_dt}
    sc["coupling"]["subiterations"].update(subiterations or {})
    if step:
        sc["coupling"]["step"] = dict(step)
    return sc


# -- runs -------------------------------------------------------------------------------
def centerline(mesh):
    """Nodes on the centreline y = 5, z = 1.2 mm (mid-width, mid-thickness), by x."""
    P = mesh.points
    nodes = np.flatnonzero(np.isclose(P[:, 1], 5.0) & np.isclose(P[:, 2], 1.2))
    return nodes[np.argsort(P[nodes, 0])]


def _numbers(d):
    return {k: v for k, v in d.items() if isinstance(v, (int, float)) and
            not isinstance(v, bool)}


def run_case(scene, progress=None):
    """Run a scene step by step; every 0.1 s sample p and u_x at the centreline nodes
    and the punch reaction. Returns the samples, CPU and wall time and statistics.
    ``progress(sim)`` is called after every step."""
    w0, c0 = time.perf_counter(), time.process_time()
    sim = wcm_core.Simulation(scene)
    nodes = centerline(sim.mesh)
    out = {"x": sim.mesh.points[nodes, 0].tolist(), "t": [], "p": [], "ux": [],
           "force": [], "force_effective": []}
    while not sim.done:
        sim.step()
        if progress is not None:
            progress(sim)
        if abs(sim.t * 10 - round(sim.t * 10)) < 1e-7:
            reg = sim.registry
            out["t"].append(round(float(sim.t), 9))
            out["p"].append(np.asarray(reg.read("pressure"))[nodes].tolist())
            out["ux"].append(np.asarray(reg.read("displacement"))[nodes, 0].tolist())
    res = sim.finish()
    h = res.history
    for s in out["t"]:
        i = int(np.argmin(np.abs(h["t"] - s)))
        out["force"].append(float(h["coupling.punch.total_force_z"][i]))
        out["force_effective"].append(float(h["forming.punch.force_z"][i]))
    out["cpu_s"] = time.process_time() - c0
    out["wall_s"] = time.perf_counter() - w0
    out["steps"] = int(res.summary["coupling_steps"])
    out["coupling"] = _numbers(res.summary["coupling"])
    out["forming"] = _numbers(res.summary["submodels"]["forming"])
    return out


def errors(case, ref, times=TIMES):
    """Relative errors of a case against the reference (module doc)."""
    tc, tr = np.asarray(case["t"]), np.asarray(ref["t"])
    ic = [int(np.argmin(np.abs(tc - s))) for s in times]
    ir = [int(np.argmin(np.abs(tr - s))) for s in times]
    if any(abs(tc[i] - s) > 1e-6 for i, s in zip(ic, times)) or \
            any(abs(tr[i] - s) > 1e-6 for i, s in zip(ir, times)):
        raise ValueError(f"samples at t = {times} missing")
    e = {}
    for key in ("p", "ux"):
        a, b = np.asarray(case[key]), np.asarray(ref[key])
        e[key] = float(max(np.abs(a[i] - b[j]).max() / np.abs(b[j]).max()
                           for i, j in zip(ic, ir)))
    fa, fb = np.asarray(case["force"])[ic], np.asarray(ref["force"])[ir]
    e["force"] = float(np.max(np.abs(fa - fb) / np.abs(fb)))
    e["error"] = max(e["p"], e["ux"])
    return e


def error_all(case, ref, start=0.0):
    """max(e_p, e_ux) over every sample time (each 0.1 s) from ``start`` both runs have."""
    common = sorted(t for t in set(case["t"]) & set(ref["t"]) if t >= start - 1e-9)
    return errors(case, ref, common)["error"] if common else math.nan


# -- the reference ----------------------------------------------------------------------
def _git_commit():
    try:
        return subprocess.run(["git", "-C", ROOT, "rev-parse", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def make_reference(end, log):
    runs = {}
    for n in REF_DIVISIONS:
        dt = BASE_DT / n
        log(f"reference: monolithic implicit, coupling step {BASE_DT:g}/{n} = {dt:g} s, "
            f"rtol {REF_RTOL:g} ...")
        runs[str(n)] = run_case(implicit_scene(dt, end=end, rtol=REF_RTOL))
        log(f"  {runs[str(n)]['steps']} steps, {runs[str(n)]['cpu_s']:.0f} s CPU, "
            f"{runs[str(n)]['coupling']['mean_iterations']:.2f} Newton iterations per step")
    return {
        "description": "Fine reference of benchmarks/integrators.py: examples/strip.toml "
                       "with forming.integrator = 'implicit', coupling.scheme = "
                       "'monolithic', forming.implicit.rtol = coupling.newton.rtol = "
                       f"{REF_RTOL:g}, time.step = {BASE_DT:g}/N for N in runs (the "
                       f"reference is N = {REF_DIVISIONS[-1]}), no file outputs. Samples "
                       "every 0.1 s at the centreline nodes y = 5, z = 1.2 mm (x): "
                       "pressure p [MPa], displacement u_x [mm]; punch reaction "
                       "coupling.punch.total_force_z (force) and forming.punch.force_z "
                       "(force_effective) [N].",
        "end": end, "base_dt": BASE_DT, "rtol": REF_RTOL,
        "made": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "commit": _git_commit(), "python": platform.python_version(),
        "runs": runs,
    }


def load_reference(end, recompute, log):
    if not recompute and os.path.exists(REFERENCE):
        with open(REFERENCE) as fh:
            ref = json.load(fh)
        if ref["end"] >= end - 1e-9 and ref["rtol"] == REF_RTOL and \
                ref["base_dt"] == BASE_DT:
            log(f"reference: {os.path.relpath(REFERENCE, ROOT)} (made {ref['made']}, "
                f"commit {str(ref['commit'])[:10]}); --reference recomputes it")
            return ref
        log("reference: the stored one does not match (end time); recomputing")
    ref = make_reference(end, log)
    if end >= END - 1e-9:
        os.makedirs(os.path.dirname(REFERENCE), exist_ok=True)
        with open(REFERENCE, "w") as fh:
            json.dump(ref, fh, indent=0)
        log(f"reference: wrote {os.path.relpath(REFERENCE, ROOT)}")
    return ref


def reference_check(ref, coarse, times, log):
    """Observed order of the time discretisation from h/4 (coarse), h/8, h/16 and the
    Richardson estimate of the reference's error."""
    r8, r16 = ref["runs"][str(REF_DIVISIONS[0])], ref["runs"][str(REF_DIVISIONS[1])]
    d816 = errors(r8, r16, times)
    log(f"\nreference check: h = {BASE_DT:g} s; difference h/8 vs h/16: e_p = "
        f"{d816['p']:.3e}, e_ux = {d816['ux']:.3e}, e_F = {d816['force']:.3e}")
    out = {"d8_16": d816}
    if coarse is None:
        log("  (no h/4 run: order not computed)")
        return out
    d48 = errors(coarse, r8, times)
    for key in ("p", "ux", "force"):
        order = math.log2(d48[key] / d816[key])
        est = d816[key] / (2.0 ** order - 1.0)
        log(f"  {key:>5s}: d(h/4, h/8) = {d48[key]:.3e}, d(h/8, h/16) = {d816[key]:.3e}, "
            f"observed order {order:.2f}, estimated error of the reference {est:.2e}")
        out[key] = {"order": order, "reference_error": est}
    return out


# -- main -------------------------------------------------------------------------------
def row_of(kind, label, scene_kw, case, e):
    c, f = case["coupling"], case["forming"]
    return {"run": f"{kind} {label}", "dt": scene_kw.get("dt", BASE_DT),
            "ms_dt": scene_kw.get("target_dt", 2e-5) if kind == "explicit" else None,
            "alpha": scene_kw.get("damping", 200.0) if kind == "explicit" else None,
            "steps": case["steps"], "iter_mean": c.get("mean_iterations"),
            "iter_max": c.get("max_iterations"),
            "expl_steps": f.get("explicit_steps"),
            "e_p": e["p"], "e_ux": e["ux"], "e_F": e["force"], "error": e["error"],
            "e_win": e["win"], "e_all": e["all"],
            "cpu_s": case["cpu_s"], "wall_s": case["wall_s"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", action="store_true",
                    help="recompute the fine reference (and store it unless --quick)")
    ap.add_argument("--quick", action="store_true", help="smoke test: end time 0.3 s")
    ap.add_argument("--out", default="out/studies/integrators")
    ap.add_argument("--explicit", nargs="*", default=None,
                    help="labels of the explicit runs (default: all)")
    args = ap.parse_args()
    end, times = (QUICK_END, QUICK_TIMES) if args.quick else (END, TIMES)
    steps = QUICK_IMPLICIT_STEPS if args.quick else IMPLICIT_STEPS
    cases = EXPLICIT_CASES[:1] if args.quick else EXPLICIT_CASES
    if args.explicit is not None:
        cases = [c for c in EXPLICIT_CASES if c[0] in args.explicit]

    def log(msg):
        print(msg, flush=True)

    now = datetime.datetime.now(datetime.timezone.utc)
    log(f"strip scene (examples/strip.toml), tau_max = 1e-4 MPa, end {end:g} s, errors at "
        f"t = {', '.join(f'{s:g}' for s in times)} s; {now:%Y-%m-%d %H:%M} UTC, "
        f"commit {str(_git_commit())[:10]}")
    # warm-up: numba's compiled kernels are loaded (or compiled) outside the timings
    run_case(implicit_scene(0.1, end=0.1))
    run_case(explicit_scene(end=0.05))
    ref_all = load_reference(end, args.reference, log)
    ref = ref_all["runs"][str(REF_DIVISIONS[-1])]

    rows, runs = [], {}
    log("\nimplicit (monolithic) runs ...")
    sweep = [(dt, IMPLICIT_RTOL, f"{dt:g}") for dt in steps]
    sweep.append((BASE_DT, None, f"{BASE_DT:g} rtol 1e-8"))
    for dt, rtol, label in sweep:
        case = run_case(implicit_scene(dt, end=end, rtol=rtol))
        e = errors(case, ref, times)
        e["all"] = error_all(case, ref)
        e["win"] = error_all(case, ref, times[0])
        rows.append(row_of("implicit", label, {"dt": dt}, case, e))
        if rtol is not None:
            runs[("implicit", dt)] = case
        log(f"  dt = {dt:g} s: error {e['error']:.3e} (e_p {e['p']:.3e}, e_ux {e['ux']:.3e}), "
            f"{case['cpu_s']:.1f} s CPU, {case['wall_s']:.1f} s wall")
    check = reference_check(ref_all, runs.get(("implicit", BASE_DT / 4)), times, log)

    log("\nexplicit (strong IQN-ILS + fixed stress) runs ...")
    for label, kw in cases:
        t0 = time.process_time()
        try:
            case = run_case(explicit_scene(end=end, **kw))
        except wcm_core.RunError as exc:
            log(f"  {label}: run stopped after {time.process_time() - t0:.0f} s CPU: {exc}")
            continue
        e = errors(case, ref, times)
        e["all"] = error_all(case, ref)
        e["win"] = error_all(case, ref, times[0])
        rows.append(row_of("explicit", label, kw, case, e))
        runs[("explicit", label)] = case
        log(f"  {label}: error {e['error']:.3e} (e_p {e['p']:.3e}, e_ux {e['ux']:.3e}), "
            f"{case['cpu_s']:.1f} s CPU, {case['wall_s']:.1f} s wall")

    log("\nwork-precision table (error = max(e_p, e_ux); e_F: punch reaction, not in error; "
        "e_win, e_all: the same over the 0.1 s samples from 0.6 s, from 0.1 s; dt: coupling "
        "step [s]; ms_dt: mass-scaling target step [s]; alpha: damping [1/s]; "
        "iter: Newton iterations (implicit) or sub-iterations (explicit) per coupling step; "
        "expl_steps: explicit steps of the accepted solution)")
    log(format_table(rows))
    summarise(rows, log)
    write_outputs(args.out, rows, check, log,
                  {f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}": c
                   for (k, v), c in runs.items()})


def summarise(rows, log):
    imp = [r for r in rows if r["run"].startswith("implicit")]
    exp = [r for r in rows if r["run"].startswith("explicit")]
    sweep = [r for r in imp if "rtol" not in r["run"]]
    if len(sweep) > 1:
        log("\nimplicit cost against the coupling step (consecutive runs):")
        for a, b in zip(sweep, sweep[1:]):
            k = math.log(b["cpu_s"] / a["cpu_s"]) / math.log(a["dt"] / b["dt"])
            order = math.log(a["error"] / b["error"]) / math.log(a["dt"] / b["dt"])
            log(f"  {a['dt']:g} -> {b['dt']:g} s: CPU x{b['cpu_s'] / a['cpu_s']:.2f} "
                f"(~ dt^-{k:.2f}), error x{b['error'] / a['error']:.3f} (order {order:.2f})")
    if exp:
        log("\nexplicit cost: every sub-iteration repeats the explicit steps of its coupling "
            "step, so the work is about expl_steps x iter_mean element-loop steps:")
        for r in exp:
            work = r["expl_steps"] * r["iter_mean"]
            log(f"  {r['run']}: {r['expl_steps']} explicit steps x {r['iter_mean']:.2f} "
                f"sub-iterations = {work:.3g} steps, {1e6 * r['cpu_s'] / work:.0f} us CPU "
                f"per step")
    for key, what in (("error", "max(e_p, e_ux) at the probe times (the measure)"),
                      ("e_win", "max(e_p, e_ux) at every 0.1 s sample from the first probe "
                                "time on (robust to noise between the probe times)"),
                      ("e_all", "max(e_p, e_ux) at every 0.1 s sample (also the start)")):
        log(f"\n{key} = {what}:")
        ratio(imp, exp, key, log)


def ratio(imp, exp, key, log):
    """Cheapest implicit and explicit runs with rows[key] <= TARGET and their CPU ratio."""
    ok_i = [r for r in imp if r[key] <= TARGET]
    ok_e = [r for r in exp if r[key] <= TARGET]
    best_i = min(ok_i, key=lambda r: r["cpu_s"]) if ok_i else None
    best_e = min(ok_e, key=lambda r: r["cpu_s"]) if ok_e else None
    for name, best, rows in (("implicit", best_i, imp), ("explicit", best_e, exp)):
        if best:
            log(f"  cheapest {name} run with {key} <= {TARGET:.0%}: {best['run']}: {key} "
                f"{best[key]:.3e} (e_p {best['e_p']:.3e}, e_ux {best['e_ux']:.3e}), "
                f"{best['cpu_s']:.1f} s CPU ({best['wall_s']:.1f} s wall)")
        elif rows:
            m = min(rows, key=lambda r: r[key])
            log(f"  no {name} run reached {TARGET:.0%}; the most accurate: {m['run']}, "
                f"{key} {m[key]:.3e}, {m['cpu_s']:.1f} s CPU")
    if best_i and best_e:
        rc = best_e["cpu_s"] / best_i["cpu_s"]
        rw = best_e["wall_s"] / best_i["wall_s"]
        log(f"  RATIO explicit/implicit CPU time at {key} <= {TARGET:.0%}: {rc:.1f}x "
            f"({rw:.1f}x wall); errors: implicit {best_i[key]:.3e}, explicit "
            f"{best_e[key]:.3e}; requirement >= 10x: {'met' if rc >= 10 else 'NOT met'}")
    elif best_i and exp:
        m = min(exp, key=lambda r: r[key])
        log(f"  lower bound of the ratio (no explicit run reached {TARGET:.0%}): "
            f"{m['cpu_s'] / best_i['cpu_s']:.1f}x at {key} {m[key]:.3e} vs "
            f"{best_i[key]:.3e}")


def write_outputs(out, rows, check, log, samples):
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "integrators.json"), "w") as fh:
        json.dump({"rows": rows, "reference_check": check, "samples": samples}, fh)
    try:
        import matplotlib
    except ImportError:
        return
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    imp = [r for r in rows if r["run"].startswith("implicit")]
    exp = [r for r in rows if r["run"].startswith("explicit")]
    ax.loglog([r["cpu_s"] for r in imp], [r["error"] for r in imp], "o-",
              label="implicit, monolithic (dt labelled)")
    for r in imp:
        ax.annotate(f"{r['dt']:g}", (r["cpu_s"], r["error"]), fontsize=7,
                    textcoords="offset points", xytext=(4, 4))
    ax.loglog([r["cpu_s"] for r in exp], [r["error"] for r in exp], "s",
              label="explicit, strong IQN-ILS")
    for r in exp:
        ax.annotate(r["run"].split(" ", 1)[1], (r["cpu_s"], r["error"]), fontsize=7,
                    textcoords="offset points", xytext=(4, -10))
    ax.axhline(TARGET, color="gray", ls="--", lw=0.8)
    ax.set_xlabel("CPU time [s]")
    ax.set_ylabel("error max(e_p, e_ux)")
    ax.set_title("strip, tau_max = 1e-4 MPa: error vs cost", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(out, "integrators.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    log(f"\nwrote {path} and integrators.json")


if __name__ == "__main__":
    main()
