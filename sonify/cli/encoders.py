"""``sonify encoders``: the registered encoders (built in and plug-ins), one line each."""

from __future__ import annotations

NAME = "encoders"


def register(sub) -> None:
    sub.add_parser(NAME, help="list the registered encoders")


def run(args) -> int:
    from sonify.encoders.registry import available

    for name, cls in available().items():
        print(f"{name}: {cls.description}")
    return 0
