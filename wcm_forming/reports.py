"""What the forming submodel reports: energies, history columns, the summary, and the
errors of a failed explicit coupling step."""

from __future__ import annotations

import numpy as np

from wcm_core.errors import RunError

from . import explicit as ex
from .contact import track_compliance

_ELEMENT = "hex8, one-point integration, Flanagan-Belytschko hourglass control"

#: units of the ``forming.*`` history columns (keys: names or glob patterns, without the
#: section prefix; see :meth:`wcm_core.submodel.Submodel.history_units`)
HISTORY_UNITS = {
    "energy_*": "mJ", "dt": "s", "dt_stable": "s", "explicit_steps": "1",
    "added_mass": "t", "newton_iterations": "1", "newton_residual": "N", "load_steps": "1",
    "cutbacks": "1", "fiber_volume_content_mean": "1", "*.force_*": "N",
    "*.displacement": "mm", "*.reaction_*": "N", "*.penetration": "mm",
}


def energies(model):
    """Kinetic, internal (without hourglass), hourglass, contact, damping energies, the
    external work and the work of mass scaling so far (mJ = N·mm)."""
    st = model.st
    ehg = float(model.ehg.sum())
    return {"kinetic": st[ex.S_KE], "internal": st[ex.S_WINT] - ehg, "hourglass": ehg,
            "contact": st[ex.S_ECON], "damping": st[ex.S_EDAMP],
            "external_work": st[ex.S_WEXT], "mass_scaling_work": st[ex.S_WMS]}


def energy_balance_error(model):
    """(absolute, relative to the external work) energy balance error."""
    bal = float(ex.energy_balance(model.st))
    ref = max(abs(model.st[ex.S_WEXT]), 1e-300)
    return bal, bal / ref


def diagnostics(model):
    """Scalars of the last coupling step for history.csv (``forming.*``)."""
    st, tl = model.st, model.tools_arr
    d = {f"energy_{k}": v for k, v in energies(model).items()}
    d["energy_balance"] = energy_balance_error(model)[0]
    d["dt"] = st[ex.S_DT]
    if model.implicit is None:
        d["dt_stable"] = st[ex.S_DT_CRIT]
        d["explicit_steps"] = float(st[ex.S_STEPS])
        d["added_mass"] = model.added_mass
    else:
        s = model.implicit.step_stats
        d["newton_iterations"] = float(s["newton_iterations"])
        d["newton_residual"] = float(s["residual"])
        d["load_steps"] = float(s["load_steps"])
        d["cutbacks"] = float(s["cutbacks"])
    # fiber volume over current volume: the mean φ the compaction law sees
    d["fiber_volume_content_mean"] = float((model.phi0 * model.vol0).sum() / model.vol_e.sum())
    pen = track_compliance(model)
    for T, tool in enumerate(model.tools):
        f = tl.tool_force[T]
        d[f"{tool['name']}.penetration"] = float(pen[T])
        nme = tool["name"]
        d[f"{nme}.force_x"], d[f"{nme}.force_y"], d[f"{nme}.force_z"] = f
        d[f"{nme}.force_normal"] = float(f @ tl.tool_normal[T])
        # along the normal, from the t = 0 (pre-loaded) plane; > 0 when pressing
        d[f"{nme}.displacement"] = float((model.tool_pos[T] - tl.tool_origin[T])
                                         @ tl.tool_normal[T])
    return d


def summary(model):
    """The forming part of summary.json."""
    st = model.st
    e = energies(model)
    bal, rel = energy_balance_error(model)
    dt_min = float(st[ex.S_DT_MIN]) if np.isfinite(st[ex.S_DT_MIN]) else None
    preload = {t["name"]: float(model.preload[T]) for T, t in enumerate(model.tools)}
    track_compliance(model)
    pen, over_travel = model.compliance
    # the penalty's compliance: how far each tool sank into the stack beyond a rigid
    # contact, largest over the run, absolute and over the tool's travel
    compliance = {t["name"]: {"max_penetration": float(pen[T]),
                              "max_penetration_over_travel": float(over_travel[T])}
                  for T, t in enumerate(model.tools)}
    if model.implicit is not None:
        return {"integrator": "implicit", "element": _ELEMENT, **model.implicit.summary(),
                "dt_min": dt_min, "dt_max": float(st[ex.S_DT_MAX]), "energies": e,
                "energy_balance_error": bal, "energy_balance_error_relative": rel,
                "tool_preload_penetration": preload, "contact_compliance": compliance}
    ke, ie = e["kinetic"], e["internal"]
    return {
        "integrator": "explicit",
        "element": _ELEMENT,
        "explicit_steps": int(st[ex.S_STEPS]),
        "dt_min": dt_min,
        "dt_max": float(st[ex.S_DT_MAX]),
        "dt_stable_last": float(st[ex.S_DT_CRIT]),
        "energies": e,
        "energy_balance_error": bal,
        "energy_balance_error_relative": rel,
        "kinetic_internal_ratio": ke / ie if ie > 0 else None,
        "added_mass": model.added_mass,
        "added_mass_ratio": model.added_mass / float(model.m_phys.sum()),
        "physical_mass": float(model.m_phys.sum()),
        "tool_preload_penetration": preload,
        "contact_compliance": compliance,
    }


def explicit_failure(model, status, t_new, nsteps, where):
    """The RunError of an explicit coupling step that ended with ``status`` (not OK)."""
    p, st = model.params, model.st
    diag = {"t": t_new, "explicit_steps": nsteps, "dt": st[ex.S_DT],
            "dt_stable": st[ex.S_DT_CRIT], "safety_factor": p["safety_factor"]}
    if status == ex.INVERTED:
        return RunError(f"forming: element {where} inverted (J = {model.jac[where]:.3g}) at "
                        f"t = {t_new:.6g} s after {nsteps} explicit steps",
                        {**diag, "element": where})
    if status == ex.NONFINITE:
        return RunError(f"forming: non-finite values at t = {t_new:.6g} s (the explicit "
                        "integration blew up)", diag)
    if status == ex.UNSTABLE:
        return RunError(
            f"forming: explicit integration unstable at t = {t_new:.6g} s: the energy "
            f"balance error exceeds {p['energy_tolerance']:g} of the largest energy. Step "
            f"{st[ex.S_DT]:.4g} s vs stable limit {st[ex.S_DT_CRIT]:.4g} s "
            f"(safety_factor = {p['safety_factor']:g}"
            + (f", fixed time_step = {p['time_step']:g} s" if p["time_step"] else "")
            + "); lower the step or the safety factor", diag)
    return RunError(f"forming: more than {p['max_steps_per_coupling_step']} explicit "
                    f"steps in one coupling step at t = {t_new:.6g} s (stable step "
                    f"{st[ex.S_DT_CRIT]:.3g} s); use mass scaling or a shorter "
                    "coupling step", diag)
