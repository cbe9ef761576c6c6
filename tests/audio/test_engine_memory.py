"""The same engine runs in the live audio callback: in the steady state it must not allocate
sample-sized arrays block after block (pedalboard-style memory test with tracemalloc)."""

import tracemalloc

from sonify.cues import Cues, Voice
from sonify.audio.engine import AudioEngine, AudioParams


def test_steady_state_render_allocates_no_sample_buffers():
    e = AudioEngine(AudioParams(), block=256)
    e.set_cues(Cues(0, [Voice(i, 100.0 * (i + 1), 0.8, -40 + 6 * i) for i in range(15)]))
    for _ in range(50):  # past the glide and any lazy set-up
        e.render(256)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(400):
        e.render(256)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename") if s.size_diff > 0)
    assert grown < 64 * 1024  # nothing accumulates; a block of samples alone is 2 KB


def test_limiting_state_allocates_no_sample_buffers():
    e = AudioEngine(AudioParams(), block=256)
    e.set_cues(Cues(0, [Voice(i, 100.0 + 31 * i, 1.0, 0.0) for i in range(60)]))
    for _ in range(50):
        e.render(256)
    assert e.limited_blocks > 0
    tracemalloc.start()
    peak_before = tracemalloc.get_traced_memory()[1]
    for _ in range(200):
        e.render(256)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak - peak_before < 16 * 1024  # no block-sized temporaries (a 256x2 float64 is 4 KB)
