"""The ``itd_ild`` glide (``AudioEngine._synth_delayed``) in real arithmetic and preallocated
contiguous buffers: the same samples as the complex form it replaced (kept here as the reference,
within 1e-6); ``_synth`` likewise against its broadcast form; and the steady state of both pan
laws allocating nothing at all (issue 21, item 5)."""

import numpy as np
import pytest

from measure import allocations, glide_steps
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


class BroadcastSynth(ComplexGlide):
    """The engine with ``_synth`` as it was written before it allocated nothing (broadcast phasor
    multiply, matmul of strided slices, a complex division), over the same state: the reference
    for the allocation-free form. Its glide is :class:`ComplexGlide`'s."""

    def _synth(self, n, k, out):
        r = self._ramp_left
        m = int(min(n, r)) if r > 0 else 0
        ph = self._phase[:k]
        e2, f2 = self._e[:, : 2 * k], self._f[:, : 2 * k]

        def weights(g):  # (k, 2) complex gains -> (2k, 2) float32: rows Im, Re of phasor·gain
            pg = ph[:, None] * g
            w = np.empty((2 * k, 2), dtype=np.float32)
            w[0::2], w[1::2] = pg.imag, pg.real
            return w

        cur, tgt = self._cur[:k], self._tgt[:k]
        if r > 0:
            slope = (tgt - cur) * (1.0 / r)
            out[:m] = e2[:m] @ weights(cur) + f2[:m] @ weights(slope)
            if m == r:
                if m < n:
                    out[m:n] = e2[m:n] @ weights(tgt)
                cur[:] = tgt
                self._ramp_left = 0
            else:
                cur += slope * n
                self._ramp_left = r - n
        else:
            out[:n] = e2[:n] @ weights(cur)
        if n == self.block:
            ph *= self._advance[:k]
        else:
            ph *= self._e[n, 0: 2 * k:2] + 1j * self._e[n, 1: 2 * k:2]
        ph /= np.abs(ph)


@pytest.mark.parametrize("law", ["equal_power", "itd_ild"])
@pytest.mark.parametrize("seed", range(4))
def test_the_allocation_free_synth_gives_the_broadcast_forms_samples(law, seed):
    """Random cue streams, a new frame every 1..9 blocks, partial blocks among them, into the
    caller's buffers: every sample within 1e-6 of the reference (full scale 1; measured: equal)."""
    rng = np.random.default_rng(300 + seed)
    params = AudioParams(pan_law=law)
    new, ref = AudioEngine(params, block=256), BroadcastSynth(params, block=256)
    worst, glided = 0.0, 0
    for cues in _cue_stream(seed, 40, int(rng.integers(3, 24))):
        new.set_cues(cues)
        ref.set_cues(cues)
        for _ in range(int(rng.integers(1, 10))):
            n = 256 if rng.random() < 0.8 else int(rng.integers(1, 256))
            glided += new._ramp_left > 0
            a, b = np.zeros((n, 2), np.float32), np.zeros((n, 2), np.float32)
            new.render(n, a)
            ref.render(n, b)
            worst = max(worst, float(np.abs(a - b).max()))
    assert glided > 50
    assert worst <= 1e-6, f"largest difference {worst:.3g}"


@pytest.mark.parametrize("law", ["equal_power", "itd_ild"])
def test_steady_state_blocks_allocate_nothing(law):
    """15 voices, 256-sample blocks, a new frame (prepared beforehand, as the pipeline does) every
    8 blocks, so glides and held blocks alternate, limiting all along: the peak of traced memory
    above what was traced before each block (tracemalloc: every temporary, even one freed before
    it returns), over 400 blocks, is 0 B under both pan laws (issue 21, item 5; it was 2672 B
    under equal_power and 5392 B under itd_ild). The step's counter wraps below 257: a larger
    Python int is a new object, the test's own allocation."""
    e, step = glide_steps(law)

    for _ in range(80):  # past the first glides and every lazy set-up (cached views)
        step()
    worst, retained = allocations(step, 400)
    assert e.limited_blocks > 400
    assert worst == 0, f"{worst} B of temporaries in one block"
    assert retained < 1024
    for _ in range(50):  # past the glide and any lazy set-up
        e.render(256)
    worst, retained = allocations(lambda: e.render(256), 400)
    assert worst == 0, f"{worst} B of temporaries in one held block"
    assert retained < 1024, f"{retained} B accumulated over 400 blocks"
