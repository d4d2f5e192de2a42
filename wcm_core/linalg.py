"""The linear algebra the submodels and coupling schemes share.

One place for what forming, flow and coupling each solved on their own before:

- :func:`smoothed_aggregation`: a pyamg smoothed-aggregation hierarchy built under a
  fixed numpy seed (reproducible runs) with a sparse-LU coarse solve;
- :func:`rigid_modes`: the six rigid-body modes of a node cloud, the near-null space of
  elasticity for the AMG;
- :func:`shifted_direct_solve`: SuperLU with a tiny diagonal shift (a rigid mode that
  nothing holds must not make the factorisation singular);
- :func:`static_pivot_solve`: SuperLU with static diagonal pivots, for coupled systems
  whose diagonal blocks are both positive, with partial pivoting as fallback;
- :class:`RebuildRule` and :func:`swap_fine_matrix`: the reuse of an AMG hierarchy
  across matrices of one shape (the flow's pressure solve, the forming AMG, the
  monolithic block preconditioner), until the iterations grow;
- :class:`ReusedAMG`: CG/GMRES preconditioned by a smoothed-aggregation hierarchy that
  is reused across matrices of one shape until the iterations grow (the rebuild rule).

>>> import numpy as np, scipy.sparse as sp
>>> K = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(500, 500), format="csr")
>>> x, its = ReusedAMG(1e-10).solve(K, np.ones(500))
>>> bool(np.linalg.norm(K @ x - 1.0) < 1e-8 * np.sqrt(500))
True
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import RunError
from .reproducible import fixed_seed


def smoothed_aggregation(A, B=None, symmetry="hermitian", max_coarse=500, **options):
    """A pyamg smoothed-aggregation hierarchy, reproducible and with a sparse coarse solve.

    Parameters
    ----------
    A : scipy.sparse matrix
        The matrix (CSR preferred).
    B : ndarray, optional
        Near-null space (n, k); None: constants.
    symmetry : {"hermitian", "symmetric", "nonsymmetric"}
        Passed to pyamg.
    max_coarse : int
        Size of the coarsest level.
    **options
        Further keyword arguments of ``pyamg.smoothed_aggregation_solver``.

    Returns
    -------
    pyamg.multilevel.MultilevelSolver

    Notes
    -----
    pyamg estimates spectral radii from a random start vector of numpy's global
    generator: without the fixed seed two identical runs build slightly different
    hierarchies. The coarse solve is sparse LU: pyamg's default dense pseudo-inverse goes
    through multithreaded BLAS, which on a busy 2-core machine made CG 45x slower.
    """
    import pyamg

    options.setdefault("coarse_solver", "splu")
    with fixed_seed():
        return pyamg.smoothed_aggregation_solver(A, B=B, symmetry=symmetry,
                                                 max_coarse=max_coarse, **options)


def rigid_modes(x):
    """Six rigid-body modes at positions x.

    Parameters
    ----------
    x : ndarray (n, 3)
        Node positions.

    Returns
    -------
    ndarray (3n, 6)
        Three translations and three rotations about the centroid, node-major.
    """
    n = len(x)
    c = x - x.mean(axis=0)
    B = np.zeros((n, 3, 6))
    for i in range(3):
        B[:, i, i] = 1.0
    B[:, 1, 3], B[:, 2, 3] = -c[:, 2], c[:, 1]
    B[:, 0, 4], B[:, 2, 4] = c[:, 2], -c[:, 0]
    B[:, 0, 5], B[:, 1, 5] = -c[:, 1], c[:, 0]
    return B.reshape(3 * n, 6)


def shifted_direct_solve(K, b, shift=1e-12):
    """Solve K x = b by SuperLU after adding ``shift · max|diag K|`` to the diagonal.

    The shift keeps a rigid mode that nothing holds (all contact nodes slipping, no pin)
    from making the factorisation singular; Newton's residual, not the correction, decides
    convergence, so the converged answer does not depend on it.
    """
    n = K.shape[0]
    s = shift * float(np.abs(K.diagonal()).max()) if n else 0.0
    return spla.splu((K + sp.diags(np.full(n, s))).tocsc()).solve(b)


def static_pivot_solve(J, rhs, shift=1e-13):
    """SuperLU with static diagonal pivots, partial pivoting if their answer is poor.

    For a coupled Jacobian whose diagonal blocks are both positive (skeleton stiffness,
    Darcy matrix) the static pivots of ``SymmetricMode`` work and keep the fill of a
    structurally symmetric matrix small (3.5k unknowns: 18 instead of 29 ms per
    factorisation). A relative shift of the diagonal is added as in
    :func:`shifted_direct_solve`.
    """
    n = J.shape[0]
    d = np.abs(J.diagonal())
    J = (J + sp.diags(shift * (d.max() if n else 0.0) * np.ones(n))).tocsc()
    try:
        x = spla.splu(J, diag_pivot_thresh=0.0, options={"SymmetricMode": True}).solve(rhs)
        if np.linalg.norm(J @ x - rhs) <= 1e-8 * max(float(np.linalg.norm(rhs)), 1e-300):
            return x
    except RuntimeError:
        pass
    return spla.splu(J).solve(rhs)


#: pyamg smoothers by name: symmetric sweeps keep the V-cycle symmetric (CG needs it)
SMOOTHERS = {
    "gauss_seidel": (("gauss_seidel", {"sweep": "symmetric"}),) * 2,
    "gauss_seidel_fb": (("gauss_seidel", {"sweep": "forward"}),
                        ("gauss_seidel", {"sweep": "backward"})),
    "jacobi": (("jacobi", {"omega": 0.6, "iterations": 2}),) * 2,
}

#: smoothers of the finest level that are no pyamg smoother: the coarse levels take the
#: symmetric Gauss–Seidel of SMOOTHERS (a line found on the fine matrix is no line of
#: the aggregated ones)
FINE_SMOOTHERS = ("line_gauss_seidel",)

#: strong coupling of the line smoother's lines, −a_ij ≥ LINE_THETA √(a_ii a_jj)
#: (measured on the compaction stacks: 0.25 and 0.4 gave the same iterations, 0.4 the
#: shorter lines and cheaper sweeps, docs/performance.md)
LINE_THETA = 0.4


def swap_fine_matrix(ml, A, pre, post):
    """Put matrix A on the finest level of hierarchy ``ml`` and set its smoothers again.

    pyamg's ``change_solve_matrix`` would reset the smoothers to a forward sweep (a
    symmetric V-cycle turns non-symmetric and CG stalls): swap the matrix, keep the
    coarse levels, and set ``pre`` / ``post`` smoothers anew.
    """
    from pyamg.relaxation.smoothing import change_smoothers  # lazy: ~0.1 s import

    ml.levels[0].A = A
    change_smoothers(ml, pre, post)


def prime_coarse_solve(ml):
    """Factor the coarsest level of ``ml`` now, as its first V-cycle would.

    pyamg's ``splu`` coarse solver factors the coarsest matrix at its first call and keeps
    that factorisation: in a one-level hierarchy whose (fine = coarse) matrix is swapped
    the V-cycle then solves with the LU of the matrix of the first solve after the build.
    A restart that rebuilds the hierarchy primes it on the matrix it was built from, so
    the continued run keeps the same (stale) factorisation as the uninterrupted one.
    """
    last = ml.levels[-1].A
    ml.coarse_solver(last, np.zeros(last.shape[0], dtype=last.dtype))


class RebuildRule:
    """When a reused hierarchy is stale: a solve needing more than ``factor`` times the
    iterations of the first solve after the last build.

    Parameters
    ----------
    factor : float

    Attributes
    ----------
    base : int or None
        Iterations of the first solve after the last build (None right after a build).
    """

    def __init__(self, factor):
        self.factor = factor
        self.base = None

    def reset(self):
        """A hierarchy was (re)built: the next solve sets the reference count."""
        self.base = None

    def stale(self, iterations, count=True):
        """Record a solve of ``iterations``; True when the hierarchy should be rebuilt
        before the next solve. ``count = False``: the solve does not set the reference
        count (it only finished another solve's iterate)."""
        if self.base is None:
            if count:
                self.base = max(iterations, 1)
            return False
        return iterations > self.factor * self.base


class ReusedAMG:
    """CG (GMRES for a non-symmetric matrix) preconditioned by a reused pyamg hierarchy.

    Reuse rule (the one of the flow's pressure solver): the hierarchy built for one
    matrix preconditions the next ones of the same shape and symmetry (the fine-level
    matrix and its smoothers swapped, the coarse levels kept) until a solve needs more
    than ``rebuild_factor`` times the iterations of the first solve after the last
    build, or fails; then it is rebuilt (a failed solve is retried on the new one). A
    solve that fails on a fresh hierarchy raises a RunError.

    Parameters
    ----------
    rtol : float
        Default relative tolerance ‖b − K x‖ ≤ rtol ‖b‖.
    maxiter : int
        Krylov iterations per solve.
    rebuild_factor : float
    strength : {"symmetric", "evolution"}
        Strength of connection; ``theta`` the drop tolerance of "symmetric".
    smoother : str
        A key of :data:`SMOOTHERS`, or ``"line_gauss_seidel"``: symmetric line
        Gauss–Seidel on the finest level (:class:`wcm_core.line_smoother.LineSmoother`,
        lines of strongly coupled unknowns found on the matrix), symmetric Gauss–Seidel
        on the coarse levels.
    max_coarse : int
        Coarsest level size (in near-null blocks).
    single : bool
        Build the hierarchy in float32 (the Krylov iteration stays in float64): the
        V-cycle moves half the bytes.
    prune : float
        Entries below ``prune`` · √(|a_ii| |a_jj|) are dropped before the hierarchy, the
        smoothers and the Krylov mat-vecs see the matrix (round-off of the assembly,
        :func:`wcm_core.prune.prune_roundoff`); 0 keeps every entry.
    smooth : bool
        Smoothed aggregation (pyamg's Jacobi-smoothed prolongator); False: plain
        aggregation, the tentative prolongator from the near-null space alone (a tenth
        of the set-up and sparser coarse levels; as many iterations on the ply stacks
        once the weak couplings are dropped, docs/performance.md).
    drop : float
        The hierarchy and its smoothers are built on a sparser matrix: entries below
        ``drop`` · √(|a_ii| |a_jj|) dropped, their magnitude added to the diagonal (the
        Krylov iteration keeps the matrix pruned by ``prune`` only); 0: the same matrix.
    label, hint : str
        Who solves and what to try instead, for the error message.

    Attributes
    ----------
    stats : dict
        ``builds``, ``solves``, ``iterations`` (of the last solve), ``total_iterations``.
    """

    def __init__(self, rtol, maxiter=400, rebuild_factor=1.5, strength="symmetric",
                 theta=0.0, smoother="gauss_seidel", max_coarse=50, single=False,
                 prune=1e-12, drop=0.0, smooth=True, label="linear solve",
                 hint="try a direct solver"):
        self.rtol, self.maxiter, self.rule = rtol, maxiter, RebuildRule(rebuild_factor)
        self.strength = (("symmetric", {"theta": theta}) if strength == "symmetric"
                         else ("evolution", {"k": 2, "proj_type": "D_A", "epsilon": 4.0}))
        self.line = smoother in FINE_SMOOTHERS
        self.pre, self.post = SMOOTHERS["gauss_seidel" if self.line else smoother]
        self._lines = None
        self.max_coarse, self.label, self.hint = max_coarse, label, hint
        self.dtype = np.float32 if single else np.float64
        self.prune, self.drop, self.smooth = prune, drop, smooth
        self.ml, self.key = None, None
        self.stats = {"builds": 0, "solves": 0, "iterations": 0, "total_iterations": 0}

    def _build(self, K, near_null, symmetric):
        from pyamg.relaxation.smoothing import change_smoothers

        B = None if near_null is None else near_null()
        self._built_from = (K.copy(), B, symmetric)     # what a restart rebuilds from
        self.ml = smoothed_aggregation(K, B=B, symmetry="hermitian" if symmetric
                                       else "nonsymmetric", strength=self.strength,
                                       presmoother=self.pre, postsmoother=self.post,
                                       max_coarse=self.max_coarse,
                                       **({} if self.smooth else {"smooth": None}))
        if self.dtype != np.float64:
            # built in double (pyamg's float32 tentative prolongator turned aggregates
            # with fewer free components than modes into NaN), then cast
            for level in self.ml.levels:
                level.A = level.A.astype(self.dtype)
                if hasattr(level, "P"):
                    level.P, level.R = level.P.astype(self.dtype), level.R.astype(self.dtype)
            change_smoothers(self.ml, self.pre, self.post)
        if self.line:
            from .line_smoother import LineSmoother

            self._lines = LineSmoother(self.ml.levels[0].A, theta=LINE_THETA)
            self._set_fine_smoother()
        self._coarse_regular()
        self.key = (K.shape[0], symmetric)
        self.rule.reset()
        self.stats["builds"] += 1

    def _set_fine_smoother(self):
        """The line smoother on the finest level (after a build or a matrix swap)."""
        level = self.ml.levels[0]
        if len(self.ml.levels) > 1:
            self._lines.set_matrix(level.A)
            level.presmoother = level.postsmoother = self._lines

    def warm_state(self):
        """The reused hierarchy as a restart rebuilds it: the matrix, near-null space and
        symmetry it was built from (under a fixed seed the same inputs give the same
        hierarchy) and the rebuild rule's reference count; None without a hierarchy."""
        if self.ml is None:
            return None
        return {"built_from": self._built_from, "base": self.rule.base}

    def restore_warm_state(self, state):
        """Rebuild the hierarchy of :meth:`warm_state` (not counted as a build)."""
        if state is None:
            self.ml = None
            return
        K, B, symmetric = state["built_from"]
        builds = self.stats["builds"]
        self._build(K, None if B is None else (lambda: B), symmetric)
        prime_coarse_solve(self.ml)
        self.stats["builds"] = builds
        self.rule.base = state["base"]

    def _coarse_regular(self):
        """Make the coarsest level solvable: an aggregate with fewer free components than
        near-null vectors leaves zero rows and columns there (unit diagonal: their
        prolongator columns are zero, the value does not matter); a coarse matrix that is
        still singular gets pyamg's pseudo-inverse (it is small: max_coarse blocks)."""
        import pyamg

        last = self.ml.levels[-1]
        d = last.A.diagonal()
        if np.any(d == 0.0):
            last.A = (last.A + sp.diags((d == 0.0).astype(last.A.dtype))).tocsr()
        try:
            spla.splu(last.A.tocsc().astype(float))
        except RuntimeError:
            self.ml.coarse_solver = pyamg.multilevel.coarse_grid_solver("pinv")

    def _krylov(self, K, b, symmetric, rtol):
        from . import krylov

        if symmetric:
            x, info, res = krylov.pcg(K, b, None, self.ml, rtol, self.maxiter)
            return x, info == 0, len(res) - 1
        x, its, rel = krylov.gmres(K, b, lambda r: krylov.vcycle(self.ml, r), rtol,
                                   restart=100, maxiter=self.maxiter)
        return x, True, its                 # (solve checks the true residual)

    def solve(self, K, b, near_null=None, rtol=None):
        """Solve K x = b; returns (x, Krylov iterations).

        A hierarchy is rebuilt and the solve retried when the reused one does not reach
        ten times the tolerance.

        Parameters
        ----------
        K : scipy.sparse.csr_matrix
        b : ndarray
        near_null : callable, optional
            Returns the near-null space (n, k); called only when a hierarchy is built.
        rtol : float, optional
            Tolerance of this solve (default: the solver's).

        Raises
        ------
        RunError
            The Krylov solve did not reach ten times its tolerance on a fresh hierarchy.
        """
        from .prune import prune_roundoff

        rtol = self.rtol if rtol is None else rtol
        full = K.tocsr()
        self.stats["solves"] += 1
        nb = float(np.linalg.norm(b))
        if nb == 0.0:
            return np.zeros_like(b), 0
        # the round-off entries of the assembly out: every sweep and mat-vec touches less
        K = prune_roundoff(full, self.prune) if self.prune else full
        # the preconditioner's matrix: weak couplings dropped, diagonally compensated
        Kp = prune_roundoff(full, self.drop, compensate=True) if self.drop > self.prune else K
        # the tangent is symmetric unless friction slips on the Coulomb branch
        symmetric = float(abs(K - K.T).max()) <= 1e-10 * float(abs(K).max())
        fresh = self.ml is None or self.key != (K.shape[0], symmetric)
        if fresh:
            self._build(Kp, near_null, symmetric)
        else:
            swap_fine_matrix(self.ml, Kp.astype(self.dtype), self.pre, self.post)
            if self.line:       # the lines of the build kept, their factors renewed
                self._set_fine_smoother()
        x, ok, its = self._krylov(K, b, symmetric, rtol)
        ok = ok and float(np.linalg.norm(b - K @ x)) <= 10 * rtol * nb
        spent = 0
        if not ok and not fresh:                 # stale hierarchy: rebuild, retry once
            spent = its
            self._build(Kp, near_null, symmetric)
            fresh = True
            x, ok, its = self._krylov(K, b, symmetric, rtol)
        rel = float(np.linalg.norm(b - full @ x)) / nb
        if not rel <= 10 * rtol:     # (also when CG stopped at its round-off floor)
            raise RunError(f"{self.label}: the AMG-Krylov solve stopped at relative "
                           f"residual {rel:.3g} after {its} iterations (target {rtol:g}); "
                           f"{self.hint}", {"iterations": its, "residual": rel})
        if self.rule.stale(its):
            self.ml = None                       # rebuild before the next solve
        its += spent
        self.stats["iterations"] = its
        self.stats["total_iterations"] += its
        return x, its


__all__ = ["FINE_SMOOTHERS", "LINE_THETA", "SMOOTHERS", "RebuildRule", "ReusedAMG",
           "prime_coarse_solve", "rigid_modes", "shifted_direct_solve",
           "smoothed_aggregation", "static_pivot_solve", "swap_fine_matrix"]
