"""The exact references of ``wcm study``: Terzaghi's column, Mandel's problem, the squeeze strip.

:func:`exact_reference` checks that the scene is the set-up a reference solves (one
:class:`~wcm_core.errors.SceneError` naming ``study.reference`` and what is expected
otherwise) and returns what the study needs: the error of a run, the default probe
times and the texts of the report. Each reference measures the pore pressure at every
node, as ``max |p − p_exact|`` (``"max"``) or its RMS (``"l2"``) divided by the
reference's pressure scale, the largest over the probe times:

- ``terzaghi``: Terzaghi's series, scale p0 (:mod:`wcm_core.study_error`; the settlement
  can be measured too);
- ``mandel``: Mandel's plate under a constant force, scale p0 = σ/2 (the undrained
  pressure), series below;
- ``squeeze``: the squeeze flow out of a saturated strip between closing plates, scale
  the exact peak pressure p(0, t).

Mandel (1953), in the form of Cheng and Detournay (1988), "A direct boundary element
method for plane strain poroelasticity", for incompressible constituents (B = 1,
ν_u = 1/2), a specimen of half-width a drained at x = ±a, plate stress σ::

    p(x, t) = σ Σ_n sin α_n / (α_n − sin α_n cos α_n) (cos(α_n x/a) − cos α_n)
                  · exp(−α_n² c t / a²),     tan α_n = (1 − ν)/(1/2 − ν) α_n,

c = K M / μ with the oedometric modulus M = E(1−ν)/((1+ν)(1−2ν)). The squeeze strip
(tests/refs/squeeze.json): a strip 0 < x < L closed at x = 0, vented at x = L, plates
closing at v, gap h = h0 − v t, uniform compaction φ = φ0 h0/h::

    p(x, t) = μ v (L² − x²) / (2 K(φ) h).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import SceneError
from .study_error import _norm, error_terzaghi, terzaghi_parameters

KEY = "study.reference"


def _refuse(name, what):
    raise SceneError((KEY, f'"{name}" needs {what}'))


def _t(sample):
    """The time a sample was taken (the first step end at or after its probe time)."""
    return sample.get("t_run", sample["t"])


# -- Mandel ---------------------------------------------------------------------------
def mandel_roots(n=200, ratio=2.0):
    """The first n positive roots of sin α − ratio α cos α (tan α = ratio α, ratio > 1)."""
    from scipy.optimize import brentq

    def f(a):
        return math.sin(a) - ratio * a * math.cos(a)

    return np.array([brentq(f, 1e-6 if k == 1 else (k - 1) * math.pi, (k - 0.5) * math.pi)
                     for k in range(1, n + 1)])


def mandel_pressure(x, t, a, c, sigma, nu=0.0, alpha=None):
    """Mandel's pore pressure p(x, t) [MPa] at distance x from the centre (200 terms).

    Parameters
    ----------
    x : array_like
        Distance from the centre line, 0 ≤ x ≤ a [mm].
    t : float
        Time since the load step [s] (> 0; the series is converged from c t/a² ≈ 1e-5).
    a, c, sigma : float
        Half-width [mm], consolidation coefficient [mm²/s], plate stress [MPa].
    nu : float
        Drained Poisson ratio of the skeleton.
    alpha : array_like, optional
        The roots (:func:`mandel_roots` with ratio (1 − ν)/(1/2 − ν)).
    """
    if alpha is None:
        alpha = mandel_roots(ratio=(1 - nu) / (0.5 - nu))
    x = np.atleast_1d(np.asarray(x, dtype=float))
    w = np.sin(alpha) / (alpha - np.sin(alpha) * np.cos(alpha))
    terms = (np.cos(np.outer(alpha, x) / a) - np.cos(alpha)[:, None]) \
        * np.exp(-alpha[:, None] ** 2 * c * t / a ** 2)
    return sigma * (w[:, None] * terms).sum(axis=0)


def _linear_elastic(scene, name):
    mats = list((scene.get("materials") or {}).values())
    mem = mats[0].get("membrane") if len(mats) == 1 else None
    if not isinstance(mem, dict) or mem.get("law") != "linear-elastic":
        _refuse(name, "one linear-elastic material ([materials.X] membrane = { law = "
                      "\"linear-elastic\", ... })")
    E, nu = float(mem["youngs_modulus"]), float(mem["poisson_ratio"])
    return E, nu, E * (1 - nu) / ((1 + nu) * (1 - 2 * nu))


def _stack(scene, name):
    mesh = scene["mesh"]
    plies = mesh.get("plies") or {}
    if not mesh.get("size") or not plies or mesh.get("file"):
        _refuse(name, "a generated stack mesh (mesh.size and mesh.plies)")
    return mesh, plies, float(plies["count"]) * float(plies["thickness"])


def _pins(scene):
    out = {}
    for b in scene.get("boundary") or []:
        out.setdefault(b["region"], set()).update(b.get("pin") or [])
    return out


def _k_along_x(scene, name, laws):
    """The law's permeability along x (K1 for fibers at 0°, K2 at 90°) as a function of φ."""
    perm = scene["flow"]["permeability"]
    angle = float(scene["mesh"]["plies"].get("angle") or 0.0) % 180.0
    if perm.get("law") not in laws or angle not in (0.0, 90.0) or scene["mesh"].get(
            "orientations"):
        _refuse(name, f"flow.permeability.law in {laws} and plies at 0° or 90° (the "
                      f"permeability along x must be a principal one)")
    i = 1 if angle == 0.0 else 2
    if perm["law"] == "constant":
        k = perm["K1"] if i == 1 or perm.get("K2") is None else perm["K2"]
        return lambda phi: float(k)
    A, B = float(perm[f"A{i}"]), float(perm[f"B{i}"])
    return lambda phi: A * math.exp(-B * phi)


