"""``sonify presets``: list the shipped presets (then the plug-ins' presets, each with its
distribution), show one with every key (its value, type, unit and
allowed range), or check a preset file without rendering.

``show`` prints one plain-text line per key under its ``[section]``, in data-flow order: grid,
camera, frontend, encoder, audio, belt, then each ``[[modifier]]`` table with its keys. The unit is read from the key's name (``_m`` metres,
``_ms`` milliseconds, ``_hz`` Hz, ...) or, for the few keys whose name does not carry it, from
:data:`NAMED_UNITS`; a key without a unit (a count, a fraction, a choice) gets none.
"""

from __future__ import annotations

from sonify.errors import SonifyError

NAME = "presets"

#: Unit spelled out for a key-name suffix; the longest matching suffix wins (``_db_s`` before ``_s``).
SUFFIX_UNITS = {
    "_db_s": "dB per second", "_dbfs": "dBFS", "_db": "dB", "_deg": "degrees", "_hz": "Hz",
    "_mps": "metres per second", "_ms": "milliseconds", "_mm": "millimetres", "_m": "metres",
    "_px": "pixels", "_s": "seconds",
}

#: Units of keys whose name has no unit suffix.
NAMED_UNITS = {
    "sample_rate": "Hz",
    "match_width": "pixels", "match_height": "pixels", "block_size": "pixels", "texture_window": "pixels",
    "speckle_window": "pixels", "speckle_range": "pixels", "lr_max_diff": "pixels", "num_disparities": "pixels",
    "uniqueness_ratio": "percent", "texture_threshold": "grey levels", "texture_local_threshold": "grey levels",
}


def register(sub) -> None:
    p = sub.add_parser(NAME, help="list, show or check presets")
    p.add_argument("action", nargs="?", default="list", choices=("list", "show", "check"),
                   help="list the shipped presets, show one with every key, or check a preset file (default %(default)s)")
    p.add_argument("name", nargs="?", help="preset name (show) or file (check)")


def unit_of(name: str) -> str | None:
    """The unit of a preset key, from its name (``None``: the key has no unit)."""
    if name in NAMED_UNITS:
        return NAMED_UNITS[name]
    for suffix in sorted(SUFFIX_UNITS, key=len, reverse=True):
        if name.endswith(suffix):
            return SUFFIX_UNITS[suffix]
    return None


def key_lines(obj) -> list[str]:
    """``  name = value  (type[ in unit][; range][; what it does])`` for each field of a parameter object."""
    from sonify.params import describe, format_value, to_table

    values = to_table(obj)
    lines = []
    for name, kind, _default, limits in describe(type(obj)):
        unit = unit_of(name)
        kind = f"{kind} in {unit}" if unit else kind
        extra = f"  ({kind}; {limits})" if limits else f"  ({kind})"
        lines.append(f"  {name} = {format_value(values[name])}{extra}")
    return lines


def sections(resolved) -> list[tuple[str, object]]:
    """(table name, parameter object) of every preset table, in data-flow order."""
    from sonify.params import build
    from sonify.stereo import FrontEndParams

    frontend = getattr(resolved, "frontend", None)
    if frontend is None:
        frontend = build(FrontEndParams, resolved.preset.section("frontend"), f"{resolved.preset.origin} [frontend]")
    return [("grid", resolved.grid), ("camera", resolved.camera), ("frontend", frontend),
            ("encoder", resolved.encoder.params), ("audio", resolved.audio), ("belt", resolved.belt)]


def run(args) -> int:
    import sonify.presets as shipped
    from sonify.pipeline import resolve
    from sonify.preset import load_preset

    if args.action == "list":
        for name in shipped.names():
            pre = load_preset(name)
            print(f"{name}: {pre.description} (encoder {pre.encoder})")
        for name, plug in shipped.plugins().items():  # after the shipped ones, as --preset finds them
            pre = load_preset(name)
            print(f"{name}: {pre.description} (encoder {pre.encoder}; from plug-in {plug.label()})")
        return 0
    if not args.name:
        raise SonifyError(f"sonify presets {args.action} needs a preset {'name' if args.action == 'show' else 'file'}")
    resolved = resolve(load_preset(args.name))
    if args.action == "check":
        print(f"ok: {args.name} (preset {resolved.preset.name}, encoder {resolved.preset.encoder})")
        return 0
    print(f"preset {resolved.preset.name}: {resolved.preset.description}")
    print(f"encoder: {resolved.preset.encoder}")
    for section, obj in sections(resolved):
        print(f"[{section}]")
        for line in key_lines(obj):
            print(line)
    for line in modifier_lines(resolved.modifiers):
        print(line)
    return 0


def modifier_lines(modifiers) -> list[str]:
    """The preset's ``[[modifier]]`` tables, in the order they apply (before the encoder): a header
    naming the ``--set modifier.N.key`` that changes it, its name and what it does, then its keys
    as for the other tables; ``[[modifier]]: none`` when the preset has none."""
    if not modifiers:
        return ["[[modifier]]: none (the encoder sees the whole grid)"]
    lines = []
    for i, m in enumerate(modifiers, 1):
        lines.append(f"[[modifier]] {i} of {len(modifiers)} (--set modifier.{i}.KEY=VALUE)")
        lines.append(f'  name = "{m.name}"  ({m.description})')
        lines.extend(key_lines(m.params))
    return lines
