"""The strip study with six separate plies: does the stack shear ply by ply?

Runs examples/strip_plies.toml (six plies, sliding interfaces, inter-ply τ_max = 2e-5 MPa
below the tools' 1e-4 MPa) and the same strip with bonded interfaces (today's shared
nodes), both with the explicit forming and the strong coupling (the monolithic scheme
does not take sliding interfaces yet; the strong scheme with the implicit forming did
not converge on this strip, bonded or not), and plots each ply's in-plane displacement
u_x along the strip at 0.6 s and 1.8 s.

    python examples/strip_plies_study.py [--out out/strip_plies] [--quick]
                                         [--plot docs/img/strip_plies.png]

``--quick``: 25 elements along x and 0.1 s coupling steps (the tests' resolution; what
docs/forming.md quotes, 1 to 2.5 min per case on a busy 2-core machine). The explicit settings
are those of examples/strip.toml, whose warning applies: its damping on the scaled mass
holds the in-plane spreading back (u_x about 4 % short at τ_max = 1e-4 MPa, the
pressure about 2× too high), for both cases alike.

Prints per case and time the u_x of every ply at the vent end (x = 100 mm), the spread
between the plies there, and the largest inter-ply slip; writes strip_plies.json.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time

import numpy as np

from wcm_core import Simulation
from wcm_core.scene import tomllib
from wcm_forming import explicit as ex

HERE = os.path.dirname(os.path.abspath(__file__))
TIMES = (0.6, 1.8)
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def scene(interfaces, quick):
    with open(os.path.join(HERE, "strip_plies.toml"), "rb") as fh:
        sc = tomllib.load(fh)
    sc = copy.deepcopy(sc)
    sc["mesh"]["plies"]["interfaces"] = interfaces
    if quick:
        sc["mesh"]["elements"] = [25, 2]
        sc["time"]["step"] = 0.1
    # explicit forming as examples/strip.toml (see the module docstring)
    sc["forming"] = {"damping": 200.0,
                     "mass_scaling": {"type": "selective", "target_dt": 2e-5},
                     "plies": sc["forming"]["plies"]}
    sc["output"] = {"vtu": False, "plots": False}
    return sc


def ply_profiles(sim, forming):
    """u_x (n_plies, nx) of each ply's elements along x (mean over y), and their x."""
    mesh = sim.mesh
    u = forming.x - mesh.points
    ue = u[mesh.cells, 0].mean(axis=1)
    xc = mesh.centroids()[:, 0]
    xs = np.unique(np.round(xc, 9))
    out = np.zeros((len(mesh.ply_angles), len(xs)))
    for k in range(len(mesh.ply_angles)):
        e = mesh.element_sets[f"ply{k + 1}"]
        idx = np.searchsorted(xs, np.round(xc[e], 9))
        out[k] = np.bincount(idx, ue[e], len(xs)) / np.bincount(idx, minlength=len(xs))
    return xs, out


def run_case(interfaces, quick):
    t0 = time.time()
    sim = Simulation(scene(interfaces, quick), progress=False)
    forming = next(m for m in sim.submodels if m.section == "forming")
    res = {}
    while not sim.done:
        sim.step()
        for T in TIMES:
            if abs(sim.t - T) < 1e-9:
                xs, prof = ply_profiles(sim, forming)
                d = forming.diagnostics()
                slips = [v for k, v in d.items() if k.endswith(".slip_max")]
                p = np.asarray(sim.registry.read("pressure"))
                xn = np.round(sim.mesh.points[:, 0], 9)
                xu, inv = np.unique(xn, return_inverse=True)
                p_x = np.bincount(inv, p) / np.bincount(inv)
                res[T] = {"x": xs.tolist(), "u_x": prof.tolist(),
                          "x_nodes": xu.tolist(), "pressure": p_x.tolist(),
                          "slip_max": max(slips) if slips else 0.0,
                          "slip_by_interface": slips}
        print(f"  {interfaces}: t = {sim.t:.2f} s ({time.time() - t0:.0f} s, explicit step "
              f"{forming.st[ex.S_DT]:.3g} s)", flush=True)
    sim.finish()
    res["wall_s"] = time.time() - t0
    return res


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    axes[1].sharey(axes[0])
    for T, ls in zip(TIMES, ("--", "-")):
        for case, c in (("sliding", "k"), ("bonded", "tab:gray")):
            r = results[case][T]
            axes[2].plot(r["x_nodes"], r["pressure"], ls, color=c, label=f"{case}, t = {T} s")
    axes[2].set_xlabel("x along the strip (mm)")
    axes[2].set_ylabel("resin pressure p (MPa)")
    axes[2].set_title("pressure (mean over y, z)")
    axes[2].legend(fontsize=8)
    axes[2].grid(alpha=0.3)
    for ax, T in zip(axes[:2], TIMES):
        for case, style in (("sliding", "-"), ("bonded", ":")):
            r = results[case][T]
            for k, u in enumerate(r["u_x"]):
                # thicker lines below: plies that move together stay visible
                ax.plot(r["x"], u, style, color=COLOURS[k], lw=3.6 - 0.5 * k)
        ax.set_title(f"u_x of each ply, t = {T} s")
        ax.set_xlabel("x along the strip (mm)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("in-plane displacement u_x of the ply (mm)")
    handles = [plt.Line2D([], [], color=c, label=f"ply {k + 1}") for k, c in enumerate(COLOURS)]
    handles += [plt.Line2D([], [], color="k", ls="-", label="sliding interfaces"),
                plt.Line2D([], [], color="k", ls=":", label="bonded (shared nodes)")]
    axes[1].legend(handles=handles, fontsize=8, loc="upper left")
    fig.suptitle("Strip, 6 UD-NCF plies: ply-by-ply u_x (inter-ply τ_max = 2e-5 MPa, "
                 "tools 1e-4 MPa)")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/strip_plies")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--plot", default=None, help="figure path (default: OUT/strip_plies.png)")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    results = {case: run_case(case, a.quick) for case in ("sliding", "bonded")}
    for case, res in results.items():
        for T in TIMES:
            u_end = [u[-1] for u in res[T]["u_x"]]
            print(f"{case:8s} t = {T} s: u_x at the vent end by ply (bottom→top) "
                  + " ".join(f"{v:.4f}" for v in u_end)
                  + f" mm; spread {max(u_end) - min(u_end):.4f} mm; largest inter-ply slip "
                  f"{res[T]['slip_max']:.4f} mm; pressure at the closed end "
                  f"{res[T]['pressure'][0]:.4g} MPa")
        print(f"{case:8s} wall time {res['wall_s']:.0f} s")
    with open(os.path.join(a.out, "strip_plies.json"), "w") as fh:
        json.dump(results, fh, indent=1, default=float)
    plot(results, a.plot or os.path.join(a.out, "strip_plies.png"))


if __name__ == "__main__":
    main()
