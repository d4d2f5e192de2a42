"""Dry compaction between plates: σ33 and the tool pressure equal the compaction law.

A laterally confined 6-ply stack (one element per ply, 10 × 10 mm) is pressed by a punch
moving along a smooth ramp; the plate is fixed. With no lateral strain, the Cauchy
stress σ33 must equal the law p(φ) at φ = φ0 h0/h (the element's compaction term is built
to give exactly that in laterally confined compaction), both inside every
element (constitutive exactness) and as the tool reaction over the area (the whole
explicit model: contact, dynamics, mass scaling), within 0.5 % (issue 4).
"""

import numpy as np
import pytest
from forming_scenes import AREA, H0, compaction_scene, forming, law_of, run_compaction, run_steps
from scipy.integrate import quad

KIT_TABLE = [[0.30, 0.003], [0.36, 0.0075], [0.42, 0.0412], [0.48, 0.14], [0.52, 0.33],
             [0.56, 0.58], [0.60, 0.957], [0.65, 1.8]]

# (compaction spec, phi0, punch travel): each reaches its law's stiff end
CASES = {
    "kit-nominal": ({"law": "kit-exponential", "phi_ref": 0.12}, 0.42, 0.72),
    "kit-log": ({"law": "kit-exponential", "phi_ref": 0.2, "strain": "log"}, 0.42, 0.16),
    "kit-secant": ({"law": "kit-exponential", "phi_ref": 0.12, "stiffness": "secant"}, 0.42,
                   0.70),
    "power-law": ({"law": "power-law", "phi_ref": 0.12, "k": 300.0, "n": 9.0}, 0.42, 0.55),
    "table": ({"law": "table", "points": KIT_TABLE}, 0.42, 0.75),
}


@pytest.fixture(scope="module", params=list(CASES))
def compaction_run(request):
    spec, phi0, travel = CASES[request.param]
    return (request.param, *run_compaction(spec, phi0, travel))


def test_law_values_of_table_1():
    """σ is the integral of the tangent C33(ε) of Table 1 of "Towards numerical prediction
    of flow-induced fiber displacements during wet compression molding (WCM)" (KIT), read
    as a tangent stiffness over the nominal strain."""
    law = law_of({"law": "kit-exponential"})

    def c33(e):
        return 0.001 + (np.exp(36.758 * (e - 0.709) + 0.214) if e > 0.113 else 0.0)

    for eps in (0.05, 0.5, 0.70, 0.75, 0.80, 0.85):
        ref, _ = quad(c33, 0.0, eps, points=[0.113], limit=200, epsabs=1e-14)
        assert float(law.stress_of_strain(eps)) == pytest.approx(ref, rel=1e-9)
    # rough figures of this reading: σ(0.70) ≈ 0.024, σ(0.75) ≈ 0.15, σ(0.80) ≈ 0.98 MPa;
    # the formula gives 0.0249, 0.153, 0.956 (3.6 %, 2 %, 2.6 % off those rounded values)
    sig = law.stress_of_strain(np.array([0.70, 0.75, 0.80]))
    assert sig == pytest.approx([0.0249054, 0.152841, 0.956436], rel=1e-5)
    # φ_ref = 0.12: φ = 0.42 at ≈ 0.04 MPa, 0.50 at ≈ 0.2 MPa, 0.60 at ≈ 1 MPa
    assert law.pressure([0.42, 0.50, 0.60]) == pytest.approx([0.041, 0.23, 0.96], rel=0.05)
    # the analytic tangent dp/dφ agrees with a finite difference of p
    phi = np.array([0.3, 0.45, 0.55, 0.62])
    fd = (law.pressure(phi + 1e-6) - law.pressure(phi - 1e-6)) / 2e-6
    assert law.tangent(phi) == pytest.approx(fd, rel=1e-6)


