"""Pluggable encoders: DepthGrid -> Cues, one module per encoder, plus the registry.

Everything an encoder author needs, importable from here::

    from sonify.encoders import Cues, DepthGrid, Encoder, Event, HapticFrame, ParameterError, param

The plug-in contract is described in ``docs/encoders.md``; :func:`sonify.testing.check_encoder`
checks a plug-in against it. The modules of this package import each other by their full paths
(``sonify.encoders.base``), never through this package, so importing it cannot form a cycle.
"""

from sonify.cues import Cues, Event, HapticFrame, Voice, VoiceArrays, VoiceLayout
from sonify.encoders.base import Encoder, NoParams
from sonify.encoders.registry import GROUP, available, get
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import param

__all__ = ["Cues", "DepthGrid", "Encoder", "Event", "GROUP", "HapticFrame", "NoParams", "ParameterError",
           "Voice", "VoiceArrays", "VoiceLayout", "available", "get", "param"]
