"""Mandel's problem: a saturated plane-strain specimen squeezed by rigid plates (monolithic).

A 2a × 2b specimen (quarter modelled: a = b = 1 mm, 0.1 mm deep in y, plane strain),
linear elastic skeleton (E = 1 MPa, ν = 0), incompressible constituents, k = 1e-6 mm²,
μ = 1e-7 MPa·s (c = k M/μ = 10 mm²/s), drained at the free sides x = ±a, loaded at
t = 0 through rigid, frictionless, impermeable plates with the stress σ = 2e-3 MPa
(force-controlled plate). The exact pore pressure (Mandel 1953; in the form of Cheng and
Detournay 1988, "A direct boundary element method for plane strain poroelasticity", with
B = 1, ν_u = 1/2):

    p(x, t) = (2F B (1 + ν_u) / (3a)) Σ_n  sin α_n / (α_n − sin α_n cos α_n)
              · (cos(α_n x/a) − cos α_n) · exp(−α_n² c t / a²),   F = σ a,

with tan α_n = (1 − ν)/(ν_u − ν) α_n. At the centre it first rises above its undrained
value p0 = σ/2 (the Mandel–Cryer effect) before it decays.
"""

import numpy as np
import pytest

from wcm_core import Simulation
from wcm_core.study_exact import mandel_pressure, mandel_roots

A, B, LY, E, K, MU, SIG = 1.0, 1.0, 0.1, 1.0, 1e-6, 1e-7, 2e-3
P0 = SIG / 2
CV = K / MU * E          # ν = 0: the oedometric modulus is E
_roots = mandel_roots    # the first n roots of tan α = ratio α (ratio 2 for ν = 0)
ALPHA = _roots()


def exact(x, t, alpha=ALPHA):
    """The series of wcm_core.study_exact (also the `wcm study` reference "mandel")."""
    return mandel_pressure(x, t, A, CV, SIG, 0.0, alpha)


def mandel(dt=0.005, stabilisation=1.0, nx=20, nz=10):
    return {
        "scene": {"name": "mandel"},
        "time": {"end": 0.05, "step": dt},
        "mesh": {"size": [A, LY], "elements": [nx, 1], "plies": {"count": nz,
                                                             "thickness": B / nz}},
        "preform": {"fiber_volume_content": 0.5},
        "materials": {"m": {"membrane": {"law": "linear-elastic", "youngs_modulus": E,
                                         "poisson_ratio": 0.0}}},
        "boundary": [{"region": "left", "pin": ["x"]}, {"region": "front", "pin": ["y"]},
                     {"region": "back", "pin": ["y"]}, {"region": "bottom", "pin": ["z"]}],
        # the plate's force F·LY ramped in within 1 µs (the load step of the problem)
        "tools": [{"name": "plate", "side": "top", "mass": 1e-6,
                   "force": [[0.0, 0.0], [1e-6, SIG * A * LY]]}],
        # a stiff penalty: with the default 10 the plate's compliance floors the error
        "forming": {"integrator": "implicit", "contact": {"penalty": 1000.0}},
        "flow": {"viscosity": MU, "permeability": {"law": "constant", "K1": K},
                 "vents": ["right"], "initial_fill": ["all"], "solver": {"kind": "direct"}},
        "coupling": {"scheme": "monolithic", "pressure_stabilisation": stabilisation},
        "output": {"vtu": False, "plots": False},
    }


def run(scene, times=(0.01, 0.03, 0.05)):
    """Pressure/p0 along the bottom line (x from 0 to a) and the exact one, per time."""
    sim = Simulation(scene)
    pts = sim.mesh.points
    line = np.flatnonzero((np.abs(pts[:, 1]) < 1e-12) & (np.abs(pts[:, 2]) < 1e-12))
    line = line[np.argsort(pts[line, 0])]
    out = {}
    while not sim.done:
        sim.step()
        for T in times:
            if abs(sim.t - T) < 1e-9:
                out[T] = (np.asarray(sim.registry.read("pressure"))[line] / P0,
                          exact(pts[line, 0], T) / P0)
    return out


def test_the_series_is_converged_and_starts_at_the_undrained_pressure():
    """200 terms are converged from t = 1e-5 s on (400 give the same to 1e-12); the
    pressure starts at p0 = σ/2 and the Mandel–Cryer rise grows like √t (1e-7 s: 5.6e-4
    above p0 with 4000 terms)."""
    x = np.array([0.0, 0.5, 0.9])
    assert np.allclose(exact(x, 1e-5), exact(x, 1e-5, _roots(400)), rtol=0, atol=1e-12 * P0)
    assert exact(x, 1e-7, _roots(4000)) / P0 == pytest.approx([1.0, 1.0, 1.0], abs=1e-3)
    assert ALPHA[0] == pytest.approx(1.16556, abs=1e-5)


@pytest.mark.slow
def test_mandel_pressure_the_cryer_effect_and_the_stabilisation():
    base = run(mandel())
    err = {T: float(np.abs(p - e).max()) for T, (p, e) in base.items()}
    print("errors / p0", err)
    # the Mandel–Cryer effect: the centre pressure rises above p0 (exact 1.152, 1.115)
    assert base[0.01][0][0] > 1.08 and base[0.01][1][0] > 1.15
    # measured 0.060 / 0.014 / 0.018 (first order in Δt; the first step's error dominates)
    for T, bound in ((0.01, 0.08), (0.03, 0.02), (0.05, 0.025)):
        assert err[T] < bound, (T, err[T])
    half = run(mandel(dt=0.0025))
    for T in base:
        ratio = float(np.abs(half[T][0] - half[T][1]).max()) / err[T]
        print("T", T, "error ratio at Δt/2", ratio)      # measured 0.52 / 0.58 / 0.59
        assert ratio < 0.65
    # the stabilisation moves p by far less than the discretisation error (measured
    # 0.10 / 0.07 / 0.02 % of p0 against 6.0 / 1.4 / 1.8 %)
    plain = run(mandel(stabilisation=0.0))
    for T in base:
        change = float(np.abs(base[T][0] - plain[T][0]).max())
        print("T", T, "stabilisation changes p by", change)
        assert change < 0.1 * err[T]
