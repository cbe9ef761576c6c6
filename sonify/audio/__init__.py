"""Audio rendering: Cues -> samples. Never looks at depth.

engine (the AudioEngine: oscillators, gain ramps; AudioParams), prepare (voices pooled by pitch,
off the audio thread), pan (pan laws) and binaural (ITD/ILD gains), timbres (partials), earcons
(event sounds), fader (output gain), limiter (the ceiling nothing exceeds), wav (writing files)."""
