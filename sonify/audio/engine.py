"""The AudioEngine: Cues in, stereo float32 blocks out; the same engine live and offline.

How it is fast and click-free
-----------------------------
Voices are pooled by pitch (:mod:`sonify.audio.prepare`): one oscillator per distinct frequency.
An oscillator's output over a block is ``Im(E[n, k] · p_k)`` with ``E`` a precomputed block of
complex exponentials per pitch and ``p_k`` its phasor, carried across blocks (phase continuity).
Per-channel gains come from the pan law (:mod:`sonify.audio.pan`); when new Cues arrive every
oscillator's gains ramp linearly to their new targets over ``ramp_ms``, so one block is two small
matrix products: ``Im(E @ (p·g))`` and, during a ramp, ``Im(E @ (p·Δg))`` scaled by the ramp. A
voice that moves to a new pitch fades out of its old oscillator and into the new one over the
same ramp. Under the binaural pan law ``itd_ild`` each oscillator's glide in each ear starts that
ear's delay later (fractional samples, linear interpolation: ``_synth_delayed``), so onsets and
level changes reach the far ear late by the same Woodworth delay as its fine structure.

Levels: a voice's ``gain`` is a linear factor on the reference level, ``master_gain_db`` dBFS
(peak of a 0 dB sine panned hard to one side). The default reference (−12 dBFS) leaves 6 dB of
headroom under the default limiter ceiling (−6 dBFS), so a single voice never touches the
limiter and the encoder's level law holds exactly; many voices adding up are caught by the
limiter (:mod:`sonify.audio.limiter`): no sample ever exceeds the ceiling.

Steady state renders into preallocated buffers and allocates nothing at all (0 B per block under
every pan law, limiting or not: :mod:`sonify.audio.blockstep` says how). New Cues go in
two steps: :meth:`AudioEngine.prepare` does everything that allocates (pan gains, pooling by pitch,
a new pitch's exponential-table columns, cached, and earcon waveforms) and may run on another
thread; :meth:`AudioEngine.apply` only copies the result into preallocated arrays, so the live
audio callback can take it. ``set_cues(c)`` is ``apply(prepare(c))``.

At a few dozen microseconds a block, Python and NumPy call overhead costs more than the arithmetic,
so the hot paths count calls: ``apply`` remembers which oscillators the last keys mapped to and
skips looking for silent oscillators when none can be; the synth keeps its array views per
(oscillators, block, ramp) and gets every weight of a block from one multiply. Each of these gives
the same samples, bit for bit, as the plain computation (tests/audio/test_engine.py).
"""

from __future__ import annotations

import mmap
from dataclasses import dataclass

import numpy as np

from sonify.audio.earcons import EarconBank
from sonify.audio.fader import Fader
from sonify.audio.blockstep import advance_phases, block_views, gain_step
from sonify.audio.glide import synth_delayed
from sonify.audio.binaural import MAX_ITD_S
from sonify.audio.limiter import Limiter
from sonify.audio.pan import PAN_LAWS
from sonify.audio.prepare import Prepared, Preparer
from sonify.cues import Cues, Event
from sonify.errors import ParameterError
from sonify.params import param

SAMPLE_RATES = (16000, 22050, 32000, 44100, 48000, 96000)


@dataclass(frozen=True)
class AudioParams:
    """The ``[audio]`` table of a preset."""

    sample_rate: int = param(48000, choices=SAMPLE_RATES, doc="Hz")
    master_gain_db: float = param(-12.0, min=-80, max=0, doc="dBFS peak of a 0 dB voice panned hard to one side")
    ceiling_dbfs: float = param(-6.0, min=-60, max=0, doc="limiter ceiling, dBFS peak; nothing louder ever leaves")
    limiter_release_db_s: float = param(24.0, gt=0, max=1000, doc="limiter recovery speed, dB per second")
    pan_law: str = param("equal_power", choices=PAN_LAWS,
                         doc="itd_ild = binaural: Woodworth delay + head-shadow level (sonify.audio.binaural)")
    pan_span_deg: float = param(45.0, gt=0, max=180, doc="azimuth that pans hard left/right")
    ramp_ms: float = param(20.0, min=1, max=1000, doc="gain glide when new cues arrive (no clicks)")
    earcon_gain_db: float = param(0.0, min=-60, max=12, doc="earcon level re the reference level")
    max_oscillators: int = param(256, min=16, max=8192, doc="distinct pitches sounding at once")


