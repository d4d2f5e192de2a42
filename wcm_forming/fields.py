"""The fields the forming submodel publishes, and the volumes they need.

:func:`declare_fields` declares them in the registry (once, before any set-up);
:func:`publish_fields` computes and publishes them from the submodel's state: positions,
displacement, velocity, fiber volume content φ = φ0 V0/V, the current material frame,
the volume rate of the nodal volumes, log strains along the material directions, the
in-plane shear angle (rad, and in degrees as the draping ``shear_angle``), the current
fiber direction and the wrinkling indicator (compressive fiber strain), Cauchy stress,
tangent moduli, and the contact pressure and tangential traction per node.
:func:`gauss_volumes` integrates the element and nodal volumes ∫ N_a dv that φ and the
flow's control volumes see.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wcm_core import hexgeom

#: (name, location, shape, unit, description) of every published field
FIELDS = (
    ("coordinates", "node", (3,), "mm", "Current node positions"),
    ("displacement", "node", (3,), "mm", "Skeleton displacement"),
    ("velocity", "node", (3,), "mm/s", "Skeleton velocity"),
    ("fiber_volume_content", "element", (), "1", "φ = φ0 V0/V"),
    ("material_frame", "element", (3, 3), "1",
     "Current material frame: rows fiber a, perpendicular b, normal n"),
    ("volume_rate", "node", (), "mm^3/s",
     "d/dt ∫ N_a dv over the last coupling step (flow source)"),
    ("strain_fiber", "element", (), "1", "Log strain along the fiber, ln|F a0|"),
    ("strain_perpendicular", "element", (), "1",
     "Log strain along the in-plane perpendicular, ln|F b0|"),
    ("strain_shear", "element", (), "rad", "In-plane shear angle: π/2 − angle(F a0, F b0)"),
    ("strain_thickness", "element", (), "1", "Log thickness strain ln λ3, λ3 = 1/|F⁻ᵀ n0|"),
    ("shear_angle", "element", (), "degree",
     "Draping shear angle between the fiber and the stitching (in-plane perpendicular) "
     "material lines: 90° − angle(F a0, F b0)"),
    ("fiber_direction", "element", (3,), "1", "Current fiber direction F a0/|F a0|"),
    ("wrinkling_indicator", "element", (), "1",
     "Compressive fiber strain max(0, −ln|F a0|): where rovings buckle and wrinkles start"),
    ("stress", "element", (3, 3), "MPa", "Cauchy (effective) stress"),
    ("tangent_modulus", "element", (3,), "MPa",
     "Current tangent stiffness along the material axes a, b, n (the drained stiffness a "
     "fixed-stress coupling needs)"),
    ("contact_pressure", "node", (), "MPa", "Tool contact pressure"),
    ("contact_shear", "node", (3,), "MPa", "Tool tangential traction"),
    ("contact_slip", "node", (), "mm",
     "Tangential slip of the node along the tools it touched, accumulated over the run"),
)


def declare_fields(registry, section):
    """Declare every field of :data:`FIELDS` as provided by ``section``."""
    for name, where, shape, unit, doc in FIELDS:
        registry.declare(name, where, shape, unit, section, doc)


def publish_fields(model):
    """Publish the fields of the submodel's current state (positions ``model.x``,
    element state, contact state, ``model.volume_rate``, element volumes
    ``model.vol_e``)."""
    reg, s, mesh = model.registry, model.section, model.mesh
    m = len(mesh.cells)
    frame, meas = np.empty((m, 3, 3)), np.empty((4, m))
    frame_measures(model.x, mesh.cells, model.bbar, mesh.frames, frame, meas)
    la, lb, lam3, cosg = meas
    an = frame[:, 0]
    reg.publish("coordinates", model.x.copy(), s)
    reg.publish("displacement", model.x - model.X, s)
    reg.publish("velocity", model.vhalf.copy(), s)
    reg.publish("fiber_volume_content", model.phi0 * model.vol0 / model.vol_e, s)
    reg.publish("material_frame", frame, s)
    reg.publish("volume_rate", model.volume_rate.copy(), s)
    reg.publish("strain_fiber", np.log(la), s)
    reg.publish("strain_perpendicular", np.log(lb), s)
    shear = np.pi / 2 - np.arccos(np.clip(cosg, -1, 1))
    reg.publish("strain_shear", shear, s)
    reg.publish("strain_thickness", np.log(lam3), s)
    reg.publish("shear_angle", np.degrees(shear), s)
    reg.publish("fiber_direction", an, s)
    reg.publish("wrinkling_indicator", np.maximum(-np.log(la), 0.0), s)
    reg.publish("stress", model.sig.copy(), s)
    reg.publish("tangent_modulus", model.kdir.copy(), s)
    ct = model.ct
    pres = np.zeros(mesh.n_nodes)
    shear = np.zeros((mesh.n_nodes, 3))
    np.add.at(pres, ct.pair_node, ct.pair_pressure)
    nrm = model.surf.pair_normal       # each pair's normal (a plane's, or a shape's local)
    # the pair force over its area, less the normal pressure: the tangential traction
    tt = ct.pair_force / ct.pair_area[:, None] - ct.pair_pressure[:, None] * nrm
    np.add.at(shear, ct.pair_node, tt)
    reg.publish("contact_pressure", pres, s)
    reg.publish("contact_shear", shear, s)
    slip = np.zeros(mesh.n_nodes)
    np.add.at(slip, ct.pair_node, model.surf.pair_slip)
    reg.publish("contact_slip", slip, s)
    model.plies.publish(reg, model.x, s)      # sliding ply interfaces (when declared)


@njit(cache=True)
def frame_measures(x, cells, bbar, frames, frame, meas):
    """Per element, from F = Σ_a x_a ⊗ b̄_a: the current frame (rows F a0/|F a0|, n × a,
    n = cof(F) n0/|cof(F) n0|) into ``frame`` (m, 3, 3) and |F a0|, |F b0|, λ3 =
    det F/|cof(F) n0|, cos angle(F a0, F b0) into the rows of ``meas`` (4, m)."""
    F = np.empty((3, 3))
    for e in range(cells.shape[0]):
        F[:] = 0.0
        for a in range(8):
            n = cells[e, a]
            for i in range(3):
                for j in range(3):
                    F[i, j] += x[n, i] * bbar[e, a, j]
        av = np.zeros(3)
        bv = np.zeros(3)
        for i in range(3):
            for j in range(3):
                av[i] += F[i, j] * frames[e, 0, j]
                bv[i] += F[i, j] * frames[e, 1, j]
        # cofactor matrix cof(F) = det F · F⁻ᵀ
        c00 = F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]
        c01 = F[1, 2] * F[2, 0] - F[1, 0] * F[2, 2]
        c02 = F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]
        c10 = F[0, 2] * F[2, 1] - F[0, 1] * F[2, 2]
        c11 = F[0, 0] * F[2, 2] - F[0, 2] * F[2, 0]
        c12 = F[0, 1] * F[2, 0] - F[0, 0] * F[2, 1]
        c20 = F[0, 1] * F[1, 2] - F[0, 2] * F[1, 1]
        c21 = F[0, 2] * F[1, 0] - F[0, 0] * F[1, 2]
        c22 = F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
        det = F[0, 0] * c00 + F[0, 1] * c01 + F[0, 2] * c02
        n0, n1, n2 = frames[e, 2, 0], frames[e, 2, 1], frames[e, 2, 2]
        w0 = c00 * n0 + c01 * n1 + c02 * n2
        w1 = c10 * n0 + c11 * n1 + c12 * n2
        w2 = c20 * n0 + c21 * n1 + c22 * n2
        la = np.sqrt(av[0] * av[0] + av[1] * av[1] + av[2] * av[2])
        lb = np.sqrt(bv[0] * bv[0] + bv[1] * bv[1] + bv[2] * bv[2])
        lw = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        a0, a1, a2 = av[0] / la, av[1] / la, av[2] / la
        m0, m1, m2 = w0 / lw, w1 / lw, w2 / lw
        frame[e, 0, 0], frame[e, 0, 1], frame[e, 0, 2] = a0, a1, a2
        frame[e, 1, 0] = m1 * a2 - m2 * a1
        frame[e, 1, 1] = m2 * a0 - m0 * a2
        frame[e, 1, 2] = m0 * a1 - m1 * a0
        frame[e, 2, 0], frame[e, 2, 1], frame[e, 2, 2] = m0, m1, m2
        meas[0, e] = la
        meas[1, e] = lb
        meas[2, e] = det / lw
        meas[3, e] = (av[0] * bv[0] + av[1] * bv[1] + av[2] * bv[2]) / (la * lb)


#: shape functions and their ξ-derivatives at the 2×2×2 Gauss points (weights 1)
GAUSS_N = np.ascontiguousarray(hexgeom.shape_functions(hexgeom.GAUSS2))
GAUSS_DN = np.ascontiguousarray(hexgeom.shape_gradients(hexgeom.GAUSS2))


@njit(cache=True)
def gauss_volumes(x, cells, gn, gdn, vol_e, vol_n):
    """Element volumes and nodal volumes ∫ N_a dv on positions x (2×2×2 Gauss, exact for
    trilinear hexahedra): what the flow's control volumes see."""
    vol_n[:] = 0.0
    for e in range(cells.shape[0]):
        ve = 0.0
        for q in range(8):
            j00 = j01 = j02 = j10 = j11 = j12 = j20 = j21 = j22 = 0.0
            for a in range(8):
                n = cells[e, a]
                x0, x1, x2 = x[n, 0], x[n, 1], x[n, 2]
                d0, d1, d2 = gdn[q, a, 0], gdn[q, a, 1], gdn[q, a, 2]
                j00 += x0 * d0
                j01 += x0 * d1
                j02 += x0 * d2
                j10 += x1 * d0
                j11 += x1 * d1
                j12 += x1 * d2
                j20 += x2 * d0
                j21 += x2 * d1
                j22 += x2 * d2
            det = (j00 * (j11 * j22 - j12 * j21) + j01 * (j12 * j20 - j10 * j22)
                   + j02 * (j10 * j21 - j11 * j20))
            ve += det
            for a in range(8):
                vol_n[cells[e, a]] += gn[q, a] * det
        vol_e[e] = ve
