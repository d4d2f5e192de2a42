"""Fixed-point accelerators for partitioned (sub-iterated) coupling.

Each accelerator turns the fixed-point map x -> x̃ = H(x) of one coupling step into a
sequence x_k that converges to x* = H(x*) faster, or at all, than plain iteration.
All work on flat float vectors (here: the nodal pressure that the flow returns to the
forming).

- :class:`ConstantRelaxation`: x_{k+1} = x_k + ω r_k, r_k = x̃_k − x_k.
- :class:`AitkenRelaxation`: dynamic ω from the last two residuals (Irons–Tuck form),
  ω_k = −ω_{k−1} r_{k−1}·(r_k − r_{k−1}) / |r_k − r_{k−1}|² (Küttler & Wall 2008,
  "Fixed-point fluid-structure interaction solvers with dynamic relaxation").
- :class:`IQNILS`: interface quasi-Newton with an inverse Jacobian from least squares
  (Degroote, Bathe & Vierendeels 2009, "Performance of a new partitioned
  procedure versus a monolithic procedure in fluid-structure interaction"; as in
  preCICE): with V = [Δr_i], W = [Δx̃_i], α = argmin |V α + r_k|, x_{k+1} = x̃_k + W α;
  columns of earlier coupling steps may be reused; nearly dependent columns are filtered by QR.

The history is part of :meth:`snapshot` so that a restart continues identically.
"""

from __future__ import annotations

import numpy as np

from wcm_core.plugins import Registry
from wcm_core.schema import Float, Int, Section

relaxations = Registry("relaxation")


class Accelerator:
    """Base class: ``start_step()``, then ``update(x, x_tilde)`` once per sub-iteration."""

    parameters = Section({})

    def __init__(self, params=None):
        self.params = dict(params or {})
        self.omega = None

    def start_step(self):
        """Called at the start of a coupling step."""

    def update(self, x, x_tilde):
        raise NotImplementedError

    def snapshot(self):
        return dict(vars(self))

    def restore(self, state):
        vars(self).update(state)


@relaxations.register("constant")
class ConstantRelaxation(Accelerator):
    """x_{k+1} = x_k + ω (x̃_k − x_k) with a fixed ω."""

    parameters = Section({
        "omega": Float(1.0, "Relaxation factor ω.", gt=0, le=2),
    })

    def update(self, x, x_tilde):
        self.omega = self.params.get("omega", 1.0)
        return x + self.omega * (x_tilde - x)


@relaxations.register("aitken")
class AitkenRelaxation(Accelerator):
    """Aitken Δ² dynamic relaxation (Irons–Tuck), ω restarted from ω0 each step."""

    parameters = Section({
        "omega": Float(0.5, "Initial relaxation factor ω0 of each coupling step.", gt=0, le=1),
        "omega_max": Float(1.0e3, "Bound on |ω|.", gt=0),
    })

    def start_step(self):
        self._r_old = None
        self.omega = self.params.get("omega", 0.5)

    def update(self, x, x_tilde):
        r = x_tilde - x
        if getattr(self, "_r_old", None) is not None:
            dr = r - self._r_old
            den = float(dr @ dr)
            if den > 0.0:
                w = -self.omega * float(self._r_old @ dr) / den
                cap = self.params.get("omega_max", 1e3)
                self.omega = float(np.clip(w, -cap, cap))
        elif self.omega is None:
            self.omega = self.params.get("omega", 0.5)
        self._r_old = r.copy()
        return x + self.omega * r


@relaxations.register("iqn-ils")
class IQNILS(Accelerator):
    """Interface quasi-Newton, inverse least squares (IQN-ILS)."""

    parameters = Section({
        "omega": Float(0.1, "Relaxation of the first iteration (no history yet).", gt=0, le=1),
        "reuse": Int(8, "Coupling steps whose columns are kept for the next ones.", ge=0),
        "max_columns": Int(50, "Largest number of columns of V and W.", ge=1),
        "filter": Float(1e-10, "QR filter: drop columns with |R_ii| < filter·|R|.", gt=0,
                        lt=1),
    })

    def __init__(self, params=None):
        super().__init__(params)
        self._steps = []            # columns of earlier coupling steps: list of (V, W)
        self._V, self._W = [], []   # this step's columns
        self._r_old = self._xt_old = None

    def start_step(self):
        if self._V:
            self._steps.append((np.array(self._V).T, np.array(self._W).T))
        keep = self.params.get("reuse", 8)
        self._steps = self._steps[-keep:] if keep else []
        self._V, self._W = [], []
        self._r_old = self._xt_old = None

    def update(self, x, x_tilde):
        r = x_tilde - x
        if self._r_old is not None:
            self._V.insert(0, r - self._r_old)
            self._W.insert(0, x_tilde - self._xt_old)
        self._r_old, self._xt_old = r.copy(), x_tilde.copy()
        V, W = self._matrices(len(r))
        if V is None:
            self.omega = self.params.get("omega", 0.1)
            return x + self.omega * r
        V, W = self._filtered(V, W)
        alpha, *_ = np.linalg.lstsq(V, -r, rcond=None)
        self.omega = None
        return x_tilde + W @ alpha

    def _matrices(self, n):
        cols_v = list(self._V) + [c for V, _ in reversed(self._steps) for c in V.T]
        cols_w = list(self._W) + [c for _, W in reversed(self._steps) for c in W.T]
        m = min(len(cols_v), self.params.get("max_columns", 50), n)
        if m == 0:
            return None, None
        return np.array(cols_v[:m]).T, np.array(cols_w[:m]).T

    def _filtered(self, V, W):
        eps = self.params.get("filter", 1e-10)
        while V.shape[1] > 1:
            _, R = np.linalg.qr(V)
            d = np.abs(np.diag(R))
            bad = np.flatnonzero(d < eps * np.linalg.norm(R))
            if not bad.size:
                break
            keep = np.ones(V.shape[1], dtype=bool)
            keep[bad[0]] = False
            V, W = V[:, keep], W[:, keep]
        return V, W

    def snapshot(self):
        return {"_steps": [(V.copy(), W.copy()) for V, W in self._steps],
                "_V": [v.copy() for v in self._V], "_W": [w.copy() for w in self._W],
                "_r_old": None if self._r_old is None else self._r_old.copy(),
                "_xt_old": None if self._xt_old is None else self._xt_old.copy(),
                "omega": self.omega}
