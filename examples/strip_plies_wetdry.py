"""A partially infiltrated strip whose wet-dry inter-ply friction follows the resin front.

Runs examples/strip_plies_wetdry.toml (six plies, every interface sliding with the
wet-dry law; resin injected at a constant flow rate through the left edge while the
punch closes slowly and plies 2, 4, 6 are pulled out in x between plies 1, 3, 5) and
records per coupling step

- the front position along the midplane (the flow's front probe, mm),
- the wet fraction of each interface: the area-weighted mean wet weight w of its pairs
  (the weight the friction law blends with, from the fill factor of the step start),
- the friction force of each interface (|Σ tangential pair force|, N) against its dry
  and wet values Σ A lim_dry(p) and Σ A lim_wet(p) on the current contact pressures
  (lim = min(max(μ p, c |v|), τ_max); the film term c|v| is left out of the references:
  η/h × |v| = 1e-6 MPa·s/mm × 0.02 mm/s = 2e-8 MPa, ≪ μ_wet p ≈ 4e-3 MPa) and the blend
  Σ A [(1 − w) lim_dry + w lim_wet] the law prescribes where the pairs slip,
- the resin balance (part + vented − injected − initial, relative).

    python examples/strip_plies_wetdry.py [--out out/strip_plies_wetdry] [--quick]
                                          [--scheme weak|strong] [--end T]
                                          [--plot docs/img/strip_plies_wetdry.png]

``--quick``: 10 × 1 elements in plane and 0.4 s coupling steps (the test,
tests/test_plies_flow.py, runs 6 × 1 elements with 0.5 s steps to 10 s). The ParaView
files (OUT/result.pvd) carry the interface fields ``ply_pressure``, ``ply_shear``,
``ply_slip`` and ``ply_wet_weight`` (nonzero on the two nodes of every interface pair)
next to ``fill_factor`` and ``pressure``. Writes OUT/strip_plies_wetdry.json and the
figure; ``--from-json`` prints and plots an earlier run's records.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time
import warnings

import numpy as np

from wcm_core import Simulation
from wcm_core.scene import tomllib
from wcm_coupling.base import RegimeWarning

HERE = os.path.dirname(os.path.abspath(__file__))
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")


#: the strong scheme's settings for ``--scheme strong`` (those of examples/strip_plies.toml)
STRONG = {"scheme": "strong", "subiterations": {"max": 30, "rtol": 1e-5, "atol": 1e-6,
                                                 "relaxation": "iqn-ils", "fixed_stress": 1.0}}


def scene(quick=False, end=None, scheme="weak"):
    """The example scene (``quick``: the coarse resolution; ``end``: a shorter run;
    ``scheme = "strong"``: two-way coupled, the resin pressure acting on the plies)."""
    with open(os.path.join(HERE, "strip_plies_wetdry.toml"), "rb") as fh:
        sc = copy.deepcopy(tomllib.load(fh))
    if quick:
        sc["mesh"]["elements"] = [10, 1]
        sc["time"]["step"] = 0.4
    if end is not None:
        sc["time"]["end"] = end
    if scheme == "strong":
        sc["coupling"] = copy.deepcopy(STRONG)
    return sc


def interface_limits(plies):
    """Per interface k: (dry, wet) friction force values Σ A lim_s(p) (N) on the pairs'
    current contact pressure p (film term left out, see the module docstring)."""
    pp = plies.pp
    p = np.maximum(pp.pressure, 0.0)
    out = {}
    for k in plies.interfaces:
        s = plies.index == k
        vals = []
        for side in (0, 1):
            mu, tau = pp.law[s, side, 0], pp.law[s, side, 1]
            vals.append(float(np.sum(pp.area[s] * np.minimum(mu * p[s], tau))))
        w = pp.wet[s]
        blend = float(np.sum(pp.area[s] * ((1 - w) * np.minimum(pp.law[s, 0, 0] * p[s],
                                                               pp.law[s, 0, 1])
                                           + w * np.minimum(pp.law[s, 1, 0] * p[s],
                                                            pp.law[s, 1, 1]))))
        out[k] = vals + [blend, float(np.sum(pp.area[s] * w) / np.sum(pp.area[s]))]
    return out


def run(sc, out_dir=None, progress=True):
    """Run the scene step by step; returns the per-step records (dict of lists)."""
    t0 = time.time()
    with warnings.catch_warnings():
        # weak coupling on a scene whose consolidation time exceeds the step: the resin
        # pressure (≤ 1e-3 MPa here) is far below the compaction stress, see the .toml
        warnings.simplefilter("ignore", RegimeWarning)
        sim = Simulation(sc, out_dir=out_dir, progress=False)
    forming = next(m for m in sim.submodels if m.section == "forming")
    flow = next(m for m in sim.submodels if m.section == "flow")
    ks = forming.plies.interfaces
    rec = {"t": [], "front": [], "balance": [], "injected": [], "vented": [],
           "inlet_pressure": []}
    for k in ks:
        for c in ("shear", "normal", "dry", "wet", "blend", "wet_fraction", "slip_max"):
            rec[f"{k}.{c}"] = []
    while not sim.done:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*slip_limit.*")
            sim.step()
        d, df = forming.diagnostics(), flow.diagnostics()
        rec["t"].append(sim.t)
        front = [v for key, v in df.items() if key.startswith("front.")]
        rec["front"].append(float(front[0]))
        rec["balance"].append(float(flow.resin.balance_error()))
        rec["injected"].append(float(flow.resin.injected))
        rec["vented"].append(float(flow.resin.vented))
        rec["inlet_pressure"].append(float(max((v for key, v in df.items()
                                                if key.startswith("inlet")
                                                and key.endswith("_pressure")), default=0.0)))
        lims = interface_limits(forming.plies)
        for k in ks:
            key = f"plies.interface{k}"
            rec[f"{k}.shear"].append(d[f"{key}.shear_force"])
            rec[f"{k}.normal"].append(d[f"{key}.normal_force"])
            rec[f"{k}.slip_max"].append(d[f"{key}.slip_max"])
            for c, v in zip(("dry", "wet", "blend", "wet_fraction"), lims[k]):
                rec[f"{k}.{c}"].append(v)
        if progress:
            print(f"  t = {sim.t:.2f} s  front {rec['front'][-1]:6.2f} mm  wet "
                  + " ".join(f"{rec[f'{k}.wet_fraction'][-1]:.2f}" for k in ks)
                  + f"  balance {rec['balance'][-1]:.1e}  ({time.time() - t0:.0f} s)",
                  flush=True)
    sim.finish()
    rec["interfaces"] = list(ks)
    rec["area"] = {str(k): float(forming.plies.pp.area[forming.plies.index == k].sum()) for k in ks}
    rec["wall_s"] = time.time() - t0
    return rec


def plot(rec, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array(rec["t"])
    ks = rec["interfaces"]
    k0 = ks[0]
    fig, ax = plt.subplots(2, 3, figsize=(16, 8.5), constrained_layout=True)

    def lines(a, col, ylabel, title):
        for k, c in zip(ks, COLOURS):
            # thicker lines below: interfaces that coincide stay visible
            a.plot(t, col(k), "-", color=c, lw=3.2 - 0.5 * (k - 1), label=f"interface {k} "
                   f"(plies {k}/{k + 1})")
        a.set_xlabel("time t (s)")
        a.set_ylabel(ylabel)
        a.set_title(title)
        a.grid(alpha=0.3)

    a = ax[0, 0]
    a.plot(t, rec["front"], "k-", label="front at the midplane (fill factor 0.5)")
    a.plot(t, np.array(rec["injected"]) / (0.58 * 24.0), "k:",
           label="injected volume / (pore fraction 0.58 × 24 mm²)")
    a.axhline(30.0, color="tab:gray", ls="--", label="vent (x = 30 mm)")
    a.set_xlabel("time t (s)")
    a.set_ylabel("front position x_f (mm)")
    a.set_title("resin front along the strip (inlet at x = 0)")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    lines(ax[0, 1], lambda k: rec[f"{k}.wet_fraction"], "wet fraction Σ A w / Σ A (1)",
          "wet fraction of each interface")
    ax[0, 1].legend(fontsize=8)
    a = ax[0, 2]
    area = rec["area"][str(k0)]
    a.plot(t, np.array(rec[f"{k0}.normal"]) / area, "k-",
           label="mean contact pressure of interface 1, N/A")
    a.plot(t, rec["inlet_pressure"], "tab:blue", label="resin pressure at the inlet")
    a.set_xlabel("time t (s)")
    a.set_ylabel("pressure (MPa)")
    a.set_title("contact pressure between the plies and resin pressure")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    a = ax[1, 0]
    lines(a, lambda k: rec[f"{k}.shear"], "interface friction force (N)",
          "friction force of each interface")
    a.plot(t, rec[f"{k0}.dry"], "k--", label="dry value Σ A μ_dry p")
    a.plot(t, rec[f"{k0}.wet"], "k:", label="wet value Σ A μ_wet p")
    a.legend(fontsize=8)
    a = ax[1, 1]
    lines(a, lambda k: np.array(rec[f"{k}.shear"]) / np.array(rec[f"{k}.normal"]),
          "friction force / normal force (1)", "effective friction coefficient")
    a.axhline(0.3, color="k", ls="--", label="dry μ = 0.3")
    a.axhline(0.1, color="k", ls=":", label="wet μ = 0.1")
    a.set_ylim(0.0, 0.35)
    a.legend(fontsize=8, loc="lower left")
    a = ax[1, 2]
    a.semilogy(t, np.maximum(np.abs(rec["balance"]), 1e-18), "k.-",
               label="|part + vented − injected − initial| / scale (0 drawn at 1e-18)")
    a.axhline(1e-10, color="tab:red", ls="--", label="bound 1e-10")
    a.set_xlabel("time t (s)")
    a.set_ylabel("relative resin balance error (1)")
    a.set_title("resin balance")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    fig.suptitle("Strip, 6 UD-NCF plies, alternate plies pulled out (0.02 mm/s) while resin "
                 "is injected: the wet-dry friction follows the front")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=100)


def report(rec):
    """Print the numbers docs/forming.md quotes."""
    t = np.array(rec["t"])
    print(f"front at the end: {rec['front'][-1]:.2f} mm (t = {t[-1]:g} s; injected volume / "
          f"pore cross-section {rec['injected'][-1] / (0.58 * 24.0):.2f} mm); inlet pressure "
          f"{rec['inlet_pressure'][-1]:.3g} MPa; injected {rec['injected'][-1]:.2f} mm^3, "
          f"vented {rec['vented'][-1]:.3g} mm^3")
    print(f"resin balance: largest |error| {np.abs(rec['balance']).max():.2e} (relative)")
    for k in rec["interfaces"]:
        sh, bl = np.array(rec[f"{k}.shear"]), np.array(rec[f"{k}.blend"])
        mu = sh / np.array(rec[f"{k}.normal"])
        print(f"interface {k}: friction force {sh[0]:.4g} N at t = {t[0]:g} s (dry value "
              f"{rec[f'{k}.dry'][0]:.4g}), {sh[-1]:.4g} N at the end (dry value "
              f"{rec[f'{k}.dry'][-1]:.4g}, wet value {rec[f'{k}.wet'][-1]:.4g}); F/N "
              f"{mu[0]:.4f} → {mu[-1]:.4f}; wet fraction {rec[f'{k}.wet_fraction'][-1]:.3f}; "
              f"|force/blend − 1| ≤ {np.max(np.abs(sh / bl - 1)):.1e}; slip max "
              f"{max(rec[f'{k}.slip_max']):.3f} mm")
    if "wall_s" in rec:
        print(f"wall time {rec['wall_s']:.0f} s")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/strip_plies_wetdry")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--end", type=float, default=None, help="shorter run (s)")
    ap.add_argument("--scheme", choices=("weak", "strong"), default="weak",
                    help="coupling scheme (the scene's is weak; strong: two-way)")
    ap.add_argument("--plot", default=None,
                    help="figure path (default: OUT/strip_plies_wetdry.png)")
    ap.add_argument("--from-json", default=None,
                    help="print and plot the records of an earlier run instead of running")
    a = ap.parse_args(argv)
    if a.from_json:
        with open(a.from_json) as fh:
            rec = json.load(fh)
    else:
        rec = run(scene(a.quick, a.end, a.scheme), out_dir=a.out)
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "strip_plies_wetdry.json"), "w") as fh:
            json.dump(rec, fh, indent=1)
    report(rec)
    plot(rec, a.plot or os.path.join(a.out, "strip_plies_wetdry.png"))


if __name__ == "__main__":
    main()
