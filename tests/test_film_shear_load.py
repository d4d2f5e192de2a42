"""The film's wall shear as a tangential load of the forming (``film_shear_force``).

A film of constant thickness h over a porous layer on an elastic stack pinned at its
bottom, permeable through its thickness only and drained at the bottom, inlet p0 at
x = 0 (the leak-off case of docs/flow.md): p = p0 cosh(λ(L − x))/cosh(λL) in the film,
so the wall shear is τ_x = −(h/2) p′ and its integral over the film is exactly
∫ τ_x da = (h/2) W (p(0) − p(L)) = (h/2) W p0 (1 − 1/cosh λL). The load the skeleton
receives from the coupling (``external_force`` minus the pressure's own nodal force)
must be that integral, in the strong scheme of the step's converged state, in the
monolithic scheme of the step start (the load is lagged by one step there); with
``shear_load = false`` it is absent and the top of the stack moves back.
"""

import functools

import numpy as np
import pytest

import wcm_core
from wcm_core.mesh import stack_mesh

MU, L, D, H, LAM, P0, NX = 1e-7, 20.0, 1.0, 0.05, 0.125, 0.1, 20
E = 5000.0     # MPa: stiff, so the film thickness stays h (the pressure compacts by 2e-5 h)


def scene(scheme, shear_load=True):
    k3 = LAM**2 * H**3 * D / 12.0
    coupling = {"scheme": scheme}
    if scheme == "strong":
        coupling["subiterations"] = {"rtol": 1e-10, "max": 40}
    return {
        "time": {"end": 1.5, "step": 0.5},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"stack": {"membrane": {"law": "linear-elastic", "youngs_modulus": E,
                                             "poisson_ratio": 0.0}}},
        "boundary": [{"region": "bottom", "pin": ["x", "y", "z"]},
                     {"region": "front", "pin": ["y"]}, {"region": "back", "pin": ["y"]}],
        "forming": {"integrator": "implicit"},
        "flow": {"viscosity": MU, "solver": {"kind": "direct"},
                 "permeability": {"law": "constant", "K1": 1e-14, "K3": k3},
                 "initial_fill": ["all"], "vents": ["bottom"],
                 "inlets": [{"region": "edge", "pressure": P0}],
                 "film": {"gap": H, "shear_load": shear_load}},
        "coupling": coupling,
        "output": {"vtu": False, "plots": False},
    }


def nodal_area(mesh, x):
    """Nodal areas of the film (the top faces) on the geometry x, independently."""
    area = np.zeros(mesh.n_nodes)
    for f in mesh.region_faces("top"):
        q = x[f]
        area[f] += 0.5 * np.linalg.norm(np.cross(q[2] - q[0], q[3] - q[1])) / 4
    return area


@functools.cache
def run(scheme, shear_load=True):
    mesh = stack_mesh((L, 1.0), (NX, 1), [D], elements_through=2)
    x0 = mesh.points.copy()
    top = np.isclose(x0[:, 2], D)
    mesh.add_node_set("edge", np.flatnonzero(top & np.isclose(x0[:, 0], 0.0)))
    sim = wcm_core.Simulation(scene(scheme, shear_load), mesh=mesh)
    reg = sim.registry
    loads, tau_da = [], []
    while not sim.done:
        sim.step()
        xc = np.asarray(reg.read("coordinates"))
        p = np.asarray(reg.read("pressure"))
        loads.append(np.asarray(reg.read("external_force")) - sim.scheme.fluid_force(p, xc))
        tau = np.asarray(reg.read("film_shear"))
        tau_da.append((tau * nodal_area(mesh, xc)[:, None]).sum(axis=0))
    sim.close()
    return {"loads": loads, "tau_da": tau_da, "top": top, "x": xc, "x0": x0}


@pytest.mark.parametrize("scheme", ["monolithic", "strong"])
def test_forming_receives_the_integrated_film_shear(scheme):
    r = run(scheme)
    total = r["loads"][-1].sum(axis=0)
    # the load the skeleton gets is ∫ τ da of the film, to round-off: the converged
    # state's (strong), the step start's (monolithic, lagged)
    ref = r["tau_da"][-1] if scheme == "strong" else r["tau_da"][-2]
    assert ref[0] > 0
    assert abs(total[0] - ref[0]) < 1e-10 * ref[0], (total, ref)
    # only on the film's nodes (strong: the pressure force of the relaxed iterate is
    # recomputed here from the converged p, apart by the sub-iterations' rtol 1e-10 of p A)
    tol = 1e-12 if scheme == "monolithic" else 1e-8
    assert np.abs(r["loads"][-1][~r["top"]]).max() < tol * ref[0]
    # against the leak-off solution: (h/2) W (p0 − p(L)), W = 1 mm
    exact = 0.5 * H * P0 * (1.0 - 1.0 / np.cosh(LAM * L))
    err = abs(total[0] / exact - 1.0)
    print(f"{scheme}: Σ F_x = {total[0]:.6e} N, ∫τ da = {ref[0]:.6e}, exact {exact:.6e} "
          f"({err:.2e})")
    assert err < 3e-3, err      # the film's p on 20 elements along x (Δx² error ~1e-3)


def test_shear_load_moves_the_top_downstream_and_can_be_switched_off():
    on, off = run("monolithic"), run("monolithic", shear_load=False)
    assert np.abs(off["loads"][-1]).max() < 1e-12
    top = on["top"]
    ux_on = (on["x"] - on["x0"])[top, 0]
    ux_off = (off["x"] - off["x0"])[top, 0]
    # the film drags the top along the flow (+x): a layer pinned at its bottom under the
    # mean shear τ̄ = ∫τ da / L shears by about τ̄ D / G, G = E/2 (ν = 0)
    du = ux_on.mean() - ux_off.mean()
    simple = on["tau_da"][-2][0] / L * D / (E / 2)
    print(f"mean top displacement from the shear {du:.3e} mm, simple shear {simple:.3e} mm")
    assert 0.5 * simple < du < 1.5 * simple, (du, simple)
