"""Benchmark of one flow pressure update on a moving geometry.

One update = assembly of the Darcy operator on the moved geometry + AMG-CG to rtol 1e-8.
Stack 100 × 10 × 2 mm, 200 × 20 × 8 hexes (37,989 nodes), exponential permeability law at
φ0 = 0.45, fibers at 90°, saturated, vent on the right edge; the geometry closes by 0.2 %
of the thickness per update with a non-uniform bulge and a through-thickness shear, so
every update has new element shapes, new φ = φ0 V0/V and a compaction source.

Baseline, in the same run: scikit-fem defaults (default quadrature, a new Basis every
update), a fresh pyamg smoothed-aggregation hierarchy and CG from zero. Optimised: the
wcm_flow submodel itself (compiled 2×2×2 kernel into a fixed CSR pattern, hierarchy
reuse, warm start). Ratios only, measured in one run; plus how the cost grows with size
and how CG iterations behave with strong anisotropy and thin elements.

Usage::

    python benchmarks/flow_update.py                       # everything (several minutes)
    python benchmarks/flow_update.py --sizes 5k,40k --baseline-updates 2
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from wcm_core import FieldRegistry, declare_core_fields, hexgeom, stack_mesh
from wcm_core.schema import validate
from wcm_flow import FlowSubmodel
from wcm_flow.assembly import assemble_skfem
from wcm_flow.permeability import make_law, permeability_tensors

MU, PHI0, DT = 1e-7, 0.45, 0.1
SIZES = {"5k": (100, 10, 4), "40k": (200, 20, 8), "300k": (400, 40, 16), "600k": (500, 50, 22)}


def moved(mesh, k, n_updates=50):
    """Geometry of update k: closing, a bulge and a shear (bottom fixed)."""
    X, Y, Z = mesh.points.T
    s = k / n_updates
    x = mesh.points.copy()
    x[:, 2] = Z * (1.0 - 0.002 * k) * (1.0 + 0.01 * s * np.sin(np.pi * X / 100.0)
                                       * np.cos(np.pi * Y / 10.0))
    x[:, 0] = X + 0.02 * s * np.sin(np.pi * Z / 2.0)
    return x


class Stand:
    """A flow submodel on a registry whose geometry this script publishes (as forming)."""

    def __init__(self, mesh, law=None, strength="auto", degree=0):
        self.mesh = mesh
        self.v0 = mesh.volumes()
        reg = declare_core_fields(FieldRegistry(mesh.n_nodes, mesh.n_elements), mesh,
                                  fiber_volume_content=PHI0)
        for name, loc, shape in (("coordinates", "node", (3,)),
                                 ("fiber_volume_content", "element", ()),
                                 ("material_frame", "element", (3, 3))):
            reg.declare(name, loc, shape, "1", "bench")
        self.reg = reg
        self.publish(mesh.points)
        flow = {"viscosity": MU, "permeability": law or {"law": "exponential"},
                "initial_fill": ["all"], "vents": ["right"],
                "solver": {"kind": "amg", "rtol": 1e-8, "strength": strength,
                           "prolongator_degree": degree}}
        self.model = FlowSubmodel(validate(FlowSubmodel.schema, flow), None)
        self.model.declare(reg, mesh)
        self.model.setup(reg, mesh)
        self.t = 0.0
        solve = self.model.solver.solve

        def keep(A, b, x0=None, free=None):   # the last system, for the direct comparison
            self.last_system = (A, b)
            return solve(A, b, x0, free)
        self.model.solver.solve = keep

    def publish(self, x):
        self.reg.publish("coordinates", x, "bench")
        self.reg.publish("fiber_volume_content", PHI0 * self.v0 / self.mesh.volumes(x), "bench")
        self.reg.publish("material_frame", self.mesh.frames, "bench")

    def update(self, x):
        """One pressure update on geometry x; returns (wall time, timings, CG iterations)."""
        self.publish(x)
        t0 = time.perf_counter()
        self.model.advance(self.t, DT)
        wall = time.perf_counter() - t0
        self.t += DT
        return wall, dict(self.model.timings), self.model.stats["cg_iterations"]


def _pore_skfem(basis, phi):
    """Nodal pore volumes ∫ N_a (1 - φ) dv by scikit-fem."""
    from skfem import LinearForm, asm

    w = np.broadcast_to((1.0 - phi)[:, None], (len(phi), basis.X.shape[-1]))
    return asm(LinearForm(lambda v, w: w["por"] * v), basis, por=w)


def baseline_update(mesh, x, pore_prev, law):
    """scikit-fem defaults + fresh SA hierarchy + CG from zero.

    Returns (pressure, pore volumes, timings, CG iterations); the pore volumes of this
    geometry are the next update's ``pore_prev`` (the compaction source).
    """
    import pyamg
    from skfem import Basis, ElementHex1, condense

    tm = {}
    t0 = time.perf_counter()
    phi = PHI0 * mesh.volumes() / mesh.volumes(x)
    kmu = permeability_tensors(law, phi, mesh.frames) / MU
    basis = Basis(mesh.to_skfem(x), ElementHex1())           # default quadrature: 4×4×4
    tm["basis"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    A, _ = assemble_skfem(mesh, x, kmu, basis=basis)
    pore = _pore_skfem(basis, phi)
    rhs = -(pore - pore_prev) / DT                            # compaction source
    Ai, bi, _, interior = condense(A, rhs, D=mesh.region_nodes("right"))
    tm["assembly"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ml = pyamg.smoothed_aggregation_solver(Ai)
    tm["amg_setup"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = []
    pi = ml.solve(bi, tol=1e-8, accel="cg", residuals=res)
    tm["solve"] = time.perf_counter() - t0
    p = np.zeros(mesh.n_nodes)
    p[interior] = pi
    return p, pore, tm, len(res) - 1


def interleaved_run(mesh, law, n_updates, n_baseline):
    """One measurement: baseline updates interleaved with the 50 optimised ones.

    The machine is shared, so the two alternate and see the same background load.
    """
    from skfem import Basis, ElementHex1

    base, walls, tms, its = [], [], [], []
    pore = _pore_skfem(Basis(mesh.to_skfem(mesh.points), ElementHex1()),
                       np.full(mesh.n_elements, PHI0))
    stand = Stand(mesh)
    per = -(-n_updates // n_baseline)
    k_opt, diff = 0, None
    for k in range(1, n_baseline + 1):
        t0 = time.perf_counter()
        p_base, pore, tm, it = baseline_update(mesh, moved(mesh, k, n_updates), pore, law)
        base.append((time.perf_counter() - t0, tm, it))
        while k_opt < min(n_updates, k * per):
            k_opt += 1
            w, tm1, it1 = stand.update(moved(mesh, k_opt, n_updates))
            walls.append(w), tms.append(tm1), its.append(it1)
            if k_opt == 1:   # same geometry as the first baseline update
                diff = np.abs(stand.model.p - p_base).max() / np.abs(p_base).max()
    return {"base": base, "walls": walls, "tms": tms, "its": its, "diff": diff,
            "builds": stand.model.solver.stats["rebuilds"]}


def main_benchmark(n_updates, n_baseline, repeats):
    nx, ny, nz = SIZES["40k"]
    mesh = stack_mesh((100.0, 10.0), (nx, ny), [2.0], angles=90.0, elements_through=nz)
    law = make_law({"law": "exponential"})
    print(f"# one pressure update, {mesh.n_nodes} nodes, {mesh.n_elements} hexes; "
          f"{repeats} repeats of ({n_baseline} baseline + {n_updates} optimised updates, "
          f"interleaved)")
    # warm-up (numba compilation is cached on disk; first call still loads it)
    Stand(stack_mesh((10.0, 1.0), (4, 2), [1.0], angles=90.0)).update(
        stack_mesh((10.0, 1.0), (4, 2), [1.0]).points)
    runs = []
    for r in range(repeats):
        run = interleaved_run(mesh, law, n_updates, n_baseline)
        tb = np.mean([b[0] for b in run["base"]])
        to = float(np.mean(run["walls"]))
        print(f"repeat {r + 1}: baseline {tb:.3f} s, optimised {to:.4f} s (mean of "
              f"{n_updates}), ratio {tb / to:.1f}x; medians "
              f"{np.median([b[0] for b in run['base']]) / np.median(run['walls']):.1f}x")
        runs.append((tb, to, run))
    tb = min(r[0] for r in runs)
    to = min(r[1] for r in runs)
    run = min(runs, key=lambda r: r[1])[2]
    base = min(runs, key=lambda r: r[0])[2]["base"]
    walls, tms, its = run["walls"], run["tms"], run["its"]
    print(f"baseline: {tb:.3f} s per update (best of {repeats} means of {n_baseline}); "
          + ", ".join(f"{k} {np.mean([b[1][k] for b in base]):.3f} s" for k in base[0][1])
          + f"; CG iterations {base[-1][2]}")
    print(f"optimised: {to:.4f} s per update (best of {repeats} means of {n_updates} "
          f"moving-geometry updates); first {walls[0]:.3f} s (hierarchy build), later mean "
          f"{np.mean(walls[1:]):.4f} s")
    print(f"RATIO baseline / optimised = {tb / to:.1f}x (target >= 40x); per repeat: "
          + ", ".join(f"{r[0] / r[1]:.1f}x" for r in runs))
    print(f"CG iterations per update: first {its[0]}, min {min(its)}, max {max(its)}, mean "
          f"{np.mean(its):.1f}; hierarchy builds {run['builds']} in {n_updates} updates")
    print(f"pressure vs baseline at update 1: max rel. difference {run['diff']:.2e} "
          f"(2x2x2 vs 4x4x4 quadrature, solver tolerances)")
    print("breakdown, mean per update (s):")
    for key in tms[0]:
        print(f"  {key:10s} {np.mean([t[key] for t in tms]):.4f}"
              f"   (first update {tms[0][key]:.4f})")
    print(f"  {'(other)':10s} {to - np.mean([sum(t.values()) for t in tms]):.4f}")


def scaling(sizes, n_updates=6, degree=1):
    print(f"\n# scaling: fresh hierarchy on the first update, reused after; exponential law, 90°; "
          f"prolongator_degree = {degree}")
    print(f"{'size':>5} {'nodes':>8} {'s/update':>9} {'us/node':>8} {'it first':>8} "
          f"{'it mean':>7} {'assembly':>8} {'amg setup':>9} {'solve':>7} {'build(s)':>8}")
    for name in sizes:
        nx, ny, nz = SIZES[name]
        mesh = stack_mesh((100.0, 10.0), (nx, ny), [2.0], angles=90.0, elements_through=nz)
        stand = Stand(mesh, degree=degree)
        rows = [stand.update(moved(mesh, k)) for k in range(1, n_updates + 1)]
        later = rows[1:]
        w = np.mean([r[0] for r in later])
        print(f"{name:>5} {mesh.n_nodes:8d} {w:9.4f} {1e6 * w / mesh.n_nodes:8.3f} "
              f"{rows[0][2]:8d} {np.mean([r[2] for r in later]):7.1f} "
              f"{np.mean([r[1]['assembly'] for r in later]):8.4f} "
              f"{np.mean([r[1]['amg_setup'] for r in later]):9.4f} "
              f"{np.mean([r[1]['solve'] for r in later]):7.4f} "
              f"{rows[0][1]['amg_setup']:8.3f}")


def anisotropy(sizes):
    """CG iterations (fresh hierarchy, from zero) for anisotropic K and thin elements."""
    print("\n# anisotropy and thin elements: CG iterations to rtol 1e-8 or the round-off floor "
          "(fresh hierarchy; auto: +N = discarded symmetric probe; floor = relative residual "
          "of the direct solution)")
    cases = {
        "exponential law, 90°, aspect 2": (None, 1),
        "K1/K3=1e3 (K3 through), aspect 10": ({"law": "constant", "K1": 1e-3, "K2": 1e-4,
                                               "K3": 1e-6}, 10),
        "K3/K1=1e3 (strong through thin), aspect 10": ({"law": "constant", "K1": 1e-6,
                                                        "K3": 1e-3}, 10),
        "isotropic, aspect 10": ({"law": "constant", "K1": 1e-5}, 10),
    }
    print(f"{'case':45s} {'nodes':>7} {'symmetric':>10} {'evolution':>10} {'auto':>8} "
          f"{'setup sym/evo/auto (s)':>23} {'residual':>9} {'direct':>9}")
    for name in sizes:
        nx, ny, nz = SIZES[name]
        for label, (law, ar) in cases.items():
            if ar == 1:
                mesh = stack_mesh((100.0, 10.0), (nx, ny), [2.0], angles=90.0,
                                  elements_through=nz)
            else:  # in-plane size h, thickness elements h/ar: aspect ratio ar
                h = 100.0 / nx
                mesh = stack_mesh((100.0, 10.0), (nx, ny), [h * nz / ar], angles=0.0,
                                  elements_through=nz)
            out, rel = [], float("nan")
            for strength in ("symmetric", "evolution", "auto"):
                try:
                    stand = Stand(mesh, law, strength)
                    solver = stand.model.solver
                    solver.params = {**solver.params, "maxiter": 300}
                    _, tm, it = stand.update(moved(mesh, 1))
                    d = solver.stats["discarded_iterations"]
                    out.append((f"{it}+{d}" if d else str(it), tm["amg_setup"]))
                    rel = solver.stats["residual"]
                except Exception as exc:   # report, do not hide
                    out.append((f"fail({type(exc).__name__})", float("nan")))
            floor = direct_residual(stand)
            print(f"{label:45s} {mesh.n_nodes:7d} {out[0][0]:>10} {out[1][0]:>10} "
                  f"{out[2][0]:>8} {out[0][1]:7.3f}/{out[1][1]:.3f}/{out[2][1]:.3f} "
                  f"{rel:9.2e} {floor:9.2e}")


def direct_residual(stand):
    """Relative residual of the sparse direct solution of the stand's last system."""
    import scipy.sparse.linalg as spla

    A, b = stand.last_system
    x = spla.spsolve(A.tocsc(), b)
    return float(np.linalg.norm(b - A @ x) / np.linalg.norm(b))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=50)
    ap.add_argument("--baseline-updates", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3,
                    help="repeat the interleaved measurement; best-of means are compared")
    ap.add_argument("--sizes", default="5k,40k,300k,600k",
                    help="comma-separated subset of " + ",".join(SIZES))
    ap.add_argument("--aniso-sizes", default="5k,40k")
    ap.add_argument("--degrees", default="0,1,2",
                    help="prolongator degrees of the scaling table (0: auto)")
    ap.add_argument("--skip-main", action="store_true")
    a = ap.parse_args()
    import numba
    import pyamg
    import skfem
    print(f"# numba threads {numba.get_num_threads()}, pyamg {pyamg.__version__}, "
          f"scikit-fem {skfem.__version__}; gauss points per hex: wcm 8, baseline "
          f"{len(hexgeom.GAUSS2) * 8}")
    if not a.skip_main:
        main_benchmark(a.updates, a.baseline_updates, a.repeats)
    if a.sizes:
        for d in a.degrees.split(","):
            scaling(a.sizes.split(","), degree=int(d))
    if a.aniso_sizes:
        anisotropy(a.aniso_sizes.split(","))
