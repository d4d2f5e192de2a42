"""The draping law of UD non-crimp fabrics: ``udncf-hyperelastic``.

A hyperelastic membrane law in the invariants of C along the two material lines of a
ply, the fiber a0 and the in-plane perpendicular b0 (the direction the stitching holds
the rovings together), both taken from the ply angle of the layup
(:func:`wcm_core.mesh.frames_from_angles`: b0 = n0 × a0). With C̃ the right
Cauchy–Green tensor in the reference material frame,

    I4 = a0·C·a0 = C̃11,   I6 = b0·C·b0 = C̃22,   I8 = a0·C·b0 = C̃12,
    γ = asin(I8 / √(I4 I6))       (shear angle: 90° minus the angle between F a0, F b0)

and the energy per reference volume

    W = ½ E1(e_a) e_a² + W_b(e_b) + W_s(γ) + 2 G13 E13² + 2 G23 E23²,
    e_a = (I4 − 1)/2,  e_b = (I6 − 1)/2,

with E1 = ``E1_tension`` for e_a ≥ 0 and ``E1_compression`` (buckling rovings) below,
W_b' = E2 e_b + E2_cubic e_b³ in tension (stitching) and E2_compression e_b in
compression, and W_s' = τ(γ) the shear stress–angle curve

    τ(γ) = sign γ · (G12 |γ| + G12_lock · Φ(|γ|)),   Φ' = smoothstep from γ_lock − w to
    γ_lock,

i.e. a tangent dτ/dγ that rises smoothly from G12 to G12 + G12_lock over the width w
below the locking angle and stays there (bounded, so the explicit step does not
collapse). S = 2 ∂W/∂C gives in the material frame

    S11 = E1 e_a − τ c/(cos γ I4),  S22 = W_b' − τ c/(cos γ I6),
    S12 = τ/(cos γ √(I4 I6)),       c = sin γ,

and no 33 term: the compaction law (:mod:`wcm_forming.compaction`) carries the
thickness. Why hyperelastic and not hypoelastic: the invariants follow the material
lines F a0, F b0 by construction, so the fiber direction rotates with the material for
any shear; a hypoelastic law in the Green–Naghdi (polar) or Jaumann frame rotates the
fibers with R of F = RU and misplaces them by up to half the shear angle in trellising
(Badel, Vidal-Sallé and Boisse 2008, "Large deformation analysis of fibrous materials
using rate constitutive equations", Computers & Structures 86: 1164). A rigid rotation
leaves every invariant, hence S, unchanged.

The structure (stiff fiber tension, soft compression, stitching-governed perpendicular
tension, soft nonlinear shear with locking, soft out-of-plane shear) is that of
Schirmaier, Dörr, Henning and Kärger (2017), "A macroscopic approach to simulate the
forming behaviour of stitched unidirectional non-crimp fabrics (UD-NCF)", Composites
Part A 102: 322. Its fitted parameters are not reproduced here: every default is a
placeholder **to calibrate** (picture-frame and bias-extension tests, following
Cao et al. 2008, "Characterization of mechanical behavior of woven fabrics:
experimental methods and benchmark results", Composites Part A 39: 1037). The
asymmetry of UD-NCF shear under positive and negative shear (the stitching pattern)
is not modelled.
"""

from __future__ import annotations

import math

import numpy as np

from wcm_core.errors import SceneError
from wcm_core.plugins import membrane_laws
from wcm_core.schema import Float, Section

from .materials import N_PARAMS, MembraneLaw

#: kernel kind code of the law (evaluated in :func:`wcm_forming.law_kernels.membrane_stress`)
KIND_NCF = 3


