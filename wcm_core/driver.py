"""The time loop: build what a scene needs, advance it through a coupling scheme, write.

Research codes drive it step by step::

    sim = Simulation("scene.toml", out_dir="out")
    while not sim.done:
        sim.step()
        p = sim.registry.read("pressure")      # read any field between steps
    result = sim.finish()

and may overwrite fields between steps with ``sim.registry.write(name, value)``.
"""

from __future__ import annotations

import functools
import math
import os
import platform
import time as _time
from dataclasses import dataclass, field

import numpy as np

from . import threads
from .core_fields import declare_core_fields  # noqa: F401  (public here too)
from .errors import RunError, SceneError, WcmError
from .mesh import Mesh
from .meshbuild import check_regions, mesh_from_scene
from .node_map import submodel_view
from .output import HistoryWriter, ProbeSet, VtkWriter
from .output.folder import prepare_output_dir
from .output.plots import write_plots
from .output.resume import resume_outputs
from .output.summary import SummaryWriter
from .output.units import history_units
from .plugins import coupling_schemes, load_plugins
from .registry import FieldRegistry
from .run_control import RunControl, parse_every, read_restart
from .scene import active_submodels, load_scene
from .scheme import CouplingScheme, Sequential  # noqa: F401  (public here too)
from .sizes import check_mesh_size, check_scene_size


def _checked_mesh(mesh):
    if not isinstance(mesh, Mesh):
        raise SceneError([("mesh", f"Simulation(mesh=...) expects a wcm_core.Mesh, got "
                                   f"{type(mesh).__name__}")])
    return mesh


@dataclass
class RunResult:
    """What a run returns.

    Attributes
    ----------
    history : dict of str -> ndarray
        The columns of history.csv.
    probes : dict of str -> dict of str -> ndarray
        Each probe's columns (t, x, y, z, field components).
    fields : dict of str -> ndarray
        Final values of every published field.
    summary : dict
        The content of summary.json.
    out_dir : str or None
    """

    history: dict
    probes: dict
    fields: dict
    summary: dict
    out_dir: str | None = None
    mesh: object = field(default=None, repr=False)


@functools.lru_cache(maxsize=1)
def _versions():
    import importlib.metadata as md

    v = {"python": platform.python_version()}
    for p in ("wcm", "numpy", "scipy", "scikit-fem", "pyamg", "numba", "meshio"):
        try:
            v[p] = md.version(p)
        except md.PackageNotFoundError:
            v[p] = None
    return v


