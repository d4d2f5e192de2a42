"""A research code's coupling scheme: the submodels advance once per step in a given order.

wcm's ``none`` scheme advances the active submodels in their ``order``; this one takes
the order from the scene (``[coupling] scheme = "ordered", sequence = ["cure", "motion"]``)
and can limit the coupling step. It shows every hook a scheme has (docs/extending.md);
tests/test_extending.py selects it from a scene and runs it.
"""

from wcm_core import CouplingScheme, SceneError, coupling_schemes
from wcm_core.schema import Float, Section, Str, Vector


@coupling_schemes.register("ordered")
class OrderedSequence(CouplingScheme):
    """One pass per coupling step over the submodels in ``sequence`` (one-way data flow)."""

    parameters = Section({
        "sequence": Vector(None, doc="Sections of the active submodels, in the order they "
                           "advance; every active submodel exactly once.", item=Str()),
        "max_step": Float(None, "Largest coupling step; absent: the scene's time.step.", "s",
                          gt=0),
    })

    def setup(self):
        # called after every submodel's declare and setup: all fields are known here
        by = {m.section: m for m in self.submodels}
        seq = list(self.params["sequence"])
        if sorted(seq) != sorted(by):
            raise SceneError([("coupling.sequence", f"expected each active submodel once "
                               f"({', '.join(sorted(by))}), got {seq}")])
        self.sequence = [by[s] for s in seq]
        self.steps = 0

    def advance(self, t, dt):
        for m in self.sequence:
            m.advance(t, dt)
        self.steps += 1
        return None            # the full step was taken (a shorter one may be returned)

    def max_time_step(self, t):
        return self.params["max_step"]

    def diagnostics(self, row=None):
        return {"steps": float(self.steps)}      # history.csv column coupling.steps

    def summary(self):
        return {"sequence": [m.section for m in self.sequence], "steps": self.steps}

    def snapshot(self):
        return self.steps      # with the submodels' snapshots: enough to restart

    def restore(self, state):
        self.steps = state
