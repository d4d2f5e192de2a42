"""The implicit quasi-static forming integrator (forming.integrator = "implicit").

Checked against the explicit integrator run quasi-statically on the same scene, against
exact references (the compaction law, the friction limit min(μ p, τ_max) A, the Terzaghi
series), and for its numerics: quadratic Newton convergence, AMG = direct, cut-back of
load steps, and the errors it reports.
"""

import numpy as np
import pytest
from forming_scenes import (
    AREA,
    BLOCK_E,
    BLOCK_H,
    ELASTIC,
    NO_OUTPUT,
    block,
    compaction_scene,
    forming,
    press_scene,
    run_compaction,
    run_steps,
)

from wcm_core import RunError, Simulation
from wcm_coupling.cases import column_nodes, ref, terzaghi_scene


def implicit(scene, **params):
    """The scene with the implicit integrator (no damping or mass scaling: quasi-static)."""
    scene = dict(scene)
    scene["forming"] = {"integrator": "implicit"}
    if params:
        scene["forming"]["implicit"] = params
    return scene


def elastic_block(elements=(3, 3), layers=3, nu=0.3, strain=0.15, steps=1, params=None):
    """A 10 × 10 × 2 mm Saint Venant–Kirchhoff block, bottom fixed, its top pushed down by
    ``strain`` × 2 mm (z only, prescribed displacement) over 1 s in ``steps`` coupling steps."""
    return implicit({
        "time": {"end": 1.0, "step": 1.0 / steps},
        "mesh": {"generator": "stack", "size": [10.0, 10.0], "elements": list(elements),
                 "plies": {"count": layers, "thickness": 2.0 / layers}},
        "materials": {"block": {"membrane": {"law": "linear-elastic", "youngs_modulus": 10.0,
                                             "poisson_ratio": nu}}},
        "boundary": [{"region": "bottom", "fix": True},
                     {"region": "top", "components": ["z"],
                      "displacement": [[0.0, [0.0, 0.0, 0.0]],
                                       [1.0, [0.0, 0.0, -2.0 * strain]]]}],
        "output": NO_OUTPUT,
    }, **(params or {}))


# -- 1. dry compaction -----------------------------------------------------------------

COMPACTION = {"law": "kit-exponential", "phi_ref": 0.12}
PHI0 = 0.42


def compaction_rows(scene):
    """(t, punch force, plate force, law p(φ) A) per coupling step, and the run result."""
    _, rows, _, res = run_compaction(COMPACTION, PHI0, 0.72, scene=scene)
    assert res.summary["status"] == "completed"
    return np.array([(r["t"], AREA * r["tool"], AREA * r["plate"], AREA * r["law"])
                     for r in rows]), res


@pytest.fixture(scope="module")
def compaction_runs():
    scene = compaction_scene(COMPACTION, phi0=PHI0, travel=0.72)
    return compaction_rows(scene), compaction_rows(implicit(scene))


@pytest.mark.slow
def test_dry_compaction_matches_explicit_and_the_law(compaction_runs):
    (ex_rows, ex_res), (im_rows, im_res) = compaction_runs
    np.testing.assert_allclose(ex_rows[:, 0], im_rows[:, 0])
    big = im_rows[:, 1] > 0.01 * im_rows[:, 1].max()
    assert big.sum() >= 15
    for rows in (ex_rows, im_rows):
        # punch and plate against the law p(φ) A at the stack's thickness
        for col in (1, 2):
            err = np.abs(rows[big, col] / rows[big, 3] - 1.0)
            assert err.max() < 5e-3, err.max()
    diff = np.abs(im_rows[big, 1] / ex_rows[big, 1] - 1.0)
    print(f"compaction: implicit vs explicit punch force, max {diff.max():.2e} relative; "
          f"end {im_rows[-1, 1]:.4f} N vs {ex_rows[-1, 1]:.4f} N")
    # measured 6.9e-3: the implicit contact takes the penalty of the step start for the
    # whole 0.05 s step, the explicit one updates it every ~1000 explicit steps (1.9e-3
    # when both lagged a coupling step; 1.5e-3 against the implicit at 0.0125 s)
    assert diff.max() < 1e-2
    assert im_rows[-1, 3] > 90.0               # reached the stiff end of the law (≈ 1 MPa)
    s = im_res.summary["submodels"]["forming"]
    assert s["integrator"] == "implicit"
    assert abs(s["energy_balance_error_relative"]) < 1e-6
    assert s["cutbacks"] == 0 and s["load_steps"] == len(im_rows)