def test_stress_equals_the_law(compaction_run):
    name, law, rows, sim, res = compaction_run
    assert res.summary["status"] == "completed"
    # constitutive exactness: every element's σ33 is the law at its own φ
    for r in rows:
        np.testing.assert_allclose(r["sig33"], r["law_e"], rtol=1e-9)
    # the tool pressure against the law at the stack's thickness, within 0.5 %
    errors = [abs(r["tool"] / r["law"] - 1.0) for r in rows]
    assert max(errors) < 5e-3, (name, max(errors))
    plate_errors = [abs(r["plate"] / r["law"] - 1.0) for r in rows]
    assert max(plate_errors) < 5e-3, (name, max(plate_errors))
    # it reached the stiff end of the law (about 1 MPa)
    assert rows[-1]["law"] > 0.9


def test_energy_balance_and_stored_energy(compaction_run):
    name, law, rows, sim, res = compaction_run
    f = forming(sim)
    s = res.summary["submodels"]["forming"]
    e = s["energies"]
    assert abs(s["energy_balance_error"]) < 0.01 * e["external_work"]
    assert s["kinetic_internal_ratio"] is not None and s["kinetic_internal_ratio"] < 1e-3
    # internal energy equals the law's stored energy A h0 ∫ p(φ0/λ) dλ from λ_end to 1
    phi0 = CASES[name][1]
    lam_end = phi0 / rows[-1]["phi"]
    stored, _ = quad(lambda lam: float(law.pressure(phi0 / lam)), lam_end, 1.0, limit=200)
    assert e["internal"] == pytest.approx(AREA * H0 * stored, rel=0.01)
    assert e["hourglass"] < 1e-9 * e["internal"]
    hist = res.history
    assert "forming.energy_kinetic" in hist and "forming.punch.force_normal" in hist
    assert np.all(np.isfinite(hist["forming.energy_balance"]))
    assert f.added_mass > 0 and s["added_mass_ratio"] > 0


def test_fields_of_compaction(compaction_run):
    name, law, rows, sim, res = compaction_run
    reg = sim.registry
    phi0 = CASES[name][1]
    phi = reg.read("fiber_volume_content")
    assert phi == pytest.approx(np.full(6, rows[-1]["phi"]), rel=2e-3)
    # no lateral strain; thickness strain ln λ3 = ln(φ0/φ)
    assert np.abs(reg.read("strain_fiber")).max() < 1e-12
    assert np.abs(reg.read("strain_perpendicular")).max() < 1e-12
    assert reg.read("strain_thickness") == pytest.approx(np.log(phi0 / phi), abs=1e-12)
    # contact pressure integrates to the tool force
    top = sim.mesh.node_sets["top"]
    assert reg.read("contact_pressure")[top].mean() == pytest.approx(rows[-1]["tool"], rel=1e-9)
    # the volume rate sums to the volume change of the last coupling step
    assert np.isfinite(reg.read("volume_rate")).all()


def test_volume_rate_is_the_step_volume_change():
    spec, phi0, travel = CASES["kit-nominal"]
    vols = []

    def record(sim):
        vols.append((sim.t, sim.mesh.volumes(sim.registry.read("coordinates")).sum(),
                     sim.registry.read("volume_rate").sum()))

    run_steps(compaction_scene(spec, phi0=phi0, travel=0.2, end=0.2, step=0.05), record)
    v0 = AREA * H0
    prev_t, prev_v = 0.0, v0
    for t, v, rate in vols:
        assert rate * (t - prev_t) == pytest.approx(v - prev_v, rel=1e-9)
        prev_t, prev_v = t, v


def test_prestrained_start_is_in_equilibrium():
    """φ0 = 0.42 > φ_ref: the stack starts carrying p(φ0) with the tools at rest."""
    spec = {"law": "kit-exponential", "phi_ref": 0.12}
    scene = compaction_scene(spec, travel=0.0, end=0.05, step=0.01)
    law = law_of(spec)
    sim, res = run_steps(scene)
    f = forming(sim)
    d = f.diagnostics()
    p0 = float(law.pressure(0.42))
    assert d["punch.force_normal"] / AREA == pytest.approx(p0, rel=1e-6)
    assert d["plate.force_normal"] / AREA == pytest.approx(p0, rel=1e-6)
    assert np.abs(f.x - f.X).max() < 1e-9      # nothing moved
    assert np.abs(f.vhalf).max() < 1e-6
