"""Draping verification: a biaxial 0/90 fabric with nearly no shear stiffness drawn by a
hemispherical punch into a matched spherical cavity, against the kinematic (pin-jointed
net) drape of the same sphere (issue 15; docs/forming.md, "Draping verification").

Geometry (mm; z up, the blank flat at 0 ≤ z ≤ t, centred at x = y = 0). A punch sphere
of radius R_p, its pole 0.05 mm above the blank, pushes the blank into a cavity sphere
(``inside = true``) of radius R_c = R_p + t centred on the blank's mid-plane, until the
punch's centre reaches the cavity's (3s² − 2s³ at 11 points). At the end the fabric is
squeezed between the two spheres, its mid-surface on R_m = R_p + t/2: the kinematic
reference is ``drape(Sphere(R_m), pole, ...)`` (``wcm_forming.kinematic_drape``). The
blank's corner has to start inside the cavity (√2 · half side < R_c).

Fabric: one layer of ``udncf-hyperelastic`` in the pin-jointed limit with both material
lines inextensible (E1 = E2 = 2·10⁴ MPa in tension and compression), so the law's a0
(0°) and b0 (90°) are the two yarn families of one biaxial layer, symmetric under
a0 ↔ b0; in-plane shear G12 = 0.01 MPa without locking stiffening, out-of-plane shear
G13 = G23 = 50 MPa; the mesh along the fibers. A quarter blank (x, y ≥ 0) with symmetry
conditions on x = 0 and y = 0 (``--full``: also the whole blank); the mirror x ↔ y is
measured, not imposed. Explicit, selective mass scaling to 1e-6 s, damping 20/s.

Printed: the FE and kinematic maximum shear on the diagonal, the worst diagonal cell, the
symmetry error, a refinement study (14, 20, 28 cells per quarter edge); plotted
(``--out``/drape_hemisphere.png): shear angle against the arc length along the diagonal
(√2 u at u = v, fabric coordinates), FE meshes and kinematic net, and their difference.

Run: ``python examples/drape_hemisphere.py --out DIR [--quick] [--full]`` (``--quick``:
R_p = 20 mm, one 10 × 10 mesh, the case of tests/test_drape_hemisphere.py).
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from wcm_core import Simulation
from wcm_core.mesh import stack_mesh
from wcm_forming.kinematic_drape import Sphere, drape

R_PUNCH = 50.0          # mm
THICKNESS = 0.5         # mm, one layer of elements
# pin-jointed limit of the draping law (the bias-extension set of docs/forming.md) with the
# stitching direction b0 made a second inextensible fiber family: one layer is a biaxial
# 0/90 fabric whose two families are the law's a0 and b0, symmetric under a0 ↔ b0
LAW = {"law": "udncf-hyperelastic", "E1_tension": 2.0e4, "E1_compression": 2.0e4,
       "E2": 2.0e4, "E2_cubic": 0.0, "E2_compression": 2.0e4, "G12": 0.01, "G12_lock": 0.0,
       "G13": 50.0, "G23": 50.0}


def geometry(radius=R_PUNCH, t=THICKNESS):
    """Punch radius R_p, cavity radius R_c = R_p + t, mid-surface radius R_m = R_p + t/2
    (mm, dict)."""
    return {"R_p": radius, "t": t, "R_c": radius + t, "R_m": radius + t / 2}


def scene(half_size=35.0, elements=14, end=0.1, stroke=1.0, friction=0.1, damping=20.0,
          target_dt=1e-6, geo=None, full=False):
    """The scene (dict) and its mesh (module doc): a quarter blank, or the whole one.

    Parameters
    ----------
    half_size : float
        Half the blank's side (the quarter is half_size²), mm; its corner must start
        inside the cavity (√2 half_size < R_p + t).
    elements : int
        Elements along each edge of the quarter (cells along the fibers).
    end : float
        Duration of the stroke, s (the 3s² − 2s³ ramp at 11 points, linear between).
    stroke : float
        Fraction of the full stroke (1: the punch's centre reaches the cavity's).
    friction : float
        Coulomb coefficient on the punch and the cavity.
    full : bool
        The whole blank (2 ``elements`` cells per edge, only the centre line held in x
        and y) instead of the quarter with symmetry conditions: the mirror symmetries
        are then measured too.
    """
    g = geo or geometry()
    t = g["t"]
    if math.sqrt(2.0) * half_size >= g["R_c"]:
        raise ValueError(f"half_size = {half_size} mm: the blank's corner lies outside the "
                         f"cavity (radius {g['R_c']} mm)")
    if full:
        mesh = stack_mesh((2 * half_size,) * 2, (2 * elements,) * 2, [t], angles=[0.0],
                          origin=(-half_size, -half_size, 0.0))
        centre = np.flatnonzero(np.linalg.norm(mesh.points[:, :2], axis=1) < 1e-9)
        mesh.node_sets["centre"] = centre
        held = [{"region": "centre", "pin": ["x", "y"]}]
    else:
        mesh = stack_mesh((half_size, half_size), (elements, elements), [t], angles=[0.0])
        held = [{"region": "left", "pin": ["x"]}, {"region": "front", "pin": ["y"]}]
    z0 = t + 0.05 + g["R_p"]                      # pole 0.05 mm above the stack
    travel = stroke * (z0 - t / 2)
    ramp = [[end * k / 10, [0.0, 0.0, -travel * (3 * (k / 10) ** 2 - 2 * (k / 10) ** 3)]]
            for k in range(11)]
    coul = {"law": "coulomb", "coefficient": friction}
    sc = {
        "time": {"end": end, "step": end / 20},
        "preform": {"fiber_volume_content": 0.45},
        "materials": {"ncf": {"density": 1.8e-9, "membrane": LAW,
                              "compaction": {"law": "power-law", "phi_ref": 0.45}}},
        "tools": [
            {"name": "punch", "kind": "sphere", "origin": [0.0, 0.0, z0], "radius": g["R_p"],
             "side": "top", "normal": [0.0, 0.0, -1.0], "displacement": ramp,
             "friction": coul},
            {"name": "cavity", "kind": "sphere", "inside": True, "origin": [0.0, 0.0, t / 2],
             "radius": g["R_c"], "side": "bottom", "friction": coul},
        ],
        "boundary": held,
        "forming": {"mass_scaling": {"type": "selective", "target_dt": target_dt},
                    "damping": damping},
        "output": {"vtu": False, "plots": False},
    }
    return sc, mesh


def run_fe(elements, half_size=35.0, out_dir=None, full=False, **kw):
    """Run the scene (:func:`scene`; ``kw`` its keywords).

    Returns
    -------
    dict
        ``h`` cell size, ``n`` cells per quarter edge, ``gamma`` (n, n) shear angles of
        the quarter's cells [i, j] at (u, v) = ((i + ½) h, (j + ½) h) (degrees),
        ``gamma_full`` (2n, 2n) the whole blank's (``full`` only), ``x`` (n, n, 3) cell
        centres and ``top`` (n, n, 4, 3) the cells' top (punch side) nodes at the end,
        ``punch_centre``, ``fiber_strain`` (largest |log stretch| of both families),
        ``summary``, ``history``, ``seconds`` (wall).
    """
    sc, mesh = scene(half_size, elements, full=full, **kw)
    if out_dir is not None:
        sc["output"] = {"vtu": True, "plots": False, "vtu_interval": sc["time"]["end"] / 4}
    t0 = time.perf_counter()
    sim = Simulation(sc, out_dir=out_dir, mesh=mesh)
    res = sim.run()
    wall = time.perf_counter() - t0
    h = half_size / elements
    Xc = mesh.points[mesh.cells].mean(axis=1)
    ij = np.rint(Xc[:, :2] / h - 0.5).astype(int)        # cell index, −n … n − 1 if full
    gam = sim.registry.read("shear_angle")
    x = sim.registry.read("coordinates")
    q = np.flatnonzero((ij[:, 0] >= 0) & (ij[:, 1] >= 0))
    n = elements
    g = np.full((n, n), np.nan)
    g[ij[q, 0], ij[q, 1]] = gam[q]
    xc = np.full((n, n, 3), np.nan)
    xc[ij[q, 0], ij[q, 1]] = x[mesh.cells[q]].mean(axis=1)
    top = np.full((n, n, 4, 3), np.nan)
    top[ij[q, 0], ij[q, 1]] = x[mesh.cells[q][:, 4:]]
    out = {"h": h, "n": n, "gamma": g, "x": xc, "top": top}
    if full:
        gf = np.full((2 * n, 2 * n), np.nan)
        gf[ij[:, 0] + n, ij[:, 1] + n] = gam
        out["gamma_full"] = gf
    # both families: the law's a0 (strain_fiber) and b0 (strain_perpendicular)
    out["fiber_strain"] = float(max(np.abs(sim.registry.read("strain_fiber")).max(),
                                    np.abs(sim.registry.read("strain_perpendicular")).max()))
    punch = sc["tools"][0]
    out["punch_centre"] = np.array(punch["origin"]) + np.array(punch["displacement"][-1][1])
    out.update(summary=res.summary, history=res.history, seconds=wall)
    return out


def kinematic(spacing=0.5, geo=None, half_size=35.0):
    """The pin-jointed net on the same mid-surface, the sphere of radius R_m, from the
    pole, covering |u|, |v| ≤ half_size."""
    g = geo or geometry()
    n = int(math.ceil(half_size / spacing))
    return drape(Sphere(g["R_m"]), (0.0, 0.0, g["R_m"]), spacing, n)


def fe_diagonal(fe):
    """(fabric coordinate u, arc length √2 u, γ) of the diagonal cells i = j."""
    u = (np.arange(fe["n"]) + 0.5) * fe["h"]
    k = np.arange(fe["n"])
    return u, math.sqrt(2.0) * u, fe["gamma"][k, k]


def kin_diagonal(net):
    """(arc length along the diagonal √2 u, γ) of the net's nodes u = v ≥ 0."""
    k = np.arange(net.n + 1)
    return math.sqrt(2.0) * net.spacing * k, net.shear_angles()[net.n + k, net.n + k]


