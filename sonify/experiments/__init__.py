"""Psychophysics: trial tables, stimulus rendering in batches (WAV + sidecar + manifest), shipped
batteries, and sound-level calibration (dB SPL at 0 dBFS)."""
