"""sonify: stereo depth to sound and touch for blind pedestrians, live and offline.

The contracts live in :mod:`sonify.grid` (what sensing produces) and :mod:`sonify.cues` (what
encoders produce); everything else is a producer or a consumer of those two.
"""

__version__ = "0.1.0"
