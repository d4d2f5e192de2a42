"""The superficial resin film ([flow.film], wcm_flow/film*.py) against closed forms.

- Squeeze film between parallel plates (Stefan): a disc of radius R, film thickness h
  closing at ḣ < 0, Reynolds (h³/(12μ)) ∇²p = ḣ, p(R) = 0:
  p = 3μ(−ḣ)(R² − r²)/h³ and F = ∫ p da = 3πμR⁴(−ḣ)/(2h³).
- The same on a square plate a × a through the whole flow submodel (film on the top face
  of a rigid, nearly impermeable stack): F = (−ḣ) 12μ/h³ ∫u, ∇²u = −1, u = 0 on the
  edges, ∫u = Σ_{m,n odd} 64 a²/(π⁶ m² n² (m² + n²)/a²).
- Leak-off into a rigid porous layer (docs/flow.md "Superficial resin film"): a film of
  constant thickness h over a layer of thickness d, permeable through the thickness only
  (K3), drained at its bottom; inlet p0 at x = 0, closed at x = L. Steady:
  (h³/(12μ)) p'' = (K3/(μ d)) p, so p = p0 cosh(λ(L − x))/cosh(λL), λ² = 12 K3/(h³ d),
  and the inflow per unit width is (h³/(12μ)) p0 λ tanh(λL).
- Resin conservation with a moving film front: a pool squeezed by a closing gap spreads
  and leaks into a dry stack; the balance holds to 1e-10.
"""

import numpy as np
import pytest
import scipy.sparse.linalg as sla

import wcm_core
from wcm_core.errors import SceneError
from wcm_core.mesh import stack_mesh
from wcm_flow.film import FilmOperator

MU = 1e-7


def disc_quads(radius, n):
    """Quads of a disc: the square [-1, 1]² of n × n cells mapped onto it elliptically."""
    u = np.linspace(-1.0, 1.0, n + 1)
    U, V = np.meshgrid(u, u, indexing="ij")
    x = radius * U * np.sqrt(1 - V**2 / 2)
    y = radius * V * np.sqrt(1 - U**2 / 2)
    pts = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    quads = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]],
                     axis=-1).reshape(-1, 4)
    edge = np.zeros((n + 1, n + 1), dtype=bool)
    edge[0] = edge[-1] = edge[:, 0] = edge[:, -1] = True
    return pts, quads, edge.ravel()


def stefan(n, radius=20.0, h=0.1, hdot=-0.01, tilt=None):
    """Discrete squeeze film on the disc: (pressure error / max p, F / F_exact − 1)."""
    pts, quads, edge = disc_quads(radius, n)
    if tilt is not None:   # the same disc in a tilted plane: the operator is geometric
        pts = pts @ tilt.T
    op = FilmOperator(quads, len(pts))
    hh = np.full(len(pts), h)
    C = op.matrix(pts, hh, MU).tocsr()
    _, area = op.nodal_integrals(pts, hh)
    free = ~edge
    p = np.zeros(len(pts))
    p[free] = sla.spsolve(C[free][:, free].tocsc(), -hdot * area[free])
    r2 = np.sum(pts**2, axis=1)
    exact = 3 * MU * (-hdot) * (radius**2 - r2) / h**3
    force = 3 * np.pi * MU * radius**4 * (-hdot) / (2 * h**3)
    return np.abs(p - exact).max() / exact.max(), area @ p / force - 1.0


def test_stefan_disc_pressure_and_force_converge():
    ns = (8, 16, 32)
    errs = [stefan(n) for n in ns]
    # default resolution (16 cells across): force within 1 % (measured -0.93 %), nodal
    # parabola within 2e-4 of its peak (measured 1.2e-4)
    assert abs(errs[1][1]) < 0.01
    assert errs[1][0] < 2e-4
    orders = [np.log2(errs[i][1] / errs[i + 1][1]) for i in range(2)]
    assert all(1.9 < o < 2.1 for o in orders), orders   # measured 1.97, 1.99
    assert errs[2][0] < errs[1][0] < errs[0][0]
    # the film follows the stack surface wherever it lies in space
    c, s = np.cos(0.7), np.sin(0.7)
    tilt = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ np.array([[c, -s, 0], [s, c, 0],
                                                                     [0, 0, 1]])
    assert stefan(16, tilt=tilt) == pytest.approx(errs[1], rel=1e-9, abs=1e-12)


