"""Render the demo street (the scene `sonify demo` plays) with two presets, in a script.

    python examples/render_scene.py [OUT_FOLDER]

The visual-system preset gives the sound; the varde-belt preset, with one override, gives the
belt schedule. Writes street.wav (FLOAT, what `sonify render` would write) and street.belt.csv
into OUT_FOLDER (default: the current folder) and prints what it rendered.
"""

import sys
from pathlib import Path

import soundfile as sf

from sonify import api

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
scene = api.demo_scene()

sound = api.render(scene, preset="visual-system")
print(f"audio: {sound.audio.shape[0]} samples x {sound.audio.shape[1]} channels at {sound.sample_rate} Hz "
      f"({sound.duration_s:.2f} s), peak {abs(sound.audio).max():.3f}")
sf.write(out / "street.wav", sound.audio, sound.sample_rate, subtype="FLOAT")

belt = api.render(scene, preset="varde-belt", overrides=["encoder.no_free_path_m=2.0"])
print(f"belt: {belt.belt.motors} motors, {len(belt.belt)} changes; events: "
      + (", ".join(f"{e['name']} at {e['t']:.2f} s" for e in belt.events) or "none"))
(out / "street.belt.csv").write_text(belt.belt.csv_text())
