"""The ``itd_ild`` glide (``AudioEngine._synth_delayed``) in real arithmetic and preallocated
contiguous buffers: the same samples as the complex form it replaced (kept here as the reference,
within 1e-6), and its steady state's temporaries bounded (issue 21, item 5: 0 B not reached yet)."""

import numpy as np
import pytest

from measure import allocations
from sonify.audio.engine import AudioEngine, AudioParams
from sonify.cues import Cues, Voice


class ComplexGlide(AudioEngine):
    """The engine with the glide as it was computed before (complex, broadcast): the reference."""

    def __init__(self, params, block):
        super().__init__(params, block)
        kmax = params.max_oscillators
        self._zb = np.zeros((block, kmax), dtype=np.complex128)

    def _synth_delayed(self, n, k, out):
        ph = self._phase[:k]
        z = self._e[:n, 0: 2 * k:2] + 1j * self._e[:n, 1: 2 * k:2]
        z = z * ph[None, :]
        i = (np.arange(1, n + 1, dtype=np.float64) + self._rpos)[:, None]
        start, tgt = self._start[:k], self._tgt[:k]
        delta = tgt - start
        for c in (0, 1):
            frac = np.clip((i - self._dly[None, :k, c]) / self._rspan, 0.0, 1.0)
            yc = z @ start[:, c]
            w = z * delta[None, :, c]
            out[:n, c] = yc.imag + np.einsum("nk,nk->n", w.imag, frac)
        self._rpos += n
        self._ramp_left -= n
        if self._ramp_left <= 0:
            self._ramp_left = 0
            self._cur[:k] = tgt
        else:
            frac = np.clip((self._rpos - self._dly[:k]) / self._rspan, 0.0, 1.0)
            self._cur[:k] = start + delta * frac
        if n == self.block:
            ph *= self._advance[:k]
        else:
            ph *= self._e[n, 0: 2 * k:2] + 1j * self._e[n, 1: 2 * k:2]
        ph /= np.abs(ph)


def _cue_stream(seed, frames, voices):
    """Random frames of ``voices`` voices: pitches from a small set (so keys come and go), gains,
    azimuths over the whole circle (both ears' delays), and some frames with fewer voices."""
    rng = np.random.default_rng(seed)
    pitches = 110.0 * 2 ** (rng.integers(0, 36, size=voices * 2) / 12)
    out = []
    for f in range(frames):
        m = voices if f % 5 else max(1, voices // 3)
        idx = rng.choice(len(pitches), size=m, replace=False)
        out.append(Cues(f / 30, [Voice(int(j), float(pitches[j]), float(rng.uniform(0.05, 1.0)),
                                       float(rng.uniform(-180, 180))) for j in idx]))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_the_glide_gives_the_complex_forms_samples(seed):
    """Six random cue streams, a new frame every 1..9 blocks, partial blocks among them: every
    sample within 1e-6 of the reference (full scale 1)."""
    rng = np.random.default_rng(100 + seed)
    params = AudioParams(pan_law="itd_ild")
    new, ref = AudioEngine(params, block=256), ComplexGlide(params, block=256)
    worst, glided = 0.0, 0
    for cues in _cue_stream(seed, 40, int(rng.integers(3, 24))):
        new.set_cues(cues)
        ref.set_cues(cues)
        for _ in range(int(rng.integers(1, 10))):
            n = 256 if rng.random() < 0.8 else int(rng.integers(1, 256))
            glided += new._ramp_left > 0
            a, b = new.render(n).copy(), ref.render(n).copy()
            worst = max(worst, float(np.abs(a - b).max()))
    assert glided > 50  # the glide was exercised
    assert worst <= 1e-6, f"largest difference {worst:.3g}"


@pytest.mark.parametrize("law, measured", [("equal_power", 2672), ("itd_ild", 5392)])
def test_steady_state_blocks_allocate_no_sample_sized_temporaries(law, measured):
    """15 voices, 256-sample blocks, a new frame (prepared beforehand, as the pipeline does) every
    8 blocks, so glides and held blocks alternate: the peak of traced memory above what was traced
    before each block (tracemalloc: every temporary, even one freed before it returns), over 400
    blocks. The glide itself now allocates nothing (itd_ild fell from 64 616 B to 5392 B a block);
    NOT YET the 0 B issue 21 asks: what remains is ``_synth``'s broadcast phasor multiply and strided
    weight copies (numpy iterator structs, ~2.5 KB), shared by both laws, and the glide's per-block
    ``cur`` update (2-D mixed-type ufuncs). Bound: measured + 15 %."""
    e = AudioEngine(AudioParams(pan_law=law), block=256)
    frames = [e.prepare(Cues(0, [Voice(i, 100.0 * (i + 1), 0.5 + 0.3 * ((i + k) % 2), -40 + 6 * i + k)
                                 for i in range(15)])) for k in range(8)]
    state = {"n": 0}

    def step():
        if state["n"] % 8 == 0:
            e.apply(frames[(state["n"] // 8) % 8])
        state["n"] += 1
        e.render(256)

    for _ in range(80):  # past the first glides and every lazy set-up (cached views)
        step()
    worst, retained = allocations(step, 400)
    assert worst <= measured * 1.15, f"{worst} B of temporaries in one block (measured {measured} B)"
    assert retained < 1024
