"""Hemisphere draping of a [0/90/90/0] UD-NCF stack (examples/hemisphere.toml).

Runs the scene (or reads a finished run with ``--from DIR``) and prints: the punch force,
the draw-in of the flange edge along 0° (edge midpoints) and 45° (corners), the largest
shear angle and where, the kinetic / internal energy ratio, the energy balance and the
symmetry error of the shear-angle field under the geometry's mirrors x ↔ −x and y ↔ −y
(the signed shear angle changes sign under a mirror), their product (x, y) ↔ (−x, −y)
and, for its magnitude only, under
x ↔ y (the swap turns [0/90/90/0] into [90/0/0/90], the same stack as a membrane).
Writes to the output folder, besides the run's own files: ``hemisphere_shear.png``
(shear angle of the top ply, top view of the formed part), ``hemisphere_draw_in.png``
(formed outline of the blank and its draw-in against the polar angle),
``hemisphere_force.png`` (tool forces against the punch stroke) and
``hemisphere_report.json`` (the printed numbers). The tools' surfaces are in
``tool_<name>.pvd`` beside ``result.pvd`` (open them together in ParaView).

``--profile`` times the explicit kernels on the run's final state in CPU time on one
thread (element forces, the whole force evaluation, the shaped tools' contact search
alone) and reports the share of the force evaluation the contact search takes.

Usage::

    python examples/hemisphere.py [--quick] [--elements N] [--out DIR] [--profile]
    python examples/hemisphere.py --from out/hemisphere      # post-process a run
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import sys
import time

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:      # Python 3.10
    import tomli as tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
SCENE = os.path.join(HERE, "hemisphere.toml")
QUICK_ELEMENTS = 24


def scene_dict(elements=None, end=None, vtu_interval=None, path=SCENE):
    """The scene of ``path`` as a dict, with ``elements`` per side, the run shortened to
    ``end`` (s; the punch moves along its own time table, so the stroke ends earlier) and
    the ParaView interval changed, when given."""
    with open(path, "rb") as fh:
        scene = tomllib.load(fh)
    if elements is not None:
        scene["mesh"]["elements"] = [int(elements), int(elements)]
    if end is not None:
        scene["time"]["end"] = float(end)
    if vtu_interval is not None:
        scene["output"]["vtu_interval"] = float(vtu_interval)
    return scene


def run_scene(scene, out_dir, progress=True):
    """Run ``scene`` into ``out_dir``; returns (Simulation, wall time in s)."""
    from wcm_core.driver import Simulation

    t0 = time.perf_counter()
    sim = Simulation(scene, out_dir=out_dir, progress=progress, overwrite=True)
    sim.run()
    return sim, time.perf_counter() - t0


# -- reading a run ------------------------------------------------------------------------
def read_history(out_dir):
    """history.csv as a dict of column → float array."""
    with open(os.path.join(out_dir, "history.csv")) as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def frames(out_dir):
    """(time, path) of the stack's ParaView frames from result.pvd."""
    with open(os.path.join(out_dir, "result.pvd")) as fh:
        text = fh.read()
    return [(float(t), os.path.join(out_dir, f))
            for t, f in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', text)]


def read_frame(path):
    """Points, hexahedra and the cell fields of one VTU frame."""
    import meshio

    m = meshio.read(path)
    cells = m.cells_dict["hexahedron"]
    cd = {k: np.asarray(v[0]) for k, v in m.cell_data.items()}
    return m.points, cells, cd


# -- measures -------------------------------------------------------------------------------
def mirror_index(c, transform):
    """For each point of c (m, 2) the index of the point nearest its image
    ``transform(c)``, and the largest distance of that match (mm)."""
    from scipy.spatial import cKDTree

    d, j = cKDTree(c).query(transform(c))
    return j, float(d.max())


def symmetry_errors(c_ref, gamma):
    """Symmetry errors of a shear-angle field on elements with reference centroids
    c_ref (m, 2): max |γ(e) − s γ(mirror e)| over max |γ|, for x ↔ −x and y ↔ −y
    (s = −1: the signed angle flips), their product (x, y) ↔ (−x, −y) (s = +1) and |γ|
    under x ↔ y."""
    scale = max(float(np.abs(gamma).max()), 1e-12)
    out = {}
    maps = {"x_-x": (lambda c: c * [-1.0, 1.0], -1.0),
            "y_-y": (lambda c: c * [1.0, -1.0], -1.0),
            "rotation_180": (lambda c: -c, 1.0),
            "x_y_magnitude": (lambda c: c[:, ::-1], None)}
    for name, (tr, s) in maps.items():
        j, dist = mirror_index(c_ref, tr)
        if s is None:
            diff = np.abs(np.abs(gamma) - np.abs(gamma[j]))
        else:
            diff = np.abs(gamma - s * gamma[j])
        out[name] = {"max_deg": float(diff.max()), "max_relative": float(diff.max() / scale),
                     "rms_deg": float(np.sqrt(np.mean(diff ** 2))), "match_mm": dist}
    return out


def edge_draw_in(p0, p1, half):
    """Radial draw-in r0 − r1 (mm, > 0 inwards) of the top-surface nodes on the blank's
    edge (|x| or |y| = ``half``): per node (polar angle in degrees, draw-in), and the
    means over the edge midpoints (0°) and the corners (45°)."""
    ztop = p0[:, 2].max()
    tol = 1e-6 * half
    top = np.abs(p0[:, 2] - ztop) < 1e-9 + 1e-6 * abs(ztop)
    edge = top & (np.maximum(np.abs(p0[:, 0]), np.abs(p0[:, 1])) > half - tol)
    idx = np.nonzero(edge)[0]
    r0 = np.hypot(p0[idx, 0], p0[idx, 1])
    r1 = np.hypot(p1[idx, 0], p1[idx, 1])
    ang = np.degrees(np.arctan2(p0[idx, 1], p0[idx, 0])) % 360.0
    d = r0 - r1
    mid = np.min(np.abs(p0[idx][:, :2]), axis=1) < tol       # (±half, 0), (0, ±half)
    corner = np.abs(np.abs(p0[idx, 0]) - np.abs(p0[idx, 1])) < tol
    order = np.argsort(ang)
    return {"angle_deg": ang[order], "draw_in_mm": d[order], "nodes": idx[order],
            "along_0": (float(d[mid].mean()), float(d[mid].min()), float(d[mid].max())),
            "along_45": (float(d[corner].mean()), float(d[corner].min()),
                         float(d[corner].max()))}


def analyse(out_dir):
    """All printed measures of the run in ``out_dir`` (a dict) plus arrays for the plots."""
    with open(os.path.join(out_dir, "summary.json")) as fh:
        summ = json.load(fh)
    hist = read_history(out_dir)
    fr = frames(out_dir)
    p0, cells, cd0 = read_frame(fr[0][1])
    p1, _, cd1 = read_frame(fr[-1][1])
    ply = cd0["ply"].ravel().astype(int)
    c0 = p0[cells].mean(axis=1)
    top_ply = int(np.argmax([c0[ply == k, 2].mean() for k in np.unique(ply)]))
    on_top = ply == top_ply
    gamma = cd1["shear_angle"].ravel()
    g_top = gamma[on_top]
    c_top0, c_top1 = c0[on_top], p1[cells[on_top]].mean(axis=1)
    k = int(np.argmax(np.abs(g_top)))
    half = 0.5 * float(p0[:, 0].max() - p0[:, 0].min())
    di = edge_draw_in(p0, p1, half)
    fm = summ["submodels"]["forming"]
    e = fm["energies"]
    stroke = hist["forming.punch.displacement"]
    force = hist["forming.punch.force_normal"]
    sym = {f"ply{q + 1}": symmetry_errors(c0[ply == q, :2], gamma[ply == q])
           for q in np.unique(ply)}
    comp = fm.get("contact_compliance", {})
    # the largest kinetic / internal ratio over the draw, once the internal energy has
    # reached a tenth of its largest value (before, both are small): a snap-through
    # shows here, not in the final ratio
    ek, ei = hist["forming.energy_kinetic"], hist["forming.energy_internal"]
    late = (ei >= 0.1 * ei.max()) & (ei > 0)
    i_max = int(np.argmax(np.where(late, ek / np.where(ei > 0, ei, 1.0), -1.0)))
    report = {
        "elements": int(len(cells)), "nodes": int(len(p0)), "status": summ["status"],
        "t": summ["t"], "wall_time_s": summ["wall_time_s"],
        "explicit_steps": fm.get("explicit_steps"), "dt_min": fm.get("dt_min"),
        "added_mass_ratio": fm.get("added_mass_ratio"),
        "punch_stroke_mm": float(stroke[-1]),
        "punch_force_final_N": float(force[-1]), "punch_force_max_N": float(force.max()),
        "holder_force_final_N": float(hist["forming.holder.force_normal"][-1]),
        "holder_lift_max_mm": float(-hist["forming.holder.displacement"].min()),
        "draw_in_0deg_mm": di["along_0"], "draw_in_45deg_mm": di["along_45"],
        "shear_max_deg": float(g_top[k]),
        "shear_max_at_reference_xy_mm": [float(v) for v in c_top0[k, :2]],
        "shear_max_at_current_xyz_mm": [float(v) for v in c_top1[k]],
        "shear_max_all_plies_deg": float(np.abs(gamma).max()),
        "kinetic_internal_ratio": fm.get("kinetic_internal_ratio"),
        "kinetic_internal_ratio_max": float(ek[i_max] / ei[i_max]) if late.any() else None,
        "kinetic_internal_ratio_max_at_s": float(hist["t"][i_max]),
        "energies_mJ": e,
        "energy_balance_error_mJ": fm.get("energy_balance_error"),
        "energy_balance_error_relative": fm.get("energy_balance_error_relative"),
        "hourglass_over_external": e["hourglass"] / max(e["external_work"], 1e-300),
        "max_penetration_mm": {n: v["max_penetration"] for n, v in comp.items()},
        "symmetry": sym, "top_ply": top_ply + 1,
    }
    plot_data = {"hist": hist, "p0": p0, "p1": p1, "cells": cells[on_top],
                 "gamma_top": g_top, "max_at": c_top1[k], "draw_in": di, "half": half}
    return report, plot_data


# -- plots ----------------------------------------------------------------------------------
def plot(out_dir, report, d):
    """The three PNGs (shear map, draw-in, forces)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    # shear angle of the top ply, top view of the formed part (the ply's upper face)
    cells, p1 = d["cells"], d["p1"]
    # the 4 upper corners of each hexahedron (largest reference z), counter-clockwise
    upper = cells[:, 4:8]
    polys = p1[upper][:, :, :2]
    fig, ax = plt.subplots(figsize=(7, 6))
    g = d["gamma_top"]
    lim = float(np.abs(g).max())
    pc = PolyCollection(polys, array=g, cmap="RdBu_r", edgecolors="none")
    pc.set_clim(-lim, lim)
    ax.add_collection(pc)
    ax.autoscale_view()
    ax.set_aspect("equal")
    fig.colorbar(pc, ax=ax, label="shear angle of the top ply (°)")
    ax.plot(*d["max_at"][:2], "k*", ms=12, label=f"max |γ| = {abs(report['shear_max_deg']):.1f}°")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(f"Hemisphere, top ply ({report['elements']} elements), punch stroke "
                 f"{report['punch_stroke_mm']:.1f} mm")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "hemisphere_shear.png"), dpi=130)
    plt.close(fig)

    # draw-in: the formed outline of the top surface and the draw-in along the edge
    di = d["draw_in"]
    nodes = di["nodes"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5.5))
    h = d["half"]
    a1.plot([-h, h, h, -h, -h], [-h, -h, h, h, -h], "k--", lw=1, label="blank (reference)")
    loop = np.append(nodes, nodes[0])
    a1.plot(d["p1"][loop, 0], d["p1"][loop, 1], "C0-", label="blank edge, formed")
    th = np.linspace(0, 2 * np.pi, 200)
    a1.plot(50 * np.cos(th), 50 * np.sin(th), "C3:", label="punch radius 50 mm")
    a1.set_aspect("equal")
    a1.set_xlabel("x (mm)")
    a1.set_ylabel("y (mm)")
    a1.set_title("Outline of the blank, top view")
    a1.legend(loc="upper right", fontsize=8)
    a2.plot(di["angle_deg"], di["draw_in_mm"], "C0.-", ms=3, label="top-surface edge nodes")
    a2.axhline(report["draw_in_0deg_mm"][0], color="C1", ls="--",
               label=f"mean at 0°/90°/…: {report['draw_in_0deg_mm'][0]:.1f} mm")
    a2.axhline(report["draw_in_45deg_mm"][0], color="C2", ls="--",
               label=f"mean at 45°/135°/…: {report['draw_in_45deg_mm'][0]:.1f} mm")
    a2.set_xlabel("polar angle of the edge node (°)")
    a2.set_ylabel("radial draw-in r₀ − r (mm)")
    a2.set_xticks(np.arange(0, 361, 45))
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8)
    a2.set_title("Draw-in of the flange edge")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "hemisphere_draw_in.png"), dpi=130)
    plt.close(fig)

    hist = d["hist"]
    s = hist["forming.punch.displacement"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(s, hist["forming.punch.force_normal"], "C0.-", label="punch (along its stroke)")
    ax.plot(s, hist["forming.die.force_z"], "C1.-", label="die, z")
    ax.plot(s, hist["forming.holder.force_normal"], "C2.-",
            label="blank holder (set: 200 N)")
    ax.set_xlabel("punch stroke (mm)")
    ax.set_ylabel("force of the stack on the tool (N)")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Tool forces during the draw")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "hemisphere_force.png"), dpi=130)
    plt.close(fig)


# -- profile ----------------------------------------------------------------------------------
def profile(sim, repeat=200):
    """CPU time (s) per call of the explicit kernels on the forming submodel's current
    state, on one thread (process CPU time: a loaded machine does not skew the shares):
    element forces, the whole force evaluation of a step (elements, tools, contact, ply
    pairs) and the shaped tools' contact search (gaps and normals of all pairs)."""
    import numba

    from wcm_forming import explicit as ex
    from wcm_forming.contact_search import surface_gaps

    m = sim.submodel("forming")

    def timed(f):
        f()                                     # compiled already; warm the caches
        t0 = time.process_time()
        for _ in range(repeat):
            f()
        return (time.process_time() - t0) / repeat

    n_threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        t_el = timed(lambda: ex.element_forces(m.x, m.el, m.omega2, m.fint))
        t_all = timed(lambda: ex.compute_forces(
            m.t, 0.0, False, m.x, m.vhalf, m.m_node, m.el, m.ct, m.tools_arr, m.hist,
            m.fint, m.fcon, m.omega2, m.omega2_pairs, m.tool_pos, m.tool_vel, m.plies.pp,
            m.surf))
        pr_node, pr_tool = m.ct[0], m.ct[1]
        t_search = timed(lambda: surface_gaps(m.x, pr_node, pr_tool, m.tool_pos, m.surf))
    finally:
        numba.set_num_threads(n_threads)
    return {"repeat": repeat, "pairs": int(len(pr_node)), "threads": 1,
            "element_forces_s": t_el, "force_evaluation_s": t_all,
            "contact_search_s": t_search,
            "contact_search_share": t_search / t_all,
            "contact_and_tools_share": (t_all - t_el) / t_all}


def print_report(r):
    """The measures, one per line."""
    print(f"mesh: {r['elements']} elements, {r['nodes']} nodes; status {r['status']} at "
          f"t = {r['t']:g} s; wall {r['wall_time_s']:.1f} s; explicit steps "
          f"{r['explicit_steps']:.0f}, added mass {100 * r['added_mass_ratio']:.0f} % of the "
          f"physical")
    print(f"punch: stroke {r['punch_stroke_mm']:.2f} mm, force {r['punch_force_final_N']:.1f} N"
          f" at the end (max {r['punch_force_max_N']:.1f} N); holder force "
          f"{r['holder_force_final_N']:.1f} N, largest lift {r['holder_lift_max_mm']:.2f} mm")
    a0, a45 = r["draw_in_0deg_mm"], r["draw_in_45deg_mm"]
    print(f"draw-in of the flange edge: along 0° {a0[0]:.2f} mm (edge midpoints "
          f"{a0[1]:.2f}…{a0[2]:.2f}), along 45° {a45[0]:.2f} mm (corners "
          f"{a45[1]:.2f}…{a45[2]:.2f})")
    x, y = r["shear_max_at_reference_xy_mm"]
    print(f"max shear angle of the top ply (ply {r['top_ply']}): {r['shear_max_deg']:.1f}° at "
          f"reference (x, y) = ({x:.1f}, {y:.1f}) mm, polar angle "
          f"{np.degrees(np.arctan2(y, x)):.0f}°, radius {np.hypot(x, y):.1f} mm; "
          f"all plies {r['shear_max_all_plies_deg']:.1f}°")
    e = r["energies_mJ"]
    print(f"energies (mJ): external {e['external_work']:.1f}, internal {e['internal']:.1f}, "
          f"hourglass {e['hourglass']:.1f}, contact+friction {e['contact']:.1f}, damping "
          f"{e['damping']:.1f}, kinetic {e['kinetic']:.2f}")
    if r["kinetic_internal_ratio_max"] is not None:
        print(f"kinetic/internal largest {r['kinetic_internal_ratio_max']:.3f} at t = "
              f"{r['kinetic_internal_ratio_max_at_s']:g} s (history samples)")
    print(f"kinetic/internal at the end {r['kinetic_internal_ratio']:.4f}; energy balance error "
          f"{r['energy_balance_error_mJ']:.3g} mJ = "
          f"{100 * r['energy_balance_error_relative']:.4f} % of the external work; "
          f"hourglass {100 * r['hourglass_over_external']:.1f} % of it")
    print("max penetration (mm): " + ", ".join(f"{k} {v:.3f}"
                                                 for k, v in r["max_penetration_mm"].items()))
    for ply, s in r["symmetry"].items():
        print(f"symmetry of the shear angle, {ply}: " + "; ".join(
            f"{k} max {v['max_deg']:.2f}° ({100 * v['max_relative']:.1f} %), rms "
            f"{v['rms_deg']:.2f}°" for k, v in s.items()))
    if "profile" in r:
        p = r["profile"]
        print(f"profile, CPU on 1 thread ({p['pairs']} contact pairs): force evaluation "
              f"{1e3 * p['force_evaluation_s']:.2f} ms (elements "
              f"{1e3 * p['element_forces_s']:.2f} ms), contact search "
              f"{1e3 * p['contact_search_s']:.3f} ms = "
              f"{100 * p['contact_search_share']:.1f} % of it; contact + tools "
              f"{100 * p['contact_and_tools_share']:.1f} %")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help=f"coarse mesh ({QUICK_ELEMENTS} × {QUICK_ELEMENTS} elements per ply)")
    ap.add_argument("--elements", type=int, help="elements per side of each ply")
    ap.add_argument("--end", type=float, help="end time (s): a shorter stroke")
    ap.add_argument("--out", help="output folder (default out/hemisphere[_quick])")
    ap.add_argument("--from", dest="from_dir", help="post-process the run in this folder")
    ap.add_argument("--profile", action="store_true",
                    help="time the explicit kernels on the final state")
    args = ap.parse_args(argv)
    if args.from_dir:
        out = args.from_dir
        sim = None
    else:
        n = args.elements or (QUICK_ELEMENTS if args.quick else None)
        out = args.out or os.path.join("out", "hemisphere_quick" if args.quick else "hemisphere")
        sim, wall = run_scene(scene_dict(n, args.end), out, progress=sys.stderr.isatty())
        print(f"run: {wall:.1f} s wall (load {os.getloadavg()[0]:.1f})")
    report, data = analyse(out)
    if args.profile:
        if sim is None:
            ap.error("--profile needs a run (not --from)")
        report["profile"] = profile(sim)
    print_report(report)
    plot(out, report, data)
    with open(os.path.join(out, "hemisphere_report.json"), "w") as fh:
        json.dump(report, fh, indent=1)
    print(f"plots and hemisphere_report.json in {out}/; ParaView: result.pvd with "
          f"tool_*.pvd")
    return report


if __name__ == "__main__":
    main()
