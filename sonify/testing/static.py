"""The rules :func:`sonify.testing.check_encoder` checks on an encoder's class, without encoding:
``class``, ``name``, ``params``, ``table`` and the edge values ``validate`` is tried with, and
``no-synthesis`` / ``imports`` on its module's source. Each raises AssertionError naming the rule."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re
import typing
from typing import Any, Callable

from sonify.encoders.base import Encoder
from sonify.errors import ParameterError
from sonify.params import build, to_table

#: Sonify modules an encoder may import (besides sonify.encoders.*).
LEAVES = ("sonify.grid", "sonify.cues", "sonify.params", "sonify.errors", "sonify.scene", "sonify.raycast", "sonify.files", "sonify.outnames",
          "sonify.reading", "sonify.evidence", "sonify.objects", "sonify.objects_many", "sonify.walkable", "sonify.walkable.alerts", "sonify.walkable.memory",
          "sonify.walkable.space")
#: Modules whose import means the encoder makes sound itself (or renders), which it must not.
SYNTHESIS_MODULES = ("sounddevice", "soundfile", "pyaudio", "simpleaudio", "sonify.audio", "sonify.haptics",
                     "sonify.render", "sonify.session", "sonify.live")
_NAME = re.compile(r"[a-z0-9][a-z0-9_-]*\Z")


class Checker:
    """Raises the AssertionError of a broken rule, naming the encoder and the rule."""

    def __init__(self, label: str) -> None:
        self.label = label

    def fail(self, rule: str, message: str) -> None:
        raise AssertionError(f"check_encoder({self.label}): rule '{rule}': {message}")

    def require(self, ok: bool, rule: str, message: str | Callable[[], str]) -> None:
        if not ok:
            self.fail(rule, message() if callable(message) else message)


def check_class(ck: Checker, cls: Any) -> None:
    ck.require(isinstance(cls, type) and issubclass(cls, Encoder), "class",
               f"{cls!r} is not a subclass of sonify.encoders.Encoder")
    ck.require(not inspect.isabstract(cls), "class", f"{cls.__name__} leaves abstract methods: "
               f"{', '.join(sorted(getattr(cls, '__abstractmethods__', ())))}")
    ck.require(isinstance(cls.name, str) and bool(_NAME.match(cls.name)), "name",
               f"name = {cls.name!r}: must be a lower-case word of letters, digits, '-' or '_'")
    d = cls.description
    ck.require(isinstance(d, str) and bool(d.strip()) and "\n" not in d, "name",
               f"description = {d!r}: must be one non-empty line")


_SCALARS = (bool, int, float, str)


def field_kinds(ck: Checker, P: type) -> dict[str, Any]:
    ck.require(dataclasses.is_dataclass(P) and isinstance(P, type), "params", f"Params = {P!r} is not a dataclass")
    ck.require(bool(P.__dataclass_params__.frozen), "params", f"{P.__name__} is not frozen (@dataclass(frozen=True))")
    hints = typing.get_type_hints(P)
    kinds = {}
    for f in dataclasses.fields(P):
        ck.require(f.default is not dataclasses.MISSING, "params", f"{P.__name__}.{f.name} has no default")
        ck.require("doc" in f.metadata, "params", f"{P.__name__}.{f.name} was not made with sonify.params.param()")
        ck.require(bool(str(f.metadata.get("doc", "")).strip()), "params",
                   f"{P.__name__}.{f.name} has no doc (param(..., doc='what it does, in what unit'))")
        kind = hints[f.name]
        inner = typing.get_args(kind) if typing.get_origin(kind) is tuple else None
        ok = kind in _SCALARS or (inner is not None and len(inner) == 2 and inner[1] is Ellipsis and inner[0] in _SCALARS)
        ck.require(ok, "params", f"{P.__name__}.{f.name}: type {kind!r} cannot come from a TOML table "
                   "(use bool, int, float, str or tuple[<one of those>, ...])")
        kinds[f.name] = kind
    return kinds


def _wrong_value(kind: Any) -> Any:
    if typing.get_origin(kind) is tuple:
        return "not a list"
    return [1, 2] if kind is str else "text"


def check_table(ck: Checker, P: type, kinds: dict[str, Any], where: str) -> None:
    default = P()
    try:
        again = build(P, to_table(default), where)
    except ParameterError as err:
        ck.fail("table", f"the defaults, written as a preset table, are refused: {err}")
    ck.require(again == default, "table", f"the defaults change through a table: {default} -> {again}")
    key = (sorted(kinds)[0] + "_x") if kinds else "no_such_key"
    try:
        build(P, {key: 1}, where)
        ck.fail("table", f"an unknown key {key!r} was accepted")
    except ParameterError as err:
        ck.require(repr(key) in str(err) and "\n" not in str(err), "table",
                   f"the error for unknown key {key!r} does not name it on one line: {err}")
    for name, kind in kinds.items():
        bad = _wrong_value(kind)
        try:
            build(P, {name: bad}, where)
            ck.fail("table", f"{name} = {bad!r} (wrong type) was accepted")
        except ParameterError as err:
            ck.require("\n" not in str(err), "table", f"the error for {name} = {bad!r} is not one line: {err}")
        except Exception as err:  # noqa: BLE001 - the point: anything but ParameterError is a traceback
            ck.fail("table", f"{name} = {bad!r} raised {type(err).__name__} ({err}), not a ParameterError")


def edge_values(f: dataclasses.Field, kind: Any) -> list[Any]:
    """Values at the edges of a field's declared limits (what a preset may legally write)."""
    m = f.metadata
    inner = typing.get_args(kind)[0] if typing.get_origin(kind) is tuple else kind
    if inner is bool:
        scalars = [not f.default] if kind is bool else [True, False]
    elif m.get("choices") is not None:
        scalars = list(m["choices"])
    elif inner is str:
        scalars = [""]
    else:
        scalars = []
        for key in ("min", "max"):
            if m.get(key) is not None:
                scalars.append(m[key])
        if m.get("gt") is not None:
            scalars.append(m["gt"] + (1 if inner is int else max(abs(m["gt"]) * 1e-3, 1e-3)))
        if m.get("lt") is not None:
            scalars.append(m["lt"] - (1 if inner is int else max(abs(m["lt"]) * 1e-3, 1e-3)))
        if m.get("min") is None and m.get("gt") is None:
            scalars += [0, -1]
        if m.get("max") is None and m.get("lt") is None:
            scalars.append(10 ** 6)
        scalars = [inner(v) for v in scalars]
    if typing.get_origin(kind) is not tuple:
        return [v for v in scalars if v != f.default]
    n = m.get("length")
    sizes = [n] if n is not None else [0, 1, 3]
    return [tuple([v] * k) for v in scalars for k in sizes if tuple([v] * k) != f.default]


def _imports(cls: type) -> list[str] | None:
    try:
        source = inspect.getsource(inspect.getmodule(cls))
    except (OSError, TypeError):
        return None
    names = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.append(node.module)
            names += [f"{node.module}.{a.name}" for a in node.names if node.module == "sonify"]
    return names


def check_imports(ck: Checker, cls: type) -> str | None:
    """The two import rules; a note (returned) when the module's source is not available."""
    names = _imports(cls)
    if names is None:
        return "imports not checked: the module's source is not available"
    for n in names:
        bad = next((s for s in SYNTHESIS_MODULES if n == s or n.startswith(s + ".")), None)
        ck.require(bad is None, "no-synthesis", f"{cls.__module__} imports {n}: encoders return cues and never "
                   "make samples (the renderers do)")
    for n in names:
        if n == "sonify" or not n.startswith("sonify."):
            continue
        ok = n in LEAVES or n.startswith(tuple(x + "." for x in LEAVES)) or n == "sonify.encoders" \
            or n.startswith("sonify.encoders.")
        ck.require(ok, "imports", f"{cls.__module__} imports {n}: an encoder imports only "
                   f"{', '.join(LEAVES)} and sonify.encoders")
    return None
