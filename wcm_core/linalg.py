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
- :class:`LinearSolver`: direct up to a size, AMG-preconditioned CG/GMRES above.

>>> import numpy as np, scipy.sparse as sp
>>> K = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(50, 50), format="csr")
>>> b = np.ones(50)
>>> x = LinearSolver("amg", 10, 1e-10).solve(K, b)
>>> bool(np.linalg.norm(K @ x - b) < 1e-8)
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


class LinearSolver:
    """Newton corrections: SuperLU up to a size, AMG-preconditioned CG/GMRES above.

    Parameters
    ----------
    kind : {"auto", "direct", "amg"}
        "auto" solves directly up to ``direct_max_dofs`` unknowns.
    direct_max_dofs : int
        Crossover of "auto".
    rtol : float
        Relative tolerance of the Krylov solve.
    maxiter : int
        Krylov iterations allowed.
    label, hint : str
        Who solves and what to try instead, for the error message.

    Attributes
    ----------
    stats : dict
        ``solves``, ``krylov_iterations``, ``direct`` counts.
    """

    def __init__(self, kind, direct_max_dofs, rtol, maxiter=400, label="linear solve",
                 hint="try a direct solver"):
        self.kind, self.direct_max, self.rtol = kind, direct_max_dofs, rtol
        self.maxiter, self.label, self.hint = maxiter, label, hint
        self.stats = {"solves": 0, "krylov_iterations": 0, "direct": 0}

    def solve(self, K, b, near_null=None):
        """Solve K x = b.

        Parameters
        ----------
        K : scipy.sparse matrix
        b : ndarray
        near_null : callable, optional
            Returns the AMG near-null space; called only when the AMG path is taken.

        Returns
        -------
        ndarray

        Raises
        ------
        RunError
            The Krylov solve did not reach ten times its tolerance.
        """
        n = K.shape[0]
        self.stats["solves"] += 1
        direct = self.kind == "direct" or (self.kind == "auto" and n <= self.direct_max)
        if direct:
            self.stats["direct"] += 1
            return shifted_direct_solve(K, b)
        K = K.tocsr()
        # the tangent is symmetric unless friction slips on the Coulomb branch: then CG
        # with a symmetric hierarchy, else GMRES (scipy's: pyamg's Householder GMRES ran
        # 13x slower per iteration on 5.6k unknowns)
        scale = float(abs(K).max())
        symmetric = float(abs(K - K.T).max()) <= 1e-10 * scale
        ml = smoothed_aggregation(K, B=None if near_null is None else near_null(),
                                  symmetry="hermitian" if symmetric else "nonsymmetric")
        res = []

        def count(_):
            res.append(1)

        if symmetric:
            x, _ = spla.cg(K, b, M=ml.aspreconditioner(), rtol=self.rtol,
                           maxiter=self.maxiter, callback=count)
        else:
            x, _ = spla.gmres(K, b, M=ml.aspreconditioner(), rtol=self.rtol, restart=100,
                              maxiter=max(1, self.maxiter // 100), callback=count,
                              callback_type="pr_norm")
        self.stats["krylov_iterations"] += len(res)
        rel = float(np.linalg.norm(b - K @ x)) / max(float(np.linalg.norm(b)), 1e-300)
        if not rel <= 10 * self.rtol:
            raise RunError(f"{self.label}: the AMG-Krylov solve stopped at relative "
                           f"residual {rel:.3g} after {len(res)} iterations (target "
                           f"{self.rtol:g}); {self.hint}",
                           {"residuals": [float(r) for r in res[-10:]]})
        return x


__all__ = ["LinearSolver", "rigid_modes", "shifted_direct_solve", "smoothed_aggregation",
           "static_pivot_solve"]
