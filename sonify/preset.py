"""Presets: TOML files that choose an encoder and set every parameter, found by name or path.

A preset has the tables ``[preset]`` (name, description, encoder), ``[grid]`` (the DepthGrid the
front end or scene produces), ``[camera]`` (the mounting prior: height, pitch, field of view),
``[encoder]`` (the chosen encoder's parameters), ``[audio]`` (the audio engine), and optionally
``[frontend]`` (the stereo front end) and ``[belt]`` (the belt renderer), and any number of
``[[modifier]]`` tables (grid modifiers applied in order before the encoder, each with ``name =``
and its parameters: :mod:`sonify.modifiers`). This module reads the file, checks the tables it
owns and applies ``--set section.key=value`` overrides (``--set modifier.N.key=value`` for the
N-th modifier table, 1-based); the sections that belong to plug-ins, and the modifiers'
parameters, are checked by :func:`sonify.pipeline.resolve`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import sonify.presets as shipped
from sonify.errors import ParameterError, did_you_mean
from sonify.params import param, parse_value, read_toml

SECTIONS = ("preset", "grid", "camera", "encoder", "audio", "frontend", "belt")


@dataclass(frozen=True)
class GridParams:
    """The ``[grid]`` table: the coarse grid every source reduces to."""

    rows: int = param(15, min=1, max=256)
    cols: int = param(16, min=1, max=256)
    min_height_m: float = param(0.0, min=0, max=3, doc="ignore obstacle points lower than this above the ground")
    supersample: int = param(6, min=1, max=32, doc="scene inputs: rays per cell along each axis")


@dataclass
class Preset:
    """A preset's raw tables plus where it came from (a shipped name or a file path)."""

    name: str
    encoder: str
    description: str
    tables: dict[str, dict[str, Any]]
    origin: str
    overrides: list[str] = field(default_factory=list)
    modifiers: list[dict[str, Any]] = field(default_factory=list)
    #: the plug-in distribution that ships this preset ({"name", "version"}), None for a shipped
    #: preset, a file or an encoder's defaults (recorded in sidecars only when set)
    package: dict[str, str] | None = None

    def section(self, name: str) -> dict[str, Any]:
        return dict(self.tables.get(name, {}))

    def with_overrides(self, assignments: Iterable[str]) -> "Preset":
        """A copy with ``section.key=value`` assignments applied (values parsed as TOML).

        ``preset.encoder=NAME`` naming another encoder swaps it: the preset's own ``[encoder]``
        table was written for the old one, so the new encoder starts from its defaults, plus the
        ``encoder.key=value`` assignments given here (in any order)."""
        tables = copy.deepcopy(self.tables)
        modifiers = copy.deepcopy(self.modifiers)
        applied = list(self.overrides)
        encoder = self.encoder
        for text in assignments:
            key, sep, raw = text.partition("=")
            section, dot, leaf = key.strip().partition(".")
            if not sep or not dot or not leaf:
                raise ParameterError(f"--set {text!r}: expected section.key=value, e.g. encoder.max_distance_m=4")
            if section == "modifier":
                number, dot, mkey = leaf.partition(".")
                if not (number.isdigit() and dot and mkey and 1 <= int(number) <= len(modifiers)):
                    raise ParameterError(f"--set {text!r}: expected modifier.N.key=value with N = 1..{len(modifiers)} "
                                         f"(the preset's [[modifier]] tables, in order)")
                modifiers[int(number) - 1][mkey] = parse_value(raw.strip())
                applied.append(text)
                continue
            if section not in SECTIONS:
                raise ParameterError(f"--set {text!r}: unknown section {section!r}{did_you_mean(section, SECTIONS)}; "
                                     f"allowed: {', '.join(SECTIONS)}")
            value = parse_value(raw.strip())
            if section == "preset":
                if leaf != "encoder" or not isinstance(value, str):
                    raise ParameterError(f"--set {text!r}: only preset.encoder=NAME can be set in [preset]")
                encoder = value
            else:
                tables.setdefault(section, {})[leaf] = value
            applied.append(text)
        if encoder != self.encoder:
            own = [t for t in assignments if t.partition("=")[0].strip().partition(".")[0] == "encoder"]
            tables["encoder"] = {}
            for text in own:
                key, _, raw = text.partition("=")
                tables["encoder"][key.strip().partition(".")[2]] = parse_value(raw.strip())
        return Preset(self.name, encoder, self.description, tables, self.origin, applied, modifiers, self.package)

    def as_json(self) -> dict[str, Any]:
        out = {"name": self.name, "encoder": self.encoder, "origin": self.origin,
               "overrides": list(self.overrides), "tables": copy.deepcopy(self.tables),
               "modifiers": copy.deepcopy(self.modifiers)}
        if self.package is not None:
            out["package"] = dict(self.package)
        return out


