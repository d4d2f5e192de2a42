"""Where the film's thickness comes from: the gap between the tool and the stack surface.

The film needs one thing of the tool: the gap g(x, t) ≥ 0 along the surface normal
between each film node x (the stack surface on the registry's current ``coordinates``)
and the tool surface at time t. Every source here has the same two methods,
``gap(x, t) -> (k,)`` for the film's nodes and ``gradient(x, t) -> (k, 3)`` (∂g/∂x, for
the monolithic Newton), so a shaped tool only adds a class:

- :class:`PlaneToolGap`: a rigid plane of the scene's ``[[tools]]`` with prescribed
  motion (``velocity`` or ``displacement``), gap = (x − p(t))·n, n pointing from the tool
  into the stack, p(t) = p(0) + d(t) (or + ∫ v dt), the same plane the forming's contact
  sees (its t = 0 point and normal are found the same way);
- :class:`PrescribedGap`: a flat tool parallel to the surface at a prescribed distance
  ``flow.film.gap`` (constant or a history) above its highest node, for rigid stacks
  and verification.

The film thickness is h ≈ max(g, h_min) (:func:`film_thickness`, a smooth maximum):
where the stack touches the tool the resin still passes through the surface roughness
of thickness ``min_thickness``.
"""

from __future__ import annotations

import numpy as np

from wcm_core.errors import SceneError
from wcm_core.schema import evaluate_history


def _integral(history, t, n=3):
    """∫_0^t of a vector History (piecewise linear, held constant outside its table)."""
    if not isinstance(history, list) or not history or not isinstance(history[0], list):
        return np.asarray(history, dtype=float) * t
    knots = [0.0] + [r[0] for r in history if 0.0 < r[0] < t] + [t]
    vals = np.array([np.broadcast_to(evaluate_history(history, s), (n,)) for s in knots],
                    dtype=float)
    return np.sum(0.5 * (vals[1:] + vals[:-1]) * np.diff(knots)[:, None], axis=0)


class PlaneToolGap:
    """Gap to a rigid plane tool of ``[[tools]]`` with prescribed motion.

    Parameters
    ----------
    tool : dict
        The validated tool table (``point``, ``normal``, ``velocity``/``displacement``).
    mesh : wcm_core.Mesh
        For the default point and normal (the tool's ``side`` surface at t = 0).
    nodes : ndarray of int
        The film's nodes.
    """

    def __init__(self, tool, mesh, nodes):
        self.tool, self.nodes = tool, np.asarray(nodes)
        region = tool["side"] if tool["side"] is not None else tool["region"]
        quads = mesh.region_faces(region)
        if tool["normal"] is not None:
            n = np.asarray(tool["normal"], dtype=float)
        else:   # opposite of the surface's mean outward normal, as the contact takes it
            q = mesh.points[quads]
            n = -np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1]).sum(axis=0)
        self.normal = n / np.linalg.norm(n)
        if tool["point"] is not None:
            p = np.asarray(tool["point"], dtype=float)
        else:   # touching: the surface node farthest into the tool
            rn = mesh.region_nodes(region)
            p = mesh.points[rn[np.argmin(mesh.points[rn] @ self.normal)]]
        self.point0 = p

    def point(self, t):
        """A point of the plane at time t (mm)."""
        tool = self.tool
        if tool["displacement"] is not None:
            return self.point0 + np.asarray(evaluate_history(tool["displacement"], t), float)
        if tool["velocity"] is not None:
            return self.point0 + _integral(tool["velocity"], t)
        return self.point0

    def velocity(self, t):
        """Velocity (3,) of the tool at time t (mm/s)."""
        tool = self.tool
        if tool["velocity"] is not None:
            return np.broadcast_to(np.asarray(evaluate_history(tool["velocity"], t), float),
                                   (3,))
        if tool["displacement"] is not None:   # central difference of the history
            e = 1e-6 * max(abs(t), 1.0)
            return (self.point(t + e) - self.point(max(t - e, 0.0))) / (t + e - max(t - e, 0))
        return np.zeros(3)

    def gap(self, x, t):
        """Gap (k,) between the film nodes at positions x (n, 3) and the plane (mm)."""
        return (np.asarray(x)[self.nodes] - self.point(t)) @ self.normal

    def gradient(self, x, t):
        """∂gap/∂x (k, 3) at the film nodes: the tool normal."""
        return np.broadcast_to(self.normal, (len(self.nodes), 3))


class PrescribedGap:
    """A flat tool at the prescribed distance g(t) above the film's highest node.

    The surface normal is +z out of the stack (a top face); the gap at a node is
    g(t) + (z_top − z), so a flat surface sees g(t) everywhere.
    """

    def __init__(self, history, mesh, nodes):
        self.history, self.nodes = history, np.asarray(nodes)
        self.z_top = float(mesh.points[self.nodes, 2].max())

    def velocity(self, t):
        """The flat tool moves along its normal only: no sliding (mm/s)."""
        return np.zeros(3)

    def gap(self, x, t):
        """Gap (k,) of the film nodes at positions x (n, 3) at time t (mm)."""
        g = float(evaluate_history(self.history, t))
        return g + self.z_top - np.asarray(x)[self.nodes, 2]

    def gradient(self, x, t):
        """∂gap/∂x (k, 3) at the film nodes: −e_z."""
        out = np.zeros((len(self.nodes), 3))
        out[:, 2] = -1.0
        return out


def make_gap(params, scene, mesh, nodes):
    """The gap source of a validated ``[flow.film]`` table.

    Raises
    ------
    SceneError
        ``flow.film.tool`` names no tool of ``[[tools]]`` or a force-controlled one
        (its travel is the forming's unknown, not in the registry).
    """
    if params["gap"] is not None:
        return PrescribedGap(params["gap"], mesh, nodes)
    tools = scene.get("tools") or []
    names = [t["name"] for t in tools]
    if params["tool"] not in names:
        raise SceneError([("flow.film.tool", f"no tool named '{params['tool']}' in "
                           f"[[tools]] (tools: {', '.join(names) or 'none'})")])
    tool = tools[names.index(params["tool"])]
    if tool.get("force") is not None:
        raise SceneError([("flow.film.tool", f"tool '{tool['name']}' is force-controlled: "
                           "its position is the forming's unknown and the film cannot "
                           "see it; prescribe its velocity or displacement")])
    return PlaneToolGap(tool, mesh, nodes)


def film_thickness(gap, h_min):
    """h ≈ max(gap, h_min) (mm): the tool touching the stack leaves the roughness h_min.

    h = h_min + s(gap − h_min) with the C¹ blend s(u) = 0 (u ≤ −δ), (u + δ)²/(4δ)
    (|u| < δ), u (u ≥ δ), δ = h_min/2: exactly the gap above 1.5 h_min and h_min below
    0.5 h_min. A kink at gap = h_min, where the film volume's slope jumps from 1 to 0,
    made the monolithic Newton of the pool scene stall where the punch met the stack.
    """
    g = np.asarray(gap, dtype=float)
    u, d = g - h_min, 0.5 * h_min
    return np.where(u >= d, g, h_min + np.where(u <= -d, 0.0, (u + d) ** 2 / (4 * d)))


def film_thickness_slope(gap, h_min):
    """dh/dgap of :func:`film_thickness`."""
    u = np.asarray(gap, dtype=float) - h_min
    d = 0.5 * h_min
    return np.where(u >= d, 1.0, np.where(u <= -d, 0.0, (u + d) / (2 * d)))


__all__ = ["PlaneToolGap", "PrescribedGap", "film_thickness", "film_thickness_slope",
           "make_gap"]
