"""Audio rendering: Cues -> samples. The engine (oscillators, gain ramps, earcons), the limiter
that nothing exceeds, pan laws and binaural gains, and WAV writing. Never looks at depth."""