# -- 2. friction block, pulled by a prescribed displacement ----------------------------

PRESS = 10.0           # N on the top face


def friction_scene(mu, tau_max, u_stick, integrator):
    """Block pressed by PRESS N onto a frictional plate (0–0.2 s), its top then moved in x
    to ``u_stick`` (0.4–1.0 s, stick), held (to 1.3 s), and moved to 0.1 mm (to 2 s,
    slip). Explicit: mass damping α = 50 1/s (the lag α m / k is < 1 % of the force)."""
    scene = {
        "time": {"end": 2.0, "step": 0.1},
        "mesh": block(n_through=1),
        "materials": {"block": ELASTIC},
        "tools": [{"name": "plate", "side": "bottom",
                   "friction": {"law": "coulomb", "coefficient": mu, "tau_max": tau_max}}],
        "boundary": [{"region": "top", "force": [[0.0, [0.0, 0.0, 0.0]],
                                                [0.2, [0.0, 0.0, -PRESS]]]},
                     {"region": "top", "components": ["x", "y"],
                      "displacement": [[0.0, [0.0, 0.0, 0.0]], [0.4, [0.0, 0.0, 0.0]],
                                       [1.0, [u_stick, 0.0, 0.0]],
                                       [1.3, [u_stick, 0.0, 0.0]],
                                       [2.0, [0.1, 0.0, 0.0]]]}],
        "forming": {"damping": 50.0},
        "output": NO_OUTPUT,
    }
    return implicit(scene) if integrator == "implicit" else scene


def friction_rows(scene):
    rows = []

    def record(sim):
        f = forming(sim)
        bottom = sim.mesh.node_sets["bottom"]
        rows.append((sim.t, f.diagnostics()["plate.force_x"],
                     float((f.x[bottom, 0] - f.X[bottom, 0]).mean())))

    sim, res = run_steps(scene, record)
    assert res.summary["status"] == "completed"
    return np.array(rows), forming(sim)


FRICTION_CASES = {
    "coulomb": (0.3, 1.0, 0.3 * PRESS),       # μ p A = 3 N < τ_max A = 100 N
    "tau_max": (0.3, 0.01, 0.01 * 100.0),     # τ_max A = 1 N < μ p A = 3 N
}


@pytest.fixture(scope="module", params=list(FRICTION_CASES))
def friction_runs(request):
    mu, tau_max, limit = FRICTION_CASES[request.param]
    u_stick = 0.01 * limit          # about 0.6 of the limit (tangential compliance)
    ex_rows, _ = friction_rows(friction_scene(mu, tau_max, u_stick, "explicit"))
    im_rows, f = friction_rows(friction_scene(mu, tau_max, u_stick, "implicit"))
    return request.param, mu, tau_max, limit, ex_rows, im_rows, f


