"""The strip study of the WCM paper: τ_max ∈ {1e-5, 1e-4, 1e-3} MPa on the strip scene.

The strip study of "Towards numerical prediction of flow-induced fiber displacements
during wet compression molding (WCM)" (KIT): a pre-infiltrated UD-NCF strip 100 × 10 ×
2.4 mm, fibers across it, compacted at 0.05 mm/s for 1.8 s, pinned in x at the left end,
vented at the right end, with the plates' friction limited to τ_max. Expected, as in the
publication: low τ_max → global slip, strain develops inside-out; high τ_max → strain
starts at the vent and moves inwards (outside-in), higher pressures.

    python examples/strip_study.py [--out out/strip_study] [--tau 1e-5 1e-4 1e-3 [1e-2]]
                                   [--scheme monolithic|explicit] [--quick] [--workers N]

``--scheme monolithic`` (default) runs examples/strip_monolithic.toml (implicit forming,
monolithic u–p); ``explicit`` runs examples/strip.toml (explicit forming, strong
coupling), whose damping of 200/s on the scaled mass puts the pressure about 2× too high
at τ_max = 1e-4 (see the warning in that file). ``--quick`` is the coarse version the
tests run (25 elements along x, 0.1 s steps). ``--elements NX NY NZ`` (NZ per ply) and
``--dt`` override the resolution (benchmarks/strip_convergence.py uses them).

The cases run as a sweep (:func:`wcm_core.sweep_run.run_sweep`, the API of ``wcm
sweep``) over both plates' τ_max, zipped: ``--workers N`` runs them in parallel local
processes, ``--dask ADDRESS`` on a Dask cluster, and the study run again into the same
``--out`` keeps the cases that completed. Writes to ``--out``: one directory per case
(``tau1e-05/`` …: history.csv, probes/, result.pvd + vtk/ for ParaView), sweep.csv and
sweep.png (the sweep's table and plot), and

- strip_maps.png: perpendicular strain ε⊥ and pressure p over the x–z section at mid-width
  at t = 0.6 s (the publication's Fig. 3);
- strip_profiles.png: in-plane displacement u_x, ε⊥ and p along the centreline at 0.6 and
  1.8 s (the publication's Fig. 4);
- strip_history.png: mean fiber volume content and the punch reaction (effective, fluid,
  total) over time;
- strip_study.json: the numbers the script prints.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time

import numpy as np

import wcm_core
from wcm_core.scene import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
# the publication's three; add 1e-2 MPa (--tau 1e-5 1e-4 1e-3 1e-2) to see where our strip
# is held (docs/scenes.md: at the shipped resolution its u_x and strain profiles are not
# within 1 % of the fine run, the three below are)
TAUS = (1e-5, 1e-4, 1e-3)
MAP_TIME, END_TIME = 0.6, 1.8
LENGTH, WIDTH = 100.0, 10.0
PHI0, H0, CLOSING = 0.42, 2.4, 0.05     # initial φ, thickness (mm), punch speed (mm/s)
# one colour per τ_max in every panel (others: the next of EXTRA_COLOURS)
COLOURS = {1e-5: "tab:blue", 1e-4: "tab:orange", 1e-3: "tab:red", 1e-2: "tab:purple"}
EXTRA_COLOURS = ("tab:green", "tab:brown", "tab:olive", "tab:cyan", "tab:gray")
# "strain appears" at a centreline sample when |ε⊥| exceeds this: a third of the strain
# the interior of the slipping strip reaches at 0.6 s (1.25 %), twice the strain of
# the held strip's interior at τ_max = 1e-2 MPa (0.2 %)
ONSET_STRAIN = 0.004
# history.csv columns: punch reaction split (forces on the stack, N; negative = pressing)
EFFECTIVE, FLUID, TOTAL = ("forming.punch.force_z", "coupling.punch.fluid_force_z",
                           "coupling.punch.total_force_z")
PHI_MEAN = "forming.fiber_volume_content_mean"


def strip_scene(tau, scheme="monolithic", elements=None, dt=None, end=None, every_step=True,
                vtu=True):
    """The strip scene as a dict, for one τ_max.

    Parameters
    ----------
    tau : float
        Friction limit τ_max of both plates (MPa).
    scheme : {"monolithic", "explicit"}
        examples/strip_monolithic.toml or examples/strip.toml.
    elements : tuple of 3 int, optional
        Elements along x, across (y), through the thickness per ply.
    dt : float, optional
        Coupling step (s).
    end : float, optional
        End time (s).
    every_step : bool
        Sample the centreline probe at every coupling step (the strain-onset tracking
        needs it), not only at 0.6 and 1.8 s.
    vtu : bool
        Write the ParaView files.
    """
    name = "strip_monolithic.toml" if scheme == "monolithic" else "strip.toml"
    with open(os.path.join(HERE, name), "rb") as fh:
        scene = tomllib.load(fh)
    scene = copy.deepcopy(scene)
    scene["scene"]["name"] = f"strip_tau{tau:g}"
    for tool in scene["tools"]:
        tool["friction"]["tau_max"] = tau
    if elements is not None:
        nx, ny, nz = elements
        scene["mesh"]["elements"] = [int(nx), int(ny)]
        scene["mesh"]["plies"]["elements_through"] = int(nz)
    if dt is not None:
        scene["time"]["step"] = float(dt)
    if end is not None:
        scene["time"]["end"] = float(end)
    probe = scene["output"]["probes"][0]
    probe["fields"] = ["displacement", "strain_perpendicular", "pressure"]
    if every_step:
        probe["times"] = []
    scene["output"]["vtu"] = vtu
    scene["output"]["plots"] = False     # this script draws its own
    if scheme == "explicit":
        # sticking plates (τ_max = 1e-3) make the start of the motion stiff: the first
        # 0.05 s step does not converge in 30 (or 100) sub-iterations, 0.01 s steps
        # do; the adaptive step cuts back where needed and grows again
        scene["coupling"]["step"] = {"adaptive": True, "min": 1e-4}
    return scene


def _snapshot(sim):
    """State of the x–z section at mid-width: face quads (current x, z) and values."""
    mesh, reg = sim.mesh, sim.registry
    ref = mesh.points
    x = reg.read("coordinates")
    cent = ref[mesh.cells].mean(axis=1)
    ymid = WIDTH / 2.0
    # the row of elements just below mid-width (the strip is uniform across: pinned in y)
    ybelow = cent[:, 1][cent[:, 1] < ymid].max()
    row = np.isclose(cent[:, 1], ybelow)
    faces = []
    for cell in mesh.cells[row]:
        hi = cell[ref[cell, 1] > ref[cell, 1].min() + 1e-9]     # its 4 nodes at y = ymid
        order = np.lexsort((ref[hi, 0], ref[hi, 2]))            # z, then x
        a, b, c, d = hi[order]                                  # (x0,z0) (x1,z0) (x0,z1) (x1,z1)
        faces.append((a, b, d, c))
    faces = np.array(faces)
    return {"quads": x[faces][:, :, [0, 2]],
            "strain": np.asarray(reg.read("strain_perpendicular"))[row].copy(),
            "node_xz": x[:, [0, 2]].copy(),
            "node_p": np.asarray(reg.read("pressure")).copy(),
            # two triangles per face quad: the pressure map interpolates nodal values
            "triangles": np.vstack([faces[:, [0, 1, 2]], faces[:, [0, 2, 3]]])}


def run_case(scene, out_dir=None, map_time=MAP_TIME, progress=False):
    """Run one scene; return (RunResult, snapshot at ``map_time``, wall s, CPU s)."""
    t0, c0 = time.perf_counter(), time.process_time()
    sim = wcm_core.Simulation(scene, out_dir=out_dir, progress=progress)
    snap = None
    while not sim.done:
        sim.step()
        if snap is None and sim.t >= map_time - 1e-9:
            snap = _snapshot(sim)
    res = sim.finish()     # a failed step raised RunError (summary.json written)
    return res, snap, time.perf_counter() - t0, time.process_time() - c0


def profile(res, t, key):
    """Centreline samples of ``key`` at time ``t``: (reference x [mm], values)."""
    p = res.probes["centerline"]
    ts = np.unique(p["t"])
    tk = ts[np.argmin(np.abs(ts - t))]
    m = p["t"] == tk
    n = int(m.sum())
    return np.linspace(0.0, LENGTH, n), np.asarray(p[key][m])


_EXTRA = {}


def colour(tau):
    """The colour of a τ_max, the same in every panel and figure."""
    if tau in COLOURS:
        return COLOURS[tau]
    return _EXTRA.setdefault(tau, EXTRA_COLOURS[len(_EXTRA) % len(EXTRA_COLOURS)])


def strain_onset(res, threshold=ONSET_STRAIN):
    """Where the perpendicular strain appears and how the strained zone grows.

    "Strain appears" at a centreline sample when |ε⊥| first exceeds ``threshold``.
    Tracked over the probe times (every coupling step in :func:`strip_scene`). Returns a
    dict: ``t`` (the first probe time with any sample above it), ``x`` (the reference x of
    the largest |ε⊥| at that time, mm), ``first`` (reference x of the samples above it
    then), and ``left_edge``: (t, x) of the left end of the strained zone at every probe
    time from then on (it moves towards the pinned end when the strain spreads inwards
    from the vent).
    """
    p = res.probes["centerline"]
    ts = np.unique(p["t"])
    thr = threshold
    onset, edge = None, []
    for t in ts:
        x0, e = profile(res, t, "strain_perpendicular")
        above = np.abs(e) > thr
        if not above.any():
            continue
        if onset is None:
            onset = {"t": float(t), "x": float(x0[np.argmax(np.abs(e))]),
                     "first": x0[above].tolist()}
        edge.append((float(t), float(x0[above].min())))
    if onset is None:
        return {"t": None, "x": None, "first": [], "left_edge": [], "threshold": thr}
    onset["left_edge"] = edge
    onset["threshold"] = float(thr)
    return onset


def numbers(res):
    """The numbers the docs quote for one case."""
    out = {}
    for t in (MAP_TIME, END_TIME):
        x0, ux = profile(res, t, "displacement_x")
        _, p = profile(res, t, "pressure")
        _, e = profile(res, t, "strain_perpendicular")
        out[f"{t:g}"] = {
            "peak_pressure": float(p.max()), "max_ux": float(ux.max()),
            "mid_ux_fraction": float(np.interp(LENGTH / 2, x0, ux) / ux.max()),
            "max_strain": float(np.abs(e).max()),
            "pressure_monotone": bool(np.all(np.diff(p) <= 1e-9 * p.max()))}
    h = res.history
    out["phi_mean"] = [float(h[PHI_MEAN][0]), float(h[PHI_MEAN][-1])]
    out["punch"] = {k: float(h[c][-1]) for k, c in (("effective", EFFECTIVE),
                                                    ("fluid", FLUID), ("total", TOTAL))}
    on = strain_onset(res)
    out["onset"] = {"t": on["t"], "x": on["x"], "threshold": on["threshold"],
                    "left_edge": on["left_edge"]}
    return out


# -- plots -------------------------------------------------------------------------------

def _save(fig, path, dpi=100):
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def plot_maps(snaps, path):
    """ε⊥ and p over the x–z section at mid-width at t = 0.6 s, one row per τ_max."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from matplotlib.tri import Triangulation

    taus = list(snaps)
    fig, ax = plt.subplots(len(taus), 2, figsize=(13, 1.2 + 1.5 * len(taus)),
                           squeeze=False, constrained_layout=True)
    emax = max(np.abs(s["strain"]).max() for s in snaps.values())
    for i, tau in enumerate(taus):
        s = snaps[tau]
        pc = PolyCollection(s["quads"], array=s["strain"], cmap="viridis",
                            edgecolors="none")
        pc.set_clim(0.0, emax)
        ax[i, 0].add_collection(pc)
        ax[i, 0].autoscale_view()
        tri = Triangulation(s["node_xz"][:, 0], s["node_xz"][:, 1], s["triangles"])
        # one pressure scale per row: the peaks differ by 40x between the τ_max
        tp = ax[i, 1].tripcolor(tri, s["node_p"], shading="gouraud", cmap="magma",
                                vmin=0.0, vmax=s["node_p"].max())
        fig.colorbar(tp, ax=ax[i, 1], label="p [MPa]", shrink=0.9)
        for j in range(2):
            ax[i, j].set_xlim(0.0, 105.0)
            ax[i, j].set_ylim(0.0, 2.45)
            ax[i, j].set_ylabel("z [mm]")
            ax[i, j].set_title(f"τ_max = {tau:g} MPa", fontsize=9, loc="left")
        if i == len(taus) - 1:
            ax[i, 0].set_xlabel("x (current) [mm]")
            ax[i, 1].set_xlabel("x (current) [mm]")
    fig.colorbar(pc, ax=ax[:, 0], label="perpendicular strain ε⊥ [-]", shrink=0.9)
    fig.suptitle(f"perpendicular strain (left, one scale) and pressure (right, one scale "
                 f"per row), x–z section at mid-width (y = {WIDTH / 2:g} mm), t = "
                 f"{MAP_TIME:g} s; pinned at x = 0, vent at the right end", fontsize=10)
    _save(fig, path, dpi=75)        # ≤ 150 KB with four rows of smooth shading


