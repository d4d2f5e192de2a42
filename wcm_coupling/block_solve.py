"""The iterative solve of the monolithic u–p Jacobian on large meshes.

GMRES on J = [[K, −G], [Gᵀ/Δt, A]] with the block lower-triangular preconditioner
[[K̂, 0], [Gᵀ/Δt, Ŝ]]: K̂ one smoothed-aggregation V-cycle on the skeleton stiffness (its
near-null space the rigid-body modes), Ŝ one on the Schur approximation
S = A + Gᵀ diag(K)⁻¹ G/Δt.

:class:`BlockSolver` keeps both hierarchies across Newton iterations and coupling steps
with the rebuild rule of :class:`wcm_core.linalg.ReusedAMG`: a new matrix of the same
shapes replaces the fine level of each hierarchy (smoothers set again, the coarse levels
kept) until a GMRES solve needs more than ``rebuild_factor`` times the iterations of the
first solve after the last build, or fails (then it is rebuilt and the solve retried).
Building the two hierarchies is most of the cost of a fresh solve (docs/performance.md).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from wcm_core.errors import RunError
from wcm_core.krylov import gmres, vcycle
from wcm_core.linalg import RebuildRule, prime_coarse_solve, smoothed_aggregation, swap_fine_matrix

#: pyamg's smoothed-aggregation default smoothers, set again after a fine-level swap
_SMOOTHER = ("gauss_seidel", {"sweep": "symmetric"})
#: strength of connection of the Schur hierarchy: "evolution" with the D_A projection (the
#: flow's choice for thin elements) keeps GMRES at 13-17 iterations from 5k to 77k
#: unknowns on the squeeze strip, where the symmetric measure (pyamg's default, theta 0)
#: needed 26 -> 53 as the elements turned from flat to tall (docs/performance.md)
SCHUR_STRENGTH = {"evolution": ("evolution", {"k": 2, "proj_type": "D_A", "epsilon": 2.0}),
                  "symmetric": ("symmetric", {"theta": 0.0})}


class BlockSolver:
    """Block-preconditioned GMRES for the monolithic Jacobian with reused AMG hierarchies.

    Parameters
    ----------
    rtol : float
        Relative tolerance ‖rhs − J sol‖ ≤ rtol ‖rhs‖ (accepted up to 10 rtol).
    reuse : bool
        Keep the hierarchies across solves (False: build both for every solve, the
        behaviour before the reuse, kept for the comparison in benchmarks and tests).
    rebuild_factor : float
        Rebuild when a solve needs more than this many times the GMRES iterations of the
        first solve after the last build.
    restart, maxiter : int
        GMRES restart length and number of restarts.
    schur_strength : {"evolution", "symmetric"}
        Strength of connection of the Schur hierarchy (:data:`SCHUR_STRENGTH`;
        "symmetric" is the behaviour before, kept for the comparison).

    Attributes
    ----------
    stats : dict
        ``builds``, ``solves``, ``iterations`` (of the last solve), ``total_iterations``,
        ``setup_time`` and ``solve_time`` (s, wall clock; setup includes S and the
        hierarchies), ``setup_cpu`` and ``solve_cpu`` (s, CPU time of the process).
    """

    def __init__(self, rtol, reuse=True, rebuild_factor=1.5, restart=100, maxiter=20,
                 schur_strength="evolution"):
        self.rtol, self.reuse, self.rule = rtol, reuse, RebuildRule(rebuild_factor)
        self.schur_strength = SCHUR_STRENGTH[schur_strength]
        self.restart, self.maxiter = restart, maxiter
        self.mk = self.ms = self.key = None
        self.stats = {"builds": 0, "solves": 0, "iterations": 0, "total_iterations": 0,
                      "setup_time": 0.0, "solve_time": 0.0, "setup_cpu": 0.0,
                      "solve_cpu": 0.0}

    def _build(self, Kff, S, modes, nt):
        B = np.vstack([modes(), np.zeros((nt, 6))])
        self._built_from = (Kff.copy(), S.copy(), B)    # what a restart rebuilds from
        self.mk = smoothed_aggregation(Kff, B=B, symmetry="nonsymmetric")
        # pyamg may compact its input in place (evolution strength): give it a copy
        self.ms = smoothed_aggregation(S.copy(), strength=self.schur_strength)
        self.key = (Kff.shape[0], S.shape[0])
        self.rule.reset()
        self.stats["builds"] += 1

    def warm_state(self):
        """The reused hierarchies as a restart rebuilds them (the matrices and modes they
        were built from, the rebuild rule's count); None without them."""
        if self.mk is None:
            return None
        return {"built_from": self._built_from, "base": self.rule.base}

    def restore_warm_state(self, state):
        """Rebuild the hierarchies of :meth:`warm_state` (not counted as a build)."""
        if state is None:
            self.mk = None
            return
        Kff, S, B = state["built_from"]
        builds = self.stats["builds"]
        self._build(Kff, S, lambda: B[:Kff.shape[0]], B.shape[0] - Kff.shape[0])
        prime_coarse_solve(self.mk)
        prime_coarse_solve(self.ms)
        self.stats["builds"] = builds
        self.rule.base = state["base"]

    @property
    def factor(self):
        """The rebuild factor of the reuse rule."""
        return self.rule.factor

    def _gmres(self, J, rhs, Gt, nu):
        mk, ms = self.mk, self.ms

        def apply(r):
            yu = vcycle(mk, np.ascontiguousarray(r[:nu]))
            yp = vcycle(ms, r[nu:] - Gt @ yu)
            return np.concatenate([yu, yp])

        # right-preconditioned, stops at the true residual's round-off floor (scipy's
        # gmres kept restarting there: 800 iterations for one solve at 324k unknowns)
        return gmres(J, rhs, apply, self.rtol, restart=self.restart,
                     maxiter=self.restart * self.maxiter)

    def solve(self, Kff, G, Gt, App, J, rhs, modes, nt=0):
        """Solve J sol = rhs; returns (sol, GMRES iterations).

        Parameters
        ----------
        Kff, G, Gt, App : scipy.sparse matrices
            The blocks of J on the free unknowns (skeleton stiffness with the tool rows,
            fluid-force coupling, volume-source coupling over Δt, Darcy operator).
        J : scipy.sparse matrix
            The whole Jacobian.
        rhs : ndarray
        modes : callable
            Returns the rigid-body modes (n_u − nt, 6) of the free skeleton components;
            called only when a hierarchy is built.
        nt : int
            Number of force-controlled tool travels appended to the skeleton unknowns.

        Raises
        ------
        RunError
            When the residual is above 10 rtol on fresh hierarchies.
        """
        import time

        t0, c0 = time.perf_counter(), time.process_time()
        nu = Kff.shape[0]
        Kff, Gt, J = Kff.tocsr(), Gt.tocsr(), J.tocsr()
        S = (App + Gt @ sp.diags(1.0 / Kff.diagonal()) @ G).tocsr()
        fresh = not self.reuse or self.mk is None or self.key != (nu, S.shape[0])
        if fresh:
            self._build(Kff, S, modes, nt)
        else:
            swap_fine_matrix(self.mk, Kff, _SMOOTHER, _SMOOTHER)
            swap_fine_matrix(self.ms, S, _SMOOTHER, _SMOOTHER)
        t1, c1 = time.perf_counter(), time.process_time()
        sol, its, rel = self._gmres(J, rhs, Gt, nu)
        spent = 0
        if not rel <= 10 * self.rtol and not fresh:   # stale hierarchies: rebuild, retry
            spent = its
            t2, c2 = time.perf_counter(), time.process_time()
            self._build(Kff, S, modes, nt)
            t1 += time.perf_counter() - t2
            c1 += time.process_time() - c2
            sol, its, rel = self._gmres(J, rhs, Gt, nu)
        t3, c3 = time.perf_counter(), time.process_time()
        self.stats["setup_time"] += t1 - t0
        self.stats["solve_time"] += t3 - t1
        self.stats["setup_cpu"] += c1 - c0
        self.stats["solve_cpu"] += c3 - c1
        self.stats["solves"] += 1
        if not rel <= 10 * self.rtol:
            raise RunError(f"monolithic coupling: block-preconditioned GMRES stopped at "
                           f"relative residual {rel:.3g} after {its} iterations",
                           {"scheme": "monolithic"})
        if self.rule.stale(its):
            self.mk = None                        # rebuild before the next solve
        its += spent
        self.stats["iterations"] = its
        self.stats["total_iterations"] += its
        return sol, its


def block_gmres(Kff, G, Gt, App, J, rhs, modes, nt, rtol):
    """One solve on fresh hierarchies with the symmetric Schur strength: the solver
    before :class:`BlockSolver`. ``modes`` is the array of rigid-body modes; returns
    (sol, GMRES iterations)."""
    return BlockSolver(rtol, reuse=False, schur_strength="symmetric").solve(
        Kff, G, Gt, App, J, rhs, lambda: modes, nt)


__all__ = ["SCHUR_STRENGTH", "BlockSolver", "block_gmres"]