def shear_curve(gamma, g12, g12_lock, gamma_lock, width):
    """τ(γ) and dτ/dγ of the shear stress–angle curve (numpy, angles in rad).

    Parameters
    ----------
    gamma : array_like
        Shear angle γ (rad).
    g12, g12_lock : float
        Initial shear modulus and the stiffness added at locking (MPa).
    gamma_lock, width : float
        Locking angle and the width of the transition below it (rad).

    Returns
    -------
    tau, dtau : ndarray
        Shear stress (MPa) and its tangent (MPa/rad).
    """
    g = np.abs(np.asarray(gamma, dtype=float))
    t = np.clip((g - (gamma_lock - width)) / width, 0.0, 1.0)
    phi = np.where(g >= gamma_lock, 0.5 * width + (g - gamma_lock),
                   width * (t ** 3 - 0.5 * t ** 4))
    s = 3 * t ** 2 - 2 * t ** 3
    return np.sign(gamma) * (g12 * g + g12_lock * phi), g12 + g12_lock * s


@membrane_laws.register("udncf-hyperelastic")
class UDNCFHyperelastic(MembraneLaw):
    """UD-NCF draping law: hyperelastic in the fiber/stitching invariants (module doc).

    Placeholder defaults, to calibrate: fiber tension 2·10⁴ MPa, compression 10 MPa,
    stitching (perpendicular) tension 1 MPa stiffening cubically, perpendicular
    compression 1 MPa, shear 0.05 MPa rising by 5 MPa to a locking angle of 50° over a
    20° transition, out-of-plane shear 0.05 MPa.
    """

    kind = KIND_NCF
    parameters = Section({
        "E1_tension": Float(2.0e4, "Fiber direction, tension (to calibrate).", "MPa", gt=0),
        "E1_compression": Float(10.0, "Fiber direction, compression: rovings buckle (to "
                                "calibrate).", "MPa", gt=0),
        "E2": Float(1.0, "Perpendicular tension held by the stitching, initial (to "
                    "calibrate).", "MPa", gt=0),
        "E2_cubic": Float(50.0, "Perpendicular tension stiffening: S = E2·e + E2_cubic·e³ "
                          "(to calibrate).", "MPa", ge=0),
        "E2_compression": Float(1.0, "Perpendicular compression (rovings pressed together; "
                                "to calibrate).", "MPa", gt=0),
        "G12": Float(0.05, "In-plane shear modulus before locking (to calibrate).", "MPa",
                     gt=0),
        "G12_lock": Float(5.0, "Shear stiffness added at the locking angle (to calibrate).",
                          "MPa", ge=0),
        "locking_angle": Float(50.0, "Shear angle at which the locking stiffness is fully "
                               "reached (to calibrate).", "degree", gt=0, lt=90),
        "locking_width": Float(20.0, "Width of the smooth transition below the locking "
                               "angle.", "degree", gt=0, lt=90),
        "G13": Float(0.05, "Out-of-plane shear a–n (to calibrate).", "MPa", gt=0),
        "G23": Float(0.05, "Out-of-plane shear b–n (to calibrate).", "MPa", gt=0),
    })

    def __init__(self, params, path="materials"):
        super().__init__(params, path)
        p = self.params
        if p["locking_width"] > p["locking_angle"]:
            raise SceneError([(f"{path}.membrane.locking_width",
                               f"{p['locking_width']}° exceeds locking_angle = "
                               f"{p['locking_angle']}° (the transition starts at "
                               "locking_angle − locking_width ≥ 0)")])

    def kernel_row(self):
        p = self.params
        row = np.zeros(N_PARAMS)
        row[:11] = [p["E1_tension"], p["E1_compression"], p["E2"], p["E2_cubic"],
                    p["E2_compression"], p["G12"], p["G12_lock"],
                    math.radians(p["locking_angle"]), math.radians(p["locking_width"]),
                    p["G13"], p["G23"]]
        return self.kind, row

    def small_strain_stiffness(self):
        p = self.params
        g12 = shear_curve(0.0, p["G12"], p["G12_lock"], math.radians(p["locking_angle"]),
                          math.radians(p["locking_width"]))[1]
        return np.diag([p["E1_tension"], p["E2"], 0.0, float(g12), p["G13"], p["G23"]])

    def shear_stress(self, gamma):
        """τ(γ) of the law (MPa) at shear angles ``gamma`` (rad): the picture-frame curve."""
        p = self.params
        return shear_curve(gamma, p["G12"], p["G12_lock"], math.radians(p["locking_angle"]),
                           math.radians(p["locking_width"]))[0]
