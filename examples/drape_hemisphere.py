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
from wcm_forming.kinematic_drape import HeightSurface, drape, hemisphere_on_plane

R_PUNCH = 50.0          # mm
R_FILLET = 10.0         # die edge radius, mm
T_PLY = 0.25            # mm per ply, two plies
CLEARANCE = 0.0         # mm added to the punch–die gap beyond the fabric's thickness
# pin-jointed limit of the draping law (bias-extension set, docs/forming.md)
LAW = {"law": "udncf-hyperelastic", "E1_compression": 2.0e4, "G12": 0.01, "G12_lock": 0.0,
       "E2": 0.01, "E2_cubic": 0.0, "E2_compression": 0.01, "G13": 50.0, "G23": 50.0}


def geometry(radius=R_PUNCH, fillet=R_FILLET, t_ply=T_PLY, clearance=CLEARANCE):
    """Tool and mid-surface dimensions (module doc): dict of R_m, rho_m, r_c, R_d, t."""
    t = 2 * t_ply
    rm, rho = radius + t / 2, fillet + t / 2
    rc = math.sqrt((rm + rho + clearance) ** 2 - rho ** 2)
    return {"R_p": radius, "r_f": fillet, "t": t, "R_m": rm, "rho_m": rho, "r_c": rc,
            "R_d": rc - fillet}


def scene(half_size=100.0, elements=25, end=0.1, stroke=1.0, holder_force=50.0,
          friction=0.2, damping=20.0, target_dt=1e-6, geo=None):
    """The quarter-blank scene (dict) and its mesh.

    Parameters
    ----------
    half_size : float
        Half the blank's side (the quarter is half_size²), mm.
    elements : int
        Elements along each edge of the quarter (cells along the fibers).
    end : float
        Duration of the stroke, s (smooth 3s² − 2s³ ramp).
    stroke : float
        Fraction of the full stroke (1: the punch's centre reaches the mid-plane).
    holder_force : float
        Blank holder force on the quarter, N.
    friction : float
        Coulomb coefficient on the die face and the holder (the punch is frictionless).
    """
    g = geo or geometry()
    t = g["t"]
    mesh = stack_mesh((half_size, half_size), (elements, elements), [T_PLY, T_PLY],
                      angles=[0.0, 90.0])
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
             "side": "top", "normal": [0.0, 0.0, -1.0], "displacement": ramp},
            {"name": "die", "kind": "die", "origin": [0.0, 0.0, -0.001], "axis": [0, 0, 1.0],
             "radius": g["R_d"], "edge_radius": g["r_f"], "side": "bottom", "friction": coul},
            {"name": "holder", "kind": "die", "origin": [0.0, 0.0, t + 0.001],
             "axis": [0.0, 0.0, -1.0], "radius": g["r_c"] + 2.0, "edge_radius": 3.0,
             "side": "top", "normal": [0.0, 0.0, -1.0], "mass": 2.5e-4, "friction": coul,
             "force": [[0.0, 0.0], [end / 20, holder_force]]},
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
    ef = np.abs(sim.registry.read("strain_fiber"))
    return {"h": h, "n": elements, "gamma": g, "fiber_strain": float(ef.max()),
            "summary": res.summary, "history": res.history, "seconds": wall}


def kinematic(spacing=0.5, geo=None, half_size=100.0):
    """The pin-jointed net on the same mid-surface, hemisphere_on_plane(R_m, ρ_m)."""
    g = geo or geometry()
    height = hemisphere_on_plane(g["R_m"], g["rho_m"])
    n = int(math.ceil(1.0 * half_size / spacing))
    return drape(HeightSurface(height), (0.0, 0.0, g["R_m"]), spacing, n)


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
