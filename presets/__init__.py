"""The presets shipped with sonify, as TOML package data, and the presets plug-ins ship. This module
only lists and locates them; :mod:`sonify.preset` reads and checks them.

A plug-in distribution ships a preset through the entry-point group :data:`GROUP`
(``sonify.presets``): the entry point's name is the preset's name (what ``--preset NAME`` writes),
its value ``package:FILE.toml`` names a TOML file inside that package of the distribution (package
data; ``package`` may be dotted; a plain module's folder is used for a module). Nothing is imported
to list them but the package that holds each file (importlib.resources locates it there, so
editable installs work too).

A shipped name always wins: a plug-in preset that claims one, or a name two distributions both
claim, or whose value or file is wrong, is skipped with one warning line (stderr) naming the
distribution; only asking for that name fails, with the same reason.
"""

from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass
from importlib import resources
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

#: The entry-point group whose entry points name plug-in preset files.
GROUP = "sonify.presets"

_warned: set[str] = set()   # warning lines already written by this process (each is written once)


def names() -> list[str]:
    """Names of the shipped presets (file stems), sorted."""
    return sorted(p.name[:-5] for p in resources.files(__name__).iterdir() if p.name.endswith(".toml"))


def path(name: str) -> Path | None:
    """The shipped preset file called ``name``, or None."""
    f = resources.files(__name__) / f"{name}.toml"
    return Path(str(f)) if f.is_file() else None


@dataclass(frozen=True)
class PluginPreset:
    """A preset file a plug-in distribution ships: its name, the file, and the distribution (its
    project name and version, as importlib.metadata reads them) with the entry point's value."""

    name: str
    path: Path
    distribution: str
    version: str
    value: str

    def label(self) -> str:
        return f"{self.distribution} {self.version}"


def _dist(ep: EntryPoint) -> tuple[str, str]:
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "unknown distribution", "?"
    return dist.name or "unknown distribution", dist.version or "?"


def _locate(ep: EntryPoint) -> tuple[Path | None, str | None]:
    """The file ``package:FILE.toml`` names, or None and what is wrong (one line)."""
    module, sep, file = ep.value.partition(":")
    module, file = module.strip(), file.strip()
    if not (sep and module and file.lower().endswith(".toml") and "/" not in file and "\\" not in file):
        return None, f"its value {ep.value!r} is not 'package:FILE.toml'"
    try:
        spec = importlib.util.find_spec(module)
        if spec is None:
            return None, f"no module {module!r} is installed"
        if spec.submodule_search_locations is not None:
            base = resources.files(module)
        elif spec.origin:
            base = Path(spec.origin).parent
        else:
            return None, f"module {module!r} has no folder to hold {file}"
        found = base / file
        if not found.is_file():
            return None, f"{file} is not in {module!r} (ship it as package data)"
        return Path(str(found)), None
    except Exception as e:  # noqa: BLE001 - any failure of a plug-in's package is the plug-in's
        text = " ".join(str(e).split())
        return None, f"locating it failed: {type(e).__name__}{': ' + text if text else ''}"


def _claims() -> dict[str, list[EntryPoint]]:
    claims: dict[str, list[EntryPoint]] = {}
    for ep in entry_points(group=GROUP):
        claims.setdefault(ep.name, []).append(ep)
    return claims


def _lookup(name: str, eps: list[EntryPoint]) -> tuple[PluginPreset | None, str | None]:
    """The usable plug-in preset behind ``name`` or None and why not (one line)."""
    labels = [" ".join(_dist(ep)) for ep in eps]
    if name in names():
        return None, (f"plug-in preset {name!r} from distribution {', '.join(labels)} skipped: the name is one of "
                      "sonify's shipped presets")
    if len(eps) > 1:
        return None, f"plug-in preset {name!r} skipped: distributions {', '.join(labels)} all register that name"
    ep = eps[0]
    found, problem = _locate(ep)
    if found is None:
        return None, f"plug-in preset {name!r} ({ep.value}) from distribution {labels[0]} skipped: {problem}"
    return PluginPreset(name, found, *_dist(ep), ep.value), None


def _warn(problem: str) -> None:
    if problem not in _warned:
        _warned.add(problem)
        sys.stderr.write(f"sonify: warning: {problem}\n")


def plugins() -> dict[str, PluginPreset]:
    """Name -> plug-in preset, for every usable entry point of :data:`GROUP`, sorted by name; each
    skipped one is one warning line (see the module docstring)."""
    found = {}
    for name, eps in sorted(_claims().items()):
        preset, problem = _lookup(name, eps)
        if problem:
            _warn(problem)
        else:
            found[name] = preset
    return found


def plugin(name: str) -> tuple[PluginPreset | None, str | None]:
    """The plug-in preset called ``name``: (it, None); (None, why it cannot be used) when a plug-in
    claims the name but is skipped; (None, None) when no plug-in claims it. Only the entry points
    claiming ``name`` are looked at."""
    eps = _claims().get(name)
    if not eps:
        return None, None
    preset, problem = _lookup(name, eps)
    return preset, None if problem is None else problem.replace(" skipped: ", " cannot be used: ", 1)
