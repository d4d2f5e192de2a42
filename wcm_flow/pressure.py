"""The pressure solve of one fill sub-step, with the terms a coupling scheme adds.

:class:`PressureSolve` solves A p = b on the free nodes with p = p_fixed elsewhere (the
Dirichlet rows eliminated, the pattern kept: :func:`wcm_flow.solver.apply_dirichlet`),
starting CG from an extrapolated pressure, and adds two terms a split coupling may
publish for the step:

- the fixed-stress term (S_a/Δt)(p_a − p_a^(k−1)) of the nodal balance, with the storage
  S (``fixed_stress_storage``, mm³/MPa) and the last sub-iteration's pressure p^(k−1)
  (``fixed_stress_pressure``): it stabilises the sub-iterations of a split scheme and
  vanishes when they converge (Kim, Tchelepi and Juanes 2011, "Stability and convergence
  of sequential methods for coupled flow and geomechanics: fixed-stress and
  fixed-strain splits");
- the pressure stabilisation (1/Δt) ∫ ∇w · τ ∇(p − p(t)) dv of the undrained limit, with
  the element tensor τ (``pressure_stabilisation``, mm²/MPa; τ = h²/(4M) for trilinear
  elements): it removes the checkerboard of equal-order pressure, is O(h²) consistent and
  conserves resin, the rows of the operator summing to zero (Aguilar, Gaspar, Lisbona and
  Rodrigo 2008, "Numerical stabilization of Biot's consolidation model by a perturbation
  on the flow equation").
"""

from __future__ import annotations

import time

import numpy as np

from wcm_core.errors import RunError

from . import solver as _solver

#: default of :meth:`PressureSolve.begin_step`'s ``stab``: compute it
_COMPUTE = object()


def fixed_stress(registry, dt):
    """``(S/Δt, p^(k−1))`` of the fixed-stress term, or None when not published."""
    if not (registry.has("fixed_stress_storage") and registry.has("fixed_stress_pressure")):
        return None
    S, pk = registry.get("fixed_stress_storage"), registry.get("fixed_stress_pressure")
    if S is None or pk is None or not np.any(S):
        return None
    return np.asarray(S) / dt, np.asarray(pk)


def stabilisation(registry, pattern, geo, dt, p):
    """``(data/Δt, L/Δt, p(t))`` of the pressure stabilisation, or None.

    Parameters
    ----------
    registry : wcm_core.registry.FieldRegistry
    pattern : wcm_flow.assembly.DarcyPattern
    geo : dict
        The step's assembly (``x``, ``phi``).
    dt : float
    p : ndarray (n,)
        Pressure at the step start.
    """
    tau = registry.get("pressure_stabilisation") if registry.has(
        "pressure_stabilisation") else None
    if tau is None or not np.any(tau):
        return None
    lap = pattern.assemble(geo["x"], np.asarray(tau), geo["phi"], None).data / dt
    return lap, pattern.matrix(lap), p.copy()


