"""Element volumes of trilinear hexahedra, compiled (2 × 2 × 2 Gauss points).

:func:`wcm_core.hexgeom.volumes` with numpy builds (m, 8, 3, 3) Jacobians and calls
``linalg.det``: on a few-hundred-element column ~1 ms per call, once per Newton
iteration in the flow's geometry Jacobian. This loop gives the same volumes to
round-off (tests/test_coupling_fast_path.py compares both).
"""

from __future__ import annotations

import numba
import numpy as np

from wcm_core import hexgeom

_DN = hexgeom.shape_gradients(hexgeom.GAUSS2)      # (8 qp, 8 nodes, 3), weights 1


@numba.njit(cache=True)
def _volumes(x, cells, dn, out):
    for e in range(cells.shape[0]):
        v = 0.0
        for q in range(dn.shape[0]):
            j = np.zeros((3, 3))
            for a in range(8):
                n = cells[e, a]
                for i in range(3):
                    for k in range(3):
                        j[i, k] += x[n, i] * dn[q, a, k]
            v += (j[0, 0] * (j[1, 1] * j[2, 2] - j[1, 2] * j[2, 1])
                  - j[0, 1] * (j[1, 0] * j[2, 2] - j[1, 2] * j[2, 0])
                  + j[0, 2] * (j[1, 0] * j[2, 1] - j[1, 1] * j[2, 0]))
        out[e] = v


def volumes(points, cells):
    """Element volumes (m,) on ``points`` (n, 3), as :func:`wcm_core.hexgeom.volumes`."""
    out = np.empty(len(cells))
    _volumes(np.ascontiguousarray(points, dtype=float),
             np.ascontiguousarray(cells, dtype=np.int64), _DN, out)
    return out
