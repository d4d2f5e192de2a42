"""Coupling-scheme labels and their ``[coupling]`` tables: the one map of ``wcm study``
and the stability matrix.

A label names a scheme and only what makes it that scheme: ``weak``;
``strong-ACCEL`` with ACCEL one of ``constant``, ``aitken``, ``iqn-ils``, and ``+fs`` for
the fixed-stress split (factor 1); ``monolithic`` (backward Euler) and
``monolithic-bdf2`` (``time_scheme = "bdf2"``). Everything a label does not name takes
the library's own default (the scheme's parameter table in ``wcm_coupling``), unless the
scene's ``[coupling]`` table sets it:

- the scene's physics, ``pressure_stabilisation`` and ``immersed``, is kept by every
  scheme that has the key (strong and monolithic), whatever the scene's scheme;
- the scene's solver settings are kept only by a label of the same scheme: a strong
  scene's ``subiterations`` (tolerances, maximum, the parameters of its accelerator when
  the label names the same accelerator), ``on_divergence`` and ``step``; a monolithic
  scene's ``newton`` and ``step``;
- the accelerator, the fixed-stress factor and the time scheme are the label's.

So "strong IQN-ILS" on a monolithic scene is ``subiterations = {relaxation = "iqn-ils"}``
(at most 30 sub-iterations, rtol 1e-6, ω of the first iteration 0.1) in both tools.

Examples
--------
>>> coupling_for("strong-aitken+fs", {"scheme": "monolithic", "newton": {"rtol": 1e-8}})
{'scheme': 'strong', 'subiterations': {'relaxation': {'name': 'aitken'}, 'fixed_stress': 1.0}}
>>> canonical("iqn-ils+fs")
'strong-iqn-ils+fs'
"""

from __future__ import annotations

import copy

ACCELERATORS = ("constant", "aitken", "iqn-ils")
ALL_SCHEMES = ("weak",) + tuple(f"strong-{a}{fs}" for a in ACCELERATORS
                                for fs in ("", "+fs")) + ("monolithic", "monolithic-bdf2")
_ACC_NAMES = {"constant": "constant", "aitken": "Aitken", "iqn-ils": "IQN-ILS"}
#: Human-readable column names (the stability matrix's headings).
TITLES = {"weak": "weak", "monolithic": "monolithic", "monolithic-bdf2": "monolithic BDF2",
          **{f"strong-{a}{fs}": f"strong {_ACC_NAMES[a]}{' + FS' if fs else ''}"
             for a in ACCELERATORS for fs in ("", "+fs")}}
_PHYSICS = {"weak": (), "strong": ("pressure_stabilisation", "immersed"),
            "monolithic": ("pressure_stabilisation", "immersed")}
_SOLVER = {"weak": (), "strong": ("subiterations", "on_divergence", "step"),
           "monolithic": ("newton", "step")}


def canonical(name):
    """The label of ``name``; the stability matrix's short keys (``iqn-ils+fs``) are
    accepted for ``strong-iqn-ils+fs``. Raises ``ValueError`` on an unknown name."""
    label = f"strong-{name}" if name.removesuffix("+fs") in ACCELERATORS else name
    if label not in ALL_SCHEMES:
        raise ValueError(f"unknown scheme {name!r}; choose from {', '.join(ALL_SCHEMES)}"
                         f" or 'all'")
    return label


def expand_schemes(names):
    """Scheme labels from the command line (``all`` expands to every scheme)."""
    out = []
    for n in names:
        for s in (ALL_SCHEMES if n == "all" else (canonical(n),)):
            if s not in out:
                out.append(s)
    return out


def plain_copy(v):
    """A deep copy without ``None`` values (the absent keys of a validated scene)."""
    if isinstance(v, dict):
        return {k: plain_copy(x) for k, x in v.items() if x is not None}
    if isinstance(v, list):
        return [plain_copy(x) for x in v]
    return copy.deepcopy(v)


def _relaxation(r):
    return {"name": r} if isinstance(r, str) else dict(r or {})


def coupling_for(label, base):
    """The ``[coupling]`` table of scheme ``label`` for a scene whose table is ``base``.

    Parameters
    ----------
    label : str
        A scheme label (:data:`ALL_SCHEMES`, or a short key :func:`canonical` accepts).
    base : dict, str or None
        The scene's ``[coupling]`` table (as written or validated; a bare scheme name).

    Returns
    -------
    dict
        A new table; ``base`` is not changed.
    """
    label = canonical(label)
    kind = label.split("-")[0]
    base = plain_copy({"scheme": base} if isinstance(base, str) else base or {})
    same = base.get("scheme") == kind
    out = {"scheme": kind}
    out.update({k: base[k] for k in _PHYSICS[kind] if k in base})
    out.update({k: base[k] for k in _SOLVER[kind] if same and k in base})
    if label == "monolithic-bdf2":
        out["time_scheme"] = "bdf2"
    if kind != "strong":
        return out
    acc = label.removeprefix("strong-").removesuffix("+fs")
    sub = out.get("subiterations", {})
    old = _relaxation(sub.pop("relaxation", None))
    sub["relaxation"] = old if old.get("name") == acc else {"name": acc}
    sub.pop("fixed_stress", None)
    if label.endswith("+fs"):
        sub["fixed_stress"] = 1.0
    out["subiterations"] = sub
    return out