def on_punch(fe, geo, tol=None):
    """Mask (n, n): the cells whose four top nodes lie within ``tol`` (t/10) of the
    punch's sphere at the end."""
    tol = 0.1 * geo["t"] if tol is None else tol
    d = np.linalg.norm(fe["top"] - fe["punch_centre"], axis=-1) - geo["R_p"]
    return np.abs(d).max(axis=-1) < tol


def symmetry_error(fe):
    """Largest violation of the shear field's symmetries, degrees: γ(x, y) = γ(y, x) on
    the quarter; on a full blank also γ(−x, y) = γ(x, −y) = −γ(x, y)."""
    g = fe.get("gamma_full", fe["gamma"])
    errs = [np.abs(g - g.T)]
    if "gamma_full" in fe:
        errs += [np.abs(g[::-1, :] + g), np.abs(g[:, ::-1] + g)]
    return float(max(np.nanmax(e) for e in errs))


def compare(fe, net):
    """FE against kinematic on the diagonal cells: dict of the FE maximum, the
    kinematic value at the same fabric points' maximum, the largest difference over
    all diagonal cells (degrees)."""
    u, _, g = fe_diagonal(fe)
    gk = net.shear_angle_at(u, u)
    return {"fe_max": float(np.nanmax(g)), "kin_max": float(np.nanmax(gk)),
            "worst": float(np.nanmax(np.abs(g - gk))), "u_max": float(u[np.nanargmax(g)])}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="drape_hemisphere_out", help="output directory")
    ap.add_argument("--quick", action="store_true",
                    help="punch R = 20 mm, one coarse mesh (the test's case)")
    ap.add_argument("--meshes", default="14,20,28", help="cells per quarter edge")
    ap.add_argument("--end", type=float, default=0.1, help="stroke duration (s)")
    ap.add_argument("--scaled-dt", action="store_true",
                    help="mass-scaling target 1e-6 s × h/2.5 mm (the same added mass on "
                         "every mesh) instead of 1e-6 s")
    ap.add_argument("--full", action="store_true",
                    help="also the whole blank on the coarsest mesh (mirror symmetries)")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    if args.quick:
        geo, half, meshes, end = geometry(radius=20.0), 14.0, [10], 0.04
    else:
        geo, half, meshes, end = geometry(), 35.0, [int(m) for m in args.meshes.split(",")], \
            args.end
    print("geometry (mm): " + ", ".join(f"{k} = {v:g}" for k, v in geo.items())
          + f", quarter blank {half:g} x {half:g}")
    net = kinematic(geo=geo, half_size=half)
    sk, gk = kin_diagonal(net)
    print(f"kinematic (s = {net.spacing:g} mm): diagonal shear at the blank's corner "
          f"u = v = {half:g} mm: {gk[-1]:.2f}°")
    runs = {}
    for m in meshes:
        dt = 1e-6 * (half / m) / 2.5 if args.scaled_dt else 1e-6
        fe = run_fe(m, half_size=half, end=end, geo=geo, target_dt=dt)
        c = compare(fe, net)
        sm = fe["summary"]["submodels"]["forming"]
        runs[m] = fe
        print(f"FE h = {fe['h']:.3f} mm ({m}x{m}): max diagonal shear {c['fe_max']:.2f}° "
              f"(kinematic at the same cells {c['kin_max']:.2f}°, difference "
              f"{c['fe_max'] - c['kin_max']:+.2f}°), worst diagonal cell {c['worst']:.2f}°, "
              f"diagonal symmetry {symmetry_error(fe):.3f}°, on the punch "
              f"{on_punch(fe, geo).mean():.0%} of the cells, fiber strain "
              f"{fe['fiber_strain']:.1e}, kinetic/internal {sm['kinetic_internal_ratio']:.3f}, "
              f"{fe['seconds']:.0f} s wall")
    if len(runs) > 1:
        mx = [compare(fe, net)["fe_max"] for fe in runs.values()]
        print("refinement: max diagonal shear " + " / ".join(f"{v:.2f}" for v in mx)
              + f"° (spread {max(mx) - min(mx):.2f}°)")
    if args.full:
        m = meshes[0]
        fe = run_fe(m, half_size=half, end=end, geo=geo, full=True)
        c = compare(fe, net)
        print(f"FE whole blank {2 * m}x{2 * m}: max diagonal shear {c['fe_max']:.2f}°, "
              f"symmetry (both mirrors and the diagonal) {symmetry_error(fe):.3f}°, "
              f"{fe['seconds']:.0f} s wall")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True)
    for fe in runs.values():
        u, s, g = fe_diagonal(fe)
        ax[0].plot(s, g, "o", ms=4, label=f"FE, cells h = {fe['h']:.2f} mm")
        ax[1].plot(s, g - net.shear_angle_at(u, u), "o-", ms=4,
                   label=f"FE, cells h = {fe['h']:.2f} mm")
    ax[0].plot(sk, gk, "k-", label=f"kinematic net, s = {net.spacing:g} mm")
    ax[0].set(xlabel="arc length along the diagonal in the fabric, √2·u (mm)",
              ylabel="shear angle (°)",
              title=f"diagonal u = v, punch R = {geo['R_p']:g} mm into a matched cavity")
    ax[0].legend()
    ax[1].axhline(0.0, color="k", lw=0.8)
    ax[1].set(xlabel="arc length along the diagonal in the fabric, √2·u (mm)",
              ylabel="FE − kinematic shear angle (°)", title="difference")
    ax[1].legend()
    path = os.path.join(args.out, "drape_hemisphere.png")
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
