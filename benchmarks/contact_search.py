"""Cost of the shaped-tool contact: its share of an explicit step, against a plane tool.

A ply stack (n × n elements in plane, 2 through) under a spherical punch given as an
icosphere mesh (20·4^k faces) and, for reference, under a plane. Times one explicit force
evaluation (:func:`wcm_forming.explicit.compute_forces`: element kernel + tools + contact)
and the contact kernel alone, each the fastest of ``--repeat`` calls on one thread, and
prints the contact's share of the step and the step time over the plane tool's, with the
machine load. Run ``python benchmarks/contact_search.py`` (``--quick`` for a small case).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from wcm_core import Simulation


def model(n, tool, path=None):
    """The forming submodel of a 100 × 100 mm stack with the punch just above it."""
    size, thick = 100.0, 2.0
    spec = ({"kind": "mesh", "mesh": path} if tool == "mesh" else
            {"kind": "plane", "point": [0.0, 0.0, thick + 1e-3], "normal": [0, 0, -1]})
    scene = {
        "time": {"end": 1.0, "step": 1.0},
        "mesh": {"generator": "stack", "size": [size, size], "elements": [n, n],
                 "plies": {"count": 2, "thickness": thick / 2}},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"b": {"density": 1e-6, "membrane": {"law": "linear-elastic",
                                                          "youngs_modulus": 10.0}}},
        "tools": [{"name": "punch", "side": "top", **spec}],
        "boundary": [{"region": "bottom", "fix": True}],
        "forming": {"parallel": False},
        "output": {"vtu": False, "plots": False},
    }
    sim = Simulation(scene)
    f = next(m for m in sim.submodels if m.section == "forming")
    f.x[:, 2] += 0.5         # the stack lifted 0.5 mm into the punch: a patch touches
    return f


def timed(fn, repeat):
    """The fastest of ``repeat`` calls: on a shared machine the median measures the
    scheduler (a call longer than a time slice is often pre-empted), the minimum the
    work."""
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return float(np.min(out))


def measure(n, subdivisions, repeat, folder):
    from wcm_forming import explicit as ex
    from wcm_forming.explicit_contact import contact_forces
    from wcm_forming.tool_meshes import sphere_surface, write_surface

    R = 40.0
    verts, tris = sphere_surface((50.0, 50.0, 2.0 + R + 1e-3), R, subdivisions)
    path = os.path.join(folder, f"ball{subdivisions}.stl")
    write_surface(path, verts, tris)
    rows = {}
    for tool in ("plane", "mesh"):
        f = model(n, tool, path)

        def step(f=f):
            ex.compute_forces(0.0, 1e-6, True, f.x, f.vhalf, f.m_node, f.el, f.ct,
                              f.tools_arr, f.hist, f.fint, f.fcon, f.omega2, f.omega2_pairs,
                              f.tool_pos, f.tool_vel, f.surf)

        ct, tl = f.ct, f.tools_arr

        def contact(f=f, ct=ct, tl=tl):
            contact_forces(0.0, f.x, f.vhalf, 1e-6, f.m_node, ct.pair_node, ct.pair_tool,
                           ct.pair_area, ct.pair_penalty_start, ct.pair_penalty_end,
                           ct.penalty_span, ct.pair_penalty, ct.pair_traction,
                           ct.pair_pressure, ct.pair_force, tl.tool_normal, tl.tool_law,
                           ct.pair_wet, f.tool_pos, f.tool_vel,
                           True, f.fcon, f.omega2_pairs, ct.pair_held, f.surf)

        step()
        contact()
        rows[tool] = (timed(step, repeat), timed(contact, repeat), f.mesh.n_elements,
                      len(ct.pair_node), int(np.sum(ct.pair_pressure > 0)))
    return rows, len(tris)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one small case")
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    cases = [(40, 3)] if args.quick else [(50, 4), (100, 4), (100, 5), (200, 5), (200, 6)]
    from numba import set_num_threads
    set_num_threads(1)
    print(f"{'elements':>9s} {'pairs':>6s} {'faces':>6s} {'touching':>8s} "
          f"{'step plane ms':>13s} {'step mesh ms':>12s} {'ratio':>6s} "
          f"{'contact share':>13s} {'load':>5s}")
    with tempfile.TemporaryDirectory() as tmp:
        for n, k in cases:
            rows, nf = measure(n, k, args.repeat, tmp)
            sp, cp, ne, npairs, _ = rows["plane"]
            sm, cm, _, _, touch = rows["mesh"]
            print(f"{ne:9d} {npairs:6d} {nf:6d} {touch:8d} {1e3 * sp:13.2f} {1e3 * sm:12.2f} "
                  f"{sm / sp:6.2f} {cm / sm:13.1%} {os.getloadavg()[0]:5.1f}", flush=True)


if __name__ == "__main__":
    main()
