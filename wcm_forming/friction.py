"""Friction laws at the stack's interfaces (tool–ply, ply–ply) and their kernel contract.

The base of every law is a regularised Coulomb–Tresca law: the tangential traction
grows with the relative slip at the stick stiffness k_t = ``stiffness_ratio`` × the normal
penalty, and is returned to

    |t_T| ≤ min(μ p, τ_max)

(p the contact pressure). A friction law is a class registered in
:data:`wcm_core.plugins.friction_laws`; its instance, built from the validated
parameters, *is* a point of that family. The contract, checked when a scene is read:

- ``coefficient`` μ: a float ≥ 0, ``inf`` allowed (then τ_max bounds the traction:
  a pressure-independent Tresca law);
- ``tau_max``: a float > 0 (MPa), ``inf`` for no limit;
- ``stiffness_ratio``: a finite float > 0;
- not both μ and τ_max infinite (that would be a glued contact without a limit).

A law whose parameters come from something else (a temperature, a resin state) computes
the three numbers in its constructor. A law that cannot be written in this family needs
its own kernel branch.

The ply–ply kernels (:mod:`wcm_forming.ply_kernels`) evaluate a wider family, per side
s ∈ {dry, wet} of the interface,

    lim_s = min(max(μ_s p, c_s |v_T|), τ_max,s),   lim = (1 − w) lim_dry + w lim_wet,

with c = ``film_viscosity`` η/h_film (a resin film sheared at the slip rate |v_T|, τ =
η v/h, bounded below by Coulomb on the effective contact pressure p) and w ∈ [0, 1] the
wet weight of the pair (:class:`WetDry`: a smooth step of the local fill factor over a
band; 0 for every other law). :func:`kernel_table` gives that table of a law; the tool
kernels (plane and shaped tools, both integrators) evaluate the same table, with the slip
rate relative to the tool and w from the fill factor at the contact node
(:func:`wet_weights`).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from wcm_core.errors import SceneError
from wcm_core.plugins import friction_laws
from wcm_core.schema import Float, Named, Section, Vector

#: the attributes every friction law provides to the kernels
KERNEL_PARAMETERS = ("coefficient", "tau_max", "stiffness_ratio")


@friction_laws.register("coulomb")
class Coulomb:
    """Coulomb friction with a maximal shear stress, |t_T| ≤ min(μ_f p, τ_max) (Abaqus TAUMAX).

    Elastic-slip regularisation: the tangential traction grows with the slip at
    k_t = ``stiffness_ratio`` × the normal penalty until it reaches the limit, so the
    elastic (reversible) slip is |t_T|/k_t; beyond it the node slides.
    """

    parameters = Section({
        "coefficient": Float(0.2, "Friction coefficient μ_f.", "1", ge=0),
        "tau_max": Float(None, "Maximal shear stress τ_max; absent: no limit.", "MPa", gt=0),
        "stiffness_ratio": Float(1.0, "Tangential stiffness of the elastic slip, relative to "
                                 "the normal penalty.", "1", gt=0),
    })

    def __init__(self, params):
        self.coefficient = params["coefficient"]
        self.tau_max = np.inf if params["tau_max"] is None else params["tau_max"]
        self.stiffness_ratio = params["stiffness_ratio"]


@friction_laws.register("frictionless")
class Frictionless(Coulomb):
    """No tangential traction."""

    parameters = Section({})

    def __init__(self, params):
        self.coefficient, self.tau_max, self.stiffness_ratio = 0.0, np.inf, 1.0


@friction_laws.register("viscous")
class Viscous(Coulomb):
    """Hydrodynamic friction of a wet interface: the resin film of thickness h sheared at
    the slip rate v carries τ = η v / h, bounded below by Coulomb μ p on the effective
    contact pressure and above by τ_max: |t_T| ≤ min(max(μ p, η |v_T|/h), τ_max).
    """

    parameters = Section({
        "viscosity": Float(1e-7, "Resin viscosity η of the film (1e-7 MPa s = 0.1 Pa s).",
                           "MPa s", gt=0),
        "film_thickness": Float(0.01, "Thickness h of the sheared resin film.", "mm", gt=0),
        "coefficient": Float(0.05, "Coulomb lower bound μ on the effective contact pressure.",
                             "1", ge=0),
        "tau_max": Float(None, "Maximal shear stress τ_max; absent: no limit.", "MPa", gt=0),
        "stiffness_ratio": Float(1.0, "Tangential stiffness of the elastic slip, relative to "
                                 "the normal penalty.", "1", gt=0),
    })

    def __init__(self, params):
        super().__init__(params)
        self.film_viscosity = params["viscosity"] / params["film_thickness"]


def _wet_dry_check(p, path):
    lo, hi = p["band"]
    if not 0.0 <= lo < hi <= 1.0:
        return [(f"{path}.band", f"expected 0 <= f_dry < f_wet <= 1, got {p['band']}")]
    return []


@friction_laws.register("wet-dry")
class WetDry:
    """The dry law where the interface is dry, the wet law where the resin has arrived:
    lim = (1 − w) lim_dry + w lim_wet with w = 3s² − 2s³, s = (f − f_dry)/(f_wet − f_dry)
    clipped to [0, 1], f the fill factor of the flow at the interface (registry field
    ``fill_factor``, read every coupling step). The stick stiffness blends alike.
    """

    parameters = Section({
        "dry": Named(friction_laws, "coulomb", "Law of the dry interface (no kernel "
                     "branch of its own: coulomb, viscous or frictionless)."),
        "wet": Named(friction_laws, "viscous", "Law of the wet interface."),
        "band": Vector(2, [0.2, 0.8], "Fill factors [f_dry, f_wet] between which the law "
                       "switches smoothly.", "1"),
    }, check=_wet_dry_check)

    def __init__(self, params):
        self.dry = make_friction(params["dry"], "wet-dry.dry", tool=False)
        self.wet = make_friction(params["wet"], "wet-dry.wet", tool=False)
        if isinstance(self.dry, WetDry) or isinstance(self.wet, WetDry):
            raise SceneError([("wet-dry", "the dry and wet laws cannot be wet-dry laws")])
        self.band = tuple(float(b) for b in params["band"])
        # the kernel contract of the family (the dry side's numbers)
        self.coefficient = self.dry.coefficient
        self.tau_max = self.dry.tau_max
        self.stiffness_ratio = self.dry.stiffness_ratio


def wet_weight(fill, band):
    """Wet weight w ∈ [0, 1] of fill factors ``fill`` over ``band`` = (f_dry, f_wet):
    the smooth step 3s² − 2s³ (slope 0 at both ends, at most 1.5/(f_wet − f_dry))."""
    lo, hi = band
    s = np.clip((np.asarray(fill, dtype=float) - lo) / (hi - lo), 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def uses_fill(spec):
    """True when the friction ``spec`` (``{"law": name, ...}``) reads ``fill_factor``."""
    return issubclass(friction_laws.get(spec["law"]), WetDry)


def wet_weights(registry, band, *nodes):
    """Wet weights of a wet-dry law at contact points from the registry's
    ``fill_factor``: the smooth step of the mean fill factor of the node arrays ``nodes``
    (one array per side of a pair; a tool pair has one). All 0 when the registry has no
    fill factor (yet)."""
    f = registry.get("fill_factor", None) if registry.has("fill_factor") else None
    if f is None:
        return np.zeros(len(nodes[0]))
    f = np.asarray(f, dtype=float)
    return wet_weight(sum(f[n] for n in nodes) / len(nodes), band)


def kernel_table(law):
    """The kernels' friction table of ``law``: ndarray (2, 4), rows dry and wet, columns
    (μ, τ_max, stiffness ratio, film viscosity η/h); equal rows unless :class:`WetDry`."""
    sides = (law.dry, law.wet) if isinstance(law, WetDry) else (law, law)
    return np.array([[s.coefficient, s.tau_max, s.stiffness_ratio,
                      float(getattr(s, "film_viscosity", 0.0))] for s in sides])


def contract_problems(name, law):
    """What ``law`` (an instance) breaks of the kernel contract, as a list of sentences."""
    values = {}
    for attr in KERNEL_PARAMETERS:
        v = getattr(law, attr, None)
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            return [f"friction law '{name}' must give '{attr}' as a number, got {v!r}"]
        values[attr] = float(v)
    mu, tau, ratio = values["coefficient"], values["tau_max"], values["stiffness_ratio"]
    bad = []
    if not mu >= 0.0:
        bad.append(f"coefficient μ = {mu!r} (need ≥ 0, inf allowed)")
    if not tau > 0.0:
        bad.append(f"tau_max = {tau!r} (need > 0, inf: no limit)")
    if not (ratio > 0.0 and math.isfinite(ratio)):
        bad.append(f"stiffness_ratio = {ratio!r} (need finite > 0)")
    if math.isinf(mu) and math.isinf(tau):
        bad.append("both μ and tau_max infinite (no limit at all)")
    cv = getattr(law, "film_viscosity", 0.0)
    if isinstance(cv, bool) or not isinstance(cv, numbers.Real) or not 0.0 <= cv < math.inf:
        bad.append(f"film_viscosity = {cv!r} (need finite >= 0)")
    if bad:
        return [f"friction law '{name}' gives " + "; ".join(bad)]
    return []


def _check(name, cls, params, path):
    """Scene-time contract check (installed on :data:`friction_laws`)."""
    key = f"{path}.law"
    try:
        law = cls(params)
    except SceneError as exc:
        return list(exc.problems)
    except Exception as exc:  # a plugin's constructor failing is a bad law, not a crash
        return [(key, f"friction law '{name}' could not be built from its parameters: "
                      f"{type(exc).__name__}: {exc}")]
    return [(key, m + _FAMILY) for m in contract_problems(name, law)]


_FAMILY = (". A friction law gives the kernel's regularised Coulomb–Tresca family "
           "|t_T| ≤ min(μ p, τ_max): attributes coefficient (μ ≥ 0), tau_max (> 0, inf: none) "
           "and stiffness_ratio (> 0)")

friction_laws.set_contract(_check)


def make_friction(spec, path="tools.friction", tool=True):
    """Build the friction law of ``spec`` (``{"law": name, **parameters}``, validated).

    ``tool`` is kept for the callers of the time the tool kernels took Coulomb–Tresca
    only; every law now works at tools and ply interfaces alike.

    Raises
    ------
    SceneError
        At ``path.law`` when the law breaks the kernel contract (module docstring).
    """
    cls = friction_laws.get(spec["law"])
    params = {k: v for k, v in spec.items() if k != "law"}
    law = cls(params)
    problems = contract_problems(spec["law"], law)
    if problems:
        raise SceneError([(f"{path}.law", problems[0] + _FAMILY)])
    return law
