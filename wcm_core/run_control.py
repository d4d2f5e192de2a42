"""Checkpoints and interruption of a run: the part of :class:`~wcm_core.Simulation` that
writes and reads ``checkpoint.pkl`` and ends a run early with status ``"interrupted"``
(docs/reliability.md, "Interrupted and killed runs")."""

from __future__ import annotations

import os
import pickle

from .errors import SceneError


class RunControl:
    """Mixin of :class:`~wcm_core.Simulation`: :meth:`checkpoint`, restart,
    :meth:`request_stop` and :meth:`interrupt`."""

    # -- checkpoints ---------------------------------------------------------------------
    def checkpoint(self, path):
        """Write everything needed to continue this run later (pickle, atomic).

        Continue with ``Simulation(scene, restart=path)``; the continued run gives the
        same numbers as an uninterrupted one.
        """
        state = {"t": self.t, "n_steps": self.n_steps,
                 "submodels": {m.section: m.snapshot() for m in self.submodels},
                 "scheme": self.scheme.snapshot(), "registry": self.registry.snapshot(),
                 "probes_done": [sorted(p._done) for p in self.probes.probes]}
        tmp = f"{path}.tmp"
        with open(tmp, "wb") as fh:
            pickle.dump(state, fh)
        os.replace(tmp, path)

    def _restart(self, path, state):
        names = {m.section for m in self.submodels}
        if set(state["submodels"]) != names:
            raise SceneError([("", f"checkpoint '{path}' holds submodels "
                                   f"{sorted(state['submodels'])}, the scene has {sorted(names)}")])
        self.registry.restore(state["registry"])
        for m in self.submodels:
            m.restore(state["submodels"][m.section])
        self.scheme.restore(state["scheme"])
        for p, done in zip(self.probes.probes, state["probes_done"]):
            p._done = set(done)
        self.t, self.n_steps = state["t"], state["n_steps"]

    # -- interruption ---------------------------------------------------------------------
    def request_stop(self, reason="interrupted"):
        """Ask :meth:`run` to stop after the current step (a signal handler calls it).

        The run then ends with status ``"interrupted"``, a checkpoint in the output folder
        (``checkpoint.pkl``, continue with ``Simulation(scene, restart=...)``) and its
        outputs and summary written; ``reason`` (``"SIGINT"``) goes to the diagnostic.
        """
        self._stop = reason

    @property
    def stop_requested(self):
        return self._stop is not None

    def interrupt(self, reason="interrupted", checkpoint=True):
        """End the run here with status ``"interrupted"``; return the :class:`RunResult`.

        Between steps the state is whole and a checkpoint is written (``checkpoint``);
        inside a step (a second Ctrl-C) it is not.
        """
        self.status = "interrupted"
        self.diagnostic = {"error": f"interrupted ({reason})", "type": "Interrupted",
                           "reason": reason, "t": self.t, "step": self.n_steps}
        if checkpoint and self.out_dir is not None:
            self.checkpoint_path = os.path.join(self.out_dir, "checkpoint.pkl")
            self.checkpoint(self.checkpoint_path)
        return self.finish()


def _read_checkpoint(path):
    try:
        with open(path, "rb") as fh:
            return pickle.load(fh)
    except (OSError, pickle.UnpicklingError, EOFError) as exc:
        raise SceneError([("", f"checkpoint '{path}' cannot be read: {exc}")]) from None