def test_friction_stick_and_slip_match_explicit_and_the_limit(friction_runs):
    name, mu, tau_max, limit, ex_rows, im_rows, f = friction_runs
    t = im_rows[:, 0]
    fx_ex, fx_im = ex_rows[:, 1], im_rows[:, 1]
    # stick: pulling to u_stick and holding; the plate holds less than the limit
    stick = (t > 0.45) & (t < 1.35)
    assert np.all(np.abs(fx_im[stick]) < 0.8 * limit)
    assert np.abs(fx_im[np.isclose(t, 1.3)][0]) > 0.4 * limit
    err_stick = np.abs(fx_ex[stick] / fx_im[stick] - 1.0)
    # the bottom hardly moves while sticking (< 1e-3 mm; slipping moves it 1e-2 mm a step)
    assert np.all(np.abs(im_rows[stick, 2]) < 1e-3)
    # slip: the last steps slide at the limit min(μ p, τ_max) A
    slip = t > 1.75
    err_slip = np.abs(fx_ex[slip] / fx_im[slip] - 1.0)
    print(f"{name}: explicit vs implicit plate force_x, stick max {err_stick.max():.2e}, "
          f"slip max {err_slip.max():.2e} relative; slip force {fx_im[-1]:.6f} N "
          f"(limit {limit} N)")
    assert err_stick.max() < 0.01, err_stick
    assert err_slip.max() < 1e-6, err_slip     # measured 8e-8
    for fx in (fx_ex, fx_im):
        np.testing.assert_allclose(fx[slip], -limit, rtol=5e-3)
    for rows in (ex_rows, im_rows):
        assert np.all(np.diff(rows[slip, 2]) > 5e-3)      # sliding on
    # the implicit contact state at the end: every bottom node at the cone's surface
    shear = np.linalg.norm(f.registry.read("contact_shear"), axis=1)
    pres = f.registry.read("contact_pressure")
    bottom = f.mesh.node_sets["bottom"]
    np.testing.assert_allclose(shear[bottom], np.minimum(mu * pres[bottom], tau_max),
                               rtol=1e-6)
    assert pres[bottom].sum() * 25.0 == pytest.approx(PRESS, rel=1e-6)   # 4 × 25 mm²


# -- 3. Terzaghi consolidation ---------------------------------------------------------

TV = (0.05, 0.2)
P0 = 0.002


def terzaghi_profiles(scene):
    """{T_v: (p/p0 on the column, settlement/(p0 H/M))} at the sampled T_v."""
    sim = Simulation(scene)
    col, depth = column_nodes(sim.mesh)
    out = {}
    while not sim.done:
        sim.step()
        T = round(sim.t / 10.0, 6)           # T_v = c_v t / H², c_v = 10 mm²/s
        if T in TV:
            p = np.asarray(sim.registry.read("pressure"))[col] / P0
            s = -float(np.asarray(sim.registry.read("displacement"))[col[0], 2]) / (P0 * 10.0)
            out[T] = (p, s)
    res = sim.finish()
    assert res.summary["coupling"]["unconverged_steps"] == 0
    return out, depth, res


@pytest.fixture(scope="module")
def terzaghi_runs():
    scene = terzaghi_scene(end=2.0)
    return terzaghi_profiles(scene), terzaghi_profiles(implicit(scene))


@pytest.mark.slow
def test_terzaghi_implicit_matches_explicit_and_the_series(terzaghi_runs):
    (ex, depth, _), (im, _, im_res) = terzaghi_runs
    assert set(ex) == set(im) == set(TV)
    r = ref("terzaghi")
    profiles = {round(q["T_v"], 6): q for q in r["profiles"]}
    U = {round(u["T_v"], 6): u["U"] for u in r["U"]}
    for T in TV:
        pref = np.interp(depth, r["z_over_H"], profiles[T]["p_over_p0"])
        (p_e, s_e), (p_i, s_i) = ex[T], im[T]
        dp, ds = np.abs(p_i - p_e).max(), abs(s_i / s_e - 1.0)
        print(f"T_v = {T}: implicit vs explicit |Δp|/p0 = {dp:.2e}, settlement {ds:.2e}; "
              f"vs series |p − p_ref|/p0 = {np.abs(p_i - pref).max():.4f} (implicit), "
              f"{np.abs(p_e - pref).max():.4f} (explicit), settlement "
              f"{s_i / U[T] - 1:+.4f} / {s_e / U[T] - 1:+.4f}")
        assert dp < 5e-5 and ds < 5e-6          # measured 6e-6, 8e-7
        for p, s in ((p_e, s_e), (p_i, s_i)):
            assert np.abs(p - pref).max() < 0.02     # measured 0.0145 at T_v = 0.05
            assert abs(s / U[T] - 1.0) < 0.006       # measured 0.0024
        assert p_i.max() > 0.5                 # still consolidating: a real pressure
    assert im_res.summary["submodels"]["forming"]["integrator"] == "implicit"


