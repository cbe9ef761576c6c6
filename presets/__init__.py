"""The presets shipped with sonify, as TOML package data. This module only lists and locates them;
:mod:`sonify.preset` reads and checks them."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def names() -> list[str]:
    """Names of the shipped presets (file stems), sorted."""
    return sorted(p.name[:-5] for p in resources.files(__name__).iterdir() if p.name.endswith(".toml"))


def path(name: str) -> Path | None:
    """The shipped preset file called ``name``, or None."""
    f = resources.files(__name__) / f"{name}.toml"
    return Path(str(f)) if f.is_file() else None