def _flow_end(scene, name, vent):
    fl = scene.get("flow") or {}
    if list(fl.get("vents") or []) != [vent] or fl.get("inlets") or \
            list(fl.get("initial_fill") or []) != ["all"]:
        _refuse(name, f'a saturated stack drained only at "{vent}" (flow.vents = ["{vent}"], '
                      f'flow.initial_fill = ["all"], no inlets)')
    return fl


def mandel_parameters(scene):
    """a, c, σ, ν, p0 of a Mandel quarter model (``SceneError`` on ``study.reference``).

    Expected: a stack mesh 0 < x < a, held in x at ``left`` (the centre plane) and in z at
    ``bottom``, drained at ``right`` only, one linear-elastic material, a constant
    permeability, and a rigid plate on the top side whose force steps to its final value
    (reached within 1e-3 of the consolidation time a²/c).
    """
    name = "mandel"
    mesh, plies, _ = _stack(scene, name)
    pins = _pins(scene)
    if "x" not in pins.get("left", ()) or "z" not in pins.get("bottom", ()):
        _refuse(name, "the quarter model: region \"left\" pinned in x (the centre plane "
                      "x = 0) and \"bottom\" pinned in z")
    fl = _flow_end(scene, name, "right")
    E, nu, M = _linear_elastic(scene, name)
    k = _k_along_x(scene, name, ("constant",))(0.0)
    plates = [t for t in scene.get("tools") or [] if t.get("side") == "top" and t.get("force")]
    if len(plates) != 1:
        _refuse(name, "one rigid plate on side \"top\" with a force history ([[tools]] "
                      "side = \"top\", force = [[t, F], ...])")
    hist = plates[0]["force"]
    a = float(mesh["size"][0])
    c = k * M / float(fl["viscosity"])
    if float(hist[-1][0]) > 1e-3 * a * a / c or float(hist[-1][1]) <= 0:
        _refuse(name, f"a step load: the plate force must reach its final value (> 0) by "
                      f"1e-3 a²/c = {1e-3 * a * a / c:g} s (it does at {hist[-1][0]:g} s)")
    sigma = float(hist[-1][1]) / (a * float(mesh["size"][1]))
    return {"a": a, "c": c, "sigma": sigma, "nu": nu, "p0": sigma / 2, "M": M,
            "x0": float(mesh["origin"][0]),
            "alpha": mandel_roots(ratio=(1 - nu) / (0.5 - nu))}


def error_mandel(row, par, norm):
    """Largest over the probe times of |p − p_exact| / p0 over all nodes."""
    x = row["points"][:, 0] - par["x0"]
    errs = [_norm(s["p"] - mandel_pressure(x, _t(s), par["a"], par["c"], par["sigma"],
                                           par["nu"], par["alpha"]), norm) / par["p0"]
            for s in row["samples"]]
    return max(errs) if errs else math.nan


# -- squeeze --------------------------------------------------------------------------
def squeeze_pressure(x, t, par):
    """The squeeze strip's exact pressure [MPa] at x [mm] from the closed end, time t."""
    h = par["h0"] - par["v"] * t
    phi = par["phi0"] * par["h0"] / h
    x = np.asarray(x, dtype=float)
    return par["mu"] * par["v"] * (par["L"] ** 2 - x * x) / (2 * par["K"](phi) * h)