# -- 4. quadratic convergence ----------------------------------------------------------

def test_newton_converges_quadratically():
    """20 % compression of an elastic block (ν = 0.3, bottom fixed: barrelling, large
    rotations at the edges) in one load step from the undeformed state."""
    sim = Simulation(elastic_block(strain=0.2, params={"rtol": 1e-14, "atol": 1e-11,
                                                       "max_iterations": 30}))
    sim.step()
    f = forming(sim)
    s = f.implicit.summary()
    assert s["load_steps"] == 1 and s["cutbacks"] == 0
    r = np.array(f.implicit.last_residuals)
    order = np.log(r[2:] / r[1:-1]) / np.log(r[1:-1] / r[:-2])
    print("residuals [N]:", " ".join(f"{v:.3e}" for v in r))
    print("orders:", " ".join(f"{v:.3f}" for v in order))
    # near the solution (r_{k-1} below 5 % of r_0) and above round-off (r_{k+1} above
    # 1e-12 r_0, about 1e4 machine epsilon of the force scale)
    use = (r[:-2] < 0.05 * r[0]) & (r[2:] > 1e-12 * r[0])
    assert use.sum() >= 2, r
    assert order[use].min() >= 1.8, order
    assert len(r) - 1 <= 8                              # Newton iterations
    assert r[-1] < 1e-11 and s["newton_iterations"] == len(r) - 1
    # the converged state: the top is where it was prescribed
    top = sim.mesh.node_sets["top"]
    np.testing.assert_allclose(f.x[top, 2] - f.X[top, 2], -0.4, atol=1e-12)


# -- 5. force-controlled tools ------------------------------------------------------------

def test_force_controlled_tool_settles_at_the_exact_stretch():
    """The tool's travel is an unknown of the Newton system (equilibrium (Σ f_contact)·n
    = F): the press starts touching the block without contact force and must find it.
    Exact: Saint Venant–Kirchhoff, ν = 0, uniaxial strain, F/A = E λ (1 − λ²)/2; the
    tool sits the penalty penetration (F/A) (H/4) / (penalty E λ²) deeper."""
    from scipy.optimize import brentq
    A_BLOCK, E_BLOCK, H_BLOCK = AREA, BLOCK_E, BLOCK_H

    sim, res = run_steps(press_scene("implicit"))
    f = forming(sim)
    lam = brentq(lambda lam: E_BLOCK * lam * (1 - lam**2) / 2 - 10.0 / A_BLOCK, 0.9, 1.0)
    u_block = H_BLOCK * (1 - lam)
    top = sim.mesh.node_sets["top"]
    u_top = -(f.x[top, 2] - f.X[top, 2]).mean()
    pen = 10.0 / A_BLOCK * (H_BLOCK / 4) / (10.0 * E_BLOCK * lam**2)
    d = f.diagnostics()
    print("top", u_top, "exact", u_block, "tool", d["press.displacement"], u_block + pen)
    # measured: 5e-12, 5e-12, 5e-13 and 5e-13 of the work
    assert u_top == pytest.approx(u_block, rel=3e-11)
    assert d["press.displacement"] == pytest.approx(u_block + pen, rel=3e-11)
    assert d["press.force_normal"] == pytest.approx(10.0, rel=3e-12)
    s = res.summary["submodels"]["forming"]
    # quasi-static: the press's work is the stored energy (no damping)
    assert abs(s["energy_balance_error"]) < 3e-12 * s["energies"]["external_work"]


# -- 6. AMG-GMRES = direct ----------------------------------------------------------------

