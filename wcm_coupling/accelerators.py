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
  columns of earlier coupling steps may be reused; nearly dependent columns are filtered
  on a QR factorisation of V that is updated, not recomputed, from one update to the next.

The history is part of :meth:`snapshot` so that a restart continues identically.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import qr, qr_delete, qr_insert, solve_triangular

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
    """Interface quasi-Newton, inverse least squares (IQN-ILS).

    The QR factorisation of V is kept from one update to the next: a new column enters
    by one Givens update (:func:`scipy.linalg.qr_insert`), columns that leave the
    history (reuse, ``max_columns``) are the trailing ones, i.e. a truncation. The filter
    drops the first column with |R_ii| < filter·|R|, then looks again, as a
    re-factorisation without that column would, but each drop is a downdate
    (:func:`scipy.linalg.qr_delete`) of a copy instead of a new QR; α then comes from
    R α = −Qᵀ r.
    """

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
        self._qr = None             # (Q, R) economic, of V before the filter

    def start_step(self):
        if self._V:
            self._steps.append((np.array(self._V).T, np.array(self._W).T))
        keep = self.params.get("reuse", 8)
        self._steps = self._steps[-keep:] if keep else []
        self._V, self._W = [], []
        self._r_old = self._xt_old = None

    def update(self, x, x_tilde):
        r = x_tilde - x
        new = self._r_old is not None
        if new:
            self._V.insert(0, r - self._r_old)
            self._W.insert(0, x_tilde - self._xt_old)
        self._r_old, self._xt_old = r.copy(), x_tilde.copy()
        m = self._columns(len(r))
        if m == 0:
            self._qr = None
            self.omega = self.params.get("omega", 0.1)
            return x + self.omega * r
        Q, R, kept = self._filtered(self._factor(m, new))
        alpha = solve_triangular(R, -(Q.T @ r))
        self.omega = None
        W = self._w_columns(kept)
        return x_tilde + W @ alpha

    def _columns(self, n):
        """Number of columns of V: this step's, then earlier steps' (newest first)."""
        total = len(self._V) + sum(V.shape[1] for V, _ in self._steps)
        return min(total, self.params.get("max_columns", 50), n)

    def _v_columns(self, m):
        cols = list(self._V[:m])
        for V, _ in reversed(self._steps):
            if len(cols) >= m:
                break
            cols.extend(V.T[:m - len(cols)])
        return np.array(cols).T

    def _w_columns(self, idx):
        cols = list(self._W) + [c for _, W in reversed(self._steps) for c in W.T]
        return np.array([cols[i] for i in idx]).T

    def _factor(self, m, new):
        """(Q, R) of the first m columns of V: the stored factorisation with the new
        column inserted in front and the trailing columns cut (the factorisation of a
        column prefix is the prefix of the factorisation)."""
        k = 0 if self._qr is None else self._qr[1].shape[1]
        Q = R = None
        if self._qr is None or k < m - (1 if new else 0):   # (first update)
            pass
        elif new:
            j = m - 1
            try:
                Q, R = qr_insert(self._qr[0][:, :j], self._qr[1][:j, :j], self._V[0], 0,
                                 which="col")
            except np.linalg.LinAlgError:   # the column lies in span(Q): no economic update
                pass
        else:
            Q, R = self._qr[0][:, :m], self._qr[1][:m, :m]
        if Q is None:
            Q, R = qr(self._v_columns(m), mode="economic")
        self._qr = (Q, R)
        return Q, R

    def _filtered(self, qr_v):
        """Drop nearly dependent columns; returns (Q, R, kept column indices)."""
        Q, R = qr_v
        kept = np.arange(R.shape[1])
        eps = self.params.get("filter", 1e-10)
        while R.shape[1] > 1:
            d = np.abs(np.diag(R))
            bad = np.flatnonzero(d < eps * np.linalg.norm(R))
            if not bad.size:
                break
            Q, R = qr_delete(Q, R, int(bad[0]), 1, which="col")
            k = R.shape[1]      # (a square Q is taken for a full QR: R keeps a zero row)
            Q, R = Q[:, :k], R[:k]
            kept = np.delete(kept, bad[0])
        return Q, R, kept

    def snapshot(self):
        # copies in the arrays' own memory order: V and W columns are Fortran-ordered
        # views, and LAPACK on a C-ordered copy rounds differently (a restarted strong run
        # drifted by 1e-15 per sub-iteration)
        def cp(a):
            return None if a is None else a.copy(order="K")

        return {"_steps": [(cp(V), cp(W)) for V, W in self._steps],
                "_V": [cp(v) for v in self._V], "_W": [cp(w) for w in self._W],
                "_r_old": cp(self._r_old), "_xt_old": cp(self._xt_old),
                "_qr": None if self._qr is None else (cp(self._qr[0]), cp(self._qr[1])),
                "omega": self.omega}
