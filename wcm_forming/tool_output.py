"""ParaView output of the rigid tools: each tool's surface at its current place, one VTU
per output frame of the stack (``tools/<name>_NNNNN.vtu``) and a collection
``tool_<name>.pvd`` per tool beside ``result.pvd`` (open them together in ParaView).

The surfaces are drawn from the same description the contact kernels use
(:mod:`wcm_forming.contact_search`): a shaped tool is moved rigidly by its travel
``tool_pos − ref``, a plane is a rectangle through its current point. Analytic shapes
are faceted for display only (the contact stays analytic):

- sphere: an icosphere (:func:`wcm_forming.tool_meshes.sphere_surface`);
- cylinder and die: a profile in the (r, z) half-plane about the axis revolved in
  ``N_AROUND`` facets; the die profile is its face (out to the stack's reach), the
  quarter-torus edge of radius r_f and the opening's wall down to max(R_d, 2 r_f);
- plane: a rectangle over the stack's reach (:func:`~wcm_forming.tool_meshes.rectangle_surface`);
- mesh: the tool's own triangles.

Face normals point out of the tool (into the stack), as for the tool meshes.
"""

from __future__ import annotations

import os

import numpy as np

from wcm_core.meshfile import write_pvd

from .contact_search import CYLINDER, DIE, MESH, PLANE, SPHERE
from .tool_meshes import rectangle_surface, sphere_surface, write_surface

#: facets around the axis of revolved tools, and along a die's rounded edge
N_AROUND, N_EDGE = 96, 8


def _basis(axis):
    """Unit axis a and two unit vectors e1, e2 with (e1, e2, a) right-handed."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = helper - (helper @ a) * a
    e1 /= np.linalg.norm(e1)
    return a, e1, np.cross(a, e1)


def revolved_surface(center, axis, r, z, outward, n_around=N_AROUND):
    """Surface of the profile points (r_k, z_k) revolved about ``axis`` through
    ``center``; ``outward`` (2,) is the profile's outward (dr, dz) at its first segment,
    which orients the faces."""
    a, e1, e2 = _basis(axis)
    th = 2 * np.pi * np.arange(n_around) / n_around
    radial = np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2        # (n_around, 3)
    pts = (np.asarray(center, float) + np.asarray(r)[:, None, None] * radial[None]
           + np.asarray(z)[:, None, None] * a)                          # (n_prof, n_around, 3)
    verts = pts.reshape(-1, 3)
    idx = np.arange(verts.shape[0]).reshape(len(r), n_around)
    jn = np.roll(np.arange(n_around), -1)
    q0, q1 = idx[:-1, :], idx[:-1, jn]
    q2, q3 = idx[1:, jn], idx[1:, :]
    tris = np.concatenate([np.stack([q0, q1, q2], -1).reshape(-1, 3),
                           np.stack([q0, q2, q3], -1).reshape(-1, 3)])
    v = verts[tris[0]]
    nrm = np.cross(v[1] - v[0], v[2] - v[0])
    want = outward[0] * radial[0] + outward[1] * a
    if nrm @ want < 0:
        tris = tris[:, ::-1].copy()
    return verts, tris


def die_profile(radius, edge_radius, reach):
    """(r, z, outward) of a die: face z = 0 from ``reach`` in to R_d + r_f, the rounded
    edge about (R_d + r_f, −r_f), the wall r = R_d down to max(R_d, 2 r_f)."""
    rc = radius + edge_radius
    r = [max(reach, rc + 1e-6)]
    z = [0.0]
    if edge_radius > 0:
        phi = np.linspace(0.5 * np.pi, np.pi, N_EDGE + 1)
        r += list(rc + edge_radius * np.cos(phi))
        z += list(-edge_radius + edge_radius * np.sin(phi))
    else:
        r.append(radius)
        z.append(0.0)
    r.append(radius)
    z.append(-max(radius, 2 * edge_radius))
    return np.array(r), np.array(z), (0.0, 1.0)


def tool_surface_now(model, T, reach):
    """Vertices and triangles of tool T of a set-up forming model at its current place;
    ``reach`` (mm) the size of the stack, for the unbounded shapes."""
    surf = model.surf
    kind = int(surf.kind[T])
    if kind == PLANE:
        n = model.tools_arr.tool_normal[T]
        return rectangle_surface(model.tool_pos[T], n, (2.4 * reach, 2.4 * reach))
    shift = model.tool_pos[T] - surf.ref[T]
    c = surf.center[T] + shift
    inside = surf.sign[T] < 0
    if kind == SPHERE:
        verts, tris = sphere_surface(c, surf.radius[T], subdivisions=4)
    elif kind == CYLINDER:
        R = surf.radius[T]
        verts, tris = revolved_surface(c, surf.axis[T], [R, R], [-1.2 * reach, 1.2 * reach],
                                       (1.0, 0.0))
    elif kind == DIE:
        r, z, out = die_profile(surf.radius[T], surf.edge_radius[T], 1.2 * reach)
        verts, tris = revolved_surface(c, surf.axis[T], r, z, out)
    elif kind == MESH:
        tris = surf.tris[surf.tri_ptr[T]:surf.tri_ptr[T + 1]]
        used, inv = np.unique(tris, return_inverse=True)
        verts, tris = surf.verts[used] + shift, inv.reshape(-1, 3)
    else:
        raise ValueError(f"tool {T}: unknown shape kind {kind}")
    if inside and kind in (SPHERE, CYLINDER):     # a cavity: normals point to its centre
        tris = tris[:, ::-1].copy()
    return verts, tris


def write_tool_frames(model, out_dir, entries):
    """Write every tool's surface for the newest stack frame ``entries[-1]`` and
    rewrite the tools' collections over all ``entries`` ((t, "vtk/step_NNNNN.vtu")).

    Parameters
    ----------
    model : FormingSubmodel
        A set-up forming submodel (its ``surf``, ``tool_pos``, ``tools``).
    out_dir : str
        The run's output folder.
    entries : list of (float, str)
        The stack's ParaView frames so far (:class:`wcm_core.output.vtk.VtkWriter`).
    """
    if not model.tools or not entries:
        return
    folder = os.path.join(out_dir, "tools")
    os.makedirs(folder, exist_ok=True)
    X = model.X
    reach = 0.5 * float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))
    k = len(entries) - 1
    for T, tool in enumerate(model.tools):
        verts, tris = tool_surface_now(model, T, reach)
        name = tool["name"]
        write_surface(os.path.join(folder, f"{name}_{k:05d}.vtu"), verts, tris)
        write_pvd(os.path.join(out_dir, f"tool_{name}.pvd"),
                  [(t, f"tools/{name}_{i:05d}.vtu") for i, (t, _) in enumerate(entries)])


__all__ = ["die_profile", "revolved_surface", "tool_surface_now", "write_tool_frames"]
