"""The error of a study run: against an exact reference or against a fine run.

Error measure (``norm``): at every probe time and for every chosen field (pressure,
displacement), ``max |f − f_ref| / max |f_ref|`` over the nodes (``"max"``) or the same
ratio of root-mean-square values (``"l2"``); the run's error is the largest of these.
Against a fine run the nodes of the run are matched to the nearest node of the fine mesh
by their reference coordinates (exact for the structured stack meshes refined by whole
factors). The exact Terzaghi reference measures the pressure in units of the load p0
(the pressure error of ``benchmarks/coupling_terzaghi.py``) and the settlement relative
to the exact one; the Mandel and squeeze references are in :mod:`wcm_core.study_exact`.
"""

from __future__ import annotations

import math

import numpy as np

REFERENCES = ("fine", "terzaghi", "mandel", "squeeze")


def _norm(a, norm):
    a = np.abs(np.asarray(a, dtype=float)).ravel()
    if a.size == 0:
        return 0.0
    return float(a.max()) if norm == "max" else float(np.sqrt(np.mean(a * a)))


def terzaghi_series(zeta, tv, terms=400):
    """Terzaghi's p/p0 at depth ζ = z/H below the drained top, T_v = c_v t / H²."""
    m = np.pi * (2 * np.arange(terms) + 1) / 2.0
    zeta = np.asarray(zeta, dtype=float)[..., None]
    return np.sum(2.0 / m * np.sin(m * zeta) * np.exp(-m * m * tv), axis=-1)


def terzaghi_degree(tv, terms=400):
    """Degree of consolidation U(T_v) = 1 − Σ 2/M² exp(−M² T_v)."""
    m = np.pi * (2 * np.arange(terms) + 1) / 2.0
    return float(1.0 - np.sum(2.0 / (m * m) * np.exp(-m * m * tv)))


def terzaghi_parameters(scene):
    """H, p0, M and c_v of a Terzaghi column scene (``ValueError`` naming what is missing)."""
    mesh = scene["mesh"]
    plies = mesh.get("plies") or {}
    if not mesh.get("size") or not plies:
        raise ValueError("study.reference = 'terzaghi' needs a stack mesh (mesh.size, plies)")
    H = float(plies["count"]) * float(plies["thickness"])
    area = float(mesh["size"][0]) * float(mesh["size"][1])
    forces = [b["force"] for b in scene.get("boundary", []) if b.get("force")
              and b["region"] == "top"]
    if not forces:
        raise ValueError("study.reference = 'terzaghi' needs a force on region 'top'")
    p0 = -float(forces[0][2]) / area
    mats = list(scene.get("materials", {}).values())
    mem = mats[0]["membrane"] if mats else None
    if not isinstance(mem, dict) or mem.get("law") != "linear-elastic":
        raise ValueError("study.reference = 'terzaghi' needs a linear-elastic material")
    E, nu = float(mem["youngs_modulus"]), float(mem["poisson_ratio"])
    M = E * (1 - nu) / ((1 + nu) * (1 - 2 * nu))
    perm = scene["flow"]["permeability"]
    if perm.get("law") != "constant":
        raise ValueError("study.reference = 'terzaghi' needs flow.permeability.law = 'constant'")
    cv = float(perm["K1"]) * M / float(scene["flow"]["viscosity"])
    return {"H": H, "p0": p0, "M": M, "cv": cv}


def error_terzaghi(row, par, fields, norm):
    """Error of a run against Terzaghi's series (pressure / p0, settlement / exact)."""
    z = row["points"][:, 2]
    zeta = (z.max() - z) / par["H"]
    errs = []
    for smp in row["samples"]:
        tv = par["cv"] * smp.get("t_run", smp["t"]) / par["H"] ** 2
        if "pressure" in fields:
            errs.append(_norm(smp["p"] / par["p0"] - terzaghi_series(zeta, tv), norm))
        if "displacement" in fields:
            s_ref = terzaghi_degree(tv) * par["p0"] * par["H"] / par["M"]
            top = np.flatnonzero(np.isclose(z, z.max()))
            s = -smp["u"][top, 2]
            errs.append(_norm(s - s_ref, norm) / s_ref)
    return max(errs) if errs else math.nan


def error_fine(row, fine, fields, norm):
    """Error of a run against the fine run ``fine`` (nearest fine node of each node)."""
    from scipy.spatial import cKDTree

    idx = cKDTree(fine["points"]).query(row["points"])[1]
    ref = {s["t"]: s for s in fine["samples"]}
    errs = []
    for smp in row["samples"]:
        f = ref.get(smp["t"])
        if f is None:
            continue
        for name, key in (("pressure", "p"), ("displacement", "u")):
            if name in fields:
                r = f[key][idx]
                scale = _norm(r, norm)
                errs.append(_norm(smp[key] - r, norm) / scale if scale > 0 else
                            _norm(smp[key] - r, norm))
    return max(errs) if errs else math.nan
