"""The encoder registry: every class registered under the entry-point group ``sonify.encoders``.

The built-ins register themselves the same way (in our pyproject), so there is one mechanism and
a third-party encoder is found without touching sonify.

Entry points load one by one, so one broken plug-in cannot stop the others (nor the built-ins):
an entry point that fails to import, is not an :class:`Encoder` subclass, or claims a name that
sonify's own encoders or another plug-in also claim, is skipped with one warning line on stderr
naming its distribution and what went wrong. Only asking for that name (a preset that needs it)
fails: a :class:`ParameterError` of one line naming the encoder and the distribution.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points

from sonify.encoders.base import Encoder
from sonify.errors import ParameterError, did_you_mean

GROUP = "sonify.encoders"
#: the distribution whose entry points are the built-ins: it wins a name a plug-in also claims
BUILTIN_DIST = "sonify"

_warned: set[str] = set()   # warning lines already written by this process (each is written once)


@dataclass(frozen=True)
class Origin:
    """Where a registered name comes from: the installed distribution providing the entry point
    (its project name and version, as importlib.metadata reads them) and the entry point's value."""

    distribution: str
    version: str
    value: str

    def label(self) -> str:
        return f"{self.distribution} {self.version}"


def _origin(ep: EntryPoint) -> Origin:
    dist = getattr(ep, "dist", None)
    if dist is None:
        return Origin("unknown distribution", "?", ep.value)
    return Origin(dist.name or "unknown distribution", dist.version or "?", ep.value)


#: the last scan of the entry points: ((the scanning function, sys.path), claims). Scanning every
#: installed distribution costs ~13 ms; a stimulus batch asked twice per trial (the encoder, then
#: its origin for the sidecar), which was half of a 0.5 s stimulus's time. What is installed is read
#: again when sys.path changes (or the scanner is replaced, as tests do).
_scanned: tuple | None = None
#: name -> (the claims it was read from, the reader, its Origin): reading a distribution's version
#: parses its METADATA (~2.5 ms), once per name and scan
_origins: dict = {}


def _claims() -> dict[str, list[EntryPoint]]:
    """Name -> the entry points claiming it (none loaded; distributions read only when needed).
    Kept per process while ``sys.path`` stays the same (:data:`_scanned`); callers only read it."""
    global _scanned
    key = (entry_points, tuple(sys.path))
    if _scanned is not None and _scanned[0][0] is key[0] and _scanned[0][1] == key[1]:
        return _scanned[1]
    claims: dict[str, list[EntryPoint]] = {}
    for ep in entry_points(group=GROUP):
        claims.setdefault(ep.name, []).append(ep)
    _scanned = (key, claims)
    return claims


def _winner(name: str, eps: list[EntryPoint]) -> tuple[EntryPoint | None, list[str]]:
    """The entry point that owns ``name`` and the problems of the ones skipped: a built-in name
    stays the built-in's; two plug-ins claiming one name are both skipped (neither is the obvious one)."""
    if len(eps) == 1:
        return eps[0], []
    origins = [_origin(ep) for ep in eps]
    builtin = [ep for ep, o in zip(eps, origins) if o.distribution == BUILTIN_DIST]
    others = [o for o in origins if o.distribution != BUILTIN_DIST]
    if builtin:
        problems = [f"plug-in encoder {name!r} from distribution {o.label()} skipped: the name is one of "
                    f"sonify's built-in encoders" for o in others]
        return builtin[0], problems
    labels = ", ".join(o.label() for o in others)
    return None, [f"plug-in encoder {name!r} skipped: distributions {labels} all register that name"]


def _load(name: str, ep: EntryPoint) -> tuple[type[Encoder] | None, str | None]:
    """The class behind ``ep``, or None and the problem (one line) when it cannot be used."""
    try:
        cls = ep.load()
    except Exception as e:   # any failure of a plug-in's import is the plug-in's, not ours
        text = " ".join(str(e).split())
        o = _origin(ep)
        return None, (f"plug-in encoder {name!r} ({o.value}) from distribution {o.label()} skipped: "
                      f"it failed to load: {type(e).__name__}{': ' + text if text else ''}")
    if not (isinstance(cls, type) and issubclass(cls, Encoder)):
        o = _origin(ep)
        return None, (f"plug-in encoder {name!r} ({o.value}) from distribution {o.label()} skipped: "
                      "it is not a sonify.encoders.Encoder subclass")
    return cls, None


def _warn(problem: str) -> None:
    if problem not in _warned:
        _warned.add(problem)
        sys.stderr.write(f"sonify: warning: {problem}\n")


def _lookup(name: str, eps: list[EntryPoint]) -> tuple[type[Encoder] | None, list[str]]:
    ep, problems = _winner(name, eps)
    if ep is None:
        return None, problems
    cls, problem = _load(name, ep)
    return cls, problems + ([problem] if problem else [])


def available() -> dict[str, type[Encoder]]:
    """Name -> encoder class, for every registered encoder that loads and is an Encoder; the
    others are skipped with a warning line each (see the module docstring)."""
    found: dict[str, type[Encoder]] = {}
    for name, eps in sorted(_claims().items()):
        cls, problems = _lookup(name, eps)
        for p in problems:
            _warn(p)
        if cls is not None:
            found[name] = cls
    return found


def get(name: str) -> type[Encoder]:
    """The encoder class registered as ``name``; a clear ParameterError (one line) listing the
    choices if none, or naming the distribution if its entry point cannot be used. Only the entry
    points claiming ``name`` are loaded."""
    claims = _claims()
    if not claims:
        raise ParameterError("no encoders are registered: install sonify (pip install -e .) so its entry points exist")
    if name not in claims:
        raise ParameterError(f"unknown encoder {name!r}{did_you_mean(name, claims)}; "
                             f"registered encoders: {', '.join(sorted(claims))}")
    cls, problems = _lookup(name, claims[name])
    if cls is None:
        raise ParameterError(problems[-1].replace(" skipped: ", " cannot be used: ", 1))
    for p in problems:
        _warn(p)
    return cls


def origin(name: str) -> Origin:
    """The distribution (name, version) providing encoder ``name``: what a sidecar and a stimulus
    spec hash record, so a plug-in upgrade is seen. Raises ParameterError like :func:`get`."""
    get(name)
    claims = _claims()
    hit = _origins.get(name)
    if hit is not None and hit[0] is claims and hit[1] is _origin:
        return hit[2]
    found = _origin(_winner(name, claims[name])[0])
    _origins[name] = (claims, _origin, found)
    return found