def plot_profiles(results, path):
    """u_x, ε⊥, p along the centreline at 0.6 s (solid) and 1.8 s (dashed)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
    panels = (("displacement_x", "in-plane displacement u_x [mm]"),
              ("strain_perpendicular", "perpendicular strain ε⊥ [-]"),
              ("pressure", "pressure p [MPa]"))
    for tau, res in results.items():
        for t, ls in ((MAP_TIME, "-"), (END_TIME, "--")):
            for a, (key, _) in zip(ax, panels):
                x0, v = profile(res, t, key)
                a.plot(x0, v, ls, color=colour(tau), label=f"τ_max = {tau:g} MPa, "
                       f"t = {t:g} s")
    for a, (_, label) in zip(ax, panels):
        a.set_xlabel("x (reference) [mm]")
        a.set_ylabel(label)
        a.grid(alpha=0.3)
    # the peaks differ 40x between the τ_max: a log axis shows every case (p = 0 at the
    # vent drops off its bottom)
    ax[2].set_yscale("log")
    ax[2].set_ylim(1e-3, None)
    ax[2].set_ylabel("pressure p [MPa] (log scale)")
    ax[0].legend(fontsize=8)
    fig.suptitle("along the centreline (mid-width, mid-thickness); pinned at x = 0, vent at "
                 "x = 100 mm", fontsize=10)
    _save(fig, path)


def plot_history(results, path):
    """Mean fiber volume content and the punch reaction split over time."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(12, 4.2), constrained_layout=True)
    for tau, res in results.items():
        h, c = res.history, colour(tau)
        ax[0].plot(h["t"], h[PHI_MEAN], color=c, label=f"τ_max = {tau:g} MPa")
        t_bound = h["t"]
        for col, ls in ((TOTAL, "-"), (EFFECTIVE, "--"), (FLUID, ":")):
            ax[1].plot(h["t"], -h[col], ls, color=c)
    # no in-plane spreading, all the squeezed volume resin: φ0 h0 / h(t)
    ax[0].plot(t_bound, PHI0 * H0 / (H0 - CLOSING * t_bound), "k:", lw=1,
               label="bound φ0 h0 / h(t) (no spreading)")
    ax[0].set_ylabel("mean fiber volume content φ [-]")
    ax[1].set_ylabel("punch reaction (compressive) [N]")
    for a in ax:
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    for ls, part in (("-", "total"), ("--", "effective (skeleton)"), (":", "fluid (resin)")):
        ax[1].plot([], [], ls, color="k", label=part)
    ax[1].legend(fontsize=8, title="colour: τ_max as left", title_fontsize=8)
    fig.suptitle("mean fiber volume content; punch reaction: effective (skeleton), fluid "
                 "(resin pressure), total", fontsize=10)
    _save(fig, path)