def square_force_integral(a, terms=401):
    """∫u over the square a × a for ∇²u = −1, u = 0 on the edges (double sine series)."""
    m = np.arange(1, terms + 1, 2, dtype=float)
    M, N = np.meshgrid(m, m, indexing="ij")
    return float(np.sum(64 * a**2 / (np.pi**6 * M**2 * N**2 * (M**2 + N**2) / a**2)))


def rigid_stack_scene(film, flow=None, end=1.0, step=0.1):
    return {
        "time": {"end": end, "step": step},
        "preform": {"fiber_volume_content": 0.5},
        "flow": {"viscosity": MU, "solver": {"kind": "direct"}, "film": film,
                 **(flow or {})},
        "output": {"vtu": False, "plots": False},
    }


def square_squeeze(n, a=20.0):
    """Film force / closed form at the end of a squeeze with h = 0.2 − 0.05 t mm."""
    sc = rigid_stack_scene({"gap": [[0.0, 0.2], [2.0, 0.1]]},
                           {"permeability": {"law": "constant", "K1": 1e-14},
                            "initial_fill": ["all"],
                            "vents": ["left", "right", "front", "back"]})
    sim = wcm_core.Simulation(sc, mesh=stack_mesh((a, a), (n, n), [0.5]))
    sim.run()
    flow = next(s for s in sim.submodels if s.section == "flow")
    h = 0.2 - 0.05 * sim.t
    exact = 0.05 * 12 * MU / h**3 * square_force_integral(a)
    d = flow.diagnostics()
    assert abs(d["balance_error"]) < 1e-12
    return d["film.force"] / exact - 1.0


def test_square_squeeze_film_through_the_flow():
    e10, e20 = square_squeeze(10), square_squeeze(20)
    assert abs(e20) < 0.01
    assert 1.8 < np.log2(e10 / e20) < 2.2, (e10, e20)


def leak_off(nx, L=20.0, d=1.0, h=0.05, lam=0.125, p0=0.1):
    """Steady film over a layer drained at its bottom: (max |p − exact| / p0, Q/Q_exact − 1)."""
    k3 = lam**2 * h**3 * d / 12.0
    mesh = stack_mesh((L, 1.0), (nx, 1), [d], elements_through=2)
    x = mesh.points
    top = np.isclose(x[:, 2], d)
    mesh.add_node_set("edge", np.flatnonzero(top & np.isclose(x[:, 0], 0.0)))
    sc = rigid_stack_scene({"gap": h},
                           {"permeability": {"law": "constant", "K1": 1e-14, "K3": k3},
                            "initial_fill": ["all"], "vents": ["bottom"],
                            "inlets": [{"region": "edge", "pressure": p0}]},
                           end=1.0, step=1.0)
    sim = wcm_core.Simulation(sc, mesh=mesh)
    sim.run()
    p = np.asarray(sim.registry.read("pressure"))
    exact = p0 * np.cosh(lam * (L - x[top, 0])) / np.cosh(lam * L)
    q_exact = h**3 / (12 * MU) * p0 * lam * np.tanh(lam * L) * 1.0
    q = float(sim.registry.read("resin_volume_injected")) / sim.t
    flow = next(s for s in sim.submodels if s.section == "flow")
    assert abs(flow.resin.balance_error()) < 1e-12
    return np.abs(p[top] - exact).max() / p0, q / q_exact - 1.0


def test_leak_off_into_a_porous_layer_against_the_1d_solution():
    (e20, q20), (e40, q40) = leak_off(20), leak_off(40)
    assert e40 < 2e-4 and abs(q40) < 5e-4, (e40, q40)   # measured 7.1e-5, 1.7e-4
    assert 1.8 < np.log2(e20 / e40) < 2.2, (e20, e40)
    assert 1.8 < np.log2(abs(q20 / q40)) < 2.2, (q20, q40)


def pool_scene(film=None, end=2.0):
    film = {"gap": [[0.0, 1.5], [2.0, 0.05]],
            "pools": [{"centre": [20.0, 20.0, 0.0], "radius": 6.0, "volume": 150.0}],
            **(film or {})}
    sc = rigid_stack_scene(film, {"permeability": {"law": "constant", "K1": 1e-5, "K3": 1e-6},
                                  "vents": ["left", "right", "front", "back"]},
                           end=end, step=0.1)
    sc["mesh"] = {"size": [40.0, 40.0], "elements": [20, 20],
                  "plies": {"count": 2, "thickness": 0.5}}
    return sc