def amg_scene(solver):
    """A 12 × 12 × 6 element block (3549 dofs), bottom fixed, pressed 0.1 mm by a punch."""
    return implicit({
        "time": {"end": 0.5, "step": 0.5},
        "mesh": {"generator": "stack", "size": [10.0, 10.0], "elements": [12, 12],
                 "plies": {"count": 6, "thickness": 2.0 / 6}},
        "materials": {"block": {"membrane": {"law": "linear-elastic", "youngs_modulus": 10.0,
                                             "poisson_ratio": 0.3}}},
        "tools": [{"name": "punch", "side": "top",
                   "displacement": [[0.0, [0.0, 0.0, 0.0]], [1.0, [0.0, 0.0, -0.2]]]}],
        "boundary": [{"region": "bottom", "fix": True}],
        "output": NO_OUTPUT,
    }, solver=solver)


def test_amg_solver_gives_the_direct_answer():
    out = {}
    for solver in ("direct", "amg"):
        sim, res = run_steps(amg_scene(solver))
        f = forming(sim)
        out[solver] = (f.x - f.X, res.summary["submodels"]["forming"],
                       f.diagnostics()["punch.force_normal"])
    (u_d, s_d, f_d), (u_a, s_a, f_a) = out["direct"], out["amg"]
    assert u_d.size >= 3000
    rel = np.abs(u_a - u_d).max() / np.abs(u_d).max()
    print(f"amg vs direct: {u_d.size} dofs, max |Δu|/max |u| = {rel:.2e}, krylov "
          f"iterations {s_a['krylov_iterations']} in {s_a['linear_solves']} solves")
    assert rel < 1e-11                         # measured 1.8e-13
    assert f_a == pytest.approx(f_d, rel=1e-12) and f_d > 1.0   # measured 1e-14
    assert s_a["krylov_iterations"] > 0 and s_d["krylov_iterations"] == 0
    assert s_a["linear_solves"] > 0


# -- 7. adaptive load steps -----------------------------------------------------------------

def test_failed_load_step_is_cut_back_to_the_same_answer():
    sim, res = run_steps(elastic_block(steps=1, params={"max_iterations": 2}))
    f = forming(sim)
    d, s = f.diagnostics(), res.summary["submodels"]["forming"]
    assert d["cutbacks"] > 0 and s["cutbacks"] == d["cutbacks"]
    assert d["load_steps"] > 1 and s["max_iterations"] <= 2
    u_cut = f.x - f.X
    sim, res = run_steps(elastic_block(steps=10))
    f = forming(sim)
    assert res.summary["submodels"]["forming"]["cutbacks"] == 0
    u_ref = f.x - f.X
    rel = np.abs(u_cut - u_ref).max() / np.abs(u_ref).max()
    print(f"cut-back: {int(d['cutbacks'])} cut-backs, {int(d['load_steps'])} load steps, "
          f"max |Δu|/max |u| against 10 steps = {rel:.2e}")
    assert rel < 2e-8                          # measured 3.7e-9


def test_newton_failure_below_step_min_is_reported():
    scene = elastic_block(steps=1, params={"max_iterations": 2, "step": {"min": 0.5}})
    with pytest.raises(RunError, match=r"Newton did not converge.*step\.min = 0\.5.*"
                                       r"last residual norms \[N\]: \d") as err:
        run_steps(scene)
    res = err.value.diagnostic["residuals"]
    assert len(res) == 3 and res[-1] > 0          # start + max_iterations
    assert str(err.value).endswith(f"{res[-1]:.3e}")


def test_krylov_failure_names_forming_and_the_remedy():
    """An AMG-Krylov solve that cannot reach its tolerance stops the run with one error
    that names the submodel and the key to change (the shared wcm_core.linalg solver)."""
    scene = elastic_block(params={"solver": "amg", "krylov_rtol": 1e-18})
    with pytest.raises(RunError, match=r"^forming \(implicit\): .*AMG-Krylov solve stopped.*"
                                       r"try forming\.implicit\.solver = \"direct\"$"):
        run_steps(scene)
