"""Scene builders shared by the forming tests (plain dicts, as a research script writes)."""

import numpy as np

from wcm_core import Simulation

NO_OUTPUT = {"vtu": False, "plots": False}


def lateral_pins():
    """Uniaxial strain: side faces held in their normal direction."""
    return [{"region": "left", "pin": ["x"]}, {"region": "right", "pin": ["x"]},
            {"region": "front", "pin": ["y"]}, {"region": "back", "pin": ["y"]}]


def compaction_scene(compaction, phi0=0.42, travel=0.72, end=1.0, n_plies=6,
                     ply_thickness=0.4, size=10.0, membrane="udncf", target_dt=1e-5,
                     damping=20.0, step=0.05):
    """A laterally confined ply stack pressed between a moving punch and a fixed plate.

    The punch moves ``travel`` mm down along a smooth (cubic) ramp over ``end`` s.
    """
    ts = np.linspace(0.0, end, 21)
    s = ts / end
    disp = travel * (3 * s**2 - 2 * s**3)
    return {
        "scene": {"name": "compaction"},
        "time": {"end": end, "step": step},
        "mesh": {"generator": "stack", "size": [size, size], "elements": [1, 1],
                 "plies": {"count": n_plies, "thickness": ply_thickness}},
        "preform": {"fiber_volume_content": phi0},
        "materials": {"ply": {"membrane": membrane, "compaction": compaction}},
        "tools": [{"name": "punch", "side": "top",
                   "displacement": [[float(t), [0.0, 0.0, -float(d)]] for t, d in
                                    zip(ts, disp)]},
                  {"name": "plate", "side": "bottom"}],
        "boundary": lateral_pins(),
        "forming": {"mass_scaling": {"type": "selective", "target_dt": target_dt},
                    "damping": damping},
        "output": NO_OUTPUT,
    }


def run_steps(scene, callback=None):
    """Run a scene step by step; ``callback(sim)`` after every coupling step."""
    sim = Simulation(scene)
    while not sim.done:
        sim.step()
        if callback is not None:
            callback(sim)
    return sim, sim.finish()


def forming(sim):
    return next(m for m in sim.submodels if m.section == "forming")
