"""Draping verification: a biaxial 0/90 stack with nearly no shear stiffness drawn over a
hemispherical punch against the kinematic (pin-jointed net) drape of the same geometry.

Geometry (mm; z up, the stack's bottom on the die face z = 0, the stack's centre at x =
y = 0). A punch sphere of radius R_p pushes the stack (thickness t) through a die
opening whose edge is rounded with r_f; a blank holder presses the flange. The die is
sized so that at the end of the stroke (the punch's centre at the stack's mid-plane,
z = t/2) the stack's mid-surface is a hemisphere standing on a plane with a fillet,
``hemisphere_on_plane(R_m, ρ_m)`` upside down, with R_m = R_p + t/2 and ρ_m = r_f + t/2:
the die edge's tube centre sits at r_c = √((R_m + ρ_m + c)² − ρ_m²), depth ρ_m below
the mid-plane, c a small clearance, the opening radius R_d = r_c − r_f. So the FE drape
and the kinematic drape (``wcm_forming.kinematic_drape``) have the same surface.

Fabric: two plies (0°, 90°) sharing nodes, ``udncf-hyperelastic`` in its pin-jointed
limit (the bias-extension parameter set of docs/forming.md: fibers inextensible both
ways E1 = 2·10⁴ MPa, G12 = E2 = 0.01 MPa, no locking, the plies tied through the
thickness by G13 = G23 = 50 MPa), the mesh along the fibers. A quarter of the blank
(x, y ≥ 0) with symmetry conditions on x = 0 and y = 0; the diagonal symmetry x ↔ y is
measured, not imposed. Explicit, selective mass scaling as examples/hemisphere.toml.

Printed: FE and kinematic maximum shear on the diagonal, the diagonal symmetry error,
a refinement study; plotted (``--out``/drape_hemisphere.png): shear angle against the arc
length along the diagonal (fabric coordinate √2 u at u = v), FE meshes and kinematic.

Run: ``python examples/drape_hemisphere.py --out /tmp/drape [--quick]``.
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
# pin-jointed limit of the draping law (bias-extension set, docs/forming.md)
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
          target_dt=1e-6, geo=None):
    """The quarter-blank scene (dict) and its mesh (module doc).

    Parameters
    ----------
    half_size : float
        Half the blank's side (the quarter is half_size²), mm; its corner must start
        inside the cavity (√2 half_size < R_p + t).
    elements : int
        Elements along each edge of the quarter (cells along the fibers).
    end : float
        Duration of the stroke, s (smooth 3s² − 2s³ ramp).
    stroke : float
        Fraction of the full stroke (1: the punch's centre reaches the cavity's).
    friction : float
        Coulomb coefficient on the punch and the cavity.
    """
    g = geo or geometry()
    t = g["t"]
    if math.sqrt(2.0) * half_size >= g["R_c"]:
        raise ValueError(f"half_size = {half_size} mm: the blank's corner lies outside the "
                         f"cavity (radius {g['R_c']} mm)")
    mesh = stack_mesh((half_size, half_size), (elements, elements), [t], angles=[0.0])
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
        "boundary": [{"region": "left", "pin": ["x"]}, {"region": "front", "pin": ["y"]}],
        "forming": {"mass_scaling": {"type": "selective", "target_dt": target_dt},
                    "damping": damping},
        "output": {"vtu": False, "plots": False},
    }
    return sc, mesh


def run_fe(elements, half_size=100.0, out_dir=None, **kw):
    """Run the quarter scene; returns dict: h (element size), ij (cell indices of the
    0° ply), gamma (its shear angles, degrees), strain_fiber, summary, seconds."""
    sc, mesh = scene(half_size, elements, **kw)
    if out_dir is not None:
        sc["output"] = {"vtu": True, "plots": False, "vtu_interval": sc["time"]["end"] / 4}
    t0 = time.perf_counter()
    sim = Simulation(sc, out_dir=out_dir, mesh=mesh)
    res = sim.run()
    wall = time.perf_counter() - t0
    ply0 = np.flatnonzero(mesh.ply == 0)
    h = half_size / elements
    Xc = mesh.points[mesh.cells[ply0]].mean(axis=1)
    ij = np.rint(Xc[:, :2] / h - 0.5).astype(int)
    g = np.full((elements, elements), np.nan)
    g[ij[:, 0], ij[:, 1]] = sim.registry.read("shear_angle")[ply0]
    # both families: the law's a0 (strain_fiber) and b0 (strain_perpendicular)
    ef = max(np.abs(sim.registry.read("strain_fiber")).max(),
             np.abs(sim.registry.read("strain_perpendicular")).max())
    x = sim.registry.read("coordinates")
    xc = np.full((elements, elements, 3), np.nan)
    xc[ij[:, 0], ij[:, 1]] = x[mesh.cells[ply0]].mean(axis=1)
    top = np.full((elements, elements, 4, 3), np.nan)      # the cells' top (punch) nodes
    top[ij[:, 0], ij[:, 1]] = x[mesh.cells[ply0][:, 4:]]
    punch = sc["tools"][0]
    centre = np.array(punch["origin"]) + np.array(punch["displacement"][-1][1])
    return {"h": h, "n": elements, "gamma": g, "fiber_strain": float(ef), "x": xc, "top": top,
            "punch_centre": centre,
            "summary": res.summary, "history": res.history, "seconds": wall}


def kinematic(spacing=0.5, geo=None, half_size=35.0):
    """The pin-jointed net on the same mid-surface, the sphere of radius R_m, from the
    pole (quarter u, v ≥ 0 is enough by symmetry but drape builds all four)."""
    g = geo or geometry()
    n = int(math.ceil(half_size / spacing))
    return drape(Sphere(g["R_m"]), (0.0, 0.0, g["R_m"]), spacing, n)


def fe_diagonal(fe):
    """(arc length along the diagonal, γ) of the cells i = j."""
    k = np.arange(fe["n"])
    u = (k + 0.5) * fe["h"]
    return math.sqrt(2.0) * u, fe["gamma"][k, k]


def kin_diagonal(net):
    """(arc length along the diagonal, γ) of the net's nodes u = v ≥ 0."""
    k = np.arange(net.n + 1)
    return math.sqrt(2.0) * net.spacing * k, net.shear_angles()[net.n + k, net.n + k]