class AudioEngine:
    """A block renderer of Cues. ``set_cues`` at frame boundaries, ``render(n)`` per block.

    ``block`` is the largest block ``render`` accepts (live: the device block size; offline: any).
    Deterministic: the same calls give the same samples, bit for bit. ``limiter`` is the output
    :class:`~sonify.audio.limiter.Limiter` (its ``gain`` and ``limited_blocks`` are public).
    """

    def __init__(self, params: AudioParams | None = None, block: int = 4096) -> None:
        self.params = p = params or AudioParams()
        if block < 1:
            raise ParameterError(f"AudioEngine block must be >= 1 sample, got {block}")
        self.sr = p.sample_rate
        self.block = int(block)
        kmax = p.max_oscillators
        # E: for oscillator j, column 2j = cos(ωj·n) and column 2j+1 = sin(ωj·n), n = 0..block.
        # Active oscillators are 0..K-1, so the active part is the contiguous E[:, :2K].
        # Fortran order: a column is contiguous and BLAS reads E 5-6x faster (measured here).
        self._e = zeros_lazy((self.block + 1, 2 * kmax), np.float32, "F")
        # F = E scaled by (n + 1): a linear gain ramp over the block is one more product with F.
        self._f = zeros_lazy((self.block + 1, 2 * kmax), np.float32, "F")
        self._freq = np.zeros(kmax)
        self._qkey = np.zeros(kmax, dtype=np.int64)
        self._phase = np.ones(kmax, dtype=np.complex128)
        self._advance = np.ones(kmax, dtype=np.complex128)  # exp(iω·block) per oscillator
        # Per-channel gains at the start of the next block and their targets. Complex: a binaural
        # delay is a per-frequency phase (sonify.audio.binaural); the other pan laws keep them real.
        # One (3, kmax, 2) array [cur, slope, tgt]: each a contiguous (kmax, 2) block, so every
        # step of a block is a contiguous ufunc (numpy allocates no iterator for one, see _synth).
        self._gst = np.zeros((3, kmax, 2), dtype=np.complex128)
        self._cur = self._gst[0]
        self._delta = self._gst[1]
        self._tgt = self._gst[2]
        self._ids: dict[int, int] = {}   # quantised frequency (mHz) -> oscillator
        self._ids_version = 0            # bumped whenever _ids changes
        # apply's memo: the keys it last mapped to oscillators cols[:m], under _ids_version
        self._applied = (None, -1, 0, False)
        self._all_live = False           # every oscillator got a non-zero target at the last apply
        # pitches dropped at max_oscillators (oscillator_limit): applies, pitches, most in one
        self.dropped_applies = self.dropped_pitches = self.dropped_max = 0
        self._k = 0
        # Sample counters are floats (exact integers): a Python int above 256 is a new object, a
        # float comes from the interpreter's free list, so counting allocates nothing.
        self._ramp_left = 0.0
        self._ramp_len = float(max(1, int(round(p.ramp_ms * 1e-3 * self.sr))))
        self._ref = 10.0 ** (p.master_gain_db / 20.0)
        self.limiter = Limiter(p.ceiling_dbfs, p.limiter_release_db_s, self.sr, self.block)
        self._limit = self.limiter.process  # bound once: render calls it every block
        self._earcon_bank = EarconBank(p, self.sr, self._ref * 10.0 ** (p.earcon_gain_db / 20.0))
        self._preparer = Preparer(p, self.sr, self.block, self._ref, kmax, self._earcon_bank.stereo)
        # Preallocated work buffers: the steady state allocates nothing at all (not even an array
        # view or an iterator: tests/audio/test_engine_delayed.py measures 0 B per block).
        # W: the weights [cur, slope, tgt], each a contiguous (2 kmax, 2) float32 block (rows 2j,
        # 2j+1 = Im, Re of phasor_j · gain_j); Y: their products with E (or F), block + 1 rows, so
        # the product is with all of E[:, :2k], a contiguous operand np.dot hands BLAS as it is.
        self._w = np.zeros((3, 2 * kmax, 2), dtype=np.float32)
        self._yb = np.zeros((3, self.block + 1, 2), dtype=np.float32)
        self._out = np.zeros((self.block, 2), dtype=np.float32)
        self._absbuf = np.zeros(kmax)
        self._step = np.zeros((kmax, 2), dtype=np.complex128)
        self._pg = np.zeros((3, kmax, 2), dtype=np.complex128)
        self._ph2 = np.zeros((kmax, 2), dtype=np.complex128)  # each phasor twice: one per channel
        self._sc = np.zeros((), dtype=np.complex128)          # 0-d operands (a Python scalar argument
        self._one = np.ones(())                               # is converted to a new array per call)
        self._cols = np.zeros(kmax, dtype=np.intp)
        self._live = np.zeros(kmax, dtype=bool)
        self._live2 = np.zeros(kmax, dtype=bool)
        self._nz = np.zeros((kmax, 2), dtype=bool)
        self._row = np.zeros(kmax, dtype=np.complex128)
        self._apply_cache: dict[int, tuple] = {}   # k -> apply's views (_apply_views)
        self._view_cache: dict[tuple, tuple] = {}  # (k, n, m) -> the block's views (_views)
        self._fader = Fader(self.sr, self.block)  # output (volume/fade) gain
        self._playing: list[list] = []  # earcons sounding: [waveform (m, 2) float32, position]
        # itd_ild: per oscillator and ear the glide's delay (samples), the gains the glide started
        # from, samples into the glide and its length (the glide lasts ramp + the largest delay)
        self._delayed = p.pan_law == "itd_ild"
        self._dly = np.zeros((kmax, 2))
        self._start = np.zeros((kmax, 2), dtype=np.complex128)
        self._rpos, self._rspan = 0.0, 1.0
        self._dmax = int(np.ceil(MAX_ITD_S * self.sr)) + 1
        # itd_ild glide scratch, all preallocated and contiguous so every step of the delayed
        # glide is a BLAS product or a contiguous ufunc (no temporaries, no iterator buffers):
        # GT rows [frac_L ⊙ E^T | frac_R ⊙ E^T | E^T] over block + 1 samples, its weights WD
        # (6k, 2), the frac products' factors (BT rows [1/R, -d/R]; AT rows [i + 1 + rpos; 1])
        kd, rows = (kmax, self.block + 1) if self._delayed else (0, 0)
        self._gt = zeros_lazy((6 * kd * rows,), np.float32)
        self._wd = np.zeros((6 * kd, 2), dtype=np.float32)
        self._bt = np.zeros((4 * kd, 2), dtype=np.float32)
        self._at = np.ones((2, rows), dtype=np.float32)
        self._yd = np.zeros((rows, 2), dtype=np.float32)
        self._ibase = np.arange(1, rows + 1, dtype=np.float32)
        self._s0 = np.zeros((), dtype=np.float32)   # 0-d operands: a Python scalar would be converted
        self._s1 = np.ones((), dtype=np.float32)
        self._sr = np.zeros(())
        self._kv = np.zeros((kmax, 2))              # per oscillator and ear: glide fraction, scratch
        self._kd = np.zeros(kd)
        self._kc = np.zeros((kmax, 2), dtype=np.complex128)
        self._kc2 = np.zeros((kmax, 2), dtype=np.complex128)
        self._z0 = np.zeros(())
        self._sr32 = np.zeros((), dtype=np.float32)
        self._dviews: dict[tuple, tuple] = {}     # (k, n) -> _synth_delayed's views

    # --- cues -------------------------------------------------------------------------------------
    def set_cues(self, cues: Cues) -> None:
        """New targets for every oscillator (gliding over ``ramp_ms``) and earcons for its events."""
        self.apply(self.prepare(cues))

    def prepare(self, cues: Cues) -> Prepared:
        """Everything about new Cues that allocates (:class:`~sonify.audio.prepare.Preparer`).

        Reads only the parameters and the prepare side's caches, never the rendering state, so it
        may run on another thread than :meth:`apply` and :meth:`render` (live: the pipeline
        thread). One thread at a time calls ``prepare``."""
        return self._preparer.prepare(cues)

    def apply(self, prepared: Prepared, ramp_samples: int | None = None) -> None:
        """Make ``prepared`` the new targets (gliding over ``ramp_ms``, or ``ramp_samples``) and
        start its earcons. Copies into preallocated arrays only: safe in an audio callback."""
        if not self._all_live:
            self._drop_silent()
        tgt = self._tgt
        keys = prepared.keys
        last_keys, version, m, in_order = self._applied
        k = self._k
        av = self._apply_cache.get(k)
        if av is None:
            av = self._apply_views(k)
        tgt_k, dly_k, start_k, cur_k = av
        if version == self._ids_version and keys == last_keys and m == k:
            # the memo holds (cols[:m] still maps keys) and every oscillator gets a new target
            if in_order:  # oscillator i plays keys[i]: whole views, no index arrays
                np.copyto(tgt_k, prepared.gains)
            else:
                tgt[self._cols[:m]] = prepared.gains
        else:
            in_order = False
            tgt[: self._k] = 0.0
            if version != self._ids_version or keys != last_keys:
                m = self._map_keys(prepared)
            if m:
                tgt[self._cols[:m]] = prepared.gains[:m]
        self._all_live = prepared.all_sound and m == self._k
        self._ramp_left = self._ramp_len if ramp_samples is None else float(max(1, int(ramp_samples)))
        if self._delayed:
            if m and prepared.delays is not None:
                if in_order:
                    np.copyto(dly_k, prepared.delays)
                else:
                    self._dly[self._cols[:m]] = prepared.delays[:m]
            if k == self._k:
                np.copyto(start_k, cur_k)
            else:
                self._start[: self._k] = self._cur[: self._k]
            self._rpos, self._rspan = 0.0, self._ramp_left
            self._ramp_left += self._dmax
        if prepared.waves:  # (a for loop over nothing would still make an iterator)
            for wave in prepared.waves:
                self._playing.append([wave, 0])

    def _apply_views(self, k: int) -> tuple:
        """apply's views of the first ``k`` oscillators' targets, delays, glide starts and gains."""
        if len(self._apply_cache) >= 16:
            self._apply_cache.clear()
        v = self._apply_cache[k] = (self._tgt[:k], self._dly[:k], self._start[:k], self._cur[:k])
        return v

    def _map_keys(self, prepared: Prepared) -> int:
        """The oscillators of ``prepared``'s pitches in cols[:m] (new ones started); returns m.
        Beyond capacity a pitch is dropped rather than stalling the audio: the known pitches get
        their targets here and 0 is returned (and nothing is memoised)."""
        ids, cols, m, in_order = self._ids, self._cols, 0, True
        for i, key in enumerate(prepared.keys):
            col = ids.get(key)
            if col is None:
                col = self._new_oscillator(key, prepared.columns[i])
                if col < 0:
                    self._tgt[cols[:m]] = prepared.gains[:m]
                    dropped = 1
                    for j in range(i + 1, len(prepared.keys)):
                        col = ids.get(prepared.keys[j])
                        if col is not None:
                            self._tgt[col] = prepared.gains[j]
                        else:
                            dropped += 1
                    self._count_dropped(dropped)
                    self._applied = (None, -1, 0, False)
                    return 0
            cols[m] = col
            in_order = in_order and col == m
            m += 1
        self._applied = (prepared.keys, self._ids_version, m, in_order)
        return m

    def reset(self) -> None:
        """Silence at once: no oscillators, no earcons, the limiter and output gain at rest
        (a live engine that was idle starts clean). Allocation-free."""
        self._cur[: self._k] = 0.0
        self._tgt[: self._k] = 0.0
        self._k = 0
        self._ids.clear()
        self._ids_version += 1
        self._all_live = False
        self._ramp_left = 0
        self._playing.clear()
        self.limiter.reset()
        self._fader.reset()

    def _new_oscillator(self, key: int, columns: tuple[np.ndarray, complex]) -> int:
        if self._k >= self.params.max_oscillators:
            return -1
        col = self._k
        self._k += 1
        table, advance = columns
        self._e[:, 2 * col:2 * col + 2] = table[:, 0:2]
        self._f[:, 2 * col:2 * col + 2] = table[:, 2:4]
        self._freq[col] = key / 1000.0
        self._qkey[col] = key
        self._phase[col] = 1.0
        self._advance[col] = advance
        self._cur[col] = 0.0
        self._tgt[col] = 0.0
        self._ids[key] = col
        self._ids_version += 1
        return col

    def _drop_silent(self) -> None:
        """Free oscillators that have faded out, keeping the active ones contiguous (the last live
        one moves into each hole). Scalar loops over preallocated arrays: no allocation."""
        k = self._k
        if not k:
            return
        live = self._live[:k]
        np.not_equal(self._cur[:k], 0.0, out=self._nz[:k])
        np.any(self._nz[:k], axis=1, out=live)
        np.not_equal(self._tgt[:k], 0.0, out=self._nz[:k])
        np.logical_or(live, np.any(self._nz[:k], axis=1, out=self._live2[:k]), out=live)
        if np.count_nonzero(live) == k:
            return
        ids = self._ids
        self._ids_version += 1
        hole, last = 0, k - 1
        while True:
            while last >= 0 and not live[last]:  # dead ones at the end just leave
                del ids[int(self._qkey[last])]
                last -= 1
            while hole < last and live[hole]:
                hole += 1
            if hole >= last:
                break
            del ids[int(self._qkey[hole])]   # hole is dead, last is live: move last into hole
            for arr in (self._freq, self._qkey, self._phase, self._advance, self._cur, self._tgt, self._dly):
                arr[hole] = arr[last]
            self._e[:, 2 * hole:2 * hole + 2] = self._e[:, 2 * last:2 * last + 2]
            self._f[:, 2 * hole:2 * hole + 2] = self._f[:, 2 * last:2 * last + 2]
            ids[int(self._qkey[hole])] = hole
            live[hole] = True
            last -= 1
        self._k = last + 1

    # --- volume and fades ----------------------------------------------------------------------
    def set_output_gain(self, gain: float, ramp_ms: float = 50.0) -> None:
        """Glide the output gain (linear, 0..16, applied after voices and earcons, before the
        limiter) to ``gain`` over ``ramp_ms``: volume steps, fades to silence and back. The
        limiter's ceiling still caps whatever the gain (:class:`~sonify.audio.fader.Fader`)."""
        self._fader.set(gain, ramp_ms)

    @property
    def output_gain(self) -> float:
        return self._fader.gain

    # --- events -----------------------------------------------------------------------------------
    def play_event(self, event: Event) -> None:
        """Start the event's earcon at the next rendered sample (positioned by data['azimuth_deg'])."""
        self._playing.append([self.earcon(event), 0])

    def set_earcon_waveform(self, name: str, index: object, mono: np.ndarray) -> None:
        """Sound events ``name`` whose ``data['index']`` is ``index`` as ``mono`` (peak 1, at this
        engine's sample rate) instead of the built-in earcon: a spoken or recorded preset prompt."""
        self._earcon_bank.set_waveform(name, index, mono)

    def play_earcon(self, wave: np.ndarray) -> None:
        """Start a waveform made by :meth:`earcon` at the next rendered sample, leaving the voices
        alone. Allocation-free: safe in an audio callback."""
        self._playing.append([wave, 0])

    def earcon(self, event: Event) -> np.ndarray:
        """The (m, 2) float32 stereo waveform of an event's earcon (cached; allocates on first use,
        so call it outside the audio callback)."""
        return self._earcon_bank.stereo(event)

    # --- rendering --------------------------------------------------------------------------------
    def render(self, n: int, out: np.ndarray | None = None) -> np.ndarray:
        """Render the next ``n`` (≤ block) stereo samples into ``out`` (float32, C-contiguous
        (n, 2)) or, by default, into an internal buffer that the next call reuses."""
        if not 0 < n <= self.block:
            raise ParameterError(f"render: n = {n} is not allowed: must be 1..{self.block}")
        if out is None:
            out = self._out if n == self.block else self._out[:n]
        k = self._k
        if k and self._delayed and self._ramp_left > 0:
            self._synth_delayed(n, k, out)
        elif k:
            self._synth(n, k, out)
        else:
            out.fill(0.0)
            r = self._ramp_left
            self._ramp_left = r - n if r > n else 0.0
        if self._playing:
            self._mix_earcons(n, out)
        fader = self._fader
        if fader.gain != 1.0 or fader.step != 0.0:
            fader.process(out)
        self._limit(out)
        return out

    # the block's views and state step (sonify.audio.blockstep; shared with ChunkedEngine)
    _views = block_views
    _gain_step = gain_step
    _advance_phases = advance_phases

    def _synth(self, n: int, k: int, out: np.ndarray) -> None:
        """Rows 2j, 2j+1 of the weights W_x = Im, Re of phasor_j · x_j (per channel, x = cur, the
        ramp's slope, tgt), so that E[:, :2k] @ W_cur = Σ_j Im(cur_j · phasor_j · exp(iω_j n)) =
        Σ_j |cur_j|·sin(ω_j n + φ_j + arg cur_j), and likewise the slope against F (E scaled by
        n + 1) and the target. Every product is np.dot of contiguous operands into a contiguous
        buffer (BLAS directly: matmul's gufunc loop and np.dot of a strided slice both allocate)."""
        r = self._ramp_left
        m = (n if r >= n else r) if r > 0 else 0
        v = self._view_cache.get((k, n, m))
        if v is None:
            v = self._views(k, n, m)
        self._gain_step(v, r, n, m)
        dot = np.dot
        w_c, w_s, w_t, e_k, f_k, yc, ys, yt, yc_m, ys_m, yc_mn, yt_mn, yc_n = v[16:29]
        dot(e_k, w_c, out=yc)
        if r > 0:
            dot(f_k, w_s, out=ys)
            np.add(yc_m, ys_m, out=yc_m)
            if m < n:
                dot(e_k, w_t, out=yt)
                np.copyto(yc_mn, yt_mn)
        np.copyto(out, yc_n)
        self._advance_phases(n, k, v[29])

    def _synth_delayed(self, n: int, k: int, out: np.ndarray) -> None:
        """A block during an ``itd_ild`` glide (:func:`sonify.audio.glide.synth_delayed`)."""
        synth_delayed(self, n, k, out)

    def _mix_earcons(self, n: int, out: np.ndarray) -> None:
        done = False
        for item in self._playing:
            wave, pos = item
            m = min(n, len(wave) - pos)
            out[:m] += wave[pos:pos + m]
            item[1] = pos + m
            done = done or item[1] >= len(wave)
        if done:  # in place: the list object is kept (no allocation in the callback)
            self._playing[:] = [item for item in self._playing if item[1] < len(item[0])]

    @property
    def active_oscillators(self) -> int:
        return self._k

    def _count_dropped(self, dropped: int) -> None:
        """Note one apply that left ``dropped`` pitches unsounded for want of an oscillator
        (``max_oscillators`` reached). Integer counters only: safe in an audio callback."""
        self.dropped_applies += 1
        self.dropped_pitches += dropped
        if dropped > self.dropped_max:
            self.dropped_max = dropped

    def oscillator_limit(self) -> dict[str, int]:
        """What ``max_oscillators`` cost so far: applies (frames) over the limit, pitches left
        unsounded summed over them, and the most in one apply (a pitch pools every voice of it).
        Not reset by :meth:`reset`: a session's totals."""
        return {"max_oscillators": self.params.max_oscillators, "frames_over_limit": self.dropped_applies,
                "dropped_pitches": self.dropped_pitches, "dropped_max": self.dropped_max}

    @property
    def limited_blocks(self) -> int:
        """Blocks the limiter reduced the gain of (settable: a caller counts from 0 per take)."""
        return self.limiter.limited_blocks

    @limited_blocks.setter
    def limited_blocks(self, value: int) -> None:
        self.limiter.limited_blocks = int(value)


