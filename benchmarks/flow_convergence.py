"""Work–precision study of the flow submodel: error vs run time and observed order.

Cases (closed-form references, as in tests/refs):

- 1D filling at constant inlet pressure: max relative front error |x_f/√(80 t) - 1| over
  t ∈ [20, 125] s (sampled every 0.25 s), x_f = resin volume / (n A);
- 1D filling at constant flow rate: max |p_in - μ q x_f/K| / p_in(125 s) over the filling;
- radial injection (isotropic, quarter plate on a polar grid): max relative error of the
  equivalent front radius at t = 5 … 50 s;
- squeeze flow of a rigid strip: relative error of the plate force at t = 2 s.

Usage::

    python benchmarks/flow_convergence.py [--plot out.png] [--quick]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from scipy.special import lambertw

import wcm_core

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
from flow_meshes import flow_model, polar_plate  # noqa: E402

K, N_POR, MU, P_IN, L, Q = 2e-5, 0.5, 1e-7, 0.1, 100.0, 0.4


def strip(cells, inlet, step, end):
    return {"time": {"end": end, "step": step},
            "mesh": {"size": [L, 1.0], "elements": [cells, 1],
                     "plies": {"count": 1, "thickness": 1.0}},
            "preform": {"fiber_volume_content": 1.0 - N_POR},
            "flow": {"viscosity": MU, "permeability": {"law": "constant", "K1": K},
                     "inlets": [inlet], "vents": ["right"], "solver": {"kind": "direct"}},
            "output": {"vtu": False, "plots": False}}


def fill_pressure(cells):
    h = wcm_core.run(strip(cells, {"region": "left", "pressure": P_IN}, 0.25, 125.0)).history
    m = h["t"] >= 20.0
    xf = h["flow.resin_volume"][m] / N_POR
    return np.max(np.abs(xf / np.sqrt(2 * K * P_IN * h["t"][m] / (MU * N_POR)) - 1))


def fill_rate(cells):
    h = wcm_core.run(strip(cells, {"region": "left", "flow_rate": Q}, 0.25, 124.0)).history
    m = h["t"] >= 5.0
    xf = h["flow.resin_volume"][m] / N_POR
    return np.max(np.abs(h["flow.inlet0_pressure"][m] - MU * Q * xf / K)) / (MU * Q * L / K)


def radial(rings):
    r0 = 2.0
    mesh = polar_plate(r0, 50.0, rings, max(4, rings // 8), quarter=True)
    model, _ = flow_model(mesh, {"viscosity": MU, "permeability": {"law": "constant", "K1": K},
                                 "inlets": [{"region": "hole", "pressure": P_IN}],
                                 "solver": {"kind": "direct"}}, phi0=1 - N_POR)
    err, t = 0.0, 0.0
    for t1 in np.arange(5.0, 50.1, 5.0):
        model.advance(t, t1 - t)
        t = t1
        z = 4 * t * K * P_IN / (N_POR * MU * r0**2) - 1
        rf = r0 * np.sqrt(z / np.real(lambertw(z / np.e)))
        r_num = np.sqrt(4 * model.resin.volume.sum() / (N_POR * np.pi) + r0**2)
        err = max(err, abs(r_num / rf - 1))
    return err


def squeeze(cells):
    from wcm_flow.inlets import face_weights

    kr = 0.008 * np.exp(-14.28 * 0.42)
    sc = {"time": {"end": 2.0, "step": 0.5},
          "mesh": {"size": [L, 1.0], "elements": [cells, 1],
                   "plies": {"count": 1, "thickness": 2.0, "angle": 90.0}},
          "preform": {"fiber_volume_content": 0.42},
          "motion": {"closing_velocity": 0.05},
          "flow": {"viscosity": MU, "permeability": {"law": "constant", "K1": 1e-3, "K2": kr},
                   "initial_fill": ["all"], "vents": ["right"], "solver": {"kind": "direct"}},
          "output": {"vtu": False, "plots": False}}
    sim = wcm_core.Simulation(sc)
    while not sim.done:
        sim.step()
    x, p = sim.registry.read("coordinates"), sim.registry.read("pressure")
    ids, w = face_weights(x, sim.mesh.region_faces("top"))
    exact = MU * 0.05 * L**3 / (3 * kr * 1.9)
    return abs(np.sum(w * p[ids]) / exact - 1)


CASES = {
    "fill1d constant pressure (front)": (fill_pressure, (25, 50, 100, 200, 400, 800)),
    "fill1d constant rate (inlet p)": (fill_rate, (25, 50, 100, 200, 400)),
    "radial isotropic (front radius)": (radial, (10, 20, 40, 80, 160)),
    "squeeze rigid (plate force)": (squeeze, (10, 20, 40, 80, 160)),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plot", help="write a work-precision PNG here")
    ap.add_argument("--quick", action="store_true", help="three resolutions per case")
    a = ap.parse_args()
    wcm_core.run(strip(5, {"region": "left", "pressure": P_IN}, 50.0, 100.0))  # warm-up
    results = {}
    for name, (fn, ns) in CASES.items():
        ns = ns[:3] if a.quick else ns
        print(f"\n# {name}")
        print(f"{'N':>6} {'error':>11} {'time (s)':>9} {'order':>6}")
        rows = []
        fn(ns[0])       # warm-up: compiled kernels and caches of this path
        for n in ns:
            t0 = time.perf_counter()
            e = fn(n)
            dt = time.perf_counter() - t0
            order = "" if not rows else f"{np.log2(rows[-1][1] / e):6.2f}"
            rows.append((n, e, dt))
            print(f"{n:6d} {e:11.3e} {dt:9.3f} {order:>6}")
        fit = np.polyfit(np.log([r[0] for r in rows]), np.log([r[1] for r in rows]), 1)[0]
        print(f"least-squares order: {-fit:.2f}")
        results[name] = rows
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4.5))
        for name, rows in results.items():
            ax.loglog([r[2] for r in rows], [r[1] for r in rows], "o-", label=name)
        ax.set_xlabel("run time (s)")
        ax.set_ylabel("relative error")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)
        print(f"\nwrote {a.plot}")


if __name__ == "__main__":
    main()
