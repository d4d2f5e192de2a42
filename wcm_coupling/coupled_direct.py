"""Direct solve of the monolithic Newton system on a cached pattern.

The coupled Jacobian ``[[K, −G], [G̃, A]]`` on the free unknowns is gathered into the
fixed CSC pattern of :class:`wcm_coupling.patterns.BlockPattern` (no slicing, no
``bmat``), scaled symmetrically by its diagonal, shifted by a relative 1e-13 of the
largest scaled diagonal and factorised by SuperLU with static pivots (partial pivoting
if their answer is poor): the same operations as
``static_pivot_solve(W J W, W rhs)`` of :mod:`wcm_core.linalg` on the ``bmat``-built
matrix, the same values, so the same correction to round-off (the pattern may hold a
few explicit zeros that scipy's products drop, which can change SuperLU's ordering).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

from .patterns import BlockPattern


class CoupledDirectSolver:
    """Assemble and solve the coupled system; keeps the pattern between iterations."""

    def __init__(self, shift=1e-13):
        self.pattern = BlockPattern()
        self.shift = shift

    def assemble(self, K, G, Gt, A, fu, fp):
        """Values of J on the cached pattern (:meth:`BlockPattern.assemble`)."""
        return self.pattern.assemble(K, G, Gt, A, fu, fp)

    def row_abs_max(self, data, block):
        """Largest row sum of |J| in the skeleton (0) or resin (1) diagonal block."""
        return self.pattern.block_row_abs_max(data, block)

    def solve(self, data, rhs):
        """J⁻¹ rhs with the diagonal scaling and static pivots (module docstring)."""
        P = self.pattern
        d = np.abs(data[P.diag])
        w = 1.0 / np.sqrt(np.where(d > 0, d, 1.0))
        s = data * w[P.rows] * w[P.cols]
        dd = np.abs(s[P.diag])
        s[P.diag] += self.shift * (dd.max() if len(dd) else 0.0)
        J = P.matrix(s)
        b = w * rhs
        try:
            x = spla.splu(J, diag_pivot_thresh=0.0, options={"SymmetricMode": True}).solve(b)
            if np.linalg.norm(J @ x - b) <= 1e-8 * max(float(np.linalg.norm(b)), 1e-300):
                return w * x
        except RuntimeError:
            pass
        return w * spla.splu(J).solve(b)
