"""Linear solvers of the pressure system: sparse direct, and pyamg SA-preconditioned CG.

Both take the symmetric positive definite system with Dirichlet rows replaced by
scaled identity rows (:func:`apply_dirichlet`), so that the matrix shape and pattern
never change and an AMG hierarchy can be reused across steps (its fine level swapped
for the new matrix). The hierarchy comes from :func:`wcm_core.linalg.smoothed_aggregation`
(fixed seed, sparse-LU coarse solve) with the flow's strength, smoother and constant
near-null space.

Examples
--------
>>> import scipy.sparse as sp, numpy as np
>>> A = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(50, 50), format="csr")
>>> s = make_solver(SCHEMA.check({"kind": "amg", "rtol": 1e-10}, "solver", None))
>>> x = s.solve(A, np.ones(50))
>>> bool(np.allclose(A @ x, 1.0, atol=1e-8))
True
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from wcm_core import sparse_fast
from wcm_core.errors import RunError
from wcm_core.linalg import RebuildRule, smoothed_aggregation, swap_fine_matrix
from wcm_core.schema import Choice, Float, Int, Section

from . import krylov

#: pre- and post-smoother: symmetric Gauss-Seidel keeps the V-cycle symmetric (required by
#: CG); forward-before/backward-after also would, with one sweep less and ~35 % more
#: iterations (measured: no faster on the benchmark)
PRE = ("gauss_seidel", {"sweep": "symmetric"})
POST = ("gauss_seidel", {"sweep": "symmetric"})

#: strength = "auto": CG iterations allowed on a fresh symmetric-strength hierarchy before
#: the solver switches to evolution strength (symmetric needs 13-25 where it works, 18-33
#: on the benchmark meshes up to 300k nodes; on K3/K1 = 1e3, aspect 10 it does not converge)
AUTO_PROBE = 30

#: prolongator_degree = 0: degree 2 above this many unknowns (exponential law, 90°, first solve
#: from zero: 33 → 22 CG iterations on 300k nodes; on 38k nodes 25 → 22 but ~+20 % per
#: update, so degree 1 there)
AUTO_DEGREE2 = 100_000

SCHEMA = Section({
    "kind": Choice(("amg", "direct"), "amg", "Pressure solver: pyamg smoothed-aggregation "
                   "preconditioned CG, or a sparse direct solve (small problems, tests)."),
    "rtol": Float(1e-8, "CG tolerance on the residual, relative to the right-hand side.", "1",
                  gt=0, lt=1),
    "maxiter": Int(200, "Maximal CG iterations per solve.", ge=1),
    "strength": Choice(("auto", "symmetric", "evolution"), "auto", "AMG strength of "
                       "connection; \"evolution\" follows strong anisotropy and thin elements "
                       "(slower setup); \"auto\" starts with \"symmetric\" and switches to "
                       "\"evolution\" for the rest of the run when CG on a fresh symmetric "
                       "hierarchy needs more than 30 iterations."),
    "theta": Float(0.0, "Threshold of the symmetric strength of connection.", "1", ge=0, lt=1),
    "prolongator_degree": Int(0, "Jacobi steps smoothing the AMG tentative prolongator; 2 "
                              "gives fewer CG iterations on large meshes (denser coarse levels, "
                              "slower setup); 0 (auto): 2 above 100,000 unknowns, else 1.",
                              ge=0, le=3),
    "rebuild_factor": Float(1.5, "Rebuild the AMG hierarchy when a solve needs more than "
                            "this factor times the iterations right after the last rebuild.",
                            "1", ge=1),
}, "Linear solver of the pressure equation.")


def apply_dirichlet(pattern, data, b, fixed, values):
    """System with the rows and columns of ``fixed`` nodes eliminated, shape kept.

    Parameters
    ----------
    pattern : wcm_flow.assembly.DarcyPattern
    data : ndarray (nnz,)
        CSR data of A.
    b : ndarray (n,)
    fixed : ndarray of bool (n,)
    values : ndarray (n,)
        Prescribed values (read on ``fixed``).

    Returns
    -------
    data : ndarray (nnz,)
        Entries in fixed rows or columns are zero; the fixed diagonal keeps its value d
        (so the scaling of the matrix is unchanged).
    rhs : ndarray (n,)
        d·value on fixed rows, b - A_fd p_d on the free ones.
    """
    pd = np.where(fixed, values, 0.0)
    A = pattern.matrix(data)
    rhs = b - A @ pd
    out = data.copy()
    out[fixed[pattern.rows] | fixed[pattern.indices]] = 0.0
    d = data[pattern.diag]
    out[pattern.diag[fixed]] = d[fixed]
    rhs[fixed] = d[fixed] * pd[fixed]
    return out, rhs


class DirectSolver:
    """Sparse LU solve (scipy SuperLU); for small problems and tests.

    Parameters
    ----------
    params : dict
        The validated ``[flow.solver]`` table.

    Attributes
    ----------
    stats : dict
        Of the last solve: ``iterations`` (0), ``residual`` (relative), ``solve_time``.
    """

    def __init__(self, params):
        self.params = params
        self.stats = {"iterations": 0, "rebuilds": 0, "setup_time": 0.0, "solve_time": 0.0}
        self._block = None      # (free mask, indptr, indices, idx, CSC map) of the last solve

    def _free_block(self, A, free):
        """``A[free][:, free]`` as CSC; the positions of its entries in A's data are kept
        while the free set and A's pattern stay (fancy indexing and the CSC conversion
        cost more than the factorisation on small meshes)."""
        A = A.tocsr()
        c = self._block
        if not (c is not None and sparse_fast.same_array(c[0], free)
                and (c[1] is A.indptr or sparse_fast.same_array(c[1], A.indptr))
                and (c[2] is A.indices or sparse_fast.same_array(c[2], A.indices))):
            idx = np.flatnonzero(free)
            marks = sp.csr_matrix((np.arange(1, A.nnz + 1, dtype=float), A.indices,
                                   A.indptr), shape=A.shape)
            M = marks[idx][:, idx].tocsc()
            M.sort_indices()
            c = self._block = (free.copy(), A.indptr.copy(), A.indices.copy(), idx,
                               M.data.astype(np.int64) - 1, M.indices, M.indptr)
        idx, pos, indices, indptr = c[3], c[4], c[5], c[6]
        Aff = sparse_fast.csc(A.data[pos], indices, indptr, (len(idx), len(idx)))
        return idx, Aff

    def solve(self, A, b, x0=None, free=None):
        """Solve ``A x = b``.

        Parameters
        ----------
        A : scipy.sparse matrix (n × n)
        b : ndarray (n,)
        x0 : ndarray, optional
            Ignored (the interface of :class:`AMGSolver`).
        free : ndarray of bool (n,), optional
            The other rows are scaled identity rows of the Dirichlet elimination: only
            the free block is factorised.

        Returns
        -------
        ndarray (n,)

        Raises
        ------
        RunError
            Non-finite solution (a singular system).
        """
        t0 = time.perf_counter()
        if free is None:
            x = spla.spsolve(A.tocsc(), b)
        else:
            x = b / A.diagonal()
            idx, Aff = self._free_block(A, free)
            x[idx] = spla.spsolve(Aff, b[idx])
        r = np.linalg.norm(A @ x - b)
        nb = np.linalg.norm(b)
        self.stats.update(iterations=0, residual=float(r / nb) if nb > 0 else float(r),
                          solve_time=time.perf_counter() - t0)
        if not np.all(np.isfinite(x)):
            raise RunError("flow: the direct pressure solve gave non-finite values (singular "
                           "system: is there a vent or a pressure inlet?)", {"solver": "direct"})
        return x


class AMGSolver:
    """CG preconditioned by a reusable pyamg smoothed-aggregation hierarchy.

    Reuse rule: the hierarchy built for one matrix preconditions the next ones (the
    fine-level matrix and its smoother are swapped, the coarse levels kept) until a solve
    needs more than ``rebuild_factor`` × the iterations of the first solve after the
    last rebuild, or fails to converge; then it is rebuilt (and a failed solve retried).
    A solve that fails on a fresh hierarchy raises a RunError with the residual history.

    Parameters
    ----------
    params : dict
        The validated ``[flow.solver]`` table.

    Attributes
    ----------
    strength : str
        Strength of connection in use (``"auto"`` may switch it to ``"evolution"``).
    base_iterations : int or None
        CG iterations of the first solve after the last rebuild (the reuse rule's
        reference).
    stats : dict
        Of the last solve: ``iterations``, ``residual``, ``setup_time``, ``solve_time``,
        ``rebuilt``, ``discarded_iterations``; ``rebuilds`` counts all builds.
    """

    def __init__(self, params):
        self.params = params
        self.ml = None
        self.rule = RebuildRule(params["rebuild_factor"])
        self.strength = "symmetric" if params["strength"] == "auto" else params["strength"]
        self.stats = {"iterations": 0, "rebuilds": 0, "setup_time": 0.0, "solve_time": 0.0,
                      "rebuilt": False, "strength": self.strength, "discarded_iterations": 0}

    def _build(self, A):
        p = self.params
        # evolution with the D_A projection copes with thin elements whose strong
        # through-thickness coupling the symmetric measure misreads (Q1 anisotropy puts
        # large positive off-diagonals in the matrix); it costs a slower setup
        strength = (("symmetric", {"theta": p["theta"]}) if self.strength == "symmetric"
                    else ("evolution", {"k": 2, "proj_type": "D_A", "epsilon": 2.0}))
        degree = p["prolongator_degree"] or (2 if A.shape[0] > AUTO_DEGREE2 else 1)
        smooth = ("jacobi", {"omega": 4.0 / 3.0, "degree": degree})
        t0 = time.perf_counter()
        # pyamg may compact its input in place (evolution strength): give it a copy
        self._built_from = A.copy()     # a restart rebuilds the same hierarchy from it
        self.ml = smoothed_aggregation(A.copy(), B=np.ones((A.shape[0], 1)),
                                       strength=strength, presmoother=PRE, postsmoother=POST,
                                       smooth=smooth)
        self.stats["setup_time"] += time.perf_counter() - t0
        self.stats["rebuilds"] += 1
        self.rule.reset()

    def warm_state(self):
        """The reused hierarchy as a restart rebuilds it: the matrix it was built from
        (built under a fixed seed, the same matrix gives the same hierarchy), the strength
        measure and the rebuild rule's reference count."""
        return {"built_from": None if self.ml is None else self._built_from,
                "strength": self.strength, "base": self.rule.base}

    def restore_warm_state(self, state):
        """Rebuild the hierarchy of :meth:`warm_state` (not counted as a rebuild)."""
        self.strength = self.stats["strength"] = state["strength"]
        if state["built_from"] is None:
            self.ml = None
        else:
            n, t = self.stats["rebuilds"], self.stats["setup_time"]
            self._build(state["built_from"])
            self.stats["rebuilds"], self.stats["setup_time"] = n, t
        self.rule.base = state["base"]

    @property
    def base_iterations(self):
        """CG iterations of the first solve after the last rebuild (None before it)."""
        return self.rule.base

    def _cg(self, A, b, x0, maxiter=None):
        return krylov.pcg(A, b, x0, self.ml, self.params["rtol"],
                          maxiter or self.params["maxiter"])

    def _probing(self):
        """True while ``strength = "auto"`` still runs on the symmetric measure."""
        return self.params["strength"] == "auto" and self.strength == "symmetric"

    def solve(self, A, b, x0=None, free=None):
        """Solve ``A x = b`` to ``rtol`` (relative to ‖b‖), warm-started from ``x0``.

        Parameters
        ----------
        A : scipy.sparse.csr_matrix (n × n)
            Symmetric positive definite (Dirichlet rows eliminated, pattern kept).
        b : ndarray (n,)
        x0 : ndarray (n,), optional
            CG start; None: zero.
        free : ndarray of bool, optional
            Accepted for the interface of :class:`DirectSolver` and not used: the
            full-size system keeps the hierarchy reusable.

        Returns
        -------
        ndarray (n,)

        Raises
        ------
        RunError
            CG did not converge on a fresh hierarchy (the residual history in its
            diagnostic).
        """
        self.stats["setup_time"] = 0.0
        self.stats["rebuilt"] = False
        nb = np.linalg.norm(b)
        if nb == 0.0:
            self.stats.update(iterations=0, residual=0.0, solve_time=0.0,
                              discarded_iterations=0)
            return np.zeros_like(b)
        if self.ml is not None and len(self.ml.levels) == 1:
            self.ml = None  # a one-level hierarchy is a direct coarse solve: nothing to reuse
        fresh = self.ml is None
        if fresh:
            self._build(A)
            self.stats["rebuilt"] = True
        else:
            t0 = time.perf_counter()
            # MultilevelSolver.change_solve_matrix rebuilds the smoothers with their default
            # (forward) sweep: the preconditioner turns non-symmetric and CG stalls. Swap
            # the fine matrix and set the symmetric smoothers again instead.
            swap_fine_matrix(self.ml, A, PRE, POST)
            self.stats["setup_time"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        discarded, switched = 0, False
        probe = fresh and self._probing()
        x, info, res = self._cg(A, b, x0, min(AUTO_PROBE, self.params["maxiter"])
                                if probe else None)
        if info != 0 and (not fresh or probe):  # stale hierarchy: rebuild and retry once
            discarded = len(res) - 1
            if probe:   # symmetric strength misreads this matrix: evolution from now on
                switched = True
                self.strength = self.stats["strength"] = "evolution"
                x0 = x  # CG lowered the energy norm of the error: keep its iterate
            t1 = time.perf_counter()
            self._build(A)
            t0 += time.perf_counter() - t1     # the rebuild counts as setup, not solve
            self.stats["rebuilt"] = True
            x, info, res = self._cg(A, b, x0)
        self.stats["solve_time"] = time.perf_counter() - t0
        n_it = len(res) - 1      # one entry per CG iteration after the start
        rel = float(np.linalg.norm(b - A @ x) / nb)
        # iterations: of the solve that gave x; discarded_iterations: of a failed first try
        # (stale hierarchy, or the symmetric probe of strength = "auto")
        self.stats.update(iterations=n_it, residual=rel, discarded_iterations=discarded)
        if info != 0 or not np.all(np.isfinite(x)) or (
                rel > 10 * self.params["rtol"] and rel * nb > 10 * krylov.roundoff_floor(A, x)):
            raise RunError(
                f"flow: AMG-CG did not converge to rtol {self.params['rtol']:g} "
                f"(relative residual {rel:.3g} after {n_it} iterations, maxiter "
                f"{self.params['maxiter']}; try solver.strength = \"evolution\" for thin "
                f"elements or strong anisotropy)",
                {"solver": "amg", "residuals": [float(r / nb) for r in res]})
        # after the auto switch the solve only finished the probe's iterate: the next
        # solve sets the reference count (else every later solve would trigger a rebuild)
        if self.rule.stale(n_it, count=not switched):
            self.ml = None  # rebuild before the next solve
        return x


def make_solver(params):
    """Solver object of a validated ``[flow.solver]`` table.

    Parameters
    ----------
    params : dict
        ``kind`` selects :class:`AMGSolver` (``"amg"``) or :class:`DirectSolver`.

    Returns
    -------
    AMGSolver or DirectSolver
    """
    return (AMGSolver if params["kind"] == "amg" else DirectSolver)(params)