class PressureSolve:
    """Pressure solves of the sub-steps of a run.

    Parameters
    ----------
    pattern : wcm_flow.assembly.DarcyPattern
    solver : DirectSolver or AMGSolver
    pressure_nodes : ndarray of bool (n,)
        Pressure-inlet nodes.
    rigid : bool
        The geometry never changes: an unchanged system gives the last answer back, and
        no extrapolation.

    Notes
    -----
    CG start: for the first solve of a coupling step on a moving geometry, the Lagrange
    polynomial through the last two or three step-end pressures (linear, then
    quadratic) evaluated at the step end; otherwise (later sub-steps, a rigid preform,
    fewer than two step ends since the start or the last :meth:`forget_history`) the last
    pressure. The direct solver ignores the start.
    """

    def __init__(self, pattern, solver, pressure_nodes, rigid):
        self.pattern, self.solver = pattern, solver
        self.pressure_nodes, self.rigid = pressure_nodes, rigid
        self.fixed_stress = None
        self.stab = None
        self._t_end = 0.0
        self._last = None        # (system key, pressure) of the last solve (rigid preform)
        self._history = []       # (t, p) at the last step ends

    def begin_step(self, registry, geo, dt, p, t_end, stab_step=None, stab=_COMPUTE):
        """Read the coupling terms of the step ending at ``t_end`` (start pressure p);
        ``stab_step = (Δt/α, p*)`` discretises the stabilisation's dp/dt as
        (α/Δt)(p − p*) (BDF2, :mod:`wcm_flow.time_scheme`; default backward Euler);
        ``stab``: the :func:`stabilisation` of exactly these arguments when the caller
        has it already (None: no stabilisation)."""
        self.fixed_stress = fixed_stress(registry, dt)
        h, p_ref = (dt, p) if stab_step is None else stab_step
        self.stab = (stabilisation(registry, self.pattern, geo, h, p_ref) if stab is _COMPUTE
                     else stab)
        self._t_end = t_end

    def end_step(self, t_end, p):
        """Remember the step-end pressure for the extrapolated start."""
        self._history = [*self._history[-2:], (t_end, p.copy())]

    def forget_history(self):
        """No extrapolation from pressures before a restore."""
        self._history = []

    def stabilisation_flux(self, inflow, p):
        """Net inflow with the stabilisation flux −(L/Δt)(p − p(t)) (rows sum to zero)."""
        if self.stab is not None:
            inflow -= self.stab[1] @ (p - self.stab[2])
        return inflow

    def _start(self, p_last, first):
        if not first or self.rigid or len(self._history) < 2:
            return p_last
        ts = [h[0] for h in self._history]
        guess = np.zeros_like(p_last)
        for i, (ti, pi) in enumerate(self._history):
            w = np.prod([(self._t_end - tj) / (ti - tj) for j, tj in enumerate(ts) if j != i])
            guess += w * pi
        return guess

    def solve(self, asm, fixed, p_in, b, p_last, stats, timings, t, first):
        """Pressure with p = p_in on ``fixed`` nodes and A p = b on the others.

        Parameters
        ----------
        asm : wcm_flow.assembly.Assembled
            The step's assembly (A's data).
        fixed : ndarray of bool (n,)
        p_in : ndarray (n,)
            Prescribed values (used on ``fixed``).
        b : ndarray (n,)
            Right-hand side (mm³/s).
        p_last : ndarray (n,)
            Pressure of the last sub-step (CG start).
        stats, timings : dict
            Counters of the coupling step and its wall-clock breakdown, updated.
        t : float
            Time of the sub-step start (error messages).
        first : bool
            First sub-step of the coupling step (extrapolated CG start).

        Returns
        -------
        ndarray (n,)

        Raises
        ------
        RunError
            The part is full and no node has a prescribed pressure (singular system).
        """
        free = ~fixed
        if not free.any():
            return np.where(self.pressure_nodes, p_in, 0.0)
        if not fixed.any():
            raise RunError(f"flow: the part is full at t = {t:g} s and has no vent and no "
                           f"pressure inlet: the pressure is undetermined (singular system)",
                           {"t": t})
        key = (fixed, p_in, b)
        if self.rigid and self._last is not None and all(
                np.array_equal(u, v) for u, v in zip(key, self._last[0])):
            return self._last[1].copy()      # same system as the last solve
        tb = time.perf_counter()
        data = asm.data
        if self.fixed_stress is not None:
            data = data.copy()
            data[self.pattern.diag] += self.fixed_stress[0]
            b = b + self.fixed_stress[0] * self.fixed_stress[1]
        if self.stab is not None:       # (τ/Δt) L (p − p(t))
            data = data + self.stab[0]
            b = b + self.stab[1] @ self.stab[2]
        data, rhs = _solver.apply_dirichlet(self.pattern, data, b, fixed, p_in)
        x0 = np.where(fixed, p_in, self._start(p_last, first))
        timings["boundary"] += time.perf_counter() - tb
        p = self.solver.solve(self.pattern.matrix(data), rhs, x0, free=free)
        ss = self.solver.stats
        timings["amg_setup"] += ss["setup_time"]
        timings["solve"] += ss["solve_time"]
        p[fixed] = p_in[fixed]
        stats["solves"] += 1
        stats["cg_iterations"] += ss["iterations"]
        stats["cg_iterations_max"] = max(stats["cg_iterations_max"], ss["iterations"])
        stats["amg_rebuilds"] += int(ss.get("rebuilt", False))
        stats["residual"] = max(stats["residual"], ss["residual"])
        self._last = (tuple(np.array(k, copy=True) for k in key), p.copy())
        return p
