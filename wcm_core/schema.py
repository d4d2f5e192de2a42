"""A small schema language for scene validation and its reference page.

A schema is a tree of :class:`Section` (TOML tables) whose leaves are typed keys
(:class:`Float`, :class:`Int`, :class:`Str`, :class:`Choice`, :class:`Vector`,
:class:`Region`, :class:`History`, :class:`Named` laws, ...). Validation fills in the
defaults, rejects unknown keys, wrong types, non-finite and out-of-range values, and
collects every problem as ``(key_path, message)``; :func:`validate` raises one
:class:`~wcm_core.errors.SceneError` listing them all. The documentation of every key
lives here, next to its default, so the reference page (``docs/scene-reference.md``)
is generated from the same objects that validate.

Examples
--------
>>> s = Section({"viscosity": Float(doc="resin viscosity", units="MPa·s", gt=0)})
>>> validate(s, {"viscosity": 1e-7})["viscosity"]
1e-07
"""

from __future__ import annotations

import copy
import math

import numpy as np

from .errors import PluginError, SceneError


class _Required:
    def __repr__(self):
        return "required"


REQUIRED = _Required()


class Context:
    """Collects problems and region references while validating."""

    def __init__(self):
        self.problems = []
        self.regions = []  # (key path, region name)

    def error(self, path, message):
        self.problems.append((path, message))
        return _INVALID


class _Invalid:
    pass


_INVALID = _Invalid()


def _kind(value):
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


class Key:
    """Base class of schema leaves.

    Parameters
    ----------
    default : object
        Value used when the key is absent; ``REQUIRED`` makes it mandatory, ``None``
        makes it optional without a value.
    doc : str
        What the key means (one sentence, for the reference page).
    units : str, optional
        Units in the mm-N-s-t system.
    """

    type_name = "value"

    def __init__(self, default=REQUIRED, doc="", units=None):
        self.default = default
        self.doc = doc
        self.units = units

    def check(self, value, path, ctx):
        return value

    def describe(self):
        return self.type_name

    def default_text(self):
        if self.default is REQUIRED:
            return "required"
        if self.default is None:
            return "—"
        return f"`{_toml(self.default)}`"


