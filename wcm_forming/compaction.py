"""Transverse compaction laws of the fabric stack: pressure as a function of φ.

Every law gives the compressive effective stress ``p(φ)`` (MPa, positive in
compression) as a function of the fiber volume content φ, measured from its own
reference (loose-stack) fiber volume content ``phi_ref``. The element evaluates the
law at φ = φ0 / λ3, where λ3 is the current thickness stretch of the element
relative to the mesh and φ0 the initial fiber volume content of ``[preform]``; a stack
that starts at φ0 > φ_ref therefore starts pre-strained, carrying p(φ0): the preform of
a scene is usually compacted beyond the loose stack the law was measured from.

Laws are registered in :data:`wcm_core.plugins.compaction_laws`. The built-in laws are
evaluated inside the numba element kernel through a kind code and a parameter row;
a research code's own law only needs ``pressure(phi)`` (and ``parameters``): it is
tabulated on a fine grid and evaluated by the monotone-table kernel.

Examples
--------
>>> law = KitExponential({"phi_ref": 0.12, "strain": "nominal", "stiffness": "tangent",
...                       "E0": 0.001, "eps0": 0.113, "a0": 1.0, "eps_I": 36.758,
...                       "eps_II": 0.709, "eps_III": 0.214})
>>> round(float(law.stress_of_strain(0.75)), 3)
0.153
"""

from __future__ import annotations

import numpy as np

from wcm_core.plugins import compaction_laws
from wcm_core.schema import Choice, Float, Section, Vector

#: kind codes understood by :func:`wcm_forming.law_kernels.compaction_pressure`
KIND_NONE, KIND_KIT, KIND_POWER, KIND_TABLE = 0, 1, 2, 3
#: length of a parameter row of a compaction law
N_PARAMS = 10

_PHI_REF = Float(0.12, "Reference (loose dry stack, first contact) fiber volume content "
                 "of the law.", "1", gt=0, lt=1)


class CompactionLaw:
    """Base class: ``pressure(phi)`` and ``tangent(phi)`` (dp/dφ) as numpy functions.

    Parameters
    ----------
    params : dict
        Validated parameters (the class's ``parameters`` section).
    """

    parameters = Section({"phi_ref": _PHI_REF})
    kind = KIND_TABLE

    def __init__(self, params):
        self.params = dict(params)
        self.phi_ref = float(self.params["phi_ref"])

    def pressure(self, phi):  # pragma: no cover - abstract
        raise NotImplementedError

    def tangent(self, phi, h=1e-7):
        """dp/dφ by central differences (built-in laws override it analytically)."""
        phi = np.asarray(phi, dtype=float)
        return (self.pressure(phi + h) - self.pressure(phi - h)) / (2 * h)

    def kernel_data(self):
        """``(kind, params row, table phi, table p, table slopes)`` for the kernel.

        The default tabulates :meth:`pressure` on 4001 points between 0.01 and 0.95 and
        hands it to the monotone cubic (PCHIP) table kernel.
        """
        x = np.linspace(0.01, 0.95, 4001)
        y = np.asarray(self.pressure(x), dtype=float)
        return KIND_TABLE, np.zeros(N_PARAMS), x, y, pchip_slopes(x, y)


