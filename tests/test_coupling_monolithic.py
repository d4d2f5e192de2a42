"""Monolithic u–p coupling (wcm_coupling.monolithic, wcm_coupling.blocks): its building
blocks against the reference fluid force and finite differences, Terzaghi against the
series, the split schemes converging to it as their tolerance tightens, and its error
handling and log.

References: tests/refs/terzaghi.json (Fourier series); the blocks against
:func:`wcm_coupling.fluid_force.nodal_fluid_force` and central differences of the flow's
own nodal (pore) volumes (:class:`wcm_flow.assembly.DarcyPattern`).
"""

import json

import numpy as np
import pytest

from wcm_core import RunError, SceneError, Simulation
from wcm_core.mesh import Mesh, stack_mesh
from wcm_core.output import read_csv
from wcm_coupling.blocks import face_coupling_matrix, source_jacobian, volume_coupling_matrix
from wcm_coupling.cases import (
    bottom_line,
    column_nodes,
    ref,
    run_terzaghi,
    squeeze_strip_scene,
    terzaghi_scene,
)
from wcm_coupling.fluid_force import nodal_fluid_force
from wcm_flow.assembly import DarcyPattern

P0 = 0.002          # Terzaghi load (MPa), as terzaghi_scene's default
# measured (nz = 10, Δt = 0.05 s, boundary force and press alike): pressure 1.45 / 0.25 %
# of p0, settlement +0.24 / +0.12 % at T_v = 0.05 / 0.2; bounds about twice that
BOUND = {0.05: (0.02, 0.005), 0.2: (0.005, 0.003)}


# -- building blocks ----------------------------------------------------------------------
def distorted_mesh(seed=0, amplitude=0.12):
    """A 3 × 2 × 2 hex block with every node (boundary included) moved at random."""
    m = stack_mesh((3.0, 2.0), (3, 2), [0.5, 0.5], elements_through=2)
    rng = np.random.default_rng(seed)
    x = m.points + rng.uniform(-amplitude, amplitude, m.points.shape) * [1.0, 1.0, 0.25]
    mesh = Mesh(m.points, m.cells, faces=m.faces)
    mesh.check_jacobians(x)
    return mesh, x, rng


