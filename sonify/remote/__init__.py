"""The walker's MIDI remote, one concern per module: :mod:`~sonify.remote.map` (the TOML map from
messages to actions: next/previous preset, mute, volume, quiet), :mod:`~sonify.remote.control`
(messages to actions, actions to the control state), :mod:`~sonify.remote.ports` (live ports,
python-rtmidi) and :mod:`~sonify.remote.script` (scripted presses from MIDI files)."""