def _toml(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + "}"
    return repr(v)


def _range_text(gt, ge, lt, le):
    parts = []
    if gt is not None:
        parts.append(f"> {gt:g}")
    if ge is not None:
        parts.append(f">= {ge:g}")
    if lt is not None:
        parts.append(f"< {lt:g}")
    if le is not None:
        parts.append(f"<= {le:g}")
    return " and ".join(parts)


class Float(Key):
    """A finite real number with an optional range (``gt``, ``ge``, ``lt``, ``le``)."""

    type_name = "number"

    def __init__(self, default=REQUIRED, doc="", units=None, *, gt=None, ge=None, lt=None,
                 le=None):
        super().__init__(default, doc, units)
        self.gt, self.ge, self.lt, self.le = gt, ge, lt, le

    def describe(self):
        r = _range_text(self.gt, self.ge, self.lt, self.le)
        return f"number {r}" if r else "number"

    def _expected(self):
        u = f" ({self.units})" if self.units else ""
        return f"expected a finite {self.describe()}{u}"

    def check(self, value, path, ctx):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return ctx.error(path, f"{self._expected()}, got {_kind(value)} {value!r}")
        value = float(value)
        if not math.isfinite(value):
            return ctx.error(path, f"{self._expected()}, got {value!r}")
        bad = ((self.gt is not None and not value > self.gt)
               or (self.ge is not None and not value >= self.ge)
               or (self.lt is not None and not value < self.lt)
               or (self.le is not None and not value <= self.le))
        if bad:
            return ctx.error(path, f"{self._expected()}, got {value!r}")
        return value


class Int(Float):
    """An integer with an optional range."""

    type_name = "integer"

    def describe(self):
        r = _range_text(self.gt, self.ge, self.lt, self.le)
        return f"integer {r}" if r else "integer"

    def check(self, value, path, ctx):
        if isinstance(value, bool) or not isinstance(value, int):
            return ctx.error(path, f"expected an {self.describe()}, got {_kind(value)} {value!r}")
        if super().check(value, path, ctx) is _INVALID:
            return _INVALID
        return int(value)


class Bool(Key):
    type_name = "boolean"

    def check(self, value, path, ctx):
        if not isinstance(value, bool):
            return ctx.error(path, f"expected true or false, got {_kind(value)} {value!r}")
        return value


class Str(Key):
    type_name = "string"

    def check(self, value, path, ctx):
        if not isinstance(value, str) or not value:
            return ctx.error(path, f"expected a non-empty string, got {_kind(value)} {value!r}")
        return value


class Choice(Key):
    """One string out of ``choices``."""

    def __init__(self, choices, default=REQUIRED, doc="", units=None):
        super().__init__(default, doc, units)
        self.choices = tuple(choices)

    def describe(self):
        return " \\| ".join(f'"{c}"' for c in self.choices)

    def check(self, value, path, ctx):
        if value not in self.choices or not isinstance(value, str):
            return ctx.error(path, f"expected one of {', '.join(map(repr, self.choices))}, "
                                   f"got {value!r}")
        return value


class Vector(Key):
    """A list of ``length`` finite numbers, each checked by an optional :class:`Float`."""

    def __init__(self, length=None, default=REQUIRED, doc="", units=None, *, item=None,
                 min_length=1):
        super().__init__(default, doc, units)
        self.length = length
        self.min_length = min_length
        self.item = item or Float()

    def describe(self):
        n = self.length if self.length else f">= {self.min_length}"
        return f"array of {n} {self.item.describe()}s"

    def check(self, value, path, ctx):
        if not isinstance(value, (list, tuple)):
            return ctx.error(path, f"expected an {self.describe()}, got {_kind(value)} {value!r}")
        if (self.length and len(value) != self.length) or len(value) < self.min_length:
            return ctx.error(path, f"expected an {self.describe()}, got {len(value)} values")
        out = [self.item.check(v, f"{path}[{i}]", ctx) for i, v in enumerate(value)]
        return _INVALID if any(o is _INVALID for o in out) else out


class ScalarOrVector(Vector):
    """A number applied to every entry, or one number per entry (``ply angle``)."""

    def describe(self):
        return f"{self.item.describe()} or array of them"

    def check(self, value, path, ctx):
        if isinstance(value, (list, tuple)):
            return super().check(value, path, ctx)
        return self.item.check(value, path, ctx)


class Region(Key):
    """The name of a mesh region (face, node set or element set), checked against the mesh."""

    type_name = "region name"

    def check(self, value, path, ctx):
        if not isinstance(value, str) or not value:
            return ctx.error(path, f"expected a region name (string), got {_kind(value)} {value!r}")
        ctx.regions.append((path, value))
        return value


class Regions(Key):
    """A list of region names (a single name is accepted too)."""

    type_name = "array of region names"

    def check(self, value, path, ctx):
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            return ctx.error(path, f"expected a region name or an array of them, got {value!r}")
        for i, v in enumerate(value):
            ctx.regions.append((f"{path}[{i}]", v))
        return value


class History(Key):
    """A time history: ``[[t0, v0], [t1, v1], ...]`` with increasing times, or a constant.

    Values may be scalars or vectors of ``width`` components; linear interpolation,
    held constant outside the table.
    """

    def __init__(self, width=1, default=REQUIRED, doc="", units=None):
        super().__init__(default, doc, units)
        self.width = width

    def describe(self):
        v = "number" if self.width == 1 else f"array of {self.width} numbers"
        return f"{v}, or table [[t, value], ...] with increasing t"

    def check(self, value, path, ctx):
        def finite(x):
            return (not isinstance(x, bool) and isinstance(x, (int, float))
                    and math.isfinite(x))

        def entry(v):
            if self.width == 1:
                return finite(v)
            return (isinstance(v, (list, tuple)) and len(v) == self.width
                    and all(finite(x) for x in v))

        if entry(value):
            return value
        if isinstance(value, list) and value and all(
                isinstance(r, (list, tuple)) and len(r) == 2 and finite(r[0]) and entry(r[1])
                for r in value):
            ts = [r[0] for r in value]
            if any(b <= a for a, b in zip(ts, ts[1:])):
                return ctx.error(path, f"history times must increase strictly, got {ts}")
            return [[float(r[0]), r[1]] for r in value]
        return ctx.error(path, f"expected a {self.describe()}, got {value!r}")


def evaluate_history(history, t):
    """Value of a validated :class:`History` at time ``t`` (numpy array or float)."""
    if not isinstance(history, list) or not history or not isinstance(history[0], list) \
            or len(history[0]) != 2 or isinstance(history[0][0], list):
        return np.asarray(history, dtype=float) if isinstance(history, list) else float(history)
    ts = np.array([r[0] for r in history])
    vs = np.array([r[1] for r in history], dtype=float)
    if vs.ndim == 1:
        return float(np.interp(t, ts, vs))
    return np.array([np.interp(t, ts, vs[:, j]) for j in range(vs.shape[1])])


class Named(Key):
    """A law or scheme chosen by name: ``"name"`` or ``{law = "name", param = ...}``.

    The parameters are validated by the chosen class's ``parameters`` :class:`Section`.

    Parameters
    ----------
    registry : wcm_core.plugins.Registry
        Where names are looked up.
    key : str
        The key holding the name inside the table (``law``, ``scheme``).
    """

    def __init__(self, registry, default=REQUIRED, doc="", *, key="law"):
        super().__init__(default, doc)
        self.registry = registry
        self.key = key

    def describe(self):
        return f'{self.registry.kind}: "name" or {{{self.key} = "name", ...}}'

    def check(self, value, path, ctx):
        if isinstance(value, str):
            value = {self.key: value}
        if not isinstance(value, dict) or not isinstance(value.get(self.key), str):
            return ctx.error(path, f"expected a {self.registry.kind} name or a table with "
                                   f"'{self.key} = \"name\"', got {value!r}")
        name = value[self.key]
        try:
            cls = self.registry.get(name)
        except PluginError as exc:
            return ctx.error(f"{path}.{self.key}", str(exc))
        params = {k: v for k, v in value.items() if k != self.key}
        schema = getattr(cls, "parameters", Section({}))
        out = schema.check(params, path, ctx)
        if out is _INVALID:
            return _INVALID
        problems = self.registry.check_contract(name, cls, out, path)
        for p, m in problems:
            ctx.error(p, m)
        if problems:
            return _INVALID
        return {self.key: name, **out}


class Section(Key):
    """A TOML table with known keys.

    Parameters
    ----------
    fields : dict
        Key name -> schema node.
    doc : str
        What the table is for.
    check : callable, optional
        ``check(value, path) -> [(path, message)]`` for constraints between keys.
    optional : bool
        When true, an absent table is ``None`` in the result (the feature is off);
        otherwise an absent table gets all its defaults.
    """

    type_name = "table"

    def __init__(self, fields, doc="", check=None, optional=False):
        super().__init__(None if optional else {}, doc)
        self.optional = optional
        self.fields = dict(fields)
        self._check = check

    def check(self, value, path, ctx):
        if not isinstance(value, dict):
            return ctx.error(path, f"expected a table, got {_kind(value)} {value!r}")
        out = {}
        bad = False
        for k in value:
            if k not in self.fields:
                known = ", ".join(sorted(self.fields)) or "none"
                ctx.error(_join(path, k), f"unknown key; expected one of: {known}")
                bad = True
        for k, node in self.fields.items():
            p = _join(path, k)
            if k in value:
                v = node.check(value[k], p, ctx)
            elif node.default is REQUIRED:
                v = ctx.error(p, f"missing required key ({node.describe()})")
            elif isinstance(node, Section):
                v = None if node.optional else node.check({}, p, ctx)
            elif isinstance(node, Named) and node.default is not None:
                v = node.check(node.default, p, ctx)
            else:
                v = copy.deepcopy(node.default)
            bad = bad or v is _INVALID
            out[k] = v
        if bad:
            return _INVALID
        if self._check:
            problems = self._check(out, path)
            for p, m in problems:
                ctx.error(p, m)
            if problems:
                return _INVALID
        return out


class SectionList(Key):
    """A TOML array of tables (``[[tools]]``), each validated by ``item``."""

    def __init__(self, item, doc="", default=()):
        super().__init__(list(default), doc)
        self.item = item

    def describe(self):
        return "array of tables"

    def check(self, value, path, ctx):
        if isinstance(value, dict):
            value = [value]
        if not isinstance(value, list):
            return ctx.error(path, f"expected an array of tables, got {_kind(value)} {value!r}")
        out = [self.item.check(v, f"{path}[{i}]", ctx) for i, v in enumerate(value)]
        return _INVALID if any(o is _INVALID for o in out) else out


class SectionMap(Key):
    """A table of named sub-tables (``[materials.NAME]``), each validated by ``item``."""

    def __init__(self, item, doc="", default=None, min_items=0):
        super().__init__({} if default is None else default, doc)
        self.item = item
        self.min_items = min_items

    def describe(self):
        return "table of named tables"

    def check(self, value, path, ctx):
        if not isinstance(value, dict):
            return ctx.error(path, f"expected a table of named tables, got {_kind(value)}")
        if len(value) < self.min_items:
            return ctx.error(path, f"expected at least {self.min_items} named table(s)")
        out = {k: self.item.check(v, _join(path, k), ctx) for k, v in value.items()}
        return _INVALID if any(o is _INVALID for o in out.values()) else out


def _join(path, key):
    return f"{path}.{key}" if path else key


def validate(schema, data, path=""):
    """Validate ``data`` against ``schema``; return the normalised copy or raise SceneError.

    Returns
    -------
    dict
        Validated values with defaults filled in. The attribute ``regions`` of the
        returned :class:`Validated` lists ``(key_path, region)`` references.
    """
    ctx = Context()
    out = schema.check(data, path, ctx)
    if ctx.problems:
        raise SceneError(ctx.problems)
    result = Validated(out)
    result.regions = ctx.regions
    return result


class Validated(dict):
    """A validated scene dict that remembers its region references."""

    regions: list


def reference(schema, path="", level=2, keep=None):
    """Markdown reference of every key of ``schema``: key, type, default, units, meaning.

    ``keep(cls)`` selects which registered laws/schemes of :class:`Named` keys are listed.
    """
    lines = []
    rows = []
    subs = []
    for k, node in schema.fields.items():
        p = _join(path, k)
        if isinstance(node, Section):
            subs.append((p, node, "", ""))
        elif isinstance(node, SectionList):
            subs.append((p, node.item, " (array of tables `[[...]]`)", node.doc))
        elif isinstance(node, SectionMap):
            subs.append((p + ".NAME", node.item, "", node.doc))
        else:
            rows.append(f"| `{p}` | {node.describe()} | {node.default_text()} | "
                        f"{node.units or ''} | {node.doc} |")
            if isinstance(node, Named):
                for name, cls in node.registry.items():
                    if keep is not None and not keep(cls):
                        continue
                    params = getattr(cls, "parameters", Section({}))
                    doc = (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else ""
                    subs.append((f"{p}", params, f' with {node.key} = "{name}"', doc))
    if schema.doc and path:
        lines.append(schema.doc + "\n")
    if rows:
        lines += ["| key | type | default | units | meaning |", "|---|---|---|---|---|", *rows, ""]
    for p, node, extra, doc in subs:
        lines.append(f"{'#' * min(level + 1, 6)} `{p}`{extra}")
        lines.append("")
        if doc:
            lines.append(doc + "\n")
        lines.append(reference(node, p, level + 1, keep))
    return "\n".join(lines)
