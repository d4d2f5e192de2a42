"""Hertz contact: a rigid sphere pressed into a thick linear-elastic block.

Verifies the shaped-tool contact (docs/forming.md, "Shaped tools") against the
Hertz force–indentation law F = (4/3) E* R^½ δ^{3/2}, E* = E/(1 − ν²), for a sphere given
analytically (kind = "sphere") or as a triangle mesh (kind = "mesh", an icosphere written
to STL). A quarter of the block (symmetry planes x = 0, y = 0 pinned), bottom held,
implicit quasi-static; the mesh is graded from h0 = a/``per_radius`` under the contact
(a = √(R δ) the contact radius at the largest indentation) to a block of ``extent`` · a.
The block's finite size makes it stiffer than the half-space by about 0.64 a/H (the
Boussinesq displacement of the half-space at the depth H of the held bottom).

Units: mm, N, MPa, s. Run ``python examples/hertz_sphere.py --quick`` (coarse, the test's
set-up) or without ``--quick`` for the refinement study; prints F/F_Hertz − 1 per case.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np

from wcm_core import Simulation
from wcm_core.mesh import stack_mesh

E, NU, R = 10.0, 0.3, 10.0
E_STAR = E / (1.0 - NU * NU)


def graded(h0, length, growth):
    """Node coordinates 0 = s_0 < s_1 < ... ≤ length, steps h0·growth^k (last one fitted)."""
    s, h = [0.0], h0
    while s[-1] + h < length * (1 - 1e-9):
        s.append(s[-1] + h)
        h *= growth
    s.append(length)
    return np.array(s)


def hertz_mesh(delta, per_radius=5.0, extent=30.0, growth=1.25):
    """Quarter block graded towards the contact at (0, 0, H)."""
    a = np.sqrt(R * delta)
    xs = graded(a / per_radius, extent * a, growth)
    n = len(xs) - 1
    dz = np.diff(xs)[::-1]                   # ply thicknesses bottom to top: fine at the top
    mesh = stack_mesh((1.0, 1.0), (n, n), dz)
    idx = np.rint(mesh.points[:, :2] * n).astype(int)     # uniform in-plane index → graded
    mesh.points[:, 0] = xs[idx[:, 0]]
    mesh.points[:, 1] = xs[idx[:, 1]]
    return mesh, float(xs[-1])


def hertz_scene(delta, height, tool="sphere", mesh_file=None, steps=2, penalty=100.0):
    """Scene: the sphere touching the block's top at the axis, pressed ``delta`` down."""
    top = [0.0, 0.0, height + R]
    if tool == "sphere":
        spec = {"kind": "sphere", "origin": top, "radius": R}
    else:
        spec = {"kind": "mesh", "mesh": mesh_file}
    return {
        "time": {"end": 1.0, "step": 1.0 / steps},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"block": {"density": 1e-6, "membrane": {
            "law": "linear-elastic", "youngs_modulus": E, "poisson_ratio": NU}}},
        "tools": [{"name": "ball", "side": "top", **spec,
                   "displacement": [[0.0, [0.0, 0.0, 0.0]], [1.0, [0.0, 0.0, -delta]]]}],
        "boundary": [{"region": "bottom", "fix": True}, {"region": "left", "pin": ["x"]},
                     {"region": "front", "pin": ["y"]}],
        "forming": {"integrator": "implicit", "contact": {"penalty": penalty},
                    "implicit": {"solver": "superlu"}},
        "output": {"vtu": False, "plots": False},
    }


def cap_surface(height, a, n):
    """The sphere's cap over the quarter block, |x|, |y| ≤ 4a, as an n × n grid of
    quads (two triangles each) on the sphere: facets of a/(n/4) fine enough that their
    sagitta (the facets lie inside the sphere by up to e²/8R) is far below δ."""
    s = np.linspace(-0.25 * 4 * a, 4 * a, n + 1)
    X, Y = np.meshgrid(s, s, indexing="ij")
    Z = height + R - np.sqrt(R * R - X ** 2 - Y ** 2)
    verts = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
    idx = np.arange(verts.shape[0]).reshape(n + 1, n + 1)
    a0, b0, c0, d0 = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    # normals downwards, out of the sphere towards the block
    tris = np.concatenate([np.stack([a0, c0, b0], -1).reshape(-1, 3),
                           np.stack([a0, d0, c0], -1).reshape(-1, 3)])
    return verts, tris


def run_hertz(delta, tool="sphere", cap_faces=60, steps=2, **mesh_kw):
    """(F_quarter·4 / F_Hertz − 1 at each load step, δ of each step, elements, seconds);
    ``tool`` "sphere" (analytic) or "mesh" (:func:`cap_surface`)."""
    from wcm_forming.tool_meshes import write_surface

    mesh, height = hertz_mesh(delta, **mesh_kw)
    with tempfile.TemporaryDirectory() as tmp:
        mesh_file = None
        if tool == "mesh":
            mesh_file = os.path.join(tmp, "cap.stl")
            write_surface(mesh_file, *cap_surface(height, np.sqrt(R * delta), cap_faces))
        scene = hertz_scene(delta, height, tool, mesh_file, steps=steps)
        t0 = time.time()
        sim = Simulation(scene, mesh=mesh)
        res = sim.run()
    wall = time.time() - t0
    f = -4.0 * res.history["forming.ball.force_z"]
    d = res.history["forming.ball.displacement"]
    law = 4.0 / 3.0 * E_STAR * np.sqrt(R) * d ** 1.5
    return f / law - 1.0, d, mesh.n_elements, wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    ap.add_argument("--quick", action="store_true", help="the coarse set-up of the test")
    ap.add_argument("--delta", type=float, default=0.02, help="indentation, mm")
    args = ap.parse_args()
    cases = ([("sphere", 5.0, 30.0), ("mesh", 5.0, 30.0)] if args.quick else
             [("sphere", 4.0, 30.0), ("sphere", 5.0, 30.0), ("sphere", 8.0, 30.0),
              ("sphere", 5.0, 60.0), ("mesh", 5.0, 30.0), ("mesh", 8.0, 30.0)])
    out = []
    for tool, per, ext in cases:
        err, d, ne, wall = run_hertz(args.delta, tool, per_radius=per, extent=ext)
        row = {"tool": tool, "per_radius": per, "extent": ext, "elements": ne,
               "delta": d.tolist(), "error": err.tolist(), "seconds": wall,
               "load": os.getloadavg()[0]}
        out.append(row)
        print(f"{tool:6s} a/h0 = {per:3.0f} block = {ext:3.0f} a  {ne:6d} elements  "
              f"F/F_Hertz - 1 = {', '.join(f'{e:+.4f}' for e in err)}  ({wall:.1f} s, "
              f"load {row['load']:.1f})", flush=True)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