def _from_table(table: dict[str, Any], origin: str, default_name: str | None = None) -> Preset:
    modifiers = table.get("modifier", [])
    if not isinstance(modifiers, list) or not all(isinstance(m, dict) for m in modifiers):
        raise ParameterError(f"{origin}: 'modifier' must be an array of tables ([[modifier]] with name = ...)")
    table = {k: v for k, v in table.items() if k != "modifier"}
    unknown = sorted(set(table) - set(SECTIONS))
    if unknown:
        raise ParameterError(f"{origin}: unknown table [{unknown[0]}]; allowed tables: {', '.join(SECTIONS)}, [[modifier]]")
    for name in SECTIONS:
        if name in table and not isinstance(table[name], dict):
            raise ParameterError(f"{origin}: '{name}' must be a table ([{name}])")
    head = dict(table.get("preset", {}))
    for key in head:
        if key not in ("name", "description", "encoder"):
            raise ParameterError(f"{origin} [preset]: unknown key {key!r}; allowed keys: description, encoder, name")
    name = head.get("name", default_name or Path(origin).stem)
    encoder = head.get("encoder")
    description = head.get("description", "")
    for key, value in (("name", name), ("encoder", encoder), ("description", description)):
        if not isinstance(value, str) or (key != "description" and not value):
            raise ParameterError(f"{origin} [preset]: {key} = {value!r} is not allowed: must be a non-empty string")
    tables = {k: dict(v) for k, v in table.items() if k != "preset"}
    return Preset(name=name, encoder=encoder, description=description, tables=tables, origin=origin,
                  modifiers=[dict(m) for m in modifiers])


#: ``load_preset(ENCODER_PREFIX + NAME)``: encoder NAME with its defaults and no preset file (``--encoder``).
ENCODER_PREFIX = "encoder:"


def encoder_preset(encoder: str) -> Preset:
    """Encoder ``encoder`` with its defaults and every other table at its defaults (a 15x16 grid,
    the default camera and audio): what ``--encoder NAME`` runs. Named after the encoder; whether
    it is registered is checked by :func:`sonify.pipeline.resolve`."""
    if not encoder:
        raise ParameterError("--encoder needs an encoder name (see sonify encoders)")
    return Preset(name=encoder, encoder=encoder, description=f"encoder {encoder} with its defaults", tables={},
                  origin=f"--encoder {encoder}")


def load_preset(name_or_path: str | Path) -> Preset:
    """A preset file by path (anything ending in .toml or existing), a shipped preset by name, then
    a plug-in's preset by name (entry-point group ``sonify.presets``: :mod:`sonify.presets`), or
    ``encoder:NAME`` (:func:`encoder_preset`)."""
    text = str(name_or_path)
    candidate = Path(text)
    if text.endswith(".toml") or candidate.exists():
        return _from_table(read_toml(candidate), str(candidate))
    if text.startswith(ENCODER_PREFIX):
        return encoder_preset(text[len(ENCODER_PREFIX):])
    found = shipped.path(text)
    if found is None:
        plug = plugin_preset(text)
        if plug is not None:
            return plug
        raise ParameterError(f"unknown preset {text!r}{did_you_mean(text, shipped.names())}; shipped presets: "
                             f"{', '.join(shipped.names())} (or give a .toml file)")
    return _from_table(read_toml(found), text)


def plugin_preset(name: str) -> Preset | None:
    """The preset a plug-in ships as ``name`` (entry-point group ``sonify.presets``), named so
    unless its file names itself, its origin naming the distribution; None when no plug-in
    claims ``name``; a one-line ParameterError when one does but its entry point is unusable."""
    plug, problem = shipped.plugin(name)
    if problem:
        raise ParameterError(problem)
    if plug is None:
        return None
    pre = _from_table(read_toml(plug.path), f"{name} (plug-in preset from {plug.label()})", default_name=name)
    pre.package = {"name": plug.distribution, "version": plug.version}
    return pre
