"""Permeability laws K(φ) and their rotation into the element frames.

A law gives the principal permeabilities (K1 along the fibers a, K2 in-plane
perpendicular b, K3 along the stacking normal n) as functions of the fiber volume
content φ; :func:`permeability_tensors` turns them into the tensors
K = K1 a⊗a + K2 b⊗b + K3 n⊗n of each element's current material frame (a, b, n its rows).
Laws register by name in :data:`wcm_core.plugins.permeability_laws`; a scene picks one
with ``permeability = {law = "name", ...}``. All permeabilities are in mm².

Examples
--------
>>> import numpy as np
>>> k = make_law("exponential").principal(np.array([0.5]))
>>> [f"{v[0]:.3e}" for v in k]
['2.204e-05', '6.342e-06', '3.718e-07']
"""

from __future__ import annotations

import math

import numpy as np

from wcm_core.errors import RunError
from wcm_core.plugins import permeability_laws
from wcm_core.schema import Choice, Float, Section, validate

_K = {"units": "mm^2", "gt": 0.0}


class PermeabilityLaw:
    """Base class of the laws: ``principal(phi) -> (K1, K2, K3)``.

    Parameters
    ----------
    params : dict
        Values of :attr:`parameters`, validated.

    Attributes
    ----------
    parameters : Section
        The law's keys in ``permeability = {law = "name", ...}`` (class attribute).
    """

    parameters = Section({})

    def __init__(self, params):
        self.params = dict(params)

    def principal(self, phi):
        """Principal permeabilities at fiber volume content ``phi``.

        Parameters
        ----------
        phi : float or ndarray

        Returns
        -------
        tuple of three ndarrays
            K1 (fibers), K2 (in-plane perpendicular), K3 (stacking normal), shaped like
            ``phi`` (mm²).
        """
        raise NotImplementedError


@permeability_laws.register("constant")
class ConstantLaw(PermeabilityLaw):
    """Constant principal permeabilities in the material frame (independent of φ)."""

    parameters = Section({
        "K1": Float(doc="Permeability along the fibers (frame axis a).", **_K),
        "K2": Float(None, "In-plane permeability perpendicular to the fibers (axis b); "
                    "default: K1.", **_K),
        "K3": Float(None, "Through-thickness permeability (axis n); default: K2.", **_K),
    })

    def principal(self, phi):
        one = np.ones_like(np.asarray(phi, dtype=float))
        k1 = self.params["K1"]
        k2 = self.params["K2"] if self.params["K2"] is not None else k1
        k3 = self.params["K3"] if self.params["K3"] is not None else k2
        return k1 * one, k2 * one, k3 * one


@permeability_laws.register("exponential")
class ExponentialLaw(PermeabilityLaw):
    """K_i = A_i exp(-B_i φ); defaults: the UD-NCF fit (Eq. 2, mm²) of "Towards numerical
    prediction of flow-induced fiber displacements during wet compression molding (WCM)"
    (KIT)."""

    parameters = Section({
        "A1": Float(0.0278, "Prefactor of K1 (fiber direction).", **_K),
        "B1": Float(14.28, "Exponent of K1.", "1"),
        "A2": Float(0.008, "Prefactor of K2 (in-plane perpendicular).", **_K),
        "B2": Float(14.28, "Exponent of K2.", "1"),
        "A3": Float(0.00015, "Prefactor of K3 (through thickness).", **_K),
        "B3": Float(12.0, "Exponent of K3.", "1"),
    })

    def principal(self, phi):
        p = self.params
        phi = np.asarray(phi, dtype=float)
        return tuple(p[f"A{i}"] * np.exp(-p[f"B{i}"] * phi) for i in (1, 2, 3))


@permeability_laws.register("kozeny-carman")
class KozenyCarmanLaw(PermeabilityLaw):
    """K_i = r_f² (1 - φ)³ / (4 k_i φ²), Kozeny constants k_i per direction."""

    parameters = Section({
        "fiber_radius": Float(0.0035, "Fiber radius r_f.", "mm", gt=0.0),
        "k1": Float(0.7, "Kozeny constant along the fibers.", "1", gt=0.0),
        "k2": Float(11.0, "Kozeny constant in-plane perpendicular.", "1", gt=0.0),
        "k3": Float(11.0, "Kozeny constant through the thickness.", "1", gt=0.0),
    })

    def principal(self, phi):
        p = self.params
        phi = np.asarray(phi, dtype=float)
        base = p["fiber_radius"] ** 2 * (1.0 - phi) ** 3 / (4.0 * phi**2)
        return tuple(base / p[k] for k in ("k1", "k2", "k3"))


