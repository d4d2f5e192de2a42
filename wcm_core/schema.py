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

from .errors import PluginError, SceneError
from .schema_keys import (  # noqa: F401  (the key types are part of this module's API)
    _INVALID,
    REQUIRED,
    Bool,
    Choice,
    Context,
    FileName,
    Float,
    History,
    Int,
    Key,
    Region,
    Regions,
    ScalarOrVector,
    Str,
    Vector,
    _Invalid,
    _kind,
    _range_text,
    _Required,
    _toml,
    evaluate_history,
)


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


def reference(schema, path="", level=2, keep=None, _open=()):
    """Markdown reference of every key of ``schema``: key, type, default, units, meaning.

    ``keep(cls)`` selects which registered laws/schemes of :class:`Named` keys are listed.
    A law whose parameters name laws of its own kind (a wet-dry friction law's dry and wet
    laws) lists the others there, not itself again.
    """
    lines = []
    rows = []
    subs = []
    for k, node in schema.fields.items():
        p = _join(path, k)
        if isinstance(node, Section):
            subs.append((p, node, "", "", None))
        elif isinstance(node, SectionList):
            subs.append((p, node.item, " (array of tables `[[...]]`)", node.doc, None))
        elif isinstance(node, SectionMap):
            subs.append((p + ".NAME", node.item, "", node.doc, None))
        else:
            rows.append(f"| `{p}` | {node.describe()} | {node.default_text()} | "
                        f"{node.units or ''} | {node.doc} |")
            if isinstance(node, Named):
                for name, cls in node.registry.items():
                    if (keep is not None and not keep(cls)) or cls in _open:
                        continue
                    params = getattr(cls, "parameters", Section({}))
                    doc = (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else ""
                    subs.append((f"{p}", params, f' with {node.key} = "{name}"', doc, cls))
    if schema.doc and path:
        lines.append(schema.doc + "\n")
    if rows:
        lines += ["| key | type | default | units | meaning |", "|---|---|---|---|---|", *rows, ""]
    for p, node, extra, doc, cls in subs:
        lines.append(f"{'#' * min(level + 1, 6)} `{p}`{extra}")
        lines.append("")
        if doc:
            lines.append(doc + "\n")
        lines.append(reference(node, p, level + 1, keep, _open + ((cls,) if cls else ())))
    return "\n".join(lines)