def test_resin_conserved_across_film_and_stack_with_a_moving_front():
    sim = wcm_core.Simulation(pool_scene())
    flow = next(s for s in sim.submodels if s.section == "flow")
    top = np.zeros(sim.mesh.n_nodes, dtype=bool)
    top[flow.film.nodes] = True
    fronts, worst = [], 0.0
    while not sim.done:
        sim.step()
        d = flow.diagnostics()
        worst = max(worst, abs(d["balance_error"]))
        fronts.append(d["film.front0"])
        part = flow.resin.total() + flow.resin.vented
        assert part == pytest.approx(150.0, rel=1e-12)
    assert worst < 1e-10
    assert flow.resin.initial == pytest.approx(150.0, rel=1e-14)
    assert fronts[-1] > 2.0 * fronts[0]           # the film spread (6 -> 14 mm) ...
    assert np.all(np.diff(fronts) >= 0)
    below = flow.resin.volume[~top].sum()
    assert below > 1.0                                     # ... and leaked into the stack
    assert flow.diagnostics()["film.pressure_max"] > 0


def test_film_geometry_jacobian_against_central_differences():
    """The film's part of ∂(A p + s − b)/∂x (thickness through the gap, and the metric of
    the moving surface: the nodes move in plane too) is exact."""
    sc = rigid_stack_scene({"gap": [[0.0, 0.3], [1.0, 0.2]]},
                           {"permeability": {"law": "constant", "K1": 1e-6},
                            "initial_fill": ["all"], "vents": ["left"]}, step=0.1)
    sc["motion"] = {"closing_velocity": 0.05}
    sim = wcm_core.Simulation(sc, mesh=stack_mesh((4.0, 3.0), (4, 3), [0.5, 0.5]))
    sim.step()
    flow = next(s for s in sim.submodels if s.section == "flow")
    reg = sim.registry
    x0 = np.array(reg.read("coordinates"))
    rng = np.random.default_rng(3)
    p = rng.uniform(0.0, 1e-3, sim.mesh.n_nodes)
    t, dt = sim.t, 0.1

    def residual(x):
        reg.write("coordinates", x)
        A, b, _, _, s = flow.saturated_system(t, dt)
        return A @ p - b + flow.film.volume / dt     # the film's part of s only

    residual(x0)
    H = flow.geometry_jacobian(t, dt, p)
    for moved in ((2,), (0, 1), (0, 1, 2)):       # normal, in-plane, both
        dx = np.zeros_like(x0)
        dx[:, moved] = rng.normal(size=(len(x0), len(moved))) * 1e-6
        fd = (residual(x0 + dx) - residual(x0 - dx)) / 2.0
        assert np.abs(H @ dx.ravel() - fd).max() < 1e-6 * np.abs(fd).max(), moved
    reg.write("coordinates", x0)


def test_a_scene_without_film_has_no_film_fields_or_columns():
    sc = pool_scene()
    sc["flow"].pop("film")
    sim = wcm_core.Simulation(sc)
    sim.step()
    flow = next(s for s in sim.submodels if s.section == "flow")
    assert flow.film is None
    assert not sim.registry.has("film_thickness")
    assert not any(k.startswith("film.") for k in flow.diagnostics())


@pytest.mark.parametrize("film, key, words", [
    ({"tool": "punch"}, "flow.film", "exactly one of 'tool'"),
    ({"gap": None}, "flow.film", "exactly one of 'tool'"),
    ({"gap": None, "tool": "lid"}, "flow.film.tool", "no tool named 'lid'"),
    ({"pools": [{"centre": [20.0, 20.0, 0.0], "radius": 6.0, "volume": 1e4}]},
     "flow.film.pools[0].volume", "do not fit under the tool"),
    ({"pools": [{"centre": [80.0, 80.0, 0.0], "radius": 6.0, "volume": 1.0}]},
     "flow.film.pools[0]", "holds no film node"),
    ({"pools": [{"centre": [20.0, 20.0, 0.0], "volume": 1.0}]},
     "flow.film.pools[0]", "exactly one of 'radius'"),
])
def test_bad_film_input_names_the_key(film, key, words):
    sc = pool_scene(film)
    if film.get("tool") and "gap" not in film:
        sc["flow"]["film"]["gap"] = [[0.0, 1.5], [2.0, 0.05]]
    if film.get("gap", 0) is None:
        sc["flow"]["film"].pop("gap")
    with pytest.raises(SceneError) as err:
        wcm_core.Simulation(sc)
    assert any(p == key and words in m for p, m in err.value.problems), err.value.problems