def symmetry_error(fe, mask=None):
    """max |γ(i, j) − γ(j, i)| over the cells (the diagonal mirror x ↔ y), degrees."""
    g = fe["gamma"]
    d = np.abs(g - g.T)
    if mask is not None:
        d = d[mask]
    return float(np.nanmax(d))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="drape_hemisphere_out", help="output directory")
    ap.add_argument("--quick", action="store_true", help="one coarse mesh, short stroke")
    ap.add_argument("--meshes", default="20,25,40", help="elements per quarter edge")
    ap.add_argument("--end", type=float, default=0.1, help="stroke duration (s)")
    ap.add_argument("--stroke", type=float, default=1.0, help="fraction of the full stroke")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    meshes = [int(m) for m in args.meshes.split(",")]
    geo = geometry()
    print("geometry: " + ", ".join(f"{k} = {v:.3f}" for k, v in geo.items()))
    net = kinematic(geo=geo)
    sk, gk = kin_diagonal(net)
    ik = int(np.nanargmax(gk))
    print(f"kinematic: max diagonal shear {gk[ik]:.2f}° at s = {sk[ik]:.1f} mm")
    runs = {}
    for m in meshes:
        fe = run_fe(m, end=args.end, stroke=args.stroke)
        s, g = fe_diagonal(fe)
        i = int(np.nanargmax(g))
        sm = fe["summary"]["submodels"]["forming"]
        runs[m] = fe
        print(f"FE {m}x{m} (h = {fe['h']:.2f} mm): max diagonal shear {g[i]:.2f}° at s = "
              f"{s[i]:.1f} mm, symmetry {symmetry_error(fe):.2f}°, fiber strain "
              f"{fe['fiber_strain']:.2e}, {fe['seconds']:.0f} s; summary keys "
              f"{sorted(sm)[:6]}")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    for m, fe in runs.items():
        s, g = fe_diagonal(fe)
        ax.plot(s, g, "o-", ms=3, label=f"FE, h = {fe['h']:.2f} mm")
    ax.plot(sk, gk, "k-", label="kinematic (pin-jointed net)")
    ax.set(xlabel="arc length along the diagonal, fabric coordinate √2·u (mm)",
           ylabel="shear angle (°)", title="hemisphere R = 50 mm, fillet 10 mm")
    ax.legend()
    path = os.path.join(args.out, "drape_hemisphere.png")
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
