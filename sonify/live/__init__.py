"""Real-time operation on the wearable: live sources paced by the wall clock, the PortAudio
callback, recording and stats. sounddevice is imported only here, when audio starts."""
