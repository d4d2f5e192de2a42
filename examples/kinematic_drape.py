"""Kinematic (pin-jointed net) draping of a 0/90 fabric over a hemisphere.

Drapes a net from the pole of a hemisphere of radius R (the sphere alone, and the
hemispherical punch blended into a flat flange by a fillet), prints the shear angle
along the diagonal where it meets the rim / its maximum, and plots the shear-angle map
in plan view and the diagonal profile (``--out``/kinematic_drape.png). Units mm, degrees.

Run: ``python examples/kinematic_drape.py --out /tmp/drape [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from wcm_forming.kinematic_drape import HeightSurface, Sphere, drape, hemisphere_on_plane


def diagonal(net):
    """(u, γ, z) along the diagonal u = v of the positive quadrant."""
    k = np.arange(net.n + 1)
    g = net.shear_angles()[net.n + k, net.n + k]
    return net.spacing * k, g, net.points[net.n + k, net.n + k, 2]


def rim_shear(net):
    """Shear angle on the diagonal where it crosses z = 0 (linear interpolation)."""
    u, g, z = diagonal(net)
    ok = np.isfinite(g)
    g, z = g[ok], z[ok]
    i = int(np.flatnonzero(z < 0)[0])
    return g[i - 1] + (g[i] - g[i - 1]) * (0.0 - z[i - 1]) / (z[i] - z[i - 1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="kinematic_drape_out", help="output directory")
    ap.add_argument("--quick", action="store_true", help="coarse nets (tests, CI)")
    ap.add_argument("--radius", type=float, default=50.0, help="hemisphere radius (mm)")
    ap.add_argument("--fillet", type=float, default=10.0, help="punch fillet radius (mm)")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    R = args.radius
    spacings = (4.0, 2.0) if args.quick else (2.0, 1.0, 0.5)
    nets = {}
    for s in spacings:
        t0 = time.perf_counter()
        n = int(np.ceil(0.55 * np.pi * R / s))
        sphere = drape(Sphere(R), (0.0, 0.0, R), s, n, keep=lambda p: p[2] >= -0.2 * R)
        print(f"sphere  s = {s:4.2f} mm: diagonal shear at the rim {rim_shear(sphere):.4f}° "
              f"({time.perf_counter() - t0:.1f} s)")
        t0 = time.perf_counter()
        m = int(np.ceil(1.3 * R / s))
        punch = drape(HeightSurface(hemisphere_on_plane(R, args.fillet)), (0.0, 0.0, R), s, m)
        u, g, _ = diagonal(punch)
        i = int(np.nanargmax(g))
        print(f"punch   s = {s:4.2f} mm: max diagonal shear {g[i]:.4f}° at u = v = {u[i]:.1f} "
              f"mm ({time.perf_counter() - t0:.1f} s)")
        nets[s] = (sphere, punch)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sphere, punch = nets[spacings[-1]]
    fig, ax = plt.subplots(1, 2, figsize=(12.5, 4.8), constrained_layout=True)
    fig.get_layout_engine().set(w_pad=0.15)
    p = punch.points
    g = punch.shear_angles()
    lim = 1.3 * R
    im = ax[0].pcolormesh(p[..., 0], p[..., 1], g, cmap="RdBu_r", vmin=-60, vmax=60,
                          shading="gouraud")
    ax[0].add_patch(plt.Circle((0, 0), R, fill=False, color="k", lw=0.8))
    ax[0].set(xlim=(-lim, lim), ylim=(-lim, lim), aspect="equal", xlabel="x (mm)",
              ylabel="y (mm)", title=f"punch R = {R:g} mm, fillet {args.fillet:g} mm")
    fig.colorbar(im, ax=ax[0], label="shear angle (°)")
    for s, (sph, pun) in nets.items():
        u, gd, z = diagonal(sph)
        ok = z >= 0
        ax[1].plot(u[ok], gd[ok], "-", label=f"sphere, s = {s:g} mm")
        u, gd, _ = diagonal(pun)
        ax[1].plot(u, gd, "--", label=f"punch, s = {s:g} mm")
    ax[1].set(xlabel="fabric coordinate u = v along the diagonal (mm)",
              ylabel="shear angle (°)", title="diagonal")
    ax[1].legend()
    path = os.path.join(args.out, "kinematic_drape.png")
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
