"""The AudioEngine measured on its output: exact continuous sines, glides without clicks, capacity,
determinism, the hot-path shortcuts bit for bit equal to the plain path; and, since the same engine
runs in the live audio callback, no sample-sized allocations block after block (tracemalloc)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sonify.cues import Cues, Event, Voice
from sonify.errors import ParameterError
from sonify.audio.engine import AudioEngine, AudioParams
from sonify.audio.timbres import TIMBRES

from measure import allocations, dominant_freq, glide_steps, rms_db

SR = 48000


def render(engine, cues_by_block, n_blocks, block):
    out = []
    for i in range(n_blocks):
        if i in cues_by_block:
            engine.set_cues(cues_by_block[i])
        out.append(engine.render(block).copy())
    return np.concatenate(out)


@pytest.mark.parametrize("freq", [65.4, 440.0, 1568.0, 5000.0])
@pytest.mark.parametrize("block", [256, 1000, 3200])
def test_one_voice_is_an_exact_continuous_sine(freq, block):
    e = AudioEngine(AudioParams(), block=block)
    x = render(e, {0: Cues(0, [Voice("a", freq, 1.0, -90)])}, 40, block)[:, 0]
    n = np.arange(len(x))
    ideal = 10 ** (-12 / 20) * np.sin(2 * np.pi * freq * n / SR)
    settled = int(0.02 * SR) + 1
    assert np.max(np.abs(x[settled:] - ideal[settled:])) < 1e-6
    assert dominant_freq(x[settled:], SR) == pytest.approx(freq, rel=0.01)


def test_single_full_level_voice_passes_the_limiter_untouched():
    e = AudioEngine(AudioParams(), block=512)
    x = render(e, {0: Cues(0, [Voice("a", 440.0, 1.0, 90)])}, 50, 512)
    assert e.limited_blocks == 0
    assert 20 * np.log10(np.abs(x).max()) == pytest.approx(-12.0, abs=0.01)


def test_many_voices_are_limited_to_the_ceiling():
    p = AudioParams(ceiling_dbfs=-6.0)
    e = AudioEngine(p, block=512)
    voices = [Voice(i, 200.0 + 37 * i, 1.0, 0.0) for i in range(40)]
    x = render(e, {0: Cues(0, voices)}, 60, 512)
    assert e.limited_blocks > 0
    assert np.abs(x).max() <= 10 ** (-6 / 20) + 1e-7


def test_shared_frequency_voices_share_one_oscillator():
    e = AudioEngine(AudioParams(), block=256)
    e.set_cues(Cues(0, [Voice(("c", r, c), 440.0, 0.01, 0.0) for r in range(1) for c in range(16)]
                    + [Voice("x", 880.0, 0.1, 0.0)]))
    e.render(256)
    assert e.active_oscillators == 2


def test_frame_changes_do_not_click():
    """A voice jumping from silence to full level, moving side and pitch, at frame boundaries:
    the sample-to-sample step stays at what a steady sine of that level and pitch makes."""
    e = AudioEngine(AudioParams(), block=3200)
    frames = {0: Cues(0, [Voice("a", 1000.0, 1.0, -45)]),
              3: Cues(0, [Voice("a", 1000.0, 0.0, -45)]),
              5: Cues(0, [Voice("a", 1000.0, 1.0, 45)]),
              7: Cues(0, [Voice("a", 1500.0, 1.0, 45)]),
              9: Cues(0, [])}
    x = render(e, frames, 12, 3200)
    steady_step = 10 ** (-12 / 20) * 2 * np.pi * 1500 / SR
    assert np.abs(np.diff(x, axis=0)).max() <= steady_step * 1.02


def test_gain_glides_over_ramp_ms():
    e = AudioEngine(AudioParams(ramp_ms=20.0), block=4800)
    x = render(e, {0: Cues(0, [Voice("a", 2400.0, 1.0, -90)])}, 1, 4800)[:, 0]
    env = np.abs(x).reshape(-1, 20).max(axis=1)  # one 2400 Hz period = 20 samples
    full = 10 ** (-12 / 20)
    assert env[0] < 0.05 * full
    assert env[24] == pytest.approx(0.5 * full, rel=0.05)  # halfway through 960 samples
    assert env[60] == pytest.approx(full, rel=1e-3)


def test_rendering_is_deterministic():
    cues = {0: Cues(0, [Voice(i, 100.0 * (i + 1), 0.3, -30 + 4 * i) for i in range(15)]),
            4: Cues(0, [Voice(i, 100.0 * (i + 2), 0.2, 10) for i in range(9)], events=[Event("hole", 0)])}
    a = render(AudioEngine(AudioParams(), block=700), cues, 12, 700)
    b = render(AudioEngine(AudioParams(), block=700), cues, 12, 700)
    assert a.tobytes() == b.tobytes()


def test_render_block_limits():
    e = AudioEngine(AudioParams(), block=64)
    with pytest.raises(ParameterError):
        e.render(65)


def test_oscillator_capacity_drops_pitches_instead_of_failing():
    e = AudioEngine(AudioParams(max_oscillators=16), block=256)
    e.set_cues(Cues(0, [Voice(i, 100.0 + i, 0.01) for i in range(40)]))
    assert e.active_oscillators == 16
    assert np.all(np.isfinite(e.render(256)))


voice = st.builds(lambda f, g, a, t: (f, g, a, t), st.floats(20, 20000), st.floats(0, 50),
                  st.floats(-180, 180), st.sampled_from(TIMBRES))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(voice, max_size=40), min_size=1, max_size=5), st.sampled_from([-20.0, -6.0, -1.0]))
def test_peak_never_exceeds_the_ceiling(frames, ceiling):
    p = AudioParams(ceiling_dbfs=ceiling)
    e = AudioEngine(p, block=800)
    peak = 0.0
    for voices in frames:
        e.set_cues(Cues(0, [Voice(i, f, g, a, timbre=t) for i, (f, g, a, t) in enumerate(voices)]))
        for _ in range(3):
            peak = max(peak, float(np.abs(e.render(800)).max()))
    assert peak <= 10 ** (ceiling / 20) * (1 + 1e-6)


def test_itd_ild_law_delays_the_far_ear():
    from sonify.audio.binaural import woodworth_itd_s

    e = AudioEngine(AudioParams(pan_law="itd_ild"), block=4800)
    e.set_cues(Cues(0, [Voice("a", 150.0, 1.0, 40.0, timbre="harmonic")]))
    x = np.concatenate([e.render(4800).copy() for _ in range(6)])[4800:]
    left, right = x[:, 0], x[:, 1]
    up = 16
    cc = np.fft.irfft(np.fft.rfft(left) * np.conj(np.fft.rfft(right)), len(left) * up)
    window = int(0.001 * SR * up)  # search lags within ±1 ms (one 150 Hz period is 6.7 ms)
    lags = np.r_[np.arange(0, window), np.arange(-window, 0)]
    lag = lags[np.argmax(np.r_[cc[:window], cc[-window:]])] / up / SR
    assert lag == pytest.approx(woodworth_itd_s(40.0), abs=20e-6)
    assert rms_db(right) > rms_db(left)


def test_layout_voices_and_an_event_in_one_frame():
    from sonify.cues import VoiceArrays, VoiceLayout

    layout = VoiceLayout([("cell", 0, c) for c in range(4)], [1500.0] * 4, [-30.0, -10.0, 10.0, 30.0])
    e = AudioEngine(AudioParams(), block=1024)
    e.set_cues(Cues(0, VoiceArrays.from_layout(layout, [0, 3], [1.0, 0.5]), events=[Event("hole", 0.0)]))
    x = np.concatenate([e.render(1024).copy() for _ in range(24)])[:, 0]
    assert e.active_oscillators == 1  # four cells, one pitch
    assert dominant_freq(x[12000:], SR) == pytest.approx(1500.0, rel=0.01)

    def band_db(seg, lo, hi):
        spec = np.abs(np.fft.rfft(seg * np.hanning(len(seg))))
        f = np.fft.rfftfreq(len(seg), 1 / SR)
        return 20 * np.log10(spec[(f > lo) & (f < hi)].max() + 1e-12)
    # the hole earcon (a fall from 440 to 220 Hz over 0.2 s) sounds at the start, not later
    assert band_db(x[:9600], 200, 460) > band_db(x[12000:21600], 200, 460) + 30


class _NoShortcuts(AudioEngine):
    """The engine with apply's memo and silent-oscillator shortcut defeated: the reference path."""

    def apply(self, prepared, ramp_samples=None):
        self._applied = (None, -1, 0, False)
        self._all_live = False
        super().apply(prepared, ramp_samples)


