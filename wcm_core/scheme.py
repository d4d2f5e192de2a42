"""The coupling-scheme base class and the scheme without coupling.

A coupling scheme (``[coupling] scheme``) advances the active submodels through one
coupling step and decides what crosses between them; :class:`CouplingScheme` is the base a
plugin subclasses (docs/extending.md). ``"none"`` (:class:`Sequential`) advances each
submodel in turn.
"""

from __future__ import annotations

from .errors import SceneError
from .plugins import coupling_schemes
from .schema import Section


class CouplingScheme:
    """Base class of coupling schemes (``coupling.scheme``).

    Parameters
    ----------
    params : dict
        Validated ``[coupling]`` table.
    submodels : list of Submodel
        Active submodels in run order.
    registry : FieldRegistry
    """

    parameters = Section({})

    def __init__(self, params, submodels, registry):
        self.params = params
        self.submodels = submodels
        self.registry = registry
        self.out_dir = None   # set by the driver before setup(); None: write no log files

    def setup(self):
        """Called after every submodel's setup (declare coupling fields here)."""

    def advance(self, t, dt):
        """Advance every submodel from ``t`` by ``dt``; may return a shorter step taken."""
        raise NotImplementedError

    def diagnostics(self, row=None):
        """Scalars for history.csv; ``row`` holds the submodels' columns of this step."""
        return {}

    def history_units(self):
        """Units of the :meth:`diagnostics` columns, as
        :meth:`wcm_core.submodel.Submodel.history_units` (names without ``coupling.``)."""
        return {}

    def summary(self):
        return {}

    def max_time_step(self, t):
        return None

    def snapshot(self):
        """State of the scheme (accelerator history ...) for sub-iterations and restart."""
        return None

    def restore(self, state):
        pass

    def close(self):
        pass


@coupling_schemes.register("none")
class Sequential(CouplingScheme):
    """Each active submodel advances in turn (forming only, flow only, or flow on a
    prescribed motion); a scene with both forming and flow must choose a coupling."""

    def setup(self):
        active = {m.section for m in self.submodels}
        if {"forming", "flow"} <= active:
            raise SceneError([("coupling.scheme", "'none' runs forming or flow alone; with "
                                                  "both active choose 'weak', 'strong' or "
                                                  "'monolithic'")])

    def advance(self, t, dt):
        for m in self.submodels:
            m.advance(t, dt)
