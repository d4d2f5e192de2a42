"""Bias-extension test of a biaxial stack (0/90 plies of udncf-hyperelastic sharing
nodes) pulled at 45° to both fiber families, against the pin-jointed kinematics of the
sample's central zone.

Kinematics (Boisse et al. 2017, "The bias-extension test for the analysis of in-plane
shear properties of textile composite reinforcements and prepregs: a review",
International Journal of Material Forming 10: 473): with inextensible yarns, the zones C
at the clamps stay rigid and the central zone A shears homogeneously. The segment of the
sample's centreline between the apexes of the two zones C lies in A and is the diagonal
of a yarn rhombus: its length D0 = √2 k s (k cells of size s along each yarn) becomes
2 k s cos(θ/2) = D0 + d, so

    γ_A = π/2 − 2 acos((D0 + d)/(√2 D0))

(D0 = H − W for a continuous sample of length H and width W; here the sample is meshed
along the fibers, cells of side s, and its edges at 45° are staircases, so D0 is found
on the discrete net: the zones C are the closure of the clamped nodes under "a cell
with three fixed corners has its fourth fixed"). The mesh follows the fibers: with the
fibers along the element diagonals the one-point hexahedra lock (the central zone
sheared 25 % more than the kinematics allow in a trial, docs/forming.md, "Draping").
"""

import math

import numpy as np
import pytest

from wcm_core import Simulation
from wcm_core.mesh import Mesh, frames_from_angles

W, H, S, BAND, T_PLY = 20.0, 50.0, 2.0, 2.0, 0.5
R2 = math.sqrt(2.0)
# both families inextensible (pin-jointed limit), shear and perpendicular very soft, the
# plies tied through the thickness (stitched biaxial NCF)
LAW = {"law": "udncf-hyperelastic", "E1_compression": 2.0e4, "G12": 0.01, "G12_lock": 0.0,
       "E2": 0.01, "E2_cubic": 0.0, "E2_compression": 0.01, "G13": 50.0, "G23": 50.0}


def bias_sample():
    """The sample (|x'| ≤ W/2, 0 ≤ y' ≤ H in load axes x' = (u − v)/√2, y' = (u + v)/√2)
    meshed with s × s cells along the fibers u, v, two plies (0°, 90°); clamped node sets
    ``low``/``high`` (cells within BAND of the ends) and D0 of the discrete net."""
    n = int(math.ceil((H + W) / R2 / S)) + 2
    ic, jc = np.meshgrid(np.arange(-n, n), np.arange(-n, n), indexing="ij")
    uc, vc = (ic + 0.5) * S, (jc + 0.5) * S
    yl, xl = (uc + vc) / R2, (uc - vc) / R2
    inside = (np.abs(xl) <= W / 2) & (yl >= 0) & (yl <= H)
    cells2d = np.stack([ic[inside], jc[inside]], 1)
    low, high = yl[inside] < BAND, yl[inside] > H - BAND
    keys = {}
    quads = np.array([[keys.setdefault(p, len(keys)) for p in
                       ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1))] for i, j in cells2d])
    ij = np.array(list(keys))
    nn = len(ij)
    pts = np.concatenate([np.c_[ij * S, np.full(nn, z)] for z in (0.0, T_PLY, 2 * T_PLY)])
    cells = np.concatenate([np.c_[quads + k * nn, quads + (k + 1) * nn] for k in (0, 1)])
    frames = np.concatenate([frames_from_angles(np.full(len(quads), a)) for a in (0.0, 90.0)])
    lown, highn = np.unique(quads[low]), np.unique(quads[high])
    mesh = Mesh(pts, cells, node_sets={"low": np.concatenate([lown + k * nn for k in range(3)]),
                                       "high": np.concatenate([highn + k * nn
                                                               for k in range(3)]),
                                       "base": np.arange(nn)},
                frames=frames, ply=np.repeat([0, 1], len(quads)),
                ply_angles=np.array([0.0, 90.0]))
    cellset = [tuple(c) for c in cells2d]

    def closure(nodes):
        fixed = {tuple(p) for p in ij[nodes]}
        grown = True
        while grown:
            grown = False
            for i, j in cellset:
                corners = ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1))
                if sum(c in fixed for c in corners) == 3:
                    fixed.update(corners)
                    grown = True
        return fixed

    c_low, c_high = closure(lown), closure(highn)
    diag = [k for k in range(-2 * n, 2 * n) if (k, k) in keys]
    k1 = max(k for k in diag if (k, k) in c_low)
    k2 = min(k for k in diag if (k, k) in c_high)
    in_c = np.array([all(c in c_low or c in c_high for c in
                         ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1))) for i, j in cellset])
    return mesh, R2 * (k2 - k1) * S, np.concatenate([in_c, in_c])


@pytest.mark.parametrize("integrator", ["implicit"])
def test_bias_extension_central_zone_follows_the_kinematics(integrator):
    """Central zone shear angle within 0.6° (and 2 %) of γ_A(d) up to ~34°; the zones C at
    the clamps stay unsheared; the yarns stay inextensible."""
    mesh, d0, in_c = bias_sample()
    assert 20.0 < d0 < H - W           # the staircase shortens D0 below H − W
    dmax = 6.4
    e = [1.0 / R2, 1.0 / R2, 0.0]
    scene = {"time": {"end": 1.0, "step": 0.25}, "preform": {"fiber_volume_content": 0.12},
             "materials": {"ncf": {"membrane": LAW}},
             "boundary": [{"region": "low", "pin": ["x", "y"]},
                          {"region": "high", "components": ["x", "y"],
                           "displacement": [[0.0, [0, 0, 0]], [1.0, [dmax * c for c in e]]]},
                          {"region": "base", "pin": ["z"]}],
             "forming": {"integrator": integrator, "implicit": {"atol": 1e-6}},
             "output": {"vtu": False, "plots": False}}
    sim = Simulation(scene, mesh=mesh)
    X = mesh.points[mesh.cells].mean(axis=1)
    yl, xl = (X[:, 0] + X[:, 1]) / R2, (X[:, 0] - X[:, 1]) / R2
    centre = (np.abs(xl) < 3.0) & (np.abs(yl - H / 2) < 3.0)
    assert centre.sum() >= 8 and in_c.sum() >= 8
    rows = []
    while not sim.done:
        sim.step()
        d = dmax * sim.t
        g = np.abs(sim.registry.read("shear_angle"))
        kin = 90.0 - 2.0 * math.degrees(math.acos((d0 + d) / (R2 * d0)))
        rows.append((kin, g[centre].mean(), np.abs(g[centre] - kin).max(), g[in_c].max()))
        assert np.abs(sim.registry.read("strain_fiber")).max() < 1e-4
    kin, mean, worst, c_max = np.array(rows).T
    assert kin[-1] > 30.0
    assert np.all(worst < 0.6) and np.all(np.abs(mean - kin) < 0.02 * kin)
    assert np.all(c_max < 0.2)          # measured ≤ 0.06°