@compaction_laws.register("kit-exponential")
class KitExponential(CompactionLaw):
    """Exponential UD-NCF compaction law of the KIT publication on WCM (its Table 1).

    The publication: "Towards numerical prediction of flow-induced fiber displacements
    during wet compression molding (WCM)" (KIT).

    Tangent stiffness C33(ε) = E0 for ε ≤ ε0 and E0 + a0·exp(εI(ε − εII) + εIII) above;
    ``stiffness = "tangent"`` integrates it, p = E0 ε + (a0/εI) e^εIII
    [e^(εI(ε−εII)) − e^(εI(ε0−εII))] for ε > ε0; ``"secant"`` reads C33 as a secant,
    p = C33(ε)·ε. The strain is nominal, ε = 1 − φ_ref/φ (default; local power-law
    exponent εI(1 − ε) ≈ 9 at ε = 0.75), or logarithmic, ε = ln(φ/φ_ref). The equation
    as printed in that publication is garbled: this is a reading (tangent stiffness,
    nominal strain; the other readings are switchable), not a quotation. Below
    ε = 0 (looser than φ_ref) the law continues with its initial slope E0.
    """

    kind = KIND_KIT
    parameters = Section({
        "phi_ref": _PHI_REF,
        "strain": Choice(("nominal", "log"), "nominal", "Strain measure of the law: nominal "
                         "1 − φ_ref/φ or logarithmic ln(φ/φ_ref)."),
        "stiffness": Choice(("tangent", "secant"), "tangent", "Read C33(ε) as the tangent "
                            "(stress is its integral) or as a secant (stress = C33·ε)."),
        "E0": Float(0.001, "Initial stiffness E33⁰.", "MPa", gt=0),
        "eps0": Float(0.113, "Strain ε33⁰ where the exponential starts.", "1", ge=0),
        "a0": Float(1.0, "Exponential amplitude a0.", "MPa", ge=0),
        "eps_I": Float(36.758, "Exponent εI.", "1", gt=0),
        "eps_II": Float(0.709, "Strain shift εII.", "1"),
        "eps_III": Float(0.214, "Exponent offset εIII.", "1"),
    })

    def _row(self):
        p = self.params
        return np.array([self.phi_ref, 1.0 if p["strain"] == "log" else 0.0,
                         1.0 if p["stiffness"] == "secant" else 0.0, p["E0"], p["eps0"],
                         p["a0"], p["eps_I"], p["eps_II"], p["eps_III"], 0.0])

    def strain(self, phi):
        """The law's strain at fiber volume content ``phi``."""
        phi = np.asarray(phi, dtype=float)
        if self.params["strain"] == "log":
            return np.log(phi / self.phi_ref)
        return 1.0 - self.phi_ref / phi

    def stress_of_strain(self, eps):
        """Compressive stress (MPa) at the law's strain ``eps``."""
        p = self.params
        eps = np.asarray(eps, dtype=float)
        e0, a0, ei, eii, eiii, c0 = p["E0"], p["a0"], p["eps_I"], p["eps_II"], p["eps_III"], \
            p["eps0"]
        above = eps > c0
        if p["stiffness"] == "secant":
            c33 = e0 + np.where(above, a0 * np.exp(ei * (eps - eii) + eiii), 0.0)
            return c33 * eps
        expo = (a0 / ei) * np.exp(eiii) * (np.exp(ei * (np.maximum(eps, c0) - eii))
                                           - np.exp(ei * (c0 - eii)))
        return e0 * eps + np.where(above, expo, 0.0)

    def pressure(self, phi):
        return self.stress_of_strain(self.strain(phi))

    def tangent(self, phi):
        p = self.params
        phi = np.asarray(phi, dtype=float)
        eps = self.strain(phi)
        deps = 1.0 / phi if p["strain"] == "log" else self.phi_ref / phi**2
        above = eps > p["eps0"]
        ex = np.where(above, p["a0"] * np.exp(p["eps_I"] * (eps - p["eps_II"]) + p["eps_III"]),
                      0.0)
        if p["stiffness"] == "secant":
            dsig = p["E0"] + ex + ex * p["eps_I"] * eps
        else:
            dsig = p["E0"] + ex
        return dsig * deps

    def kernel_data(self):
        z = np.zeros(1)
        return KIND_KIT, self._row(), z, z, z


@compaction_laws.register("power-law")
class PowerLaw(CompactionLaw):
    """Toll's power law p = k (φⁿ − φ_refⁿ) (Toll 1998).

    Toll (1998), "Packing mechanics of fiber reinforcements", Polym. Eng. Sci. 38: 1337.

    ``k`` lumps Toll's k·E_f. Below φ_ref the pressure is negative (a small tension that
    keeps a loose stack from flying apart in the element; plies would separate).
    """

    kind = KIND_POWER
    parameters = Section({
        "phi_ref": _PHI_REF,
        "k": Float(300.0, "Stiffness factor k (Toll's k·E_f).", "MPa", gt=0),
        "n": Float(9.0, "Exponent n (7–15 for carbon fabrics).", "1", gt=0),
    })

    def pressure(self, phi):
        phi = np.asarray(phi, dtype=float)
        p = self.params
        return p["k"] * (phi ** p["n"] - self.phi_ref ** p["n"])

    def tangent(self, phi):
        phi = np.asarray(phi, dtype=float)
        p = self.params
        return p["k"] * p["n"] * phi ** (p["n"] - 1.0)

    def kernel_data(self):
        z = np.zeros(1)
        row = np.zeros(N_PARAMS)
        row[:3] = self.phi_ref, self.params["k"], self.params["n"]
        return KIND_POWER, row, z, z, z


