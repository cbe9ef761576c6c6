"""Offline rendering: Cues -> WAV through the same engine as live, the JSON sidecar, and pictures."""