def test_apply_shortcuts_render_the_same_samples():
    # Repeated key sets (the memo), a pitch leaving and coming back (drop and re-add), zero gains
    # (a pitch that stays silent), a reset and a capacity overflow: bit for bit the reference path.
    def frame(i, freqs, gains=None):
        gains = gains or [0.5] * len(freqs)
        return Cues(i, [Voice(j, f, g, -40 + 10 * j) for j, (f, g) in enumerate(zip(freqs, gains))])

    a, b, c = [220.0, 330.0, 440.0], [220.0, 440.0], [220.0, 330.0, 440.0, 550.0]
    frames = [frame(0, a), frame(1, a), frame(2, b), frame(3, b), frame(4, a), frame(5, a, [0.5, 0.0, 0.3]),
              frame(6, a, [0.5, 0.0, 0.3]), frame(7, c), frame(8, c), "reset", frame(9, c), frame(10, c),
              frame(11, [100.0 + 7 * j for j in range(20)]), frame(12, [100.0 + 7 * j for j in range(20)]),
              frame(13, a), frame(14, a)]
    outs = []
    for cls in (AudioEngine, _NoShortcuts):
        e = cls(AudioParams(max_oscillators=16), block=500)
        chunks = []
        for f in frames:
            if f == "reset":
                e.reset()
                continue
            e.set_cues(f)
            for _ in range(3):
                chunks.append(e.render(500).copy())
        outs.append(np.concatenate(chunks))
    assert np.abs(outs[0]).max() > 0.01
    assert np.array_equal(outs[0], outs[1])