def pchip_slopes(x, y):
    """Fritsch–Carlson monotone cubic slopes at the table points (as scipy's PCHIP)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    h = np.diff(x)
    d = np.diff(y) / h
    m = np.zeros_like(y)
    if len(x) == 2:
        m[:] = d[0]
        return m
    for k in range(1, len(x) - 1):
        if d[k - 1] * d[k] > 0:
            w1 = 2 * h[k] + h[k - 1]
            w2 = h[k] + 2 * h[k - 1]
            m[k] = (w1 + w2) / (w1 / d[k - 1] + w2 / d[k])
    # one-sided three-point ends, limited to keep monotonicity (scipy's _edge_case)
    for k, (h0, h1, d0, d1) in ((0, (h[0], h[1], d[0], d[1])),
                                (-1, (h[-1], h[-2], d[-1], d[-2]))):
        s = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
        if np.sign(s) != np.sign(d0):
            s = 0.0
        elif np.sign(d0) != np.sign(d1) and abs(s) > abs(3 * d0):
            s = 3 * d0
        m[k] = s
    return m


def pchip_eval(x, y, m, xq):
    """Evaluate the monotone cubic; linear with the end slopes outside the table."""
    xq = np.asarray(xq, dtype=float)
    k = np.clip(np.searchsorted(x, xq) - 1, 0, len(x) - 2)
    h = x[k + 1] - x[k]
    t = (xq - x[k]) / h
    h00 = (1 + 2 * t) * (1 - t) ** 2
    h10 = t * (1 - t) ** 2
    h01 = t * t * (3 - 2 * t)
    h11 = t * t * (t - 1)
    inside = h00 * y[k] + h10 * h * m[k] + h01 * y[k + 1] + h11 * h * m[k + 1]
    lo = y[0] + m[0] * (xq - x[0])
    hi = y[-1] + m[-1] * (xq - x[-1])
    return np.where(xq < x[0], lo, np.where(xq > x[-1], hi, inside))


def _table_check(p, path):
    pts = p["points"]
    phi = [r[0] for r in pts]
    pr = [r[1] for r in pts]
    problems = []
    if any(not (0 < f < 1) for f in phi):
        problems.append((f"{path}.points", "fiber volume contents must lie in (0, 1)"))
    if any(b <= a for a, b in zip(phi, phi[1:])):
        problems.append((f"{path}.points", f"fiber volume contents must increase strictly, "
                                           f"got {phi}"))
    if any(b <= a for a, b in zip(pr, pr[1:])):
        problems.append((f"{path}.points", f"the compaction law must be monotone: pressure "
                                           f"must increase strictly with φ, got {pr}"))
    if p["phi_ref"] is not None and pts and not (phi[0] <= p["phi_ref"] <= phi[-1]):
        problems.append((f"{path}.phi_ref", f"phi_ref = {p['phi_ref']} lies outside the "
                                            f"table [{phi[0]}, {phi[-1]}]"))
    return problems


@compaction_laws.register("table")
class TableLaw(CompactionLaw):
    """Measured pressure vs. fiber volume content, monotone cubic (PCHIP) interpolation.

    ``points = [[φ, p], ...]`` with φ and p strictly increasing (what a user has from a
    compaction test). Outside the table the law continues linearly with its end slopes.
    ``phi_ref`` defaults to the first φ of the table.
    """

    kind = KIND_TABLE
    parameters = Section({
        "points": Vector(None, doc="Table [[φ, p], ...] of fiber volume content and "
                         "compressive pressure (MPa), both strictly increasing.",
                         item=Vector(2), min_length=2),
        "phi_ref": Float(None, "Reference (loose stack) fiber volume content; default: the "
                         "first φ of the table.", "1", gt=0, lt=1),
    }, check=_table_check)

    def __init__(self, params):
        params = dict(params)
        pts = np.asarray(params["points"], dtype=float)
        if params.get("phi_ref") is None:
            params["phi_ref"] = float(pts[0, 0])
        super().__init__(params)
        self.x, self.y = pts[:, 0].copy(), pts[:, 1].copy()
        self.m = pchip_slopes(self.x, self.y)

    def pressure(self, phi):
        return pchip_eval(self.x, self.y, self.m, phi)

    def kernel_data(self):
        row = np.zeros(N_PARAMS)
        row[0] = self.phi_ref
        return KIND_TABLE, row, self.x, self.y, self.m


def make_compaction_law(spec):
    """Instance of the law named in a validated ``{law = ..., ...}`` table (or None)."""
    if spec is None:
        return None
    cls = compaction_laws.get(spec["law"])
    return cls({k: v for k, v in spec.items() if k != "law"})