def _snapshot_from_vtu(case_dir, t):
    """:func:`_snapshot` of a finished case from its VTU file nearest to ``t``."""
    import types
    import xml.etree.ElementTree as ET

    import meshio

    entries = [(float(d.get("timestep")), d.get("file"))
               for d in ET.parse(os.path.join(case_dir, "result.pvd")).iter("DataSet")]
    tk, f = min(entries, key=lambda e: abs(e[0] - t))
    if abs(tk - t) > 1e-6:
        raise RuntimeError(f"{case_dir}: no VTU file at t = {t:g} s (nearest {tk:g} s)")
    m = meshio.read(os.path.join(case_dir, f))
    x = m.points
    fields = {"coordinates": x, "pressure": m.point_data["pressure"].ravel(),
              "strain_perpendicular": m.cell_data["strain_perpendicular"][0].ravel()}
    mesh = types.SimpleNamespace(points=x - m.point_data["displacement"],
                                 cells=m.cells_dict["hexahedron"])
    reg = types.SimpleNamespace(read=fields.__getitem__)
    return _snapshot(types.SimpleNamespace(mesh=mesh, registry=reg))


def _read_case(case_dir):
    """The history and centreline probe of a finished case (as :func:`numbers` reads)."""
    import types

    from wcm_core.output import read_csv

    return types.SimpleNamespace(
        history=read_csv(os.path.join(case_dir, "history.csv")),
        probes={"centerline": read_csv(os.path.join(case_dir, "probes", "centerline.csv"))})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/strip_study")
    ap.add_argument("--tau", type=float, nargs="+", default=list(TAUS))
    ap.add_argument("--scheme", choices=("monolithic", "explicit"), default="monolithic")
    ap.add_argument("--quick", action="store_true",
                    help="coarse: 25 elements along x, 0.1 s steps (the tests' version)")
    ap.add_argument("--elements", type=int, nargs=3, metavar=("NX", "NY", "NZ"),
                    help="elements along x, across, through the thickness per ply")
    ap.add_argument("--dt", type=float, help="coupling step [s]")
    ap.add_argument("--workers", type=int, default=1,
                    help="cases in parallel local processes (wcm_core.sweep_run)")
    ap.add_argument("--dask", metavar="ADDRESS", help="run the cases on this Dask cluster")
    args = ap.parse_args(argv)
    elements, dt = args.elements, args.dt
    if args.quick:
        elements, dt = elements or (25, 2, 1), dt or 0.1
    import matplotlib

    matplotlib.use("Agg")
    from wcm_core.sweep_run import run_sweep

    os.makedirs(args.out, exist_ok=True)
    results, snaps, table = {}, {}, {}
    t_all = time.perf_counter()
    # the cases are a sweep over both plates' τ_max (wcm sweep --zip), one folder each
    base = strip_scene(args.tau[0], args.scheme, elements=elements, dt=dt)
    base["output"]["vtu"] = True        # the maps at 0.6 s are read from the VTU files
    base["scene"]["name"] = "strip_study"
    sets = [(f"tools[{i}].friction.tau_max", list(args.tau))
            for i in range(len(base["tools"]))]
    print(f"tau_max = {', '.join(f'{t:g}' for t in args.tau)} MPa: running "
          f"({args.out}/tau*) ...", flush=True)
    rows = run_sweep(base, sets, args.out, zip_=True, workers=args.workers, dask=args.dask,
                     progress=True, names=[f"tau{tau:g}" for tau in args.tau])
    for tau, row in zip(args.tau, rows):
        case_dir = os.path.join(args.out, f"tau{tau:g}")
        if row["status"] != "completed":   # reported, the other cases still plotted
            print(f"tau_max = {tau:g} MPa: run stopped: {row['message']}")
            continue
        res = _read_case(case_dir)
        n = numbers(res)
        n["wall_s"] = row["wall_s"]
        wall = row["wall_s"]
        table[f"{tau:g}"] = n
        results[tau], snaps[tau] = res, _snapshot_from_vtu(case_dir, MAP_TIME)
        a, b = n[f"{MAP_TIME:g}"], n[f"{END_TIME:g}"]
        print(f"  {wall:.1f} s wall; t = 0.6 s: peak p {a['peak_pressure']:.4f}"
              f" MPa, max u_x {a['max_ux']:.3f} mm, u_x(50 mm)/max {a['mid_ux_fraction']:.2f};"
              f" t = 1.8 s: peak p {b['peak_pressure']:.4f} MPa, max u_x {b['max_ux']:.3f} mm;"
              f" strain first at x = {n['onset']['x']:.0f} mm (t = {n['onset']['t']:.2f} s);"
              f" mean φ {n['phi_mean'][0]:.3f} -> {n['phi_mean'][1]:.3f}; punch "
              f"{-n['punch']['total']:.1f} N (fluid {-n['punch']['fluid']:.1f} N)", flush=True)
    if not results:
        print("no case finished; no plots")
        return 1
    paths = [os.path.join(args.out, f) for f in ("strip_maps.png", "strip_profiles.png",
                                                 "strip_history.png")]
    plot_maps(snaps, paths[0])
    plot_profiles(results, paths[1])
    plot_history(results, paths[2])
    with open(os.path.join(args.out, "strip_study.json"), "w") as fh:
        json.dump({"elements": elements, "dt": dt, "scheme": args.scheme, "cases": table},
                  fh, indent=1)
    print(f"\nstrip study: {len(results)} of {len(args.tau)} cases in "
          f"{time.perf_counter() - t_all:.0f} s wall")
    print(f"{'tau_max [MPa]':>13} {'peak p 0.6/1.8 s [MPa]':>23} {'max u_x 0.6/1.8 s [mm]':>23}"
          f" {'u_x(50)/max 0.6 s':>18} {'strain first at':>16}")
    for tau, n in table.items():
        a, b, on = n[f"{MAP_TIME:g}"], n[f"{END_TIME:g}"], n["onset"]
        where = "-" if on["x"] is None else f"{on['x']:.0f} mm, {on['t']:.2f} s"
        print(f"{tau:>13} {a['peak_pressure']:>11.4f} /{b['peak_pressure']:>7.4f}      "
              f"{a['max_ux']:>10.3f} /{b['max_ux']:>6.3f}      {a['mid_ux_fraction']:>18.2f} "
              f"{where:>16}")
    print("plots:", *paths, sep="\n  ")
    print(f"numbers: {os.path.join(args.out, 'strip_study.json')}")
    print(f"ParaView: open {os.path.join(args.out, 'tau*', 'result.pvd')}, colour by "
          "strain_perpendicular (cells) or pressure (points)")
    return 0 if len(results) == len(args.tau) else 1


if __name__ == "__main__":
    sys.exit(main())
