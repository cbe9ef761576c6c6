"""The shipped batteries: ready-made trial tables (``sonify stimuli --battery NAME``).

``sonify/data/batteries/index.toml`` lists each battery's CSV file, a one-line description and,
the title of the published study it follows (``source``, listed by ``--battery list``) and,
optionally, a module the battery needs (``needs_module``: refused with ``needs_text`` when absent).
"""

from __future__ import annotations

from importlib import resources
from typing import Any

from sonify.errors import ParameterError

BATTERY_DIR = "batteries"


def _battery_root():
    return resources.files("sonify") / "data" / BATTERY_DIR


def battery_index() -> dict[str, dict[str, Any]]:
    from sonify.params import tomllib

    return tomllib.loads((_battery_root() / "index.toml").read_text(encoding="utf-8"))["battery"]


def battery_names() -> list[str]:
    return sorted(battery_index())


def battery_table(name: str) -> tuple[str, str]:
    """(CSV text, a name for messages) of a shipped battery."""
    index = battery_index()
    if name not in index:
        raise ParameterError(f"unknown battery {name!r}; shipped batteries: {', '.join(sorted(index))} "
                             "(--battery list describes them)")
    info = index[name]
    needs = info.get("needs_module")
    if needs:
        import importlib.util

        if importlib.util.find_spec(needs) is None:
            raise ParameterError(f"battery {name} needs {info.get('needs_text', needs)}, which this build does "
                                 "not have yet")
    text = (_battery_root() / info["file"]).read_text(encoding="utf-8")
    return text, f"battery {name}"


def describe_batteries() -> list[str]:
    lines = []
    for name, info in sorted(battery_index().items()):
        text = (_battery_root() / info["file"]).read_text(encoding="utf-8")
        n = max(0, len([ln for ln in text.splitlines() if ln.strip()]) - 1)
        lines.append(f"{name}: {n} trials; {info['description']}")
        if info.get("source"):
            lines.append(f"  source: {info['source']}")
    return lines