def test_cached_block_views_render_what_fresh_views_render():
    # Blocks of many sizes (more than the view caches keep), pitches coming and going, a loud
    # stretch for the limiter: the same samples as an engine that rebuilds every view per block.
    class Fresh(AudioEngine):
        def render(self, n, out=None):
            self._view_cache.clear()  # the synth's own views (the limiter's: tests/audio/test_limiter.py)
            return super().render(n, out)

    rng = np.random.default_rng(7)
    sizes = [int(s) for s in rng.integers(1, 700, size=60)] + [700] * 5
    outs = []
    for cls in (AudioEngine, Fresh):
        e = cls(AudioParams(), block=700)
        chunks = []
        for i, n in enumerate(sizes):
            if i % 4 == 0:
                count = 3 + (i // 4) % 5 * 6
                e.set_cues(Cues(i, [Voice(j, 150.0 + 37 * j, 1.0, -30 + 4 * j) for j in range(count)]))
            chunks.append(e.render(n).copy())
        assert e.limited_blocks > 0
        outs.append(np.concatenate(chunks))
    assert np.array_equal(outs[0], outs[1])


def test_engine_reset_puts_its_limiter_at_rest_and_the_count_restarts():
    e = AudioEngine(AudioParams(), block=512)
    e.set_cues(Cues(0, [Voice(i, 200.0 + 37 * i, 1.0, 0.0) for i in range(40)]))
    for _ in range(10):
        e.render(512)
    assert e.limiter.gain < 0.5 and e.limited_blocks == e.limiter.limited_blocks > 0
    e.limited_blocks = 0  # a caller counting per take
    e.reset()
    assert e.limiter.gain == 1.0 and e.limited_blocks == 0
    assert np.abs(e.render(512)).max() == 0.0


def test_steady_state_render_allocates_no_sample_buffers():
    """Per block of 256 samples (15 voices, holding, limiting) the engine allocates nothing at
    all: tracemalloc's peak over each block, every temporary counted (numpy's iterator structs, array
    views, numpy scalars, Python ints above 256), is 0 B. Nothing may accumulate either."""
    e = AudioEngine(AudioParams(), block=256)
    e.set_cues(Cues(0, [Voice(i, 100.0 * (i + 1), 0.8, -40 + 6 * i) for i in range(15)]))
    for _ in range(50):  # past the glide and any lazy set-up
        e.render(256)
    worst, retained = allocations(lambda: e.render(256), 400)
    assert worst == 0, f"{worst} B of temporaries in one block"
    assert retained < 1024, f"{retained} B accumulated over 400 blocks"  # (the harness's own loop: 32 B)


def test_limiting_state_allocates_nothing():
    """Limiting every block (60 voices at full level): 0 B per block (it was 6960 B before the
    limiter folded its peaks and minima by halves instead of numpy reductions)."""
    e = AudioEngine(AudioParams(), block=256)
    e.set_cues(Cues(0, [Voice(i, 100.0 + 31 * i, 1.0, 0.0) for i in range(60)]))
    for _ in range(50):
        e.render(256)
    assert e.limited_blocks > 0
    worst, retained = allocations(lambda: e.render(256), 200)
    assert e.limited_blocks > 200  # it limited all along
    assert worst == 0, f"{worst} B of temporaries in one block"
    assert retained < 1024, f"{retained} B accumulated over 200 blocks"


def test_an_itd_ild_glide_allocates_nothing():
    """During ``itd_ild`` glides (15 voices, 256-sample blocks, a new frame every 8 blocks, prepared
    beforehand as the pipeline does) nothing is allocated: 0 B per block (it was 226 600 B with the
    complex broadcast glide, 64 616 B with it in preallocated buffers, 5392 B in real arithmetic
    before ``_synth``, the glide's ``cur`` update and the limiter lost their last temporaries).
    The step's own counter stays below 257 (a larger Python int would be the test's allocation)."""
    e, step = glide_steps("itd_ild")
    for _ in range(20):
        e.render(256)

    for _ in range(40):
        step()
    worst, retained = allocations(step, 400)
    assert worst == 0, f"{worst} B of temporaries in one glide block"
    assert retained < 1024, f"{retained} B accumulated over 400 blocks"  # (the harness's own loop: 32 B)
