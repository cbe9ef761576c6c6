"""Parameter tables: TOML tables into frozen dataclasses, with one-line errors naming key and value.

Every configurable thing (an encoder's parameters, the audio engine's, a scene object) is a frozen
dataclass whose fields carry their limits in ``metadata`` (via :func:`param`). :func:`build` fills
one from a TOML table and rejects unknown keys, wrong types and out-of-range values with a
:class:`~sonify.errors.ParameterError` such as::

    presets/x.toml [encoder]: max_distance_m = -1 is not allowed: must be > 0

A leaf module (imports only :mod:`sonify.errors` and :mod:`sonify.reading`), so encoders and scenes can use it.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import typing
from pathlib import Path
from typing import Any, Mapping

from sonify.errors import InputError, ParameterError, did_you_mean

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as tomllib


def param(default: Any, *, min: float | None = None, max: float | None = None,
          gt: float | None = None, lt: float | None = None, choices: tuple | None = None,
          length: int | None = None, doc: str = "") -> Any:
    """A dataclass field with its allowed range: ``min``/``max`` inclusive, ``gt``/``lt`` strict.

    For tuple fields the limits apply to every element and ``length`` fixes the element count.
    """
    meta = dict(min=min, max=max, gt=gt, lt=lt, choices=choices, length=length, doc=doc)
    if isinstance(default, (list, dict)):
        raise TypeError("use a tuple for sequence defaults (frozen dataclasses)")
    return dataclasses.field(default=default, metadata=meta)


def format_value(value: Any) -> str:
    """A value as it would be written in TOML (true, 'text', [1, 2])."""
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


def _check_scalar(kind: type, value: Any) -> tuple[bool, Any]:
    if kind is bool:
        return isinstance(value, bool), value
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool), value
    if kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        return ok and math.isfinite(value), float(value) if ok else value
    if kind is str:
        return isinstance(value, str), value
    return isinstance(value, kind), value


def _type_name(kind: Any) -> str:
    origin = typing.get_origin(kind)
    if origin is tuple:
        inner = typing.get_args(kind)[0]
        return "a list of " + {bool: "true/false values", int: "integers", float: "numbers", str: "strings"}.get(inner, str(inner))
    return {bool: "true/false", int: "an integer", float: "a number", str: "a string"}.get(kind, str(kind))


def _limits_text(meta: Mapping[str, Any]) -> str:
    parts = []
    if meta.get("choices") is not None:
        parts.append("one of " + ", ".join(format_value(c) for c in meta["choices"]))
    for key, op in (("gt", ">"), ("min", ">="), ("lt", "<"), ("max", "<=")):
        if meta.get(key) is not None:
            parts.append(f"{op} {meta[key]}")
    return " and ".join(parts)


def _in_limits(value: Any, meta: Mapping[str, Any]) -> bool:
    if meta.get("choices") is not None and value not in meta["choices"]:
        return False
    if meta.get("min") is not None and value < meta["min"]:
        return False
    if meta.get("max") is not None and value > meta["max"]:
        return False
    if meta.get("gt") is not None and not value > meta["gt"]:
        return False
    if meta.get("lt") is not None and not value < meta["lt"]:
        return False
    return True


def coerce(f: dataclasses.Field, kind: Any, value: Any, where: str) -> Any:
    """Check ``value`` against field ``f`` of type ``kind``; return it in the field's Python type."""
    meta = f.metadata
    bad = f"{where}: {f.name} = {format_value(value)} is not allowed: must be "
    if typing.get_origin(kind) is tuple:
        inner = typing.get_args(kind)[0]
        if not isinstance(value, (list, tuple)):
            raise ParameterError(bad + _type_name(kind))
        out = []
        for v in value:
            ok, v = _check_scalar(inner, v)
            if not ok:
                raise ParameterError(bad + _type_name(kind))
            if not _in_limits(v, meta):
                raise ParameterError(bad + "a list whose items are each " + _limits_text(meta))
            out.append(v)
        if meta.get("length") is not None and len(out) != meta["length"]:
            raise ParameterError(bad + f"a list of exactly {meta['length']} items")
        return tuple(out)
    ok, value2 = _check_scalar(kind, value)
    if not ok:
        raise ParameterError(bad + _type_name(kind))
    if not _in_limits(value2, meta):
        raise ParameterError(bad + _limits_text(meta))
    return value2


def build(cls: type, table: Mapping[str, Any] | None, where: str) -> Any:
    """Fill dataclass ``cls`` from ``table`` (unknown keys rejected), then run its ``validate()``.

    ``where`` names the origin for error messages, e.g. ``"presets/default.toml [encoder]"``.
    """
    table = dict(table or {})
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(k for k in table if k not in fields)
    if unknown:
        raise ParameterError(f"{where}: unknown key {unknown[0]!r}{did_you_mean(unknown[0], fields)}; "
                             f"allowed keys: {', '.join(sorted(fields))}")
    values = {k: coerce(fields[k], hints[k], v, where) for k, v in table.items()}
    obj = cls(**values)
    check = getattr(obj, "validate", None)
    if check is not None:
        try:
            check()
        except ParameterError as e:
            raise ParameterError(f"{where}: {e}") from None
    return obj


def to_table(obj: Any) -> dict[str, Any]:
    """The dataclass as a plain TOML/JSON-able dict (tuples become lists)."""
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


def describe(cls: type) -> list[tuple[str, str, Any, str]]:
    """(name, type text, default, limits and doc) for each field: for ``sonify presets show``."""
    hints = typing.get_type_hints(cls)
    rows = []
    for f in dataclasses.fields(cls):
        text = _limits_text(f.metadata)
        doc = f.metadata.get("doc", "")
        rows.append((f.name, _type_name(hints[f.name]), f.default, "; ".join(x for x in (text, doc) if x)))
    return rows


def parse_value(text: str) -> Any:
    """Parse a ``--set key=value`` value as a TOML value; anything that is not TOML is a string.
    A value nested more than :data:`sonify.reading.MAX_DEPTH` levels is a one-line ParameterError."""
    from sonify.reading import MAX_DEPTH, nesting_depth

    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except RecursionError:
        value = None
        deep = True
    else:
        deep = nesting_depth(value) > MAX_DEPTH
    if deep:
        shown = text if len(text) <= 40 else text[:40] + "..."
        raise ParameterError(f"value {shown!r} is nested too deeply (more than {MAX_DEPTH} levels of arrays or tables)")
    return value


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file (a regular file, UTF-8, nested at most MAX_DEPTH levels); anything else is
    a one-line InputError naming the file (:func:`sonify.reading.read_toml`)."""
    from sonify.reading import read_toml as read

    return read(path, "TOML file")
