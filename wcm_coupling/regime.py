"""Consolidation numbers of a coupled scene and the warnings they give about the scheme.

Per global direction d (x, y in plane, z through the thickness), at set-up:

- L_d, the drainage length: the largest component along d of the vector from a node to
  its nearest drained node (vent or pressure inlet); a direction along which no node
  drains by more than half an element is not a drainage direction (L_d = ∞);
- K_d/μ, the mean mobility (``DrainedFlow.mobility``, at the initial φ) and C_d, the mean
  tangent stiffness (``tangent_modulus`` along the material axes a, b, n weighted by the
  squared direction cosines: membrane in plane, compaction through the thickness);
- c_d = (K_d/μ) C_d, the consolidation time T_c,d = L_d² / c_d, its ratio to the process
  time (``time.end``) and the coupling step's consolidation number N_d = c_d Δt / h_d²
  (h_d the mean element size along d).

The contraction factor of plain staggering (``strong`` with ``constant`` relaxation ω, no
fixed stress) is estimated on the slowest pressure mode: the undrained split maps a
pressure p to p̃ = −g p with g = 1 / (Δt Σ_d c_d k_d²), k_d = π/(2 L_d), so
ρ = |1 − ω (1 + g)|; ρ ≥ 1 diverges. docs/coupling.md, "Scales, tolerances and regime
warnings", gives what each warning means and what to do.
"""

from __future__ import annotations

import math

import numpy as np

from wcm_core.protocols import DrainedFlow

AXES = ("x", "y", "z")


def consolidation_numbers(L, mobility, stiffness, h, dt, end):
    """Per-direction consolidation numbers from their inputs (arrays of 3, mm, mm²/(MPa s),
    MPa, mm; dt and end in s). Returns a dict of lists and the shortest time.

    >>> r = consolidation_numbers([1.0, math.inf, math.inf], [10.0] * 3, [1.0] * 3,
    ...                           [0.1] * 3, 0.005, 0.05)
    >>> [round(v, 9) for v in (r["T_c"][0], r["N"][0], r["T_c_min"])]
    [0.1, 5.0, 0.1]
    """
    c = [float(k) * float(s) for k, s in zip(mobility, stiffness)]
    T = [(float(l) ** 2 / ci if ci > 0 else math.inf) if math.isfinite(l) else math.inf
         for l, ci in zip(L, c)]
    lam = sum(ci * (math.pi / (2 * l)) ** 2 for ci, l in zip(c, L)
              if math.isfinite(l) and l > 0)
    gain = float(1.0 / (dt * lam)) if lam > 0 else math.inf
    return {"axes": list(AXES), "L": [float(v) for v in L],
            "mobility": list(map(float, mobility)), "stiffness": list(map(float, stiffness)),
            "c": c, "T_c": T, "T_c_over_end": [t / end for t in T],
            "N": [ci * dt / float(hi) ** 2 for ci, hi in zip(c, h)],
            "T_c_min": min(T), "staggered_gain": gain, "dt": dt, "end": end}


