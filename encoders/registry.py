"""The encoder registry: every class registered under the entry-point group ``sonify.encoders``.

The built-ins register themselves the same way (in our pyproject), so there is one mechanism and
a third-party encoder is found without touching sonify.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from sonify.encoders.base import Encoder
from sonify.errors import ParameterError

GROUP = "sonify.encoders"


def available() -> dict[str, type[Encoder]]:
    """Name -> encoder class, for every registered encoder that loads and is an Encoder."""
    found: dict[str, type[Encoder]] = {}
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        cls = ep.load()
        if not (isinstance(cls, type) and issubclass(cls, Encoder)):
            raise TypeError(f"entry point {ep.name} = {ep.value} is not an encoders.base.Encoder subclass")
        found[ep.name] = cls
    return found


def get(name: str) -> type[Encoder]:
    """The encoder class registered as ``name``; a clear ParameterError listing the choices if none."""
    encs = available()
    if not encs:
        raise ParameterError("no encoders are registered: install sonify (pip install -e .) so its entry points exist")
    if name not in encs:
        raise ParameterError(f"unknown encoder {name!r}; registered encoders: {', '.join(sorted(encs))}")
    return encs[name]
