"""Forming set-ups that validate but cannot mean what they say: refused or warned.

:func:`setup_checks` looks at the tools, the boundary conditions, the compaction laws
and the time of a scene together (the schema checks each table alone):

- refused: two or more tools that all press from the same side while nothing holds the
  stack on the other (no tool there, no ``[[boundary]]`` fix, pin or motion) — the
  pre-strained stack springs apart and the tools carry nothing;
- refused: tools that travel towards each other by more than the stack is thick (along
  their normal) by ``time.end`` — they would go through the stack ("element inverted");
- warned: a compaction law's ``phi_ref`` above the start fiber volume content
  ``preform.fiber_volume_content`` — the stack starts below the law's reference state
  and carries no compaction pre-load.
"""

from __future__ import annotations

import numpy as np

from wcm_core.schema import evaluate_history

from .contact import tool_plane, tool_region


def _times(history, end):
    if isinstance(history, list) and history and isinstance(history[0], list) \
            and len(history[0]) == 2 and isinstance(history[0][1], list):
        return [0.0, *[r[0] for r in history if 0.0 < r[0] < end], end]
    return [0.0, end]


def _vec(history, t):
    return np.broadcast_to(np.asarray(evaluate_history(history, t), float), (3,))


def tool_travel(tool, n, end):
    """Largest distance (mm) the tool moves along ``n`` (into the stack) over [0, end];
    0 for a fixed or force-controlled tool."""
    for key in ("displacement", "velocity"):
        h = tool[key]
        if h is None:
            continue
        ts = np.array(_times(h, end))
        v = np.array([_vec(h, t) for t in ts]) @ n
        if key == "displacement":
            s = v - v[0]
        else:   # exact for piecewise-linear velocities
            s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(ts))])
        return float(s.max())
    return 0.0


def _planes(tools, mesh):
    out = []
    for i, tool in enumerate(tools):
        region = tool_region(tool)
        if tool.get("kind", "plane") != "plane":
            continue        # shaped tools: wcm_forming.tool_shapes.shape_problems
        if not mesh.has_region(region) or len(mesh.region_faces(region)) == 0:
            continue        # reported by the region checks
        with np.errstate(invalid="ignore", divide="ignore"):
            p, n = tool_plane(mesh, tool)
        if np.all(np.isfinite(n)):      # else: not a flat side, reported by scene_problems
            out.append((i, tool, p, n))
    return out


def _held_along(boundary, n):
    """True when a [[boundary]] holds or moves a component along ``n``."""
    comps = {c for c, v in zip("xyz", n) if abs(v) > 1e-6}
    for b in boundary:
        moved = set(b["components"]) if (b["velocity"] is not None
                                         or b["displacement"] is not None) else set()
        if b["fix"] or (set(b["pin"]) | moved) & comps:
            return True
    return False


def setup_checks(scene, tools, boundary, materials, mesh):
    """``(problems, warnings)``: ``[(key, message)]`` refusals and warning messages."""
    problems, notes = [], []
    planes = _planes(tools, mesh)
    if len(planes) >= 2 and all(n @ planes[0][3] > 0.99 for *_, n in planes) \
            and not _held_along(boundary, planes[0][3]):
        names = ", ".join(f"'{t['name']}'" for _, t, _, _ in planes)
        problems.append(("tools", f"tools {names} all press from the same side and nothing "
                         "holds the stack on the other (no tool there, no [[boundary]] fix, "
                         "pin or motion): the pre-strained stack springs apart and the "
                         "tools carry nothing; put a tool on the opposite side or hold the "
                         "stack with a [[boundary]]"))
    end = scene["time"]["end"]
    reported = set()
    for i, _, _, n in planes:
        if i in reported:
            continue
        group = [(j, t, q, m) for j, t, q, m in planes if abs(m @ n) > 0.99]
        reported.update(j for j, *_ in group)
        thick = float(np.ptp(mesh.points @ n))
        closure, movers = 0.0, []
        for j, t, q, m in group:
            gap = float(((mesh.points - q) @ m).min())
            s = tool_travel(t, m, end) - max(gap, 0.0)
            if s > 0:
                closure += s
                movers.append(j)
        if movers and closure >= thick * (1 - 1e-9):
            j = movers[0]
            key = f"tools[{j}].{'displacement' if tools[j]['displacement'] else 'velocity'}"
            who = " and ".join(f"'{tools[k]['name']}'" for k in movers)
            problems.append((key, f"tool {who} travel {closure:.4g} mm into the stack by "
                             f"time.end = {end:g} s, but the stack is only {thick:.4g} mm "
                             "thick along the tool normal: it would go through the stack "
                             "(elements invert); shorten the travel"))
    phi0 = scene["preform"]["fiber_volume_content"]
    for name, m in materials.items():
        c = m.get("compaction")
        ref = c.get("phi_ref") if isinstance(c, dict) else None
        if ref is not None and ref > phi0:
            notes.append(f"materials.{name}.compaction.phi_ref = {ref:g} is above the start "
                         f"fiber volume content preform.fiber_volume_content = {phi0:g}: "
                         "the stack starts below the law's reference state and carries no "
                         "compaction pre-load until φ reaches phi_ref")
    return problems, notes
