"""Pre-infiltrated hemisphere (examples/hemisphere_wet.toml): the wet draw and its dry twin.

Runs the wet scene (saturated stack, vents on the four flange edges, strong coupling)
and the same scene dry (``[flow]`` and ``[coupling]`` removed, everything else equal),
or reads two finished runs with ``--from DIR``, and prints:

- the resin balance: max over the run of |V_part + V_vented − V_injected − V_initial| /
  V_initial (history columns ``flow.resin_volume``, ``flow.resin_volume_vented``,
  ``flow.resin_volume_injected``; V_initial the part's resin at t = 0);
- the reaction of every tool at the end and its largest value over the run, split into
  the effective part (the skeleton's contact, ``forming.NAME.force_z``) and the fluid
  part (the resin's pressure on the faces the tool touches, ``coupling.NAME.fluid_force_z``),
  with the check that effective + fluid is the total column (``coupling.NAME.total_force_z``);
- the flow-induced fiber displacement near the flange: Δu = u_wet − u_dry at equal stroke
  (same time, same punch travel), in-plane (x, y) components, at the nodes of the outer
  edge ring (reference |x| or |y| = 100 mm), as its largest magnitude, its mean
  magnitude and its mean radial component (outward positive; the resin leaving through
  the vents drags the fibers outward, the undrained resin under the punch resists the
  draw-in).

Writes ``hemisphere_wet_report.json`` (the printed numbers) to the output folder.

Usage::

    python examples/hemisphere_wet.py [--elements N] [--end T] [--out DIR]
    python examples/hemisphere_wet.py --from out/hemisphere_wet    # post-process
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import os
import time

import hemisphere  # the dry scene's script, beside this one: its scene reader
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SCENE = os.path.join(HERE, "hemisphere_wet.toml")
TOOLS = ("punch", "die", "holder")


def scene_dict(elements=None, end=None, vtu=True):
    """The wet scene as a dict: ``elements`` per side, the run cut at ``end`` (s; the
    punch follows its own time table, so the stroke is shorter), ParaView on/off."""
    scene = hemisphere.scene_dict(elements, end, path=SCENE)
    if not vtu:
        scene["output"]["vtu"] = False
    return scene


def dry_twin(scene):
    """The same scene without resin: no ``[flow]``, no ``[coupling]``."""
    dry = copy.deepcopy(scene)
    dry.pop("flow", None)
    dry.pop("coupling", None)
    dry["scene"]["name"] = scene["scene"]["name"] + "_dry"
    return dry


def run(scene, out_dir):
    """Run ``scene`` into ``out_dir``; returns (final displacement (n, 3), reference
    coordinates (n, 3), CPU s, wall s)."""
    from wcm_core.driver import Simulation

    c0, w0 = time.process_time(), time.perf_counter()
    sim = Simulation(scene, out_dir=out_dir, progress=False, overwrite=True)
    sim.run()
    u = np.array(sim.registry.read("displacement"))
    x0 = np.array(sim.registry.read("reference_coordinates"))
    np.savez(os.path.join(out_dir, "final.npz"), displacement=u, reference=x0)
    return u, x0, time.process_time() - c0, time.perf_counter() - w0


def read_history(out_dir):
    """history.csv as a dict of column → float array."""
    with open(os.path.join(out_dir, "history.csv")) as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) if r[k] != "" else np.nan for r in rows])
            for k in rows[0]}     # a column a submodel did not write at a row is empty


def resin_balance(h):
    """Largest relative resin balance error of the run (see the module docstring)."""
    v0 = h["flow.resin_volume"][0]
    err = (h["flow.resin_volume"] + h["flow.resin_volume_vented"]
           - h["flow.resin_volume_injected"] - v0)
    return float(np.max(np.abs(err)) / v0), float(h["flow.resin_volume_vented"][-1]), float(v0)


def reaction_split(h):
    """Per tool: effective, fluid and total z-reaction at the end and at the step of the
    largest |total|, and the largest |effective + fluid − total| of the run (N)."""
    out = {}
    for name in TOOLS:
        eff = h[f"forming.{name}.force_z"]
        fl = h[f"coupling.{name}.fluid_force_z"]
        tot = h[f"coupling.{name}.total_force_z"]
        k = int(np.argmax(np.abs(tot)))
        out[name] = {"effective_end": float(eff[-1]), "fluid_end": float(fl[-1]),
                     "total_end": float(tot[-1]), "t_peak": float(h["t"][k]),
                     "effective_peak": float(eff[k]), "fluid_peak": float(fl[k]),
                     "total_peak": float(tot[k]),
                     "split_error": float(np.max(np.abs(eff + fl - tot)))}
    return out


def flange_shift(u_wet, u_dry, x0, half=100.0):
    """Δu = u_wet − u_dry in-plane at the outer edge nodes (reference |x| or |y| = half):
    largest and mean |Δu_xy| and the mean radial part (outward positive), mm."""
    edge = np.maximum(np.abs(x0[:, 0]), np.abs(x0[:, 1])) >= half - 1e-9
    d = (u_wet - u_dry)[edge, :2]
    r = x0[edge, :2] / np.linalg.norm(x0[edge, :2], axis=1, keepdims=True)
    mag = np.linalg.norm(d, axis=1)
    i = int(np.argmax(mag))
    return {"nodes": int(edge.sum()), "max": float(mag.max()), "mean": float(mag.mean()),
            "mean_radial": float(np.mean(np.sum(d * r, axis=1))),
            "at": [float(v) for v in x0[edge][i]],
            "dry_draw_in_mean": float(-np.mean(np.sum(u_dry[edge, :2] * r, axis=1)))}


def report(wet_dir, dry_dir, u_wet, u_dry, x0, timing=None):
    """The printed numbers (and hemisphere_wet_report.json in ``wet_dir``)."""
    h = read_history(wet_dir)
    bal, vented, v0 = resin_balance(h)
    split = reaction_split(h)
    shift = flange_shift(u_wet, u_dry, x0)
    with open(os.path.join(wet_dir, "summary.json")) as fh:
        summ = json.load(fh)
    coup = summ.get("coupling", {})
    rep = {"resin_balance": bal, "resin_vented_mm3": vented, "resin_initial_mm3": v0,
           "punch_stroke_mm": float(abs(h["forming.punch.displacement"][-1])),
           "pressure_max_MPa": float(h["flow.pressure_max"].max()),
           "reactions_N": split, "flange_shift_mm": shift,
           "coupling": {k: coup.get(k) for k in ("iterations", "max_iterations",
                                                  "unconverged_steps", "steps")},
           "timing": timing}
    print(f"punch stroke {rep['punch_stroke_mm']:.3f} mm, largest pressure "
          f"{rep['pressure_max_MPa']:.4g} MPa")
    print(f"resin balance: max |part + vented − injected − initial| / initial = {bal:.2e}"
          f" (initial {v0:.2f} mm³, vented {vented:.3f} mm³)")
    print("tool reactions z [N] (effective = skeleton contact, fluid = resin on the "
          "tool's touched faces):")
    for name, s in split.items():
        print(f"  {name:6s} end: eff {s['effective_end']:9.3f} + fluid {s['fluid_end']:9.3f}"
              f" = {s['total_end']:9.3f};  peak |total| at t = {s['t_peak']:.4f} s: eff "
              f"{s['effective_peak']:9.3f} + fluid {s['fluid_peak']:9.3f} = "
              f"{s['total_peak']:9.3f};  |eff + fluid − total| ≤ {s['split_error']:.1e}")
    print(f"flow-induced fiber displacement at the flange edge ({shift['nodes']} nodes, "
          f"u_wet − u_dry in-plane at equal stroke): max {shift['max']:.4f} mm, mean "
          f"{shift['mean']:.4f} mm, mean radial {shift['mean_radial']:+.4f} mm (outward +); "
          f"dry draw-in there {shift['dry_draw_in_mean']:.4f} mm")
    c = rep["coupling"]
    print(f"strong coupling: {c['iterations']} sub-iterations over {c['steps']} steps "
          f"(max {c['max_iterations']}), unconverged steps {c['unconverged_steps']}")
    with open(os.path.join(wet_dir, "hemisphere_wet_report.json"), "w") as fh:
        json.dump(rep, fh, indent=1)
    return rep


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--elements", type=int, default=None, help="elements per side")
    ap.add_argument("--end", type=float, default=None, help="end time (s)")
    ap.add_argument("--out", default="out/hemisphere_wet")
    ap.add_argument("--from", dest="src", default=None, help="post-process DIR")
    a = ap.parse_args(argv)
    base = a.src or a.out
    wet_dir, dry_dir = os.path.join(base, "wet"), os.path.join(base, "dry")
    timing = None
    if a.src is None:
        scene = scene_dict(a.elements, a.end)
        u_wet, x0, cw, ww = run(scene, wet_dir)
        u_dry, _, cd, wd = run(dry_twin(scene), dry_dir)
        timing = {"wet_cpu_s": cw, "wet_wall_s": ww, "dry_cpu_s": cd, "dry_wall_s": wd,
                  "load": os.getloadavg()}
        print(f"wet run {cw:.1f} s CPU ({ww:.1f} s wall), dry run {cd:.1f} s CPU "
              f"({wd:.1f} s wall), load average {os.getloadavg()[0]:.1f}")
    else:
        fw = np.load(os.path.join(wet_dir, "final.npz"))
        u_wet, x0 = fw["displacement"], fw["reference"]
        u_dry = np.load(os.path.join(dry_dir, "final.npz"))["displacement"]
    return report(wet_dir, dry_dir, u_wet, u_dry, x0, timing)


if __name__ == "__main__":
    main()