class Simulation(RunControl):
    """A scene built and ready to step.

    Parameters
    ----------
    scene : str, path-like, dict or Scene
        The scene (TOML file or dict), validated on construction.
    out_dir : str, optional
        Output directory; None writes nothing (results stay in memory).
    progress : bool
        Show a progress bar on stderr.
    restart : str, optional
        A file written by :meth:`checkpoint`: continue from there.
    mesh : Mesh, optional
        A mesh built in Python (:func:`~wcm_core.mesh.stack_mesh`, :class:`~wcm_core.Mesh`
        with its own node/element/face sets). The scene then has no ``[mesh]`` section:
        the mesh comes from one place only, and a scene with both is refused.
    overwrite : bool
        ``out_dir`` holds another run: remove its files first (True) or refuse (False,
        ``wcm run`` without ``--overwrite``). Never a mix of two runs.
    checkpoint_every : int or str, optional
        Write ``checkpoint.pkl`` into ``out_dir`` every N coupling steps (``25``) or
        every so much wall time (``"30s"``, ``"10min"``, ``"2h"``;
        :func:`~wcm_core.run_control.parse_every`).

    Notes
    -----
    ``restart`` with ``out_dir`` the checkpoint's own folder continues that run's
    outputs: history.csv, coupling.csv, probes, result.pvd and the VTU files are cut back
    to where they were at the checkpoint and appended to (``wcm run --restart DIR``), so
    an interrupted and restarted run leaves the same files as an uninterrupted one. Into
    another folder (or none) the outputs start at the restart state. The checkpoint must
    be of the same resolved scene and mesh (:mod:`wcm_core.checkpoint_identity`).

    Raises
    ------
    SceneError
        Bad input, naming the key; nothing is written in that case. A scene too large
        for ``time.max_steps`` or the machine's memory is refused before any allocation
        (:class:`~wcm_core.errors.SizeError`, :mod:`wcm_core.sizes`).
    OutputError
        ``out_dir`` cannot be created, or holds another run and not ``overwrite``.

    Examples
    --------
    >>> from wcm_core import Simulation, stack_mesh
    >>> mesh = stack_mesh((2.0, 2.0), (1, 1), [1.0])
    >>> sim = Simulation({"time": {"end": 1.0, "step": 1.0},
    ...                   "motion": {"closing_velocity": 0.1}}, mesh=mesh)
    >>> sim.submodel("motion").thickness(1.0)
    0.9
    """

    def __init__(self, scene, out_dir=None, progress=False, restart=None, mesh=None,
                 overwrite=True, checkpoint_every=None):
        load_plugins()
        self.wall0 = _time.perf_counter()
        self.scene = load_scene(scene, external_mesh=mesh is not None)
        self.size = check_scene_size(self.scene)      # before the mesh is allocated
        self.mesh = mesh_from_scene(self.scene) if mesh is None else _checked_mesh(mesh)
        self.size = check_mesh_size(self.scene, self.mesh)
        check_regions(self.scene, self.mesh)
        th = self.scene["threads"]
        threads.configure(th["count"] or None, th["blas"] or None)
        self._every = parse_every(checkpoint_every)
        self._last_checkpoint = _time.perf_counter()
        state, append = read_restart(restart, out_dir, self.scene, self.mesh)
        classes = active_submodels(self.scene)
        self.submodels = [c(self.scene.get(c.section) or {}, self.scene) for c in classes]
        problems = [p for m in self.submodels for p in m.check_scene(self.mesh)]
        if problems:
            raise SceneError(problems)
        self.registry = FieldRegistry(self.mesh.n_nodes, self.mesh.n_elements)
        declare_core_fields(self.registry, self.mesh,
                            self.scene["preform"]["fiber_volume_content"],
                            None if self.scene.get("gravity") is None
                            else self.scene["gravity"]["acceleration"])
        # a merged_nodes submodel sees the bonded numbering of a stack with sliding plies
        views = [submodel_view(m, self.registry, self.mesh) for m in self.submodels]
        for m, v in zip(self.submodels, views):  # all declarations first: set-ups see all
            m.declare(*v)
        for m, v in zip(self.submodels, views):
            m.setup(*v)
        cp = self.scene["coupling"]
        self.scheme = coupling_schemes.get(cp["scheme"])(cp, self.submodels, self.registry)
        self.scheme.out_dir = out_dir
        self.scheme.mesh = self.mesh
        self.scheme.setup()
        self.registry.check()
        self.time = self.scene["time"]
        self.probes = ProbeSet(self.scene["output"]["probes"], self.mesh, out_dir)
        self.probes.check_fields(self.registry)
        self.out_dir = out_dir
        self.t = 0.0
        self.n_steps = 0
        self.status = "running"
        self.diagnostic = None
        self._tol = 1e-9 * self.time["step"]
        self._vtk = None
        self._stop = None
        self.checkpoint_path = None
        self.checkpoint_at = None        # {"step", "t"} of the last checkpoint written
        self.restarted_from = None
        if out_dir is not None:
            if not append:
                prepare_output_dir(out_dir, overwrite)
            if self.scene["output"]["vtu"]:
                self._vtk = VtkWriter(out_dir, self.mesh, self.scene["output"]["vtu_interval"])
        self.history = HistoryWriter(None if out_dir is None else
                                     os.path.join(out_dir, "history.csv"))
        self._summary = SummaryWriter(None if out_dir is None else
                                      os.path.join(out_dir, "summary.json"), self.summary)
        if state is not None:
            self._restart(restart, state)
        if append:
            self.checkpoint_path = str(restart)
            self.checkpoint_at = {"step": self.n_steps, "t": self.t}
            resume_outputs(self, state["outputs"])
        self._bar = None
        if progress:
            from tqdm import tqdm

            self._bar = tqdm(total=self.time["end"], unit="s", desc=self.scene["scene"]["name"],
                             bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s "
                                        "[{elapsed}<{remaining}]")
            self._bar.update(self.t)
        if not append:          # a continued run's state at the checkpoint is written
            self._record()
        self._summary.write(force=True)         # "running" from the first step on

    def submodel(self, name):
        """The active submodel switched on by the scene section ``name``.

        Raises
        ------
        KeyError
            If no active submodel has that section, naming the active ones.
        """
        for m in self.submodels:
            if m.section == name:
                return m
        active = ", ".join(m.section for m in self.submodels) or "none"
        raise KeyError(f"no active submodel '{name}' in this scene; active: {active}")

    # -- stepping ---------------------------------------------------------------------
    @property
    def done(self):
        return self.status != "running" or self.t >= self.time["end"] - self._tol

    def next_dt(self):
        """The next coupling step: the scene's step, limited by submodels, outputs and end."""
        dt = self.time["step"]
        for m in [*self.submodels, self.scheme]:
            lim = m.max_time_step(self.t)
            if lim is not None:
                if not (lim > 0 and math.isfinite(lim)):
                    raise RunError(f"{type(m).__name__} returned an invalid step limit {lim!r} "
                                   f"at t = {self.t:g} s")
                dt = min(dt, lim)
        # back onto the grid k·step after a step was shortened for an output time
        grid = (math.floor(self.t / self.time["step"] + 1e-9) + 1) * self.time["step"]
        targets = [self.time["end"], self.probes.next_time(self.t, self._tol), grid]
        ahead = min(t for t in targets if t is not None) - self.t
        if dt >= ahead - self._tol:
            return ahead
        # a limited step: equal steps to the next target instead of a sliver at its end
        # (an adaptive coupling step of 0.0297 s left a 0.0005 s sliver to the next output
        # time, over which an explicit run's pressure spiked, and grew from the sliver)
        return ahead / math.ceil(ahead / dt - 1e-9)

    def step(self, dt=None):
        """Advance one coupling step (default length :meth:`next_dt`); return the step taken."""
        if self.done:
            raise RunError(f"the simulation is finished (t = {self.t:g} s, status {self.status})")
        dt = self.next_dt() if dt is None else float(dt)
        if self.n_steps >= self.time["max_steps"]:
            self._fail(RunError(f"time.max_steps = {self.time['max_steps']} reached at "
                                f"t = {self.t:g} s"))
        try:
            taken = self.scheme.advance(self.t, dt)
            if taken is not None:  # a scheme may cut the step back (adaptive coupling)
                if not 0.0 < taken <= dt * (1 + 1e-12):
                    raise RunError(f"coupling scheme returned an invalid step {taken!r} "
                                   f"(asked for {dt!r}) at t = {self.t:g} s")
                dt = taken
            self._check_finite(self.t + dt)
        except WcmError as exc:
            self._fail(exc)
        except (FloatingPointError, np.linalg.LinAlgError, ArithmeticError) as exc:
            self._fail(RunError(f"numerical failure at t = {self.t:g} s: {exc}"))
        self.t = self.t + dt
        if self.time["end"] - self.t < self._tol:
            self.t = self.time["end"]
        self.n_steps += 1
        self._record()
        self._periodic_checkpoint()
        self._summary.write()
        if self._bar is not None:
            self._bar.update(dt)
        return dt

    def _check_finite(self, t):
        spec = self.registry.first_nonfinite()
        if spec is not None:
            bad = int(np.count_nonzero(~np.isfinite(self.registry.read(spec.name))))
            raise RunError(f"field '{spec.name}' of '{spec.owner}' has {bad} non-finite "
                           f"value(s) at t = {t:g} s", {"field": spec.name,
                                                        "owner": spec.owner})

    def _record(self):
        row = {"step": self.n_steps, "t": self.t}
        for m in self.submodels:
            for k, v in m.diagnostics().items():
                row[f"{m.section}.{k}"] = v
        for k, v in self.scheme.diagnostics(dict(row)).items():
            row[f"coupling.{k}"] = v
        self.history.append(row)
        self.probes.sample(self.t, self.registry, self._tol)
        if self._vtk is not None and self._vtk.due(self.t, final=self.done):
            self._vtk.write(self.t, self.registry)
            for m in self.submodels:    # a submodel's own ParaView series (the tools)
                if hasattr(m, "write_vtk_frame"):
                    m.write_vtk_frame(self.out_dir, self._vtk.entries)

    def _fail(self, exc):
        self.status = "failed"
        diag = {"error": str(exc), "type": type(exc).__name__, "t": self.t,
                "step": self.n_steps, **getattr(exc, "diagnostic", {})}
        self.diagnostic = diag
        self._write_summary()
        self.close()
        if isinstance(exc, RunError):
            raise exc
        raise RunError(f"run stopped at t = {self.t:g} s (step {self.n_steps}): {exc}", diag) \
            from exc

    # -- finishing ---------------------------------------------------------------------
    def summary(self):
        return {
            "scene": self.scene["scene"]["name"],
            "status": self.status,
            "diagnostic": self.diagnostic,
            "t": self.t,
            "end_time": self.time["end"],
            "coupling_steps": self.n_steps,
            "checkpoint": self.checkpoint_path,
            "checkpoint_at": self.checkpoint_at,
            "restarted_from": self.restarted_from,
            "estimate": self.size,
            "wall_time_s": _time.perf_counter() - self.wall0,
            "active_submodels": [m.section for m in self.submodels],
            "coupling_scheme": self.scene["coupling"]["scheme"],
            "fields": {s.name: {"location": s.location, "shape": list(s.shape),
                                "units": s.units, "owner": s.owner}
                       for s in self.registry.specs()},
            "mesh": {"nodes": self.mesh.n_nodes, "elements": self.mesh.n_elements,
                     "regions": self.mesh.regions()},
            "submodels": {m.section: m.summary() for m in self.submodels},
            "coupling": self._coupling_summary(),
            "warnings": [*self.scene.warnings,
                         *(getattr(self.scheme, "regime_warnings", None) or [])],
            "units": self.history_units(),
            "versions": _versions(),
            "threads": threads.report(),
            "inputs": self.scene.raw,
        }

    def _coupling_summary(self):
        """The scheme's summary with its consolidation numbers (``regime``) when it has them."""
        s = self.scheme.summary()
        if getattr(self.scheme, "regime", None) is not None:
            s = {**s, "regime": self.scheme.regime}
        return s

    def history_units(self):
        """{history column: unit} (summary.json ``"units"``; wcm_core.output.units)."""
        return history_units(self.history.columns, self.submodels, self.scheme)

    def _write_summary(self):
        self._summary.write(force=True)

    def close(self):
        self.history.close()
        self.scheme.close()
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def finish(self):
        """Write the summary and the plots; return the :class:`RunResult`."""
        if self.status == "running":
            self.status = "completed" if self.done else "stopped"
        self._write_summary()
        self.close()
        history = self.history.arrays()     # read back from history.csv once
        if self.out_dir is not None and self.scene["output"]["plots"]:
            write_plots(self.out_dir, history, self.probes.probes,
                        self.scene["scene"]["name"], self.history_units())
        return RunResult(history, {p.name: p.arrays() for p in self.probes.probes},
                         {k: np.array(v) for k, v in self.registry.values().items()},
                         self.summary(), self.out_dir, self.mesh)

    def run(self):
        """Step to the end time and :meth:`finish`; :meth:`request_stop` (or Ctrl-C)
        ends it early with status ``"interrupted"``."""
        try:
            while not self.done and self._stop is None:
                self.step()
        except KeyboardInterrupt:      # inside a step: the state is not whole, no checkpoint
            if self.status == "running":
                self.interrupt("KeyboardInterrupt", checkpoint=False)
            raise
        if self._stop is not None and self.status == "running":
            return self.interrupt(self._stop)
        return self.finish()


def run(scene, out_dir=None, progress=False):
    """Run a scene to its end time.

    Parameters
    ----------
    scene : str, path-like, dict or Scene
    out_dir : str, optional
        Where outputs go; None: nothing is written.
    progress : bool
        Show a progress bar.

    Returns
    -------
    RunResult
    """
    return Simulation(scene, out_dir=out_dir, progress=progress).run()
