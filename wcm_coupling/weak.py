"""The ``weak`` scheme: deformation → pressure only.

Per coupling step the skeleton advances, then the flow on the new geometry (it reads
coordinates, fiber volume content and frames from the registry); nothing goes back to
the skeleton, so the stack does not consolidate.
"""

from __future__ import annotations

from wcm_core.plugins import coupling_schemes
from wcm_core.schema import Section

from .base import TIME_SCHEME, TwoWayCoupling


@coupling_schemes.register("weak")
class WeakCoupling(TwoWayCoupling):
    """Deformation → pressure only: skeleton step, then flow on the new geometry."""

    parameters = Section({"time_scheme": TIME_SCHEME})

    def setup(self):
        super().setup()
        self.setup_force_controlled_tools(supported=False)   # refused: no resin force back

    def advance(self, t, dt):
        self.skeleton.advance(t, dt)
        self.flow.advance(t, dt)
        for m in self.others:
            m.advance(t, dt)
        self.publish_split()


__all__ = ["WeakCoupling"]