def test_skfem_coupling_matrix_is_the_nodal_fluid_force():
    mesh, x, rng = distorted_mesh(0)
    n = mesh.n_nodes
    p = rng.uniform(-1.0, 2.0, n)
    bf = mesh.boundary_faces()
    faces = bf[rng.choice(len(bf), len(bf) // 2, replace=False)]
    Gv = volume_coupling_matrix(mesh, x)
    F = face_coupling_matrix(x, faces, n)
    assert Gv.shape == F.shape == (3 * n, n)
    for loaded in (None, faces):
        G = Gv if loaded is None else Gv - F
        f = (G @ p).reshape(-1, 3)
        ref = nodal_fluid_force(x, mesh.cells, p, loaded)
        err = np.max(np.abs(f - ref)) / np.max(np.abs(ref))
        print(f"loaded faces {0 if loaded is None else len(loaded)}: "
              f"max |G p - f| / max |f| = {err:.2e}")
        assert err < 1e-12
    # no faces: an empty face block
    assert face_coupling_matrix(x, None, n).nnz == 0
    # a uniform pressure on the fully immersed block: no net nodal force (divergence theorem)
    G = Gv - face_coupling_matrix(x, bf, n)
    assert np.max(np.abs(G @ np.ones(n))) < 1e-13


def nodal_volumes(pattern, x, phi0, v0, pore):
    """The flow's nodal volumes (pore = False) or pore volumes on x, the fibers conserved
    per element (φ_e = φ0 V0_e / V_e)."""
    m = len(v0)
    ve = Mesh(x, pattern.cells).volumes(x)
    a = pattern.assemble(x, np.broadcast_to(np.eye(3), (m, 3, 3)), phi0 * v0 / ve)
    return a.pore_volume if pore else a.volume


@pytest.mark.parametrize("pore", [True, False])
def test_source_jacobian_matches_central_differences(pore):
    mesh, x, _ = distorted_mesh(1)
    n, cells = mesh.n_nodes, mesh.cells
    pattern = DarcyPattern(cells, n)
    phi0 = 0.45
    v0 = mesh.volumes()
    phi = phi0 * v0 / mesh.volumes(x)           # the fiber content on the current geometry
    D = source_jacobian(x, cells, phi, pore=pore).toarray()
    assert D.shape == (n, 3 * n)
    h = 1e-6
    fd = np.empty((n, 3 * n))
    for j in range(3 * n):
        e = np.zeros(3 * n)
        e[j] = h
        fd[:, j] = (nodal_volumes(pattern, x + e.reshape(-1, 3), phi0, v0, pore)
                    - nodal_volumes(pattern, x - e.reshape(-1, 3), phi0, v0, pore)) / (2 * h)
    err = np.max(np.abs(D - fd)) / np.max(np.abs(fd))
    print(f"pore = {pore}: max |D - FD| / max |FD| = {err:.2e}")
    assert err < 1e-7
    if not pore:       # the volume rate's Jacobian is the volume coupling block transposed
        Gv = volume_coupling_matrix(mesh, x).toarray()
        assert np.allclose(D, Gv.T, rtol=0, atol=1e-13 * np.abs(Gv).max())
    else:              # the fiber term matters: it is not the plain (1 − φ) volume block
        plain = source_jacobian(x, cells, phi, pore=False).toarray()
        assert np.max(np.abs(D - (1 - phi0) * plain)) > 1e-3 * np.max(np.abs(fd))


# -- Terzaghi -------------------------------------------------------------------------------
def implicit(scene):
    scene["forming"] = {"integrator": "implicit"}
    return scene


def terzaghi_monolithic(end, **newton):
    s = implicit(terzaghi_scene(scheme="monolithic", end=end))
    if newton:
        s["coupling"]["newton"] = newton
    return s


@pytest.mark.slow
def test_monolithic_terzaghi_matches_the_series():
    out, res = run_terzaghi(terzaghi_monolithic(2.0), tv=(0.05, 0.2))
    assert set(out) == {0.05, 0.2}
    for T, (perr, s, U) in out.items():
        print(f"T_v = {T}: max |p - p_ref|/p0 = {perr:.4f}, settlement {s:.4f} vs {U:.4f} "
              f"({(s - U) / U:+.4f})")
        assert perr < BOUND[T][0], (T, perr)
        assert abs(s - U) / U < BOUND[T][1], (T, s, U)
    c = res.summary["coupling"]
    print("monolithic Terzaghi:", {k: c[k] for k in ("steps", "mean_iterations",
                                                      "max_iterations", "cutbacks",
                                                      "flow_mismatch")})
    assert res.summary["status"] == "completed" and c["steps"] == 40 and c["cutbacks"] == 0
    assert 1.0 <= c["mean_iterations"] <= 4.0 and c["max_iterations"] <= 6
    assert c["flow_mismatch"] < 1e-6      # the flow's own step reproduces the Newton p


# -- split schemes converge to the monolithic answer -------------------------------------
def record(scene, nodes):
    """Pressure at ``nodes``, displacement and time after every step, and the summary."""
    sim = Simulation(scene)
    ids = nodes(sim.mesh)
    t, p, u = [], [], []
    while not sim.done:
        sim.step()
        t.append(sim.t)
        p.append(np.array(sim.registry.read("pressure"))[ids])
        u.append(np.array(sim.registry.read("displacement")))
    return np.array(t), np.array(p), np.array(u), sim.finish().summary


def sweep(make, nodes, tolerances, p_scale, settlement=None):
    """Differences of the strong runs at each tolerance to the monolithic run at the same
    steps: max |Δp| / p_scale, max |Δu| / max |u| over all nodes, and (with ``settlement``,
    a function of the displacement history) max |Δs| / max |s|."""
    tm, pm, um, sm = record(make("monolithic", None), nodes)
    assert sm["coupling"]["cutbacks"] == 0
    rows = []
    for rtol in tolerances:
        t, p, u, s = record(make("strong", rtol), nodes)
        assert np.allclose(t, tm)                     # the same coupling steps
        c = s["coupling"]
        assert c["unconverged_steps"] == 0
        ds = np.nan
        if settlement is not None:
            ds = np.max(np.abs(settlement(u) - settlement(um))) / np.max(np.abs(settlement(um)))
        rows.append((rtol, np.max(np.abs(p - pm)) / p_scale(pm),
                     np.max(np.abs(u - um)) / np.max(np.abs(um)), ds, c["mean_iterations"]))
    print(f"monolithic: {sm['coupling']['mean_iterations']:.2f} Newton iterations per step")
    print(f"{'rtol':>8} {'max|dp|/scale':>14} {'max|du|/max|u|':>15} {'max|ds|/max|s|':>15} "
          f"{'sub-iterations':>15}")
    for r in rows:
        print(f"{r[0]:8.0e} {r[1]:14.3e} {r[2]:15.3e} {r[3]:15.3e} {r[4]:15.2f}")
    return rows


def assert_converges(dp, factor, tightest):
    assert all(b < a for a, b in zip(dp, dp[1:])), dp        # monotone
    assert dp[0] > factor * dp[-1], dp                         # overall by a large factor
    assert dp[-1] < tightest, dp


@pytest.mark.slow
def test_strong_converges_to_monolithic_on_terzaghi():
    def make(scheme, rtol):
        if scheme == "monolithic":
            return terzaghi_monolithic(0.5)
        return implicit(terzaghi_scene(scheme="strong", end=0.5, rtol=rtol))

    top = {}

    def settlement(u):                   # −u_z of the column's top node, per step
        return -u[:, top["node"], 2]

    def column(mesh):
        col = column_nodes(mesh)[0]
        top["node"] = col[0]
        return col

    rows = sweep(make, column, [1e-1, 1e-2, 1e-3, 1e-5], lambda pm: P0, settlement)
    assert_converges([r[1] for r in rows], 1e3, 1e-4)    # pressure, relative to p0
    assert_converges([r[2] for r in rows], 1e3, 1e-5)    # displacement field
    assert_converges([r[3] for r in rows], 1e3, 1e-5)    # settlement
    its = [r[4] for r in rows]
    assert its[-1] > its[0]              # a tighter tolerance costs sub-iterations


@pytest.mark.parametrize("stabilisation", [0.0, 1.0])
def test_strong_fixed_stress_converges_to_monolithic_on_squeeze_strip(stabilisation):
    """With and without the pressure stabilisation: both schemes must evaluate τ alike
    (on the step-start geometry and tangent), else the split converges to another answer
    (with τ on the Newton iterate the difference stalled at 5e-3 of the peak pressure)."""
    def make(scheme, rtol):
        s = implicit(squeeze_strip_scene(in_plane="blocked", nx=10, end=0.5, dt=0.05,
                                         fixed_stress=1.0))
        if scheme == "monolithic":
            s["coupling"] = {"scheme": "monolithic"}
        else:
            s["coupling"]["subiterations"].update(rtol=rtol, atol=1e-14, max=200)
        s["coupling"]["pressure_stabilisation"] = stabilisation
        return s

    rows = sweep(make, bottom_line, [1e-1, 1e-2, 1e-3, 1e-5, 1e-7],
                 lambda pm: np.max(np.abs(pm)))
    assert_converges([r[1] for r in rows], 1e3, 1e-3)    # relative to the peak pressure


# -- errors and log ------------------------------------------------------------------------
def test_monolithic_needs_the_implicit_integrator():
    scene = terzaghi_scene(scheme="monolithic", end=0.1)     # explicit forming by default
    with pytest.raises(SceneError, match=r"coupling\.scheme.*forming\.integrator") as err:
        Simulation(scene)
    assert err.value.keys == ["coupling.scheme"]


def test_unconverged_step_stops_with_residuals_and_keeps_the_output(tmp_path):
    """Unloaded for two steps (converged at iteration 0), then a load ramp that one Newton
    iteration cannot resolve; step.min above the step forbids a cut-back."""
    scene = terzaghi_monolithic(0.2, max_iterations=1)
    scene["coupling"]["step"] = {"min": 0.1}
    scene["boundary"][-1]["force"] = [[0.0, [0.0, 0.0, 0.0]], [0.1, [0.0, 0.0, 0.0]],
                                      [0.15, [0.0, 0.0, -P0]]]
    sim = Simulation(scene, out_dir=str(tmp_path))
    with pytest.raises(RunError, match=r"monolithic coupling: Newton did not converge at "
                                       r"coupling step 3 .*residuals") as err:
        while not sim.done:
            sim.step()
    print(err.value)
    d = err.value.diagnostic
    assert d["scheme"] == "monolithic" and d["step"] == 3 and np.isclose(d["t"], 0.15)
    assert len(d["residuals"]) == 2 and all(len(r) == 2 for r in d["residuals"])
    assert sim.status == "failed" and np.isclose(sim.t, 0.1)
    # the failed iterate moved the column; the state is back at the last good step
    for f in ("pressure", "displacement", "external_force"):
        assert np.all(np.asarray(sim.registry.read(f)) == 0.0), f
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "failed" and s["diagnostic"]["scheme"] == "monolithic"
    h = read_csv(tmp_path / "history.csv")
    assert np.allclose(h["t"], [0.0, 0.05, 0.1])             # up to the last good step
    log = read_csv(tmp_path / "coupling.csv")
    assert np.array_equal(log["step"], [1, 2, 3, 3]) and not log["converged"][-1]
    # nothing moved before the load: the first two steps converged without iterating
    assert np.all(log["iteration"][:2] == 0) and np.all(log["converged"][:2] == 1)


def test_coupling_log_has_one_row_per_newton_iteration(tmp_path):
    res = Simulation(terzaghi_monolithic(0.2), out_dir=str(tmp_path)).run()
    log = read_csv(tmp_path / "coupling.csv")
    c = res.summary["coupling"]
    steps = np.unique(log["step"])
    assert np.array_equal(steps, [1, 2, 3, 4]) and c["steps"] == 4
    assert np.allclose(np.unique(log["t"]), [0.05, 0.1, 0.15, 0.2])
    per_step = []
    for s in steps:
        rows = np.flatnonzero(log["step"] == s)
        it = log["iteration"][rows]
        assert np.array_equal(it, np.arange(len(rows)))        # 0 (start), 1, ..., k
        assert log["converged"][rows[-1]] == 1 and np.all(log["converged"][rows[:-1]] == 0)
        assert np.all(log["relaxation"][rows] == 1.0)
        per_step.append(int(it[-1]))
    print("Newton iterations per step", per_step)
    # the residual row of iteration 0 plus one row per Newton iteration
    assert sum(per_step) == c["iterations"] and len(log["step"]) == c["iterations"] + 4
    assert max(per_step) == c["max_iterations"] and min(per_step) >= 1
    h = read_csv(tmp_path / "history.csv")
    assert np.array_equal(h["coupling.iterations"][1:], per_step)


# -- a force-controlled press on a consolidating column ------------------------------------

def press_column(scheme, integrator="implicit", end=2.0, p0=0.002):
    """The Terzaghi column mirrored: drained at the bottom (vent), loaded on top by a
    force-controlled press of p0 N (on 1 mm²) instead of a boundary force. At first the
    resin carries the whole press force on the undrained top face; the press must
    balance contact + resin force, so its face load is p0 throughout."""
    scene = terzaghi_scene(scheme="strong", end=end, p0=p0)
    scene["forming"] = {"integrator": integrator}
    scene["coupling"] = {"scheme": scheme}
    scene["boundary"] = [b for b in scene["boundary"] if b.get("force") is None]
    scene["tools"] = [{"name": "press", "side": "top", "force": p0, "mass": 1e-6}]
    scene["flow"]["vents"] = ["bottom"]
    return scene


@pytest.mark.slow
def test_force_controlled_press_consolidates_as_the_series():
    p0 = 0.002
    r = ref("terzaghi")
    profiles = {round(q["T_v"], 6): q for q in r["profiles"]}
    U = {round(u["T_v"], 6): u["U"] for u in r["U"]}
    sim = Simulation(press_column("monolithic"))
    pts = sim.mesh.points
    col = np.flatnonzero((pts[:, 0] == 0.0) & (pts[:, 1] == 0.0))
    col = col[np.argsort(pts[col, 2])]
    depth = pts[col, 2] / 10.0                      # from the drained bottom
    top = sim.mesh.node_sets["top"]
    f = next(m for m in sim.submodels if m.section == "forming")
    normal = f.tool_normals()[0]                    # the press's, into the stack
    seen = set()
    while not sim.done:
        sim.step()
        T = round(sim.t / 10.0, 6)
        if T not in (0.05, 0.2):
            continue
        seen.add(T)
        p = np.asarray(sim.registry.read("pressure"))[col] / p0
        pref = np.interp(depth, r["z_over_H"], profiles[T]["p_over_p0"])
        s = -float(np.asarray(sim.registry.read("displacement"))[top, 2].mean()) / (p0 * 10.0)
        contact = f.diagnostics()["press.force_normal"]
        fluid = float(np.asarray(sim.registry.read("tool_fluid_force"))[0] @ normal)
        print(f"T_v = {T}: max |p/p0 - ref| {np.abs(p - pref).max():.4f}, settlement {s:.4f} "
              f"(series {U[T]:.4f}), press: contact {contact:.3e} + resin {fluid:.3e} N")
        assert np.abs(p - pref).max() < BOUND[T][0]
        assert s == pytest.approx(U[T], rel=BOUND[T][1])
        assert contact + fluid == pytest.approx(p0, rel=1e-8)   # the press's balance
        assert fluid > 0.5 * p0 if T == 0.05 else fluid > 0.0   # the resin carries most
    assert seen == {0.05, 0.2}


@pytest.mark.parametrize("scheme,integrator", [("strong", "implicit"), ("strong", "explicit"),
                                               ("monolithic", "explicit")])
def test_force_controlled_tools_need_the_monolithic_scheme(scheme, integrator):
    with pytest.raises(SceneError, match=r"tools\[0\]\.force.*monolithic"):
        Simulation(press_column(scheme, integrator))


def test_block_amg_gmres_gives_the_direct_answer():
    """Above newton.direct_max_dofs the coupled system is solved by GMRES with the block
    lower-triangular AMG preconditioner: the same Newton answer as SuperLU."""
    out = {}
    for name, limit in (("direct", 10**9), ("gmres", 1)):
        scene = terzaghi_scene(scheme="monolithic", end=0.25, nz=6)
        scene["forming"] = {"integrator": "implicit"}
        scene["coupling"] = {"scheme": "monolithic", "newton": {"direct_max_dofs": limit}}
        sim = Simulation(scene)
        while not sim.done:
            sim.step()
        res = sim.finish()
        out[name] = (np.asarray(sim.registry.read("pressure")),
                     np.asarray(sim.registry.read("displacement")), res.summary["coupling"])
    (pd, ud, cd), (pg, ug, cg) = out["direct"], out["gmres"]
    print("GMRES iterations", cg.get("krylov_iterations"), "Newton", cg["iterations"],
          "vs", cd["iterations"])
    assert cg.get("krylov_iterations", 0) > 0 and "krylov_iterations" not in cd
    assert np.abs(pg - pd).max() < 1e-8 * np.abs(pd).max()
    assert np.abs(ug - ud).max() < 1e-8 * np.abs(ud).max()


@pytest.mark.slow
def test_the_stabilisation_changes_terzaghi_less_than_the_discretisation_error():
    """The pressure stabilisation is O(h²) consistent: on the Terzaghi column (nz = 10,
    Δt = 0.05 s) it moves the pressure by less than the unstabilised run's distance to
    the series. Measured: changes 0.81 / 0.35 % of p0 against errors 1.25 / 0.36 % at
    T_v = 0.05 / 0.2 — at T_v = 0.2 the change is as large as the discretisation error,
    not below it by a margin (docs/coupling.md)."""
    runs = {}
    for stab in (0.0, 1.0):
        scene = terzaghi_monolithic(2.0)
        scene["coupling"]["pressure_stabilisation"] = stab
        sim = Simulation(scene)
        col, _ = column_nodes(sim.mesh)
        snaps = {}
        while not sim.done:
            sim.step()
            T = round(sim.t / 10.0, 6)
            if T in (0.05, 0.2):
                snaps[T] = np.asarray(sim.registry.read("pressure"))[col] / P0
        runs[stab] = snaps
    plain = terzaghi_monolithic(2.0)
    plain["coupling"]["pressure_stabilisation"] = 0.0
    errors, _ = run_terzaghi(plain, tv=(0.05, 0.2))     # the unstabilised discretisation
    for T in (0.05, 0.2):
        change = float(np.max(np.abs(runs[1.0][T] - runs[0.0][T])))
        print(f"T_v = {T}: stabilisation changes p by {change:.4f} p0, error {errors[T][0]:.4f}")
        assert change < errors[T][0]
