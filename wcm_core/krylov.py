"""Preconditioned CG with an AMG V-cycle, its vector work compiled (shared by the flow
solver and the implicit forming solve), and a right-preconditioned restarted GMRES that
stops at the round-off floor (the monolithic block solve, non-symmetric forming tangents).

pyamg's own CG and ``aspreconditioner`` add residual norms and BLAS calls per iteration
(on a shared two-core machine a threaded BLAS inner product of 40k entries took
milliseconds). Here the inner products and vector updates are fused serial numba
kernels (serial on purpose: a parallel region per vector operation stalls whenever the
other core is busy), mat-vecs are scipy's, and the V-cycle walks pyamg's levels directly
(public attributes ``A``, ``P``, ``R``, ``presmoother``, ``postsmoother`` and
``coarse_solver`` of a ``MultilevelSolver``).

Examples
--------
>>> import numpy as np, scipy.sparse as sp, pyamg
>>> A = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(2000, 2000), format="csr")
>>> ml = pyamg.smoothed_aggregation_solver(A, max_coarse=50)
>>> x, info, res = pcg(A, np.ones(2000), None, ml, 1e-10, 200)
>>> info, bool(np.linalg.norm(A @ x - 1.0) < 1e-8 * np.sqrt(2000))
(0, True)
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def dot(a, b):
    """Serial inner product a·b (compiled)."""
    s = 0.0
    for i in range(len(a)):
        s += a[i] * b[i]
    return s


@numba.njit(cache=True)
def _step(x, r, p, q, alpha):
    """x += α p, r -= α q; returns r·r."""
    s = 0.0
    for i in range(len(x)):
        x[i] += alpha * p[i]
        r[i] -= alpha * q[i]
        s += r[i] * r[i]
    return s


@numba.njit(cache=True)
def _direction(p, z, beta):
    """p = z + β p."""
    for i in range(len(p)):
        p[i] = z[i] + beta * p[i]


def vcycle(ml, b, lvl=0):
    """One V-cycle from a zero guess on level ``lvl`` of a pyamg hierarchy: z ≈ A⁻¹ b.

    Symmetric smoothers make it a symmetric positive definite preconditioner. A hierarchy
    of another precision than b (a float32 one, half the memory traffic) gets b cast to
    its precision and returns the answer in b's.

    Parameters
    ----------
    ml : pyamg.multilevel.MultilevelSolver
    b : ndarray
        Right-hand side on level ``lvl``.
    lvl : int

    Returns
    -------
    ndarray
    """
    level = ml.levels[lvl]
    A = level.A
    if A.dtype != b.dtype:              # a single-precision hierarchy: cast in and out
        return vcycle(ml, b.astype(A.dtype), lvl).astype(b.dtype)
    if len(ml.levels) == 1:                  # a single level is a direct coarse solve
        return ml.coarse_solver(A, b)
    x = np.zeros_like(b)
    level.presmoother(A, x, b)
    r = b - A @ x
    coarse_b = level.R @ r
    if lvl == len(ml.levels) - 2:
        coarse_x = ml.coarse_solver(ml.levels[-1].A, coarse_b)
    else:
        coarse_x = vcycle(ml, coarse_b, lvl + 1)
    x += level.P @ coarse_x
    level.postsmoother(A, x, b)
    return x


#: a true residual below FLOOR · eps · ‖|A| |x|‖ is round-off: no double-precision x does
#: better (measured: the sparse direct solution of K3/K1 = 1e3 on aspect-10 elements sits at
#: 0.35 × eps‖|A||x|‖ = 1.1e-7 ‖b‖ on 5.5k nodes, 5.9e-7 ‖b‖ on 38k nodes)
FLOOR = 2.0


def roundoff_floor(A, x):
    """‖b - A x‖ that rounding of x and of the mat-vec alone produces: FLOOR·eps·‖|A| |x|‖.

    Parameters
    ----------
    A : scipy.sparse matrix
    x : ndarray

    Returns
    -------
    float
    """
    return FLOOR * np.finfo(float).eps * float(np.linalg.norm(abs(A) @ np.abs(x)))


def pcg(A, b, x0, ml, rtol, maxiter):
    """CG preconditioned by one V-cycle of ``ml``; stops at ‖r‖ ≤ rtol ‖b‖.

    Convergence is checked on the true residual b - A x: when the recurrence says
    converged but the true residual does not (rounding in ill-conditioned systems), CG
    restarts from the current iterate with the true residual, unless that residual is
    already at the round-off floor (:func:`roundoff_floor`: strong anisotropy on thin
    elements puts it above rtol ‖b‖ for any x in double precision); then it stops there.

    Parameters
    ----------
    A : scipy.sparse matrix
        Symmetric positive definite.
    b : ndarray
    x0 : ndarray or None
        Start; None: zero.
    ml : pyamg.multilevel.MultilevelSolver
        The preconditioner's hierarchy (symmetric smoothers).
    rtol : float
        Relative tolerance on ‖b - A x‖ / ‖b‖.
    maxiter : int

    Returns
    -------
    x : ndarray
    info : int
        0 when converged, else the number of iterations done.
    residuals : list of float
        ‖r‖ of the start and of every iteration (recurrence; true after a restart).
    """
    A = A.tocsr()
    x = np.zeros_like(b) if x0 is None else np.array(x0, dtype=float)
    nb = np.sqrt(dot(b, b))
    r = b - A @ x
    res = [np.sqrt(dot(r, r))]
    it = 0
    while res[-1] > rtol * nb and it < maxiter:
        z = vcycle(ml, r)
        p = z.copy()
        rz = dot(r, z)
        while it < maxiter:
            it += 1
            q = A @ p
            pq = dot(p, q)
            if not pq > 0.0:        # breakdown: the preconditioned operator is not SPD
                return x, it, res
            rr = _step(x, r, p, q, rz / pq)
            res.append(np.sqrt(rr))
            if res[-1] <= rtol * nb:
                break
            z = vcycle(ml, r)
            rz_new = dot(r, z)
            _direction(p, z, rz_new / rz)
            rz = rz_new
        r = b - A @ x               # true residual: accept, or restart from here
        res[-1] = np.sqrt(dot(r, r))
        if res[-1] > rtol * nb and res[-1] <= roundoff_floor(A, x):
            return x, 0, res
    return x, (0 if res[-1] <= rtol * nb else it), res


def gmres(A, b, M, rtol, restart=100, maxiter=2000):
    """Right-preconditioned restarted GMRES from a zero start: A M y = b, x = M y.

    With right preconditioning the Arnoldi residual is the true one up to rounding; at
    the end of every cycle the true residual b − A x is computed, and the iteration
    stops when it is below ``rtol`` ‖b‖, or at the round-off floor
    (:func:`roundoff_floor`), or when a whole cycle did not halve it (stagnation). scipy's
    ``gmres`` restarted up to ``maxiter`` times at a residual its Arnoldi estimate said was
    converged: on the 324k-unknown monolithic strip, 800 iterations in the first solve for
    a true residual stuck at 1.3 rtol (docs/performance.md).

    Parameters
    ----------
    A : scipy.sparse matrix or LinearOperator
    b : ndarray
    M : callable
        The preconditioner r ↦ M r.
    rtol : float
    restart, maxiter : int
        Cycle length; Krylov iterations in all.

    Returns
    -------
    x : ndarray
    iterations : int
    rel : float
        ‖b − A x‖ / ‖b‖ (true residual).
    """
    from scipy.linalg import solve_triangular

    n = len(b)
    x = np.zeros(n)
    nb = float(np.linalg.norm(b))
    if nb == 0.0:
        return x, 0, 0.0
    r = b.astype(float, copy=True)
    beta = nb
    its = 0
    V = np.empty((restart + 1, n))
    while beta > rtol * nb and its < maxiter:
        H = np.zeros((restart + 1, restart))
        cs, sn = np.zeros(restart), np.zeros(restart)
        g = np.zeros(restart + 1)
        g[0] = beta
        V[0] = r / beta
        k = 0
        for j in range(min(restart, maxiter - its)):
            w = np.asarray(A @ M(V[j]), dtype=float).ravel()
            its += 1
            # classical Gram-Schmidt twice: two BLAS-2 products instead of j dots
            h = V[:j + 1] @ w
            w -= h @ V[:j + 1]
            h2 = V[:j + 1] @ w
            w -= h2 @ V[:j + 1]
            h += h2
            hn = float(np.linalg.norm(w))
            col = np.append(h, hn)
            for i in range(j):                       # earlier Givens rotations
                a, c = col[i], col[i + 1]
                col[i], col[i + 1] = cs[i] * a + sn[i] * c, -sn[i] * a + cs[i] * c
            d = math.hypot(col[j], col[j + 1])
            cs[j], sn[j] = (1.0, 0.0) if d == 0.0 else (col[j] / d, col[j + 1] / d)
            col[j], col[j + 1] = d, 0.0
            g[j + 1] = -sn[j] * g[j]
            g[j] = cs[j] * g[j]
            H[:j + 2, j] = col
            k = j + 1
            if hn == 0.0 or abs(g[j + 1]) <= rtol * nb:
                break
            V[j + 1] = w / hn
        y = solve_triangular(H[:k, :k], g[:k])
        x += np.asarray(M(y @ V[:k]), dtype=float).ravel()
        r = b - np.asarray(A @ x, dtype=float).ravel()
        last, beta = beta, float(np.linalg.norm(r))
        if beta <= rtol * nb:
            break
        if not beta <= 0.5 * last:                   # stagnation over a whole cycle
            break
        if hasattr(A, "data") and beta <= roundoff_floor(A, x):
            break
    return x, its, beta / nb
