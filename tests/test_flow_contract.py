"""The flow's contract with the driver and with coupling schemes.

- Declare, then set up: the flow decides "rigid preform, one assembly for the run" from
  every submodel's declarations, so a plugin that runs *after* it and moves the mesh is
  seen (it used to be silently ignored: the decision was taken during the flow's own
  set-up, before a later submodel had declared anything).
- :class:`wcm_core.protocols.SaturatedFlow`: the submodel implements it, and the system
  :meth:`saturated_system` returns is the one :meth:`advance` solves in a saturated part.
"""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

import wcm_core
from wcm_core import Submodel, register_submodel
from wcm_core.protocols import SaturatedFlow
from wcm_core.schema import Float, Section

L, W, H, PHI0, MU, K = 10.0, 2.0, 1.0, 0.5, 1e-7, 1e-5


@register_submodel
class LateMover(Submodel):
    """Test-only: runs after the flow (order 30) and compresses the mesh in z,
    z = Z (1 - rate·t), publishing only ``coordinates``."""

    section = "test_late_mover"
    order = 30
    schema = Section({"rate": Float(0.05, "Compression rate of z.", "1/s", ge=0, lt=1)},
                     "Test-only moving mesh published after the flow.")

    def declare(self, registry, mesh):
        super().declare(registry, mesh)
        registry.declare("coordinates", "node", (3,), "mm", self.section, "moving mesh")

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        self.t = 0.0
        self._publish()

    def geometry(self, t):
        x = self.mesh.points.copy()
        x[:, 2] *= 1.0 - self.params["rate"] * t
        return x

    def _publish(self):
        self.registry.publish("coordinates", self.geometry(self.t), self.section)

    def advance(self, t, dt):
        self.t = t + dt
        self._publish()

    def snapshot(self):
        return self.t

    def restore(self, state):
        self.t = state
        self._publish()


@register_submodel
class LateSetupMover(LateMover):
    """Test-only: the same, but declaring ``coordinates`` in its set-up (the route of a
    plugin written before the declaration pass)."""

    section = "test_late_setup_mover"

    def declare(self, registry, mesh):
        Submodel.declare(self, registry, mesh)

    def setup(self, registry, mesh):
        registry.declare("coordinates", "node", (3,), "mm", self.section, "moving mesh")
        super().setup(registry, mesh)


def scene(**extra):
    return {"time": {"end": 3.0, "step": 1.0},
            "mesh": {"size": [L, W], "elements": [10, 2],
                     "plies": {"count": 1, "thickness": H}},
            "preform": {"fiber_volume_content": PHI0},
            "flow": {"viscosity": MU, "permeability": {"law": "constant", "K1": K},
                     "initial_fill": ["all"], "vents": ["right"],
                     "solver": {"kind": "direct"}},
            "output": {"vtu": False, "plots": False}, **extra}


def flow_of(sim):
    return next(m for m in sim.submodels if m.section == "flow")


@pytest.mark.parametrize("mover", ["test_late_mover", "test_late_setup_mover"])
def test_a_later_submodel_that_moves_the_mesh_is_seen(mover):
    rate = 0.05
    sim = wcm_core.Simulation(scene(**{mover: {"rate": rate}}))
    assert [m.section for m in sim.submodels] == ["flow", mover]
    flow = flow_of(sim)
    while not sim.done:
        sim.step()
    # each flow step reads the geometry the mover published at the end of the step
    # before: after n steps it has seen z scaled by 1 - rate (n - 1) dt, and the
    # saturated part has vented exactly the pore volume lost (φ stays φ0: nobody
    # publishes fiber_volume_content)
    n, dt = sim.n_steps, 1.0
    lost = (1.0 - PHI0) * L * W * H * rate * (n - 1) * dt
    vented = float(sim.registry.read("resin_volume_vented"))
    assert n == 3 and vented == pytest.approx(lost, rel=1e-12)
    assert not flow.rigid
    assert float(sim.registry.read("pressure").max()) > 0.0    # squeezed: pressurised


def test_rigid_without_a_moving_geometry():
    sim = wcm_core.Simulation(scene())
    flow = flow_of(sim)
    assert flow.rigid
    sim.step()
    assert float(sim.registry.read("resin_volume_vented")) == 0.0
    assert float(sim.registry.read("pressure").max()) == 0.0


@pytest.mark.parametrize("source", ["pore_volume_change", "volume_rate"])
def test_flow_is_a_saturated_flow_and_its_system_is_what_it_solves(source):
    v = 0.02
    sc = scene(motion={"closing_velocity": v})
    sc["flow"]["source"] = source
    sim = wcm_core.Simulation(sc)
    flow = flow_of(sim)
    motion = next(m for m in sim.submodels if m.section == "motion")
    assert isinstance(flow, SaturatedFlow)
    assert flow.source_is_pore_volume == (source == "pore_volume_change")
    dt = 0.5
    motion.advance(0.0, dt)                 # the skeleton moves first, as in a step
    A, b, fixed, p_fixed, s = flow.saturated_system(0.0, dt)
    # the flow's volume source is what the closing squeezes out: dV/dt = -L W v (both forms)
    assert s.sum() == pytest.approx(-L * W * v, rel=1e-12)
    free = ~fixed
    assert fixed.sum() == len(sim.mesh.region_nodes("right"))   # saturated: only the vent
    p = np.where(fixed, p_fixed, 0.0)
    Aff = A.tocsr()[free][:, free]
    rhs = (b - s - A @ p)[free]
    p[free] = spla.spsolve(Aff.tocsc(), rhs)
    flow.advance(0.0, dt)
    got = sim.registry.read("pressure")
    np.testing.assert_allclose(got, p, rtol=0, atol=1e-12 * p.max())
    assert p.max() > 0.0
