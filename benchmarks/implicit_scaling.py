"""Cost of the implicit forming integrator and the monolithic coupling against mesh size.

Two studies, each measured in the same run (the machine is shared: compare ratios):

1. Forming only — the dry compaction stack (6 plies, one element each) with n × n
   elements in plane, laterally confined, closed 2 % in one coupling step of two load
   steps: time per Newton iteration split into residual evaluation (element kernel +
   contact), tangent (element stiffness + assembly) and linear solve, for the SuperLU
   and the AMG-GMRES correction; the ratio of each size to the smallest and of AMG to
   direct.
2. Monolithic u–p — the squeeze strip (`wcm_coupling.cases.squeeze_strip_scene`,
   in-plane blocked) with nx elements along the strip, three coupling steps: time per
   Newton iteration with SuperLU and with the block-AMG GMRES.

Usage: python benchmarks/implicit_scaling.py [--sizes 4 8 16 32] [--strips 25 50 100 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from wcm_core import Simulation
from wcm_coupling.cases import squeeze_strip_scene


def compaction_scene(n, solver):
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


def forming_case(n, solver):
    sim = Simulation(compaction_scene(n, solver))
    f = next(m for m in sim.submodels if m.section == "forming")
    it = f.implicit
    tm = Timer()
    tm.wrap(it, "evaluate", "evaluate")
    tm.wrap(it, "tangent", "tangent")
    tm.wrap(it.solver, "solve", "solve")
    t0 = time.perf_counter()
    while not sim.done:
        sim.step()
    wall = time.perf_counter() - t0
    s = sim.finish().summary["submodels"]["forming"]
    its = s["newton_iterations"]
    u = f.x[:, 2] - f.X[:, 2]
    return {"nodes": sim.mesh.n_nodes, "dofs": int(it.free.sum()), "iterations": its,
            "wall": wall, "per_it": wall / its, "krylov": s["krylov_iterations"],
            **{k: v / its for k, v in tm.t.items()}, "u": u}


def strip_case(nx, direct_max):
    sc = squeeze_strip_scene("blocked", nx=nx, end=0.15, dt=0.05)
    sc["forming"] = {"integrator": "implicit"}
    sc["coupling"] = {"scheme": "monolithic", "newton": {"direct_max_dofs": direct_max}}
    sim = Simulation(sc)
    t0 = time.perf_counter()
    while not sim.done:
        sim.step()
    wall = time.perf_counter() - t0
    c = sim.finish().summary["coupling"]
    p = np.asarray(sim.registry.read("pressure"))
    return {"nodes": sim.mesh.n_nodes, "iterations": c["iterations"], "wall": wall,
            "per_it": wall / c["iterations"], "krylov": c.get("krylov_iterations", 0),
            "p": p}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4, 8, 16, 32])
    ap.add_argument("--strips", type=int, nargs="+", default=[25, 50, 100, 200])
    args = ap.parse_args(argv)
    forming_case(2, "direct")           # compile the kernels outside the timings
    print("1. implicit forming, dry compaction stack n x n x 6, one coupling step")
    print(f"{'n':>4} {'nodes':>7} {'dofs':>7} {'solver':>7} {'Newton':>6} {'s/iter':>8} "
          f"{'eval':>7} {'tangent':>8} {'solve':>7} {'Krylov':>6} {'vs first':>8} "
          f"{'amg/dir':>7} {'|du|':>8}")
    base = {}
    for n in args.sizes:
        res = {s: forming_case(n, s) for s in ("direct", "amg")}
        for s, r in res.items():
            base.setdefault(s, r["per_it"])
            du = (float(np.abs(res["amg"]["u"] - res["direct"]["u"]).max())
                  if s == "amg" else 0.0)
            print(f"{n:>4} {r['nodes']:>7} {r['dofs']:>7} {s:>7} {r['iterations']:>6} "
                  f"{r['per_it']:>8.4f} {r['evaluate']:>7.4f} {r['tangent']:>8.4f} "
                  f"{r['solve']:>7.4f} {r['krylov']:>6} {r['per_it'] / base[s]:>8.1f} "
                  f"{r['per_it'] / res['direct']['per_it']:>7.2f} {du:>8.1e}")
    print("\n2. monolithic u-p, squeeze strip nx x 1 x 2, three coupling steps")
    print(f"{'nx':>5} {'nodes':>6} {'solver':>9} {'Newton':>6} {'s/iter':>8} {'Krylov':>6} "
          f"{'vs first':>8} {'gm/dir':>6} {'|dp|':>8}")
    base = {}
    for nx in args.strips:
        res = {"direct": strip_case(nx, 10**9), "block-amg": strip_case(nx, 1)}
        for s, r in res.items():
            base.setdefault(s, r["per_it"])
            dp = (float(np.abs(res["block-amg"]["p"] - res["direct"]["p"]).max())
                  if s != "direct" else 0.0)
            print(f"{nx:>5} {r['nodes']:>6} {s:>9} {r['iterations']:>6} {r['per_it']:>8.4f} "
                  f"{r['krylov']:>6} {r['per_it'] / base[s]:>8.1f} "
                  f"{r['per_it'] / res['direct']['per_it']:>6.2f} {dp:>8.1e}")


if __name__ == "__main__":
    main()
