"""Anisotropic filling on square elements (K1/K2 = 3.5, the ratio of the default
exponential law).

The trilinear Darcy matrix couples positively across the fibers there; the fill update
drops the edge fluxes that would take resin out of an open control volume along those
couplings (and the partner flux, taken back from the filled node's outflow into the
front), so the run works, conserves resin and keeps filled control volumes full.

Reference: tests/refs/radial.json, anisotropic case (exact for an elliptical hole with
semi-axes r0 (K1/K2)^(1/4), r0 (K2/K1)^(1/4)): the front is an ellipse with
x_f = ρ_f √(K1/Ke), y_f = ρ_f √(K2/Ke), ρ_f the isotropic front radius for Ke = √(K1 K2).
"""

import numpy as np
import pytest
from flow_meshes import MU, N_POR, P_IN, flow_model, front_radius
from scipy.optimize import brentq

from wcm_core import stack_mesh

K1, RATIO = 2e-5, 3.5
K2, KE = K1 / RATIO, K1 / np.sqrt(RATIO)
R0 = 6.0                                      # hole "radius" (mm): 6 elements
SX, SY = RATIO**0.25, RATIO**-0.25            # hole semi-axes / R0


def plate(angle, size=60.0, n=60):
    """Square plate, square 1 mm elements, fibers at ``angle``, elliptical hole turned with
    them (node set: the nodes inside the ellipse)."""
    mesh = stack_mesh((size, size), (n, n), [1.0], angles=angle,
                      origin=(-size / 2, -size / 2, 0.0))
    c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
    x, y = mesh.points[:, 0], mesh.points[:, 1]
    u, v = c * x + s * y, -s * x + c * y
    mesh.add_node_set("hole", np.flatnonzero((u / (R0 * SX))**2 + (v / (R0 * SY))**2
                                             <= 1.0 + 1e-9))
    return mesh


def ellipse(model, mesh):
    """Semi-axes and major-axis angle of the resin (hole included: its nodes are full)."""
    x = mesh.points[:, :2]
    M = np.einsum("a,ai,aj->ij", model.resin.volume, x, x) / N_POR
    ab = model.resin.volume.sum() / N_POR / np.pi
    lam, vec = np.linalg.eigh(M)
    a, b = np.sqrt(4 * lam[1] / (np.pi * ab)), np.sqrt(4 * lam[0] / (np.pi * ab))
    return a, b, np.degrees(np.arctan2(vec[1, 1], vec[0, 1])) % 180.0


def time_to_reach(x_f):
    return brentq(lambda t: front_radius(t, KE, R0) * SX - x_f, 1e-6, 1e5)


#: axis-ratio tolerance per fiber angle: measured -0.42 % / -0.27 % at 0° (limiter active),
#: +1.67 % / +1.11 % at 30° (limiter idle) at x_f = 20 / 25 mm
RATIO_TOL = {0.0: 0.013, 30.0: 0.03}


@pytest.mark.slow
@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_elliptic_front_on_square_elements(angle):
    mesh = plate(angle)
    model, _ = flow_model(mesh, {"viscosity": MU,
                                 "permeability": {"law": "constant", "K1": K1, "K2": K2},
                                 "inlets": [{"region": "hole", "pressure": P_IN}],
                                 "solver": {"kind": "direct"}}, phi0=1.0 - N_POR)
    t = 0.0
    for x_f in (20.0, 25.0):
        t1 = time_to_reach(x_f)
        model.advance(t, t1 - t)
        t = t1
        # 0°: the FE flux would drain empty control volumes next to the hole (the run
        # stopped with an error before the limiter); 30°: it never does on this mesh
        assert (model.stats["dropped"] > 0.0) == (angle == 0.0)
        assert abs(model.resin.balance_error()) < 1e-10     # measured ≤ 3.6e-15
        f = model.resin.volume / model.resin.pore
        # filled control volumes stay full (a deficit the front could not give back:
        # measured 2.6e-5 at 0°, 3e-14 at 30°)
        assert f[model.resin.filled].min() > 1.0 - 8e-5
        assert f.min() >= -1e-12
        a, b, ang = ellipse(model, mesh)
        assert a / b == pytest.approx(np.sqrt(RATIO), rel=RATIO_TOL[angle])
        # orientation: measured 0 at 0°, 0.14° / 0.10° at 30°
        assert abs((ang - angle + 90.0) % 180.0 - 90.0) < 0.4
        # sizes -2.0 … -3.8 % (measured): short, because the staircase hole (nodes inside
        # the ellipse) is smaller than the exact one; the isotropic run on the same mesh
        # and hole gives -2.3 % at 25 mm
        assert -0.045 < a / x_f - 1.0 < 0.0
        assert -0.045 < b / (x_f * SY / SX) - 1.0 < 0.0


def test_limiter_conserves_and_only_acts_where_needed():
    """On the 0° plate's matrix with a pressurised half: total inflow unchanged to
    round-off, no open control volume negative, admissible open nodes at most reduced
    (the give-back to the filled neighbours), never below zero."""
    from wcm_core.schema import validate
    from wcm_flow import FlowSubmodel
    from wcm_flow.assembly import DarcyPattern
    from wcm_flow.fill import limit_front_outflow, positive_couplings
    from wcm_flow.permeability import make_law, permeability_tensors

    mesh = stack_mesh((10.0, 10.0), (10, 10), [1.0])
    pat = DarcyPattern(mesh.cells, mesh.n_nodes)
    law = make_law(validate(FlowSubmodel.schema, {
        "viscosity": MU, "permeability": {"law": "constant", "K1": K1, "K2": K2}})["permeability"])
    phi = np.full(mesh.n_elements, 0.5)
    asm = pat.assemble(mesh.points, permeability_tensors(law, phi, mesh.frames) / MU, phi)
    A = pat.matrix(asm.data)
    filled = mesh.points[:, 1] <= 3.0 + 1e-9 + 0.3 * mesh.points[:, 0]
    p = np.where(filled, 0.1 * (1.0 + np.sin(mesh.points[:, 0])), 0.0)
    raw = -(A @ p)
    assert raw[~filled].min() < 0.0                   # the FE flux drains open nodes
    lim, dropped = limit_front_outflow(raw, p, positive_couplings(pat, asm.data), ~filled, A)
    assert dropped > 0.0
    assert lim.sum() == pytest.approx(raw.sum(), abs=1e-12 * np.abs(raw).sum())
    assert lim[~filled].min() >= -1e-15 * np.abs(raw).max()
    ok = ~filled & (raw >= 0.0)
    assert np.all(lim[ok] <= raw[ok] + 1e-15)
    # nothing to limit (no open node drained): the very same array back
    fine = np.where(filled, 0.0, np.maximum(raw, 0.0))
    assert limit_front_outflow(fine, p, positive_couplings(pat, asm.data), ~filled, A)[0] is fine
