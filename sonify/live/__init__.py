"""Real-time operation on the wearable, one concern per module: :mod:`~sonify.live.sources` (frame
sources paced by the wall clock), :mod:`~sonify.live.options` (what a run is asked to do, checked),
:mod:`~sonify.live.devices` (sounddevice, imported only there and only when audio starts),
:mod:`~sonify.live.session` (the threads and the PortAudio callback, stats),
:mod:`~sonify.live.recorder` (``--record`` without allocation in the callback),
:mod:`~sonify.live.grid_record` (``--record-grids``), :mod:`~sonify.live.belt` (the belt renderer on
the wall clock, the motors' safety) with :mod:`~sonify.live.belt_out` (its serial and GPIO drivers,
docs/belt-protocol.md) and :mod:`~sonify.live.realtime` (SIGTERM and the GIL while audio plays)."""