def squeeze_parameters(scene):
    """L, h0, φ0, v, μ and K(φ) of a squeeze strip (``SceneError`` on ``study.reference``).

    Expected: a stack mesh 0 < x < L held in x and y everywhere (region ``all``: uniform
    compaction), a punch on side ``top`` closing at a constant velocity (0, 0, −v) onto a
    fixed plate on side ``bottom``, saturated and drained at ``right`` only, the
    permeability law ``constant`` or ``exponential`` with a principal direction along x.
    """
    name = "squeeze"
    mesh, plies, h0 = _stack(scene, name)
    if not {"x", "y"} <= _pins(scene).get("all", set()):
        _refuse(name, "the blocked strip: region \"all\" pinned in x and y (uniform "
                      "compaction; a strip free in-plane has no exact solution)")
    fl = _flow_end(scene, name, "right")
    tools = {t.get("side"): t for t in scene.get("tools") or []}
    top, bottom = tools.get("top"), tools.get("bottom")
    vel = (top or {}).get("velocity")
    if (top is None or bottom is None or not vel or len(vel) != 3 or vel[0] or vel[1]
            or vel[2] >= 0 or top.get("force") or top.get("displacement")
            or bottom.get("velocity") or bottom.get("force") or bottom.get("displacement")):
        _refuse(name, "a punch on side \"top\" with a constant velocity [0, 0, -v] and a "
                      "fixed plate on side \"bottom\"")
    v = -float(vel[2])
    if v * scene["time"]["end"] >= 0.5 * h0:
        _refuse(name, f"a closing below half the gap by time.end (v t_end = "
                      f"{v * scene['time']['end']:g} mm, h0 = {h0:g} mm)")
    return {"L": float(mesh["size"][0]), "h0": h0, "v": v, "mu": float(fl["viscosity"]),
            "phi0": float(scene["preform"]["fiber_volume_content"]),
            "K": _k_along_x(scene, name, ("constant", "exponential")),
            "x0": float(mesh["origin"][0])}


def error_squeeze(row, par, norm):
    """Largest over the probe times of |p − p_exact| / p_exact(0, t) over all nodes."""
    x = row["points"][:, 0] - par["x0"]
    errs = []
    for s in row["samples"]:
        ref = squeeze_pressure(x, _t(s), par)
        errs.append(_norm(s["p"] - ref, norm) / float(squeeze_pressure(0.0, _t(s), par)))
    return max(errs) if errs else math.nan


# -- dispatch -------------------------------------------------------------------------
def exact_reference(scene, name, fields=None):
    """The exact reference ``name`` of a scene, checked against its set-up.

    Returns
    -------
    dict
        ``error(row, fields, norm)``, ``times`` (the default probe times), ``text`` (the
        reference for the report), ``fields`` and ``scale`` (what the pressure error is
        divided by).
    """
    end = scene["time"]["end"]

    def within(ts):
        return [t for t in ts if t <= end * (1 + 1e-9)] or [end]

    if name == "terzaghi":
        try:
            par = terzaghi_parameters(scene)
        except ValueError as exc:
            raise SceneError((KEY, str(exc).replace("study.reference = 'terzaghi' ",
                                                    '"terzaghi" '))) from None
        return {"error": lambda r, f, n: error_terzaghi(r, par, f, n), "par": par,
                "fields": fields or ["pressure"], "scale": "p0",
                "times": within([tv * par["H"] ** 2 / par["cv"] for tv in (0.05, 0.2, 0.5)]),
                "text": "Terzaghi's series (H = {H:g} mm, p0 = {p0:g} MPa, M = {M:g} MPa, "
                        "c_v = {cv:g} mm²/s)".format(**par)}
    if fields and list(fields) != ["pressure"]:
        raise SceneError((KEY, f'"{name}" measures the pressure only (--fields pressure)'))
    if name == "mandel":
        par = mandel_parameters(scene)
        return {"error": lambda r, f, n: error_mandel(r, par, n), "par": par,
                "fields": ["pressure"], "scale": "p0 = σ/2",
                "times": within([ct * par["a"] ** 2 / par["c"] for ct in (0.1, 0.3, 0.5)]),
                "text": "Mandel's series (a = {a:g} mm, σ = {sigma:g} MPa, p0 = σ/2 = "
                        "{p0:g} MPa, ν = {nu:g}, c = {c:g} mm²/s; 200 terms)".format(**par)}
    if name == "squeeze":
        par = squeeze_parameters(scene)
        p_end = float(squeeze_pressure(0.0, end, par))
        return {"error": lambda r, f, n: error_squeeze(r, par, n), "par": par,
                "fields": ["pressure"], "scale": "p_exact(0, t)",
                "times": within([end / 2, end]),
                "text": "the squeeze strip's exact profile p = μ v (L² − x²)/(2 K(φ) h) "
                        "(L = {L:g} mm, h0 = {h0:g} mm, φ0 = {phi0:g}, v = {v:g} mm/s, "
                        "μ = {mu:g} MPa·s; p(0, t_end) = ".format(**par) + f"{p_end:.4g} MPa)"}
    raise SceneError((KEY, f"unknown reference {name!r}: terzaghi, mandel, squeeze or fine"))
