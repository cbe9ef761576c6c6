"""The walker's MIDI remote: the map from messages to actions (next/previous preset, mute, volume,
quiet), the control state, live ports (python-rtmidi) and scripted presses (MIDI files)."""
