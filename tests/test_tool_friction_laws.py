"""Friction laws at a tool: a block pressed on a plate that slides under it at a known
rate; the plate's tangential force is the law's limit × the contact area (Coulomb, the
viscous film above and below its Coulomb floor, wet-dry at a prescribed fill factor
below, inside and above the band), in both integrators."""

import numpy as np
import pytest
from forming_scenes import AREA, ELASTIC, NO_OUTPUT, block, forming
from test_plies import FrontStandIn  # noqa: F401  (registers the stand-in fill factor)

from wcm_core import Simulation
from wcm_core.errors import SceneError
from wcm_forming.friction import wet_weight

F = 10.0                 # N pressing the 10 × 10 mm block: p = 0.1 MPa
P = F / AREA
END, T_SLIDE = 0.08, 0.02
#: a stiff block: with a rate-dependent limit the block's shear spring K and the film
#: c A make a relaxation to the steady slip with τ = c A / K (about 20 ms at E = 10 MPa,
#: 2 ms at 100 MPa: settled to e^-12 at the end)
STIFF = {**ELASTIC, "membrane": {**ELASTIC["membrane"], "youngs_modulus": 100.0}}


def slide_scene(integrator, friction, rate):
    """The elastic block (one element) on a plate, pressed by F on its top (held in x, y);
    the plate moves in x at ``rate`` mm/s from T_SLIDE + 0.005 on."""
    fs = {"integrator": integrator, "contact": {"penalty": 10.0}}
    if integrator == "explicit":
        fs["damping"] = 300.0
    return {
        "time": {"end": END, "step": 0.01},
        "mesh": block(n_through=1),
        "materials": {"block": STIFF},
        # the plate rises 1 µm first: in contact from the first load step (a quasi-static
        # Newton from an exactly touching, pressure-free contact has no stiffness in z)
        "tools": [{"name": "plate", "side": "bottom", "friction": friction,
                   "displacement": [[0.0, [0, 0, 0]], [0.01, [0, 0, 1e-3]],
                                    [T_SLIDE, [0, 0, 1e-3]],
                                    [T_SLIDE + 0.005, [0.0025 * rate, 0, 1e-3]],
                                    # beyond END: the rate at END is the slope
                                    # after it (the history's right derivative)
                                    [2 * END, [(2 * END - T_SLIDE - 0.0025) * rate, 0,
                                               1e-3]]]}],
        "boundary": [{"region": "top", "force": [[0.0, [0, 0, 0]], [0.01, [0, 0, -F]]]},
                     {"region": "top", "components": ["x", "y"],
                      "displacement": [[0.0, [0, 0, 0]], [END, [0, 0, 0]]]}],
        "forming": fs,
        "output": NO_OUTPUT,
    }


#: relative tolerances: measured 8e-6 (explicit) and 1e-11 (implicit) where the limit does
#: not depend on the rate; where the film acts, the block relaxes to the steady slip
#: (τ = c A / K ≈ 2 ms); backward Euler over the 10 ms load steps takes the deficit down
#: only ~7× per step (SuperLU: 0.35, 0.049, 6.7e-3 of the limit after 1, 2, 3 steps), so
#: the slide runs 6 load steps (END = 0.08 s) to settle it: 1.8e-5 left (implicit)
RTOL, RTOL_FILM = 1e-4, 1e-4


def plate_shear(scene):
    """The plate's force on the block in x (N) and normal (N) at the last two coupling
    steps."""
    sim = Simulation(scene)
    out = []
    while not sim.done:
        sim.step()
        d = forming(sim).diagnostics()
        out.append((d["plate.force_x"], d["plate.force_normal"]))
    return np.array(out[-2:])


INTEGRATORS = ["implicit", "explicit"]

COULOMB = {"law": "coulomb", "coefficient": 0.3}
#: film η/h = 1e-4/0.01 = 0.01 MPa s/mm: at 2 mm/s 0.02 MPa > μ p = 0.005 (film), at
#: 0.2 mm/s 0.002 MPa < μ p (the Coulomb floor)
VISCOUS = {"law": "viscous", "viscosity": 1e-4, "film_thickness": 0.01, "coefficient": 0.05}


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("law,rate,limit", [
    (COULOMB, 2.0, 0.3 * P),                  # μ p, independent of the rate
    (VISCOUS, 2.0, 0.01 * 2.0),               # η v / h above the floor
    (VISCOUS, 0.2, 0.05 * P),                 # the floor μ p below it
], ids=["coulomb", "viscous-film", "viscous-floor"])
def test_plate_carries_the_law_limit(integrator, law, rate, limit):
    f = plate_shear(slide_scene(integrator, law, rate))
    assert f[-1, 1] == pytest.approx(F, rel=3e-4)    # explicit: 8e-5 (damped rest)
    film = law is VISCOUS and rate > 1.0
    assert f[-1, 0] == pytest.approx(limit * AREA, rel=RTOL_FILM if film else RTOL)


#: the fill factor at the plate (z = 0) is 0.5 (the stand-in front at rest there); the
#: band places it below (w = 0), inside (w = 7/27) and above (w = 1)
@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("band", [(0.6, 0.9), (0.3, 0.9), (0.1, 0.4)],
                         ids=["dry", "inside", "wet"])
def test_wet_dry_plate_blends_at_the_fill_factor(integrator, band):
    rate = 2.0
    law = {"law": "wet-dry", "dry": COULOMB, "wet": VISCOUS, "band": list(band)}
    scene = slide_scene(integrator, law, rate)
    scene["front_standin"] = {"speed": 1e-9, "dz": 1.0}
    w = float(wet_weight(0.5, band))
    assert w == pytest.approx({0.6: 0.0, 0.3: 7 / 27, 0.1: 1.0}[band[0]])
    limit = (1 - w) * 0.3 * P + w * 0.01 * rate
    f = plate_shear(scene)
    assert f[-1, 0] == pytest.approx(limit * AREA, rel=RTOL_FILM if w > 0 else RTOL)


def test_wet_dry_tool_without_a_fill_factor_is_refused():
    law = {"law": "wet-dry", "dry": COULOMB, "wet": VISCOUS}
    with pytest.raises(Exception, match="fill_factor"):
        Simulation(slide_scene("implicit", law, 1.0))


def test_nested_wet_dry_is_refused_at_a_tool():
    inner = {"law": "wet-dry"}
    law = {"law": "wet-dry", "dry": inner, "wet": VISCOUS}
    scene = slide_scene("implicit", law, 1.0)
    scene["front_standin"] = {"speed": 1e-9, "dz": 1.0}
    with pytest.raises(SceneError):
        Simulation(scene)