#: arrays this large (bytes) are zero pages from the kernel (:func:`zeros_lazy`)
LAZY_ZERO_BYTES = 1 << 20


def zeros_lazy(shape: tuple[int, ...], dtype, order: str = "C") -> np.ndarray:
    """``np.zeros(shape, dtype, order=order)``, but for a large array an anonymous memory map:
    its pages are the kernel's zero pages until first written, so an engine's tables (``E``,
    ``F``: 6.5 MB each at 3200-sample blocks; the binaural glide's scratch, 20 MB) cost only the
    columns its oscillators use. ``np.zeros`` of the same size came from the heap after numpy
    had freed such blocks, and was cleared in full: 3-4 ms per engine, which a stimulus batch (an
    engine per trial) paid on every trial. Same contents (zeros), same layout."""
    dtype = np.dtype(dtype)
    n = int(np.prod(shape)) * dtype.itemsize
    if n < LAZY_ZERO_BYTES:
        return np.zeros(shape, dtype=dtype, order=order)
    return np.frombuffer(mmap.mmap(-1, n), dtype=dtype).reshape(shape, order=order)


def oscillator_limits(engines) -> dict[str, int]:
    """:meth:`AudioEngine.oscillator_limit` over several engines (a session's presets): frames
    over the limit and dropped pitches summed, the most in one apply, the smallest limit."""
    per = [e.oscillator_limit() for e in engines]
    return {"max_oscillators": min((d["max_oscillators"] for d in per), default=0),
            "frames_over_limit": sum(d["frames_over_limit"] for d in per),
            "dropped_pitches": sum(d["dropped_pitches"] for d in per),
            "dropped_max": max((d["dropped_max"] for d in per), default=0)}
