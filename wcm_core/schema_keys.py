"""The typed keys of the scene schema: scalars, vectors, choices, regions, histories.

:class:`Key` is the base of every leaf of a schema (:mod:`wcm_core.schema` builds the
tables from them): a default, a doc string with units, and ``check`` that validates one
value and reports problems as ``(key_path, message)``. :func:`evaluate_history` reads a
validated history (a constant or ``[[t, v], ...]``) at a time.
"""

from __future__ import annotations

import math
import os

import numpy as np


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


class FileName(Str):
    """A string used as a file or folder name (``out/NAME``, ``probes/NAME.csv``): no
    path separators, no ``..``, not absolute, not hidden, no control characters, at most
    100 characters, so that a scene received from someone else cannot write outside its
    output folder."""

    type_name = "file name"

    def check(self, value, path, ctx):
        if Str.check(self, value, path, ctx) is _INVALID:
            return _INVALID
        bad = None
        if len(value) > 100:
            bad = "longer than 100 characters"
        elif any(c in value for c in "/\\:") or os.path.isabs(value):
            bad = "contains a path separator ('/', '\\' or ':')"
        elif value.startswith(".") or value.strip() != value:
            bad = "starts with '.' or has leading/trailing spaces"
        elif any(ord(c) < 32 or ord(c) == 127 for c in value):
            bad = "contains control characters"
        if bad:
            return ctx.error(path, f"must be a plain file name (letters, digits, '_', '-', "
                                   f"'.'; it names the output file or folder), got "
                                   f"{value!r}, which {bad}")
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
