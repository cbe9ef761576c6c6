"""Pluggable encoders: DepthGrid -> Cues, one module per encoder (see :mod:`encoders.base`)."""
