"""The iterative solve of the monolithic u–p Jacobian on large meshes.

GMRES on J = [[K, −G], [Gᵀ/Δt, A]] with the block lower-triangular preconditioner
[[K̂, 0], [Gᵀ/Δt, Ŝ]]: K̂ one smoothed-aggregation V-cycle on the skeleton stiffness (its
near-null space the rigid-body modes), Ŝ one on the Schur approximation
A + Gᵀ diag(K)⁻¹ G/Δt.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from wcm_core.errors import RunError
from wcm_core.linalg import smoothed_aggregation


def block_gmres(Kff, G, Gt, App, J, rhs, modes, nt, rtol):
    """Solve J sol = rhs by block-preconditioned GMRES.

    Parameters
    ----------
    Kff, G, Gt, App : scipy.sparse matrices
        The blocks of J on the free unknowns (skeleton stiffness with the tool rows,
        fluid-force coupling, volume-source coupling over Δt, Darcy operator).
    J : scipy.sparse matrix
        The whole Jacobian.
    rhs : ndarray
    modes : ndarray (n_u − nt, 6)
        Rigid-body modes of the free skeleton components.
    nt : int
        Number of force-controlled tool travels appended to the skeleton unknowns.
    rtol : float
        Relative tolerance.

    Returns
    -------
    (ndarray, int)
        The solution and the GMRES iterations.

    Raises
    ------
    RunError
        When the residual is above 10 rtol after the iterations allowed.
    """
    nu = Kff.shape[0]
    S = (App + Gt @ sp.diags(1.0 / Kff.diagonal()) @ G).tocsr()
    B = np.vstack([modes, np.zeros((nt, 6))])
    Mk = smoothed_aggregation(Kff.tocsr(), B=B, symmetry="nonsymmetric").aspreconditioner()
    Ms = smoothed_aggregation(S).aspreconditioner()

    def apply(r):
        yu = Mk @ r[:nu]
        yp = Ms @ (r[nu:] - Gt @ yu)
        return np.concatenate([yu, yp])

    M = spla.LinearOperator(J.shape, matvec=apply)
    count = [0]

    def cb(_):
        count[0] += 1

    sol, _ = spla.gmres(J, rhs, M=M, rtol=rtol, restart=100, maxiter=20, callback=cb,
                        callback_type="pr_norm")
    rel = float(np.linalg.norm(J @ sol - rhs)) / max(float(np.linalg.norm(rhs)), 1e-300)
    if not rel <= 10 * rtol:
        raise RunError(f"monolithic coupling: block-preconditioned GMRES stopped at "
                       f"relative residual {rel:.3g} after {count[0]} iterations",
                       {"scheme": "monolithic"})
    return sol, count[0]


__all__ = ["block_gmres"]
