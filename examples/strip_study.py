"""The strip study of the WCM paper: τ_max ∈ {1e-5, 1e-4, 1e-3} MPa on the strip scene.

Runs the three scenes and plots, along the centreline at t = 0.6 s and 1.8 s, the
in-plane displacement, the perpendicular strain and the pressure, plus the punch reaction
(effective, fluid, total) against time. Expected, as in the strip study of "Towards
numerical prediction of flow-induced fiber displacements during wet compression molding
(WCM)" (KIT): low τ_max → global slip, strain develops inside-out; high τ_max → strain
starts at the vent and moves inwards (outside-in), higher pressures.

    python examples/strip_study.py [--out out/strip_study] [--tau 1e-5 1e-4 1e-3]
                                   [--scheme monolithic|explicit]

``--scheme monolithic`` (default) runs examples/strip_monolithic.toml (implicit forming,
monolithic u–p; ~6 s CPU per case, 0.7 % from the fine reference at τ_max = 1e-4 by
benchmarks/integrators.py); ``explicit`` runs examples/strip.toml (explicit forming,
strong coupling), whose damping of 200/s on the scaled mass puts the pressure about 2×
too high at τ_max = 1e-4 (see the warning in that file). Measured with the monolithic
scheme (peak pressure / largest u_x at 1.8 s): τ_max = 1e-5: 0.047 MPa / 3.34 mm;
1e-4: 0.053 MPa / 3.32 mm; 1e-3: 0.111 MPa / 3.06 mm, 3.1–3.2 Newton iterations per step,
no cut-backs (the explicit strong run needs 0.01 s steps at the start with 1e-3).
"""

import argparse
import copy
import os
import sys
import time

import numpy as np

import wcm_core
from wcm_core.scene import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/strip_study")
    ap.add_argument("--tau", type=float, nargs="+", default=[1e-5, 1e-4, 1e-3])
    ap.add_argument("--scheme", choices=("monolithic", "explicit"), default="monolithic")
    args = ap.parse_args()
    name = "strip_monolithic.toml" if args.scheme == "monolithic" else "strip.toml"
    with open(os.path.join(HERE, name), "rb") as fh:
        base = tomllib.load(fh)
    results = {}
    for tau in args.tau:
        scene = copy.deepcopy(base)
        scene["scene"]["name"] = f"strip_tau{tau:g}"
        for tool in scene["tools"]:
            tool["friction"]["tau_max"] = tau
        if args.scheme == "explicit":
            # sticking plates (τ_max = 1e-3) make the start of the motion stiff: the first
            # 0.05 s step does not converge in 30 (or 100) sub-iterations, 0.01 s steps
            # do; the adaptive step cuts back where needed and grows again
            scene["coupling"]["step"] = {"adaptive": True, "min": 1e-4}
        t0 = time.perf_counter()
        try:
            res = wcm_core.run(scene, out_dir=os.path.join(args.out, f"tau{tau:g}"),
                               progress=sys.stderr.isatty())
        except wcm_core.RunError as exc:   # reported, the other cases still plotted
            print(f"tau_max = {tau:g} MPa: run stopped: {exc}")
            continue
        p = res.probes["centerline"]
        last = p["t"] == p["t"].max()
        print(f"tau_max = {tau:g} MPa: {time.perf_counter() - t0:.0f} s wall, "
              f"peak pressure {p['pressure'][last].max():.4f} MPa, largest in-plane "
              f"displacement {p['displacement_x'][last].max():.3f} mm, punch force "
              f"{res.history['coupling.punch.total_force_z'][-1]:.2f} N")
        results[tau] = res
    plot(results, os.path.join(args.out, "strip_study.png"))


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 4, figsize=(17, 7))
    for row, t in enumerate((0.6, 1.8)):
        for tau, res in results.items():
            p = res.probes["centerline"]
            m = np.isclose(p["t"], t)
            x0 = np.linspace(0.0, 100.0, m.sum())   # material position along the strip
            for col, (key, label) in enumerate((("displacement_x", "u_x [mm]"),
                                                ("strain_perpendicular", "ε⊥ [-]"),
                                                ("pressure", "p [MPa]"))):
                ax[row, col].plot(x0, p[key][m], label=f"τ_max = {tau:g}")
                ax[row, col].set_title(f"{label} at t = {t} s", fontsize=9)
                ax[row, col].set_xlabel("x (reference) [mm]", fontsize=8)
    for tau, res in results.items():
        h = res.history
        ax[0, 3].plot(h["t"], -h["coupling.punch.total_force_z"], label=f"total {tau:g}")
        ax[0, 3].plot(h["t"], -h["forming.punch.force_z"], "--", label=f"effective {tau:g}")
    ax[0, 3].set_title("punch reaction [N]", fontsize=9)
    ax[1, 3].axis("off")
    for a in ax.ravel():
        a.grid(alpha=0.3)
        a.tick_params(labelsize=7)
    ax[0, 0].legend(fontsize=7)
    ax[0, 3].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print("wrote", path)


if __name__ == "__main__":
    main()