def scene_numbers(scheme):
    """Consolidation numbers of ``scheme``'s scene at set-up (None when the flow does not
    implement ``DrainedFlow`` or the skeleton publishes no ``tangent_modulus``)."""
    reg, mesh, flow = scheme.registry, scheme.mesh, scheme.flow
    scene = getattr(flow, "scene", None) or getattr(scheme.skeleton, "scene", None)
    if not isinstance(flow, DrainedFlow) or not reg.has("tangent_modulus") or not scene:
        return None
    x = np.asarray(reg.get("coordinates", reg.read("reference_coordinates")), dtype=float)
    xe = x[mesh.cells]
    h = (xe.max(axis=1) - xe.min(axis=1)).mean(axis=0)
    drained = np.flatnonzero(np.asarray(flow.drained_nodes()))
    if len(drained) == 0:
        L = np.full(3, math.inf)
    else:
        from scipy.spatial import cKDTree  # lazy: scipy.spatial costs ~0.3 s to import

        _, near = cKDTree(x[drained]).query(x)
        L = np.abs(x - x[drained][near]).max(axis=0)
        L = np.where(L > 0.5 * h, L, math.inf)
    kmu = np.asarray(flow.mobility(), dtype=float)
    mob = np.einsum("mdd->md", kmu).mean(axis=0)
    frame = reg.get("material_frame") if reg.has("material_frame") else None
    frame = np.asarray(reg.read("material_frame_reference") if frame is None else frame)
    moduli = np.asarray(reg.read("tangent_modulus"), dtype=float)
    # frame[m, k] is material axis k: the stiffness along global d is Σ_k cos² M_k
    stiff = np.einsum("mkd,mk->md", frame ** 2, moduli).mean(axis=0)
    time = scene["time"]
    return consolidation_numbers(L, mob, stiff, h, time["step"], time["end"])


def regime_warnings(numbers, params):
    """The one-line warnings for the scheme of ``params`` (the ``[coupling]`` table)."""
    if numbers is None:
        return []
    out = []
    dt, tmin, end = numbers["dt"], numbers["T_c_min"], numbers["end"]
    scheme = params["scheme"]
    if scheme == "weak" and tmin > dt:
        out.append(f"coupling.scheme = \"weak\" on an undrained scene: the shortest "
                   f"consolidation time {tmin:.3g} s exceeds the coupling step {dt:g} s, and "
                   "the weak scheme sends no pressure back, so the pressure is wrong "
                   "(no consolidation); use \"strong\" or \"monolithic\"")
    if scheme == "strong":
        sub = params["subiterations"]
        relax = sub["relaxation"]
        if relax["name"] == "constant" and sub["fixed_stress"] is None:
            omega = relax.get("omega", 1.0)
            rho = abs(1.0 - omega * (1.0 + numbers["staggered_gain"]))
            numbers["contraction"] = rho
            if rho >= 1.0:
                out.append(f"coupling.subiterations: plain staggering (constant relaxation "
                           f"ω = {omega:g}, no fixed stress) diverges here (estimated "
                           f"contraction factor {rho:.3g} ≥ 1: the split's gain "
                           f"{numbers['staggered_gain']:.3g} at Δt = {dt:g} s); set "
                           "fixed_stress = 1 or relaxation = \"iqn-ils\"")
    if math.isfinite(tmin) and dt > 10 * tmin and tmin >= 0.01 * end:
        out.append(f"time.step = {dt:g} s is more than 10 times the shortest consolidation "
                   f"time {tmin:.3g} s: the consolidation transient passes within one "
                   f"coupling step; if it matters, use a step ≲ {tmin / 10:.3g} s")
    return out


def format_block(numbers):
    """The start-up block: one line per drainage direction."""
    lines = ["consolidation (per direction: drainage length L, c = K C/μ, T_c = L²/c, "
             "N = c Δt/h²):"]
    for i, a in enumerate(AXES):
        T = numbers["T_c"][i]
        if T is None or not math.isfinite(T):
            lines.append(f"  {a}: no drainage along {a} (undrained)")
            continue
        lines.append(f"  {a}: L = {numbers['L'][i]:.3g} mm, c = {numbers['c'][i]:.3g} mm²/s, "
                     f"T_c = {T:.3g} s = {numbers['T_c_over_end'][i]:.3g} × end, "
                     f"N = {numbers['N'][i]:.3g}")
    return "\n".join(lines)


def jsonable(numbers):
    """``numbers`` with ∞ written as None (summary.json is strict JSON)."""
    def f(v):
        if isinstance(v, list):
            return [f(u) for u in v]
        return None if isinstance(v, float) and not math.isfinite(v) else v
    return {k: f(v) for k, v in numbers.items()}


__all__ = ["consolidation_numbers", "format_block", "jsonable", "regime_warnings",
           "scene_numbers"]
