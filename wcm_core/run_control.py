"""Checkpoints and interruption of a run: the part of :class:`~wcm_core.Simulation` that
writes and reads ``checkpoint.pkl`` and ends a run early with status ``"interrupted"``
(docs/reliability.md, "Interrupted and killed runs")."""

from __future__ import annotations

import os
import pickle
import re
import time as _time

from .checkpoint_identity import check_identity, identity
from .errors import SceneError
from .output.resume import output_marks

#: checkpoint file in a run's folder (``wcm run --restart DIR`` reads it)
CHECKPOINT = "checkpoint.pkl"
_UNITS = {"s": 1.0, "sec": 1.0, "min": 60.0, "h": 3600.0}


def parse_every(value):
    """``--checkpoint-every``: a number of coupling steps or a wall time.

    Returns ``("steps", n)`` or ``("wall", seconds)``; None stays None.

    >>> parse_every("25"), parse_every("10min"), parse_every("90s"), parse_every(3)
    (('steps', 25), ('wall', 600.0), ('wall', 90.0), ('steps', 3))

    Raises
    ------
    SceneError
        Not a positive whole number of steps or a time like ``30s``, ``10min``, ``2h``.
    """
    if value is None:
        return None
    text = str(value).strip()
    m = re.fullmatch(r"(\d+(?:\.\d*)?|\.\d+)\s*(s|sec|min|h)", text)
    if m and float(m.group(1)) > 0:
        return "wall", float(m.group(1)) * _UNITS[m.group(2)]
    if text.isdigit() and int(text) > 0:
        return "steps", int(text)
    raise SceneError([("", f"--checkpoint-every {text!r}: give a number of coupling steps "
                           f"(25) or a wall time (30s, 10min, 2h)")])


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
                 "identity": identity(self.scene, self.mesh),
                 "outputs": None if self.out_dir is None else output_marks(self),
                 "submodels": {m.section: m.snapshot() for m in self.submodels},
                 "scheme": self.scheme.snapshot(), "registry": self.registry.snapshot(),
                 "probes_done": [sorted(p._done) for p in self.probes.probes],
                 "warm": {name: obj.warm_state() for name, obj in self._warm_parts()}}
        tmp = f"{path}.tmp"
        with open(tmp, "wb") as fh:
            pickle.dump(state, fh)
        os.replace(tmp, path)
        self.checkpoint_at = {"step": self.n_steps, "t": self.t}

    def _restart(self, path, state):
        names = {m.section for m in self.submodels}
        if set(state["submodels"]) != names:
            raise SceneError([("", f"checkpoint '{path}' holds submodels "
                                   f"{sorted(state['submodels'])}, the scene has {sorted(names)}")])
        self.registry.restore(state["registry"])
        for m in self.submodels:
            m.restore(state["submodels"][m.section])
        self.scheme.restore(state["scheme"])
        warm = state.get("warm", {})
        for name, obj in self._warm_parts():
            if name in warm:
                obj.restore_warm_state(warm[name])
        for p, done in zip(self.probes.probes, state["probes_done"]):
            p._done = set(done)
        self.t, self.n_steps = state["t"], state["n_steps"]
        self.restarted_from = {"checkpoint": str(path), "step": self.n_steps, "t": self.t}

    def _periodic_checkpoint(self):
        """Write ``checkpoint.pkl`` when ``checkpoint_every`` says so (after a step)."""
        every = self._every
        if every is None or self.out_dir is None or self.done:
            return
        kind, n = every
        now = _time.perf_counter()
        if (kind == "steps" and self.n_steps % n == 0) or (
                kind == "wall" and now - self._last_checkpoint >= n):
            self.checkpoint_path = os.path.join(self.out_dir, CHECKPOINT)
            self.checkpoint(self.checkpoint_path)
            self._last_checkpoint = _time.perf_counter()
            self._summary.write(force=True)   # names the checkpoint and its step

    def _warm_parts(self):
        """(name, object) of the submodels and the scheme with ``warm_state`` /
        ``restore_warm_state``: state a step's own snapshot leaves out on purpose
        (solver hierarchies, Krylov starts) that a restart needs to continue bit for bit."""
        parts = [(m.section, m) for m in self.submodels] + [("coupling", self.scheme)]
        return [(n, o) for n, o in parts if hasattr(o, "warm_state")
                and hasattr(o, "restore_warm_state")]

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
            self.checkpoint_path = os.path.join(self.out_dir, CHECKPOINT)
            self.checkpoint(self.checkpoint_path)
        return self.finish()


def read_restart(restart, out_dir, scene, mesh):
    """The checkpoint ``restart`` checked against ``scene`` and ``mesh``, and whether the
    run continues the outputs of ``out_dir`` (the checkpoint lies in it); (None, False)
    without a restart."""
    if restart is None:
        return None, False
    state = _read_checkpoint(restart)
    check_identity(restart, state.get("identity"), scene, mesh)    # before anything is built
    append = (out_dir is not None and os.path.isdir(out_dir) and os.path.samefile(
        os.path.dirname(os.path.abspath(restart)), out_dir))
    if append and state.get("outputs") is None:
        raise SceneError([("", f"checkpoint '{restart}' was written without an output "
                               f"folder: it cannot continue the outputs of '{out_dir}'")])
    return state, append


#: what every checkpoint holds
_REQUIRED = ("t", "n_steps", "submodels", "scheme", "registry", "probes_done")


def _read_checkpoint(path):
    """The state in ``path``, or one SceneError naming the file.

    A checkpoint is a pickle: load only checkpoints you wrote (unpickling runs code).
    Any unpickling failure (garbage, a truncated file, another program's pickle) is
    reported as a file that cannot be read, never as a traceback.
    """
    try:
        with open(path, "rb") as fh:
            state = pickle.load(fh)
    except OSError as exc:
        raise SceneError([("", f"checkpoint '{path}' cannot be read: "
                               f"{exc.strerror or exc}")]) from None
    except Exception as exc:   # noqa: BLE001  (unpickling garbage raises anything)
        why = " ".join(str(exc).split())[:80]       # one line: pickle's messages wrap
        raise SceneError([("", f"checkpoint '{path}' cannot be read: not a wcm checkpoint "
                               f"({type(exc).__name__}: {why})")]) from None
    if not isinstance(state, dict) or any(k not in state for k in _REQUIRED):
        raise SceneError([("", f"checkpoint '{path}' cannot be read: not a wcm checkpoint "
                               f"(a pickle of something else)")])
    return state