@permeability_laws.register("gebart")
class GebartLaw(PermeabilityLaw):
    """Gebart's law: K1 = 8 r²(1-φ)³/(c φ²), K⊥ = C1 (√(φmax/φ) - 1)^(5/2) r².

    From Gebart (1992), "Permeability of unidirectional reinforcements for RTM".

    ``packing = "hexagonal"``: c = 53, φmax = π/(2√3), C1 = 16/(9π√6);
    ``"quadratic"``: c = 57, φmax = π/4, C1 = 16/(9π√2). K2 = K3 = K⊥. K⊥ vanishes at
    φmax: beyond it the law is undefined and the run stops with an error.
    """

    parameters = Section({
        "fiber_radius": Float(0.0035, "Fiber radius r.", "mm", gt=0.0),
        "packing": Choice(("hexagonal", "quadratic"), "hexagonal", "Fiber packing."),
    })
    _CONST = {"hexagonal": (53.0, math.pi / (2 * math.sqrt(3)), 16 / (9 * math.pi * math.sqrt(6))),
              "quadratic": (57.0, math.pi / 4, 16 / (9 * math.pi * math.sqrt(2)))}

    def principal(self, phi):
        c, phimax, c1 = self._CONST[self.params["packing"]]
        r2 = self.params["fiber_radius"] ** 2
        phi = np.asarray(phi, dtype=float)
        if np.any(phi >= phimax):
            raise RunError(f"gebart permeability: fiber volume content {float(phi.max()):.4g} "
                           f"reaches the packing limit {phimax:.4f}",
                           {"law": "gebart", "phi_max": float(phi.max())})
        k1 = 8.0 * r2 * (1.0 - phi) ** 3 / (c * phi**2)
        kp = c1 * (np.sqrt(phimax / phi) - 1.0) ** 2.5 * r2
        return k1, kp, kp


def make_law(spec):
    """The law object of a ``{law = name, ...}`` table (parameters validated, defaults in).

    >>> float(make_law({"law": "constant", "K1": 1e-5}).principal(0.5)[2])
    1e-05
    """
    if isinstance(spec, str):
        spec = {"law": spec}
    cls = permeability_laws.get(spec["law"])
    params = {k: v for k, v in spec.items() if k != "law" and v is not None}
    return cls(validate(cls.parameters, params, path="permeability"))


def permeability_tensors(law, phi, frames):
    """Element tensors K = Rᵀ diag(K1, K2, K3) R (mm²), R rows = frame axes a, b, n.

    Parameters
    ----------
    law : PermeabilityLaw
    phi : ndarray (m,)
        Fiber volume content per element.
    frames : ndarray (m, 3, 3)
        Current material frame per element (rows a, b, n; orthonormal).

    Returns
    -------
    ndarray (m, 3, 3)

    Raises
    ------
    RunError
        When φ is outside (0, 1) or the law gives a non-positive or non-finite value.
    """
    phi = np.asarray(phi, dtype=float)
    if not np.all((phi > 0.0) & (phi < 1.0)):
        bad = int(np.flatnonzero(~((phi > 0.0) & (phi < 1.0)))[0])
        raise RunError(f"fiber volume content {phi[bad]!r} of element {bad} is outside (0, 1)",
                       {"element": bad})
    k = np.stack(law.principal(phi), axis=-1)              # (m, 3)
    if not np.all(np.isfinite(k) & (k > 0.0)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(k) & (k > 0.0), axis=1))[0])
        raise RunError(f"permeability law '{law.registered_name}' gives {k[bad].tolist()} mm² "
                       f"at φ = {phi[bad]:.4g} (element {bad}); permeabilities must be "
                       f"positive and finite", {"element": bad})
    frames = np.asarray(frames, dtype=float)
    return np.matmul(np.swapaxes(frames, 1, 2) * k[:, None, :], frames)   # Rᵀ diag(k) R