def test_volume_rate_source_is_refused_with_a_film():
    sc = pool_scene()
    sc["flow"]["source"] = "volume_rate"
    with pytest.raises(SceneError, match="flow.film needs source"):
        wcm_core.Simulation(sc)


def test_film_thickness_is_a_c1_maximum_with_the_roughness():
    from wcm_flow.film_gap import film_thickness, film_thickness_slope
    hm = 0.005
    g = np.linspace(-0.01, 0.02, 3001)
    h = film_thickness(g, hm)
    assert np.all(h >= hm) and np.array_equal(h[g >= 1.5 * hm], g[g >= 1.5 * hm])
    assert np.all(h[g <= 0.5 * hm] == hm) and np.all(h - np.maximum(g, hm) < 0.13 * hm)
    e = 1e-9
    fd = (film_thickness(g + e, hm) - film_thickness(g - e, hm)) / (2 * e)
    assert np.abs(fd - film_thickness_slope(g, hm)).max() < 1e-5


def test_film_shear_poiseuille_and_couette_parts():
    """τ on the stack = −(h/2)∇p (leak-off solution) + μ U_t/h (a sliding plane tool)."""
    L, h, lam, p0, nx = 20.0, 0.05, 0.125, 0.1, 40
    mesh = stack_mesh((L, 1.0), (nx, 1), [1.0], elements_through=2)
    x = mesh.points
    top = np.isclose(x[:, 2], 1.0)
    mesh.add_node_set("edge", np.flatnonzero(top & np.isclose(x[:, 0], 0.0)))
    sc = rigid_stack_scene({"gap": h}, {"permeability": {"law": "constant", "K1": 1e-14,
                                                         "K3": lam**2 * h**3 / 12.0},
                                        "initial_fill": ["all"], "vents": ["bottom"],
                                        "inlets": [{"region": "edge", "pressure": p0}]},
                           step=1.0)
    sim = wcm_core.Simulation(sc, mesh=mesh)
    sim.run()
    tau = np.asarray(sim.registry.read("film_shear"))
    inner = top & (x[:, 0] > 1.0) & (x[:, 0] < L - 1.0)
    dp = -p0 * lam * np.sinh(lam * (L - x[inner, 0])) / np.cosh(lam * L)
    exact = -0.5 * h * dp
    err = np.abs(tau[inner, 0] - exact).max() / np.abs(exact).max()
    assert err < 2e-3, err     # measured 8.0e-4 (nodal average of the quads' gradients)
    assert np.abs(tau[inner, 1:]).max() < 1e-12 * np.abs(exact).max()
    assert np.all(tau[~top] == 0.0)
    # Couette: a plane 0.1 mm above the top sliding at 2 mm/s along x, no pressure
    from wcm_flow.assembly import Assembled, DarcyPattern
    from wcm_flow.film_model import FilmModel
    tool = {"name": "lid", "side": "top", "region": None, "point": [0.0, 0.0, 1.1],
            "normal": [0.0, 0.0, -1.0], "velocity": [2.0, 0.0, -0.05],
            "displacement": None, "force": None}
    pattern = DarcyPattern(mesh.cells, mesh.n_nodes)
    film = FilmModel({"region": "top", "tool": "lid", "gap": None, "min_thickness": 5e-3,
                      "pools": []}, {"tools": [tool]}, mesh, pattern, MU)
    film.augment(Assembled(np.zeros(len(pattern.indices)), None, None,
                           np.zeros(mesh.n_nodes)), x, 0.0)
    tau = film.shear(x, np.zeros(mesh.n_nodes), 0.0, np.ones(mesh.n_nodes))
    assert np.allclose(tau[top], [MU * 2.0 / 0.1, 0.0, 0.0], rtol=1e-12, atol=1e-20)
