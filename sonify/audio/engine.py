"""The AudioEngine: Cues in, stereo float32 blocks out; the same engine live and offline.

How it is fast and click-free
-----------------------------
Voices are pooled by frequency: every partial of every voice at the same frequency (quantised to
1 mHz) shares one oscillator, so the cost grows with the number of *distinct pitches* (15 for the
Visual System ladder), not with the number of sounding cells. An oscillator's output over a block
is ``Im(E[n, k] · p_k)`` with ``E`` a precomputed block of complex exponentials per pitch and
``p_k`` its phasor, carried across blocks (phase continuity). Per-channel gains come from the pan
law; when new Cues arrive every oscillator's gains ramp linearly to their new targets over
``ramp_ms``, so one block is two small matrix products: ``Im(E @ (p·g))`` and, during a ramp,
``Im(E @ (p·Δg))`` scaled by the ramp. A voice that moves to a new pitch fades out of its old
oscillator and into the new one over the same ramp.

Levels: a voice's ``gain`` is a linear factor on the reference level, ``master_gain_db`` dBFS
(peak of a 0 dB sine panned hard to one side). The default reference (−12 dBFS) leaves 6 dB of
headroom under the default limiter ceiling (−6 dBFS), so a single voice never touches the
limiter and the encoder's level law holds exactly; many voices adding up are caught by the
limiter. The limiter is a linked-stereo peak limiter with instant attack and a release in dB per
second (computed with a cumulative minimum, vectorised), followed by a hard clip at the ceiling:
no sample ever exceeds the ceiling.

Steady state renders into preallocated buffers (no per-block array allocation). New Cues go in
two steps: :meth:`AudioEngine.prepare` does everything that allocates (pan gains, pooling by pitch,
a new pitch's exponential-table columns, cached, and earcon waveforms) and may run on another
thread; :meth:`AudioEngine.apply` only copies the result into preallocated arrays, so the live
audio callback can take it. ``set_cues(c)`` is ``apply(prepare(c))``.

At a few dozen microseconds a block, Python and NumPy call overhead costs more than the arithmetic,
so the hot paths count calls: ``apply`` remembers which oscillators the last keys mapped to and
skips looking for silent oscillators when none can be; the synth keeps its array views per
(oscillators, block, ramp) and gets every weight of a block from one multiply; the limiter finds
chunk peaks by pairwise halving and builds the gain ramps as one small matrix product. Each of
these gives the same samples, bit for bit, as the plain computation (tests/sonify/test_synth.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sonify.audio.binaural import itd_ild_gains
from sonify.cues import Cues, Event
from sonify.errors import ParameterError
from sonify.params import param

#: Samples over which the limiter holds its gain (see AudioEngine._limit).
LIMIT_CHUNK = 32
_CHUNKS = tuple(2 ** i for i in range(LIMIT_CHUNK.bit_length()))
#: The clip ufunc itself: np.clip's Python wrapper costs more than the clip of a block.
_clip = getattr(getattr(np, "_core", None), "umath", None)
_clip = getattr(_clip, "clip", np.clip)
SAMPLE_RATES = (16000, 22050, 32000, 44100, 48000, 96000)

#: Partials of each timbre: (harmonic number, amplitude), normalised to the power of a sine.
_TIMBRE_PARTIALS = {
    "sine": ((1, 1.0),),
    "harmonic": tuple((h, 1.0 / h) for h in range(1, 7)),
    "square": tuple((h, 1.0 / h) for h in range(1, 12, 2)),
    "triangle": tuple((h, (-1.0) ** k / h ** 2) for k, h in enumerate(range(1, 12, 2))),
}
TIMBRES = tuple(_TIMBRE_PARTIALS)


def _normalised(partials):
    norm = math.sqrt(sum(a * a for _, a in partials))
    return tuple((h, a / norm) for h, a in partials)


_TIMBRE_PARTIALS = {k: _normalised(v) for k, v in _TIMBRE_PARTIALS.items()}


@dataclass(frozen=True)
class AudioParams:
    """The ``[audio]`` table of a preset."""

    sample_rate: int = param(48000, choices=SAMPLE_RATES, doc="Hz")
    master_gain_db: float = param(-12.0, min=-80, max=0, doc="dBFS peak of a 0 dB voice panned hard to one side")
    ceiling_dbfs: float = param(-6.0, min=-60, max=0, doc="limiter ceiling, dBFS peak; nothing louder ever leaves")
    limiter_release_db_s: float = param(24.0, gt=0, max=1000, doc="limiter recovery speed, dB per second")
    pan_law: str = param("equal_power", choices=("equal_power", "linear", "itd_ild"),
                         doc="itd_ild = binaural: Woodworth delay + head-shadow level (sonify.audio.binaural)")
    pan_span_deg: float = param(45.0, gt=0, max=180, doc="azimuth that pans hard left/right")
    ramp_ms: float = param(20.0, min=1, max=1000, doc="gain glide when new cues arrive (no clicks)")
    earcon_gain_db: float = param(0.0, min=-60, max=12, doc="earcon level re the reference level")
    max_oscillators: int = param(256, min=16, max=8192, doc="distinct pitches sounding at once")


def pan_gains(params: AudioParams, azimuth_deg: np.ndarray, freq_hz: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Left and right gains for each azimuth (negative = left) under the pan law.

    Equal power and linear: azimuths at or beyond ±``pan_span_deg`` are hard left/right;
    equal power L = cos θ, R = sin θ with θ = (x + 1)·π/4, linear L = (1 − x)/2, R = (1 + x)/2,
    x in −1..1 (real gains). ``itd_ild``: complex gains from :mod:`sonify.audio.binaural` at the
    physical azimuth, which need ``freq_hz`` (a delay is a frequency-dependent phase).
    """
    if params.pan_law == "itd_ild":
        if freq_hz is None:
            raise ParameterError("pan law itd_ild needs the tone frequencies")
        return itd_ild_gains(azimuth_deg, freq_hz)
    x = np.clip(np.asarray(azimuth_deg, dtype=np.float64) / params.pan_span_deg, -1.0, 1.0)
    if params.pan_law == "linear":
        return (1.0 - x) / 2.0, (1.0 + x) / 2.0
    theta = (x + 1.0) * (math.pi / 4.0)
    return np.cos(theta), np.sin(theta)


def _tone(sr: int, parts: list[tuple[float, float, float]], gap_s: float = 0.0) -> np.ndarray:
    """Concatenated tones (freq_start_hz, freq_end_hz, dur_s) with 5 ms raised-cosine edges."""
    out = []
    for f0, f1, dur in parts:
        n = max(1, int(round(dur * sr)))
        f = np.linspace(f0, f1, n)
        phase = 2 * np.pi * np.cumsum(f) / sr
        x = np.sin(phase)
        edge = min(n // 2, int(0.005 * sr))
        if edge > 0:
            ramp = 0.5 - 0.5 * np.cos(np.linspace(0, np.pi, edge))
            x[:edge] *= ramp
            x[-edge:] *= ramp[::-1]
        out.append(x)
        out.append(np.zeros(int(round(gap_s * sr))))
    return np.concatenate(out)


def earcon_waveform(event: Event, sr: int) -> np.ndarray:
    """The mono waveform (peak 1) an event sounds as. Distinct rhythm *and* pitch per kind."""
    name = event.name
    if name == "no_depth":
        return _tone(sr, [(330, 330, 0.12)] * 2, gap_s=0.08)
    if name == "no_free_path":
        return _tone(sr, [(1000, 1000, 0.06)] * 3, gap_s=0.05)
    if name == "head_height":
        return _tone(sr, [(800, 1600, 0.15)])
    if name == "hole":
        return _tone(sr, [(440, 220, 0.2)])
    if name == "sensor_lost":
        return _tone(sr, [(660, 660, 0.1), (440, 440, 0.15)], gap_s=0.03)
    if name == "sensor_resumed":
        return _tone(sr, [(440, 440, 0.1), (660, 660, 0.1)], gap_s=0.03)
    if name == "heartbeat":  # the quiet preset's sign of life: one short soft tick
        return 0.5 * _tone(sr, [(1500, 1500, 0.012)])
    if name == "preset":
        count = int(event.data.get("index", 1)) if str(event.data.get("index", "1")).isdigit() else 1
        return _tone(sr, [(880, 880, 0.08)] * max(1, min(count, 16)), gap_s=0.12)
    return _tone(sr, [(600, 600, 0.1)])


class Prepared(NamedTuple):  # immutable like a frozen dataclass, and built in a fraction of its time
    """New Cues made ready for :meth:`AudioEngine.apply`: per distinct pitch (quantised to 1 mHz)
    its key, complex (left, right) target gain and exponential-table columns; earcon waveforms.
    ``all_sound``: every pitch has a non-zero gain (then, once applied, no oscillator is silent and
    the next :meth:`AudioEngine.apply` need not look for ones to free)."""

    keys: list
    gains: np.ndarray
    columns: list
    waves: list
    all_sound: bool = False


class AudioEngine:
    """A block renderer of Cues. ``set_cues`` at frame boundaries, ``render(n)`` per block.

    ``block`` is the largest block ``render`` accepts (live: the device block size; offline: any).
    Deterministic: the same calls give the same samples, bit for bit.
    """

    def __init__(self, params: AudioParams | None = None, block: int = 4096) -> None:
        self.params = p = params or AudioParams()
        if block < 1:
            raise ParameterError(f"AudioEngine block must be >= 1 sample, got {block}")
        self.sr = p.sample_rate
        self.block = int(block)
        kmax = p.max_oscillators
        self._n = np.arange(self.block + 1, dtype=np.float64)
        # E: for oscillator j, column 2j = cos(ωj·n) and column 2j+1 = sin(ωj·n), n = 0..block.
        # Active oscillators are 0..K-1, so the active part is the contiguous E[:, :2K].
        # Fortran order: a column is contiguous and BLAS reads E 5-6x faster (measured here).
        self._e = np.zeros((self.block + 1, 2 * kmax), dtype=np.float32, order="F")
        # F = E scaled by (n + 1): a linear gain ramp over the block is one more product with F.
        self._f = np.zeros((self.block + 1, 2 * kmax), dtype=np.float32, order="F")
        self._freq = np.zeros(kmax)
        self._qkey = np.zeros(kmax, dtype=np.int64)
        self._phase = np.ones(kmax, dtype=np.complex128)
        self._advance = np.ones(kmax, dtype=np.complex128)  # exp(iω·block) per oscillator
        # Per-channel gains at the start of the next block and their targets. Complex: a binaural
        # delay is a per-frequency phase (sonify.audio.binaural); the other pan laws keep them real.
        # They live side by side with the ramp's slope in one (kmax, 6) array, [cur | slope | tgt],
        # so one multiply by the phasors gives every weight a block needs (see _synth).
        self._gst = np.zeros((kmax, 6), dtype=np.complex128)
        self._cur = self._gst[:, 0:2]
        self._delta = self._gst[:, 2:4]
        self._tgt = self._gst[:, 4:6]
        self._ids: dict[int, int] = {}   # quantised frequency (mHz) -> oscillator
        self._ids_version = 0            # bumped whenever _ids changes
        # apply's memo: the keys it last mapped to oscillators cols[:m], under _ids_version
        self._applied = (None, -1, 0, False)
        self._all_live = False           # every oscillator got a non-zero target at the last apply
        self._k = 0
        self._ramp_left = 0
        self._ramp_len = max(1, int(round(p.ramp_ms * 1e-3 * self.sr)))
        self._ref = 10.0 ** (p.master_gain_db / 20.0)
        self._ceiling = 10.0 ** (p.ceiling_dbfs / 20.0)
        beta = 10.0 ** (p.limiter_release_db_s / 20.0 / self.sr)  # release factor per sample
        steps = np.arange(self.block + 1, dtype=np.float64)
        self._release_tables = {c: ((beta ** (c * steps)).astype(np.float32), (beta ** (-c * steps)).astype(np.float32))
                                for c in _CHUNKS}
        self._lim_gain = 1.0  # limiter gain after the last sample
        self._gain2 = np.zeros((self.block, 2), dtype=np.float32)
        # per chunk size c: [[ramp (i + 1)/c, each twice (left, right)], [ones]]: see _limit
        self._chunk_ramp = {c: np.stack([np.repeat(np.arange(1, c + 1, dtype=np.float32) / c, 2),
                                         np.ones(2 * c, dtype=np.float32)]) for c in _CHUNKS}
        self._lim_tmp = np.zeros(self.block, dtype=np.float32)
        self._lim_steps = np.zeros((self.block + 1, 2), dtype=np.float32)
        self._lim_cache: dict[int, tuple] = {}  # block size -> the limiter's views (_limit_views)
        # Preallocated work buffers: the steady state allocates no sample-sized arrays.
        self._w = np.zeros((2 * kmax, 6), dtype=np.float32)
        self._y = np.zeros((self.block, 2), dtype=np.float32)
        self._out = np.zeros((self.block, 2), dtype=np.float32)
        self._env = np.zeros(self.block, dtype=np.float32)
        self._mag = np.zeros((self.block, 2), dtype=np.float32)
        self._mag_flat = self._mag.reshape(-1)
        self._absbuf = np.zeros(kmax)
        self._step = np.zeros((kmax, 2), dtype=np.complex128)
        self._pg = np.zeros((kmax, 6), dtype=np.complex128)
        self._cols = np.zeros(kmax, dtype=np.intp)
        self._live = np.zeros(kmax, dtype=bool)
        self._live2 = np.zeros(kmax, dtype=bool)
        self._nz = np.zeros((kmax, 2), dtype=bool)
        self._row = np.zeros(kmax, dtype=np.complex128)
        self._view_cache: dict[tuple, tuple] = {}  # (k, n, m) -> the block's views (_views)
        self._col_cache: dict[int, tuple[np.ndarray, complex]] = {}  # prepare side only
        self._last_columns: tuple[list | None, list] = (None, [])     # prepare side only
        self._layouts: dict[int, tuple] = {}  # prepare side only: per-layout pan and pitch tables
        self._out_gain = 1.0          # output (volume/fade) gain now, and where it is going
        self._out_target = 1.0
        self._out_step = 0.0          # change per sample while gliding
        self._out_ramp = np.arange(1, self.block + 1, dtype=np.float32)
        self._out_env = np.zeros(self.block, dtype=np.float32)
        self._earcons: list[list] = []  # [waveform (m, 2) float32, position]
        self._earcon_cache: dict[tuple, np.ndarray] = {}
        self._custom_earcons: dict[tuple[str, str], np.ndarray] = {}
        self.limited_blocks = 0

    # --- cues -------------------------------------------------------------------------------------
    def set_cues(self, cues: Cues) -> None:
        """New targets for every oscillator (gliding over ``ramp_ms``) and earcons for its events."""
        self.apply(self.prepare(cues))

    def prepare(self, cues: Cues) -> "Prepared":
        """Everything about new Cues that allocates: pan gains, pooling voices by pitch, the
        exponential-table columns of their oscillators (cached per pitch), earcon waveforms.

        Reads only the parameters and this side's caches, never the rendering state, so it may run
        on another thread than :meth:`apply` and :meth:`render` (live: the pipeline thread). One
        thread at a time calls ``prepare``."""
        p = self.params
        bank = cues.bank
        if len(bank) and bank.layout is not None and p.pan_law != "itd_ild":
            keys, gains = self._pool_layout(bank)
            keys, columns = self._columns_of(keys)
            return Prepared(keys, gains, columns, [self.earcon(ev) for ev in cues.events], all_sound=True)
        qs, ls, rs = [], [], []
        if len(bank):
            per_partial = p.pan_law == "itd_ild"
            if not per_partial:
                gl, gr = pan_gains(p, bank.azimuth_deg)
            amp = bank.gain * self._ref
            if isinstance(bank.timbre, str):
                groups = [(bank.timbre, slice(None))]
            else:
                names = np.array(bank.timbre)
                groups = [(t, names == t) for t in sorted(set(bank.timbre))]
            for timbre, sel in groups:
                if timbre not in _TIMBRE_PARTIALS:
                    raise ParameterError(f"unknown timbre {timbre!r}; allowed: {', '.join(TIMBRES)}")
                f0, a0, az0 = bank.freq_hz[sel], amp[sel], bank.azimuth_deg[sel]
                if not per_partial:
                    l0, r0 = gl[sel], gr[sel]
                for h, a in _TIMBRE_PARTIALS[timbre]:
                    f = f0 * h if h != 1 else f0
                    if per_partial:
                        l0, r0 = pan_gains(p, az0, f)
                    ok = f < 0.45 * self.sr
                    w = a0 * a
                    qs.append(np.rint(f[ok] * 1000.0).astype(np.int64))
                    ls.append(np.asarray(w * l0)[ok])
                    rs.append(np.asarray(w * r0)[ok])
        if qs:
            q = np.concatenate(qs)
            keys, inv = np.unique(q, return_inverse=True)
            gains = np.zeros((len(keys), 2), dtype=np.complex128)
            for ch, parts in ((0, ls), (1, rs)):
                w = np.concatenate(parts).astype(np.complex128)
                gains[:, ch] = np.bincount(inv, weights=w.real, minlength=len(keys))
                gains[:, ch] += 1j * np.bincount(inv, weights=w.imag, minlength=len(keys))
        else:
            keys, gains = np.zeros(0, dtype=np.int64), np.zeros((0, 2), dtype=np.complex128)
        key_list, columns = self._columns_of(keys.tolist())
        waves = [self.earcon(ev) for ev in cues.events]
        return Prepared(key_list, gains, columns, waves, all_sound=bool(np.all(np.any(gains != 0, axis=1))))

    def _pool_layout(self, bank) -> tuple[list, np.ndarray]:
        """Voices drawn from a fixed layout (one per cell): the pan gains and every cell's partial
        pitches are worked out once per layout; per frame only the sounding cells' gains are
        pooled by pitch (a few vector operations instead of a sort per frame)."""
        entry = self._layouts.get(id(bank.layout))
        if entry is None or entry[0] is not bank.layout:
            entry = self._layout_entry(bank.layout)
        _, keys, glr, partials = entry
        idx = bank.index
        # (left, right) weight of every sounding cell; the pitch of partial p of cell i, channel c,
        # is bin 2·key + c, so one bincount pools both channels (each bin sums in cell order, as
        # two per-channel bincounts would).
        w = glr.take(idx, axis=0)  # take: several times faster than fancy indexing here
        w *= (bank.gain * self._ref)[:, None]
        n = len(keys)
        pooled = None
        for cell_bin, ok, a in partials:
            sel = cell_bin.take(idx, axis=0)
            wa = w if a == 1.0 else w * a
            if ok is not None:
                keep = ok.take(idx)
                sel, wa = sel[keep], wa[keep]
            pooled_p = np.bincount(sel.reshape(-1), weights=wa.reshape(-1), minlength=2 * n)
            pooled = pooled_p if pooled is None else pooled + pooled_p
        pooled = pooled.reshape(n, 2)
        both = pooled.view(np.complex128).reshape(n)  # left + i·right: non-zero iff either is
        if np.count_nonzero(both) == n:
            return keys.tolist(), pooled.astype(np.complex128)
        on = both.nonzero()[0]  # (flatnonzero and fancy indexing cost several times more here)
        return keys.take(on).tolist(), pooled.take(on, axis=0).astype(np.complex128)

    def _layout_entry(self, layout) -> tuple:
        if len(self._layouts) >= 8:
            self._layouts.clear()
        gl, gr = pan_gains(self.params, layout.azimuth_deg)
        per_partial = []
        for h, a in _TIMBRE_PARTIALS[layout.timbre]:
            f = layout.freq_hz * h
            ok = f < 0.45 * self.sr
            per_partial.append((np.rint(f * 1000.0).astype(np.int64), None if ok.all() else ok, a))
        keys, inv = np.unique(np.concatenate([q for q, _, _ in per_partial]), return_inverse=True)
        n_cells = len(layout.freq_hz)
        bins = 2 * inv.reshape(len(per_partial), n_cells, 1) + np.arange(2)  # (partial, cell, channel)
        partials = [(bins[i], ok, a) for i, (_, ok, a) in enumerate(per_partial)]
        entry = (layout, keys, np.stack([gl, gr], axis=1), partials)
        self._layouts[id(layout)] = entry
        return entry

    def _columns_of(self, keys: list) -> tuple[list, list]:
        """(keys, their columns). Frames mostly repeat the last frame's pitches: then the last
        lists are handed out again (neither is ever modified), which also lets apply's memo match."""
        last_keys, last_columns = self._last_columns
        if keys == last_keys:
            return last_keys, last_columns
        columns = [self._columns(k) for k in keys]
        self._last_columns = (keys, columns)
        return keys, columns

    def _columns(self, key: int) -> tuple[np.ndarray, complex]:
        """(block + 1, 4) float32 [cos, sin, (n+1)·cos, (n+1)·sin] of pitch ``key`` (mHz) and its
        per-block phase advance; cached, so a pitch costs its trigonometry once."""
        hit = self._col_cache.get(key)
        if hit is None:
            if len(self._col_cache) >= 4 * self.params.max_oscillators:
                self._col_cache.clear()
            w = 2 * math.pi * (key / 1000.0) / self.sr
            cols = np.empty((self.block + 1, 4), dtype=np.float32)
            cols[:, 0] = np.cos(w * self._n)
            cols[:, 1] = np.sin(w * self._n)
            np.multiply(cols[:, 0:2], self._n[:, None] + 1.0, out=cols[:, 2:4], casting="unsafe")
            hit = (cols, complex(math.cos(w * self.block), math.sin(w * self.block)))
            self._col_cache[key] = hit
        return hit

    def apply(self, prepared: "Prepared", ramp_samples: int | None = None) -> None:
        """Make ``prepared`` the new targets (gliding over ``ramp_ms``, or ``ramp_samples``) and
        start its earcons. Copies into preallocated arrays only: safe in an audio callback."""
        if not self._all_live:
            self._drop_silent()
        tgt = self._tgt
        keys = prepared.keys
        last_keys, version, m, in_order = self._applied
        if version == self._ids_version and keys == last_keys and m == self._k:
            # the memo holds (cols[:m] still maps keys) and every oscillator gets a new target
            if in_order:  # oscillator i plays keys[i]
                tgt[:m] = prepared.gains
            else:
                tgt[self._cols[:m]] = prepared.gains
        else:
            tgt[: self._k] = 0.0
            if version != self._ids_version or keys != last_keys:
                m = self._map_keys(prepared)
            if m:
                tgt[self._cols[:m]] = prepared.gains[:m]
        self._all_live = prepared.all_sound and m == self._k
        self._ramp_left = self._ramp_len if ramp_samples is None else max(1, int(ramp_samples))
        for wave in prepared.waves:
            self._earcons.append([wave, 0])

    def _map_keys(self, prepared: "Prepared") -> int:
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
                    for j in range(i + 1, len(prepared.keys)):
                        col = ids.get(prepared.keys[j])
                        if col is not None:
                            self._tgt[col] = prepared.gains[j]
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
        self._earcons.clear()
        self._lim_gain = 1.0
        self._out_gain = self._out_target
        self._out_step = 0.0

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
            for arr in (self._freq, self._qkey, self._phase, self._advance, self._cur, self._tgt):
                arr[hole] = arr[last]
            self._e[:, 2 * hole:2 * hole + 2] = self._e[:, 2 * last:2 * last + 2]
            self._f[:, 2 * hole:2 * hole + 2] = self._f[:, 2 * last:2 * last + 2]
            ids[int(self._qkey[hole])] = hole
            live[hole] = True
            last -= 1
        self._k = last + 1

    # --- volume and fades ----------------------------------------------------------------------
    def set_output_gain(self, gain: float, ramp_ms: float = 50.0) -> None:
        """Glide the output gain (linear, applied after voices and earcons, before the limiter)
        to ``gain`` over ``ramp_ms``: volume steps, fades to silence and back. The limiter's
        ceiling still caps whatever the gain."""
        if not (math.isfinite(gain) and 0.0 <= gain <= 16.0):
            raise ParameterError(f"output gain {gain!r} is not allowed: must be within 0..16")
        samples = max(1.0, ramp_ms * 1e-3 * self.sr)
        self._out_target = float(gain)
        self._out_step = (self._out_target - self._out_gain) / samples

    @property
    def output_gain(self) -> float:
        return self._out_gain

    def _apply_output_gain(self, n: int, out: np.ndarray) -> None:
        g0, step, target = self._out_gain, self._out_step, self._out_target
        if step == 0.0:
            if g0 != 1.0:
                out *= g0
            return
        env = np.multiply(self._out_ramp[:n], step, out=self._out_env[:n])
        env += g0
        np.clip(env, min(g0, target), max(g0, target), out=env)
        out[:, 0] *= env
        out[:, 1] *= env
        self._out_gain = float(env[-1])
        if self._out_gain == target:
            self._out_step = 0.0

    # --- events -----------------------------------------------------------------------------------
    def play_event(self, event: Event) -> None:
        """Start the event's earcon at the next rendered sample (positioned by data['azimuth_deg'])."""
        self._earcons.append([self.earcon(event), 0])

    def set_earcon_waveform(self, name: str, index: object, mono: np.ndarray) -> None:
        """Sound events ``name`` whose ``data['index']`` is ``index`` as ``mono`` (peak 1, at this
        engine's sample rate) instead of the built-in earcon: a spoken or recorded preset prompt."""
        mono = np.asarray(mono, dtype=np.float64).reshape(-1)
        peak = float(np.max(np.abs(mono))) if mono.size else 0.0
        if not (mono.size and np.all(np.isfinite(mono)) and peak > 0):
            raise ParameterError(f"earcon for {name!r} {index!r}: the waveform is empty, silent or not finite")
        self._custom_earcons[(name, str(index))] = mono / peak
        self._earcon_cache = {k: v for k, v in self._earcon_cache.items() if k[:2] != (name, str(index))}

    def play_earcon(self, wave: np.ndarray) -> None:
        """Start a waveform made by :meth:`earcon` at the next rendered sample, leaving the voices
        alone. Allocation-free: safe in an audio callback."""
        self._earcons.append([wave, 0])

    def earcon(self, event: Event) -> np.ndarray:
        """The (m, 2) float32 stereo waveform of an event's earcon (cached; allocates on first use,
        so call it outside the audio callback)."""
        az = event.data.get("azimuth_deg", 0.0)
        az = float(az) if isinstance(az, (int, float)) and math.isfinite(az) else 0.0
        key = (event.name, str(event.data.get("index", "")), round(az, 1))
        wave = self._earcon_cache.get(key)
        if wave is None:
            mono = self._custom_earcons.get(key[:2])
            if mono is None:
                mono = earcon_waveform(event, self.sr)
            mono = mono * (self._ref * 10.0 ** (self.params.earcon_gain_db / 20.0))
            gl, gr = pan_gains(self.params, np.array([az]), np.array([1000.0]))
            wave = np.stack([mono * abs(gl[0]), mono * abs(gr[0])], axis=1).astype(np.float32)
            self._earcon_cache[key] = wave
        return wave

    # --- rendering --------------------------------------------------------------------------------
    def render(self, n: int, out: np.ndarray | None = None) -> np.ndarray:
        """Render the next ``n`` (≤ block) stereo samples into ``out`` (float32, C-contiguous
        (n, 2)) or, by default, into an internal buffer that the next call reuses."""
        if not 0 < n <= self.block:
            raise ParameterError(f"render: n = {n} is not allowed: must be 1..{self.block}")
        if out is None:
            out = self._out[:n]
        k = self._k
        if k:
            self._synth(n, k, out)
        else:
            out.fill(0.0)
            self._ramp_left = max(0, self._ramp_left - n)
        if self._earcons:
            self._mix_earcons(n, out)
        if self._out_gain != 1.0 or self._out_step != 0.0:
            self._apply_output_gain(n, out)
        self._limit(n, out)
        return out

    def _views(self, k: int, n: int, m: int) -> tuple:
        """The slices of the state arrays a block of ``n`` samples with ``k`` oscillators and a
        ramp over its first ``m`` samples works on; kept while (k, n, m) stay the same, so the
        steady state does not rebuild two dozen views per block."""
        v = self._view_cache.get((k, n, m))
        if v is not None:
            return v
        pg = self._pg[:k]
        w = self._w[: 2 * k]
        e, f = self._e, self._f
        v = (None, self._phase[:k, None], self._gst[:k], pg, w[0::2], pg.imag, w[1::2], pg.real,
             self._cur[:k], self._tgt[:k], self._delta[:k], self._step[:k],
             e[:m, : 2 * k], f[:m, : 2 * k], e[m:n, : 2 * k], e[:n, : 2 * k], self._y[:m, :2],
             w[:, 0:2], w[:, 2:4], w[:, 4:6], self._phase[:k], self._advance[:k], self._absbuf[:k])
        if len(self._view_cache) >= 16:
            self._view_cache.clear()
        self._view_cache[(k, n, m)] = v
        return v

    def _synth(self, n: int, k: int, out: np.ndarray) -> None:
        """Rows 2j, 2j+1 of the weights W = Im, Re of phasor_j · [cur | slope | tgt]_j (per
        channel), so that E[:, :2k] @ W[:, 0:2] = Σ_j Im(cur_j · phasor_j · exp(iω_j n)) =
        Σ_j |cur_j|·sin(ω_j n + φ_j + arg cur_j), and likewise columns 2:4 (the ramp's slope,
        against F) and 4:6 (the target)."""
        r = self._ramp_left
        m = min(n, r) if r > 0 else 0
        (_, phase_col, gst, pg, w_im, pg_im, w_re, pg_re, cur, tgt, slope, step,
         e_ramp, f_ramp, e_hold, e_all, y, w_cur, w_slope, w_tgt, ph, advance, absbuf) = self._views(k, n, m)
        matmul, copyto = np.matmul, np.copyto
        if r > 0:  # gains glide from cur by `slope` per sample: g(i) = cur + slope·(i + 1), i < r
            np.subtract(tgt, cur, out=slope)
            slope *= 1.0 / r
            np.multiply(phase_col, gst, out=pg)
            copyto(w_im, pg_im, casting="unsafe")
            copyto(w_re, pg_re, casting="unsafe")
            ramp_out = out[:m]
            matmul(e_ramp, w_cur, out=ramp_out)
            matmul(f_ramp, w_slope, out=y)
            ramp_out += y
            if m == r:
                cur[:] = tgt
                self._ramp_left = 0
                if m < n:  # the rest of the block holds the target
                    matmul(e_hold, w_tgt, out=out[m:n])
            else:
                cur += np.multiply(slope, n, out=step)
                self._ramp_left = r - n
        else:
            np.multiply(phase_col, gst, out=pg)
            copyto(w_im, pg_im, casting="unsafe")
            copyto(w_re, pg_re, casting="unsafe")
            matmul(e_all, w_cur, out=out)
        if n == self.block:
            ph *= advance
        else:  # a partial block (offline frame ends): the advance is row n of E
            row = self._row[:k]
            row.real = self._e[n, 0: 2 * k:2]
            row.imag = self._e[n, 1: 2 * k:2]
            ph *= row
        np.divide(ph, np.abs(ph, out=absbuf), out=ph)

    def _mix_earcons(self, n: int, out: np.ndarray) -> None:
        done = False
        for item in self._earcons:
            wave, pos = item
            m = min(n, len(wave) - pos)
            out[:m] += wave[pos:pos + m]
            item[1] = pos + m
            done = done or item[1] >= len(wave)
        if done:  # in place: the list object is kept (no allocation in the callback)
            self._earcons[:] = [item for item in self._earcons if item[1] < len(item[0])]

    def _limit(self, n: int, out: np.ndarray) -> None:
        """Linked-stereo peak limiter: instant attack, release at ``limiter_release_db_s``.

        The gain is held over chunks of ``LIMIT_CHUNK`` samples (0.67 ms at 48 kHz; release steps
        of 0.02 dB, inaudible; 64-sample chunks put measurable sidebands on a limited tone):
        chunk j gets g(j) = min(carry·B^(j+1), min over i <= j of
        r(i)·B^(j-i)), r(i) the gain that puts chunk i's peak exactly at the ceiling (<= 1) and
        B > 1 the per-chunk release factor. As B^j · cummin(r(i)·B^-i) it is a handful of vector
        operations per block. A final clip makes the ceiling exact."""
        ceiling = self._ceiling
        v = self._lim_cache.get(n)
        if v is None:
            v = self._limit_views(n)
        (_, mag, halving, env, down, up, up1, env_a, env_b, steps, h, h_inner, d, ramp, g, g_chunks) = v
        np.abs(out, out=mag)
        if self._lim_gain >= 1.0 and float(mag.max()) <= ceiling:
            return  # nothing to do: the common case for a single voice
        self.limited_blocks += 1
        # Chunk peaks by halving: the max of adjacent pairs, log2(2c) times, ping-ponging between
        # two buffers (chunks are aligned powers of two, so pairs never straddle two chunks).
        # Exact, and several times faster than a reduction over rows of 2c samples.
        mx = np.maximum
        for even, odd, into in halving:
            mx(even, odd, out=into)
        mx(env, ceiling, out=env)  # r = min(ceiling / peak, 1) in two operations
        np.divide(ceiling, env, out=env)
        env *= down
        gain = self._lim_gain
        carry = gain * up1  # up1 is the table's own scalar: the same arithmetic as min(env[0], gain·up[1])
        if env[0] > carry:
            env[0] = carry
        np.minimum.accumulate(env, out=env)
        env *= up
        np.minimum(env, 1.0, out=env)
        # Smooth the held gains into ramps: chunk j glides from h(j-1) to h(j), h(j) =
        # min(g(j), g(j+1)), so every sample of chunk j has a gain <= g(j) (no overshoot) and the
        # gain never steps; only a drop at the very first chunk of a block can reach the clip.
        # Row j of `steps` is [h(j) - h(j-1), h(j-1)] (h(-1) = the carried gain), so the gains of
        # the block, for both channels side by side, are one small product steps @ [ramp; 1]:
        # gain(j, i) = (h(j) - h(j-1))·(i + 1)/c + h(j-1), i < c (far cheaper than broadcasting).
        h[0] = gain
        np.minimum(env_a, env_b, out=h_inner)
        last = env[-1]
        h[-1] = last
        self._lim_gain = float(last)
        np.subtract(h[1:], h[:-1], out=d)
        np.matmul(steps, ramp, out=g_chunks)
        out *= g
        _clip(out, -ceiling, ceiling, out=out)

    def _limit_views(self, n: int) -> tuple:
        """The limiter's slices for blocks of ``n`` samples (kept while n stays the same)."""
        c = math.gcd(n, LIMIT_CHUNK)  # the largest power-of-two chunk that tiles this block
        nc = n // c
        halving, bufs, size = [], (self._mag_flat, self._lim_tmp), 2 * n
        while size > nc:
            src, dst = bufs[len(halving) % 2], bufs[(len(halving) + 1) % 2]
            half = size >> 1
            halving.append((src[0:size:2], src[1:size:2], dst[:half]))
            size = half
        env = bufs[len(halving) % 2][:nc]
        up, down = self._release_tables[c]
        steps = self._lim_steps[: nc + 1]
        h = steps[:, 1]
        v = (n, self._mag[:n], tuple(halving), env, down[:nc], up[:nc], up[1], env[:-1], env[1:],
             steps[:nc], h, h[1:nc], steps[:nc, 0], self._chunk_ramp[c], self._gain2[:n],
             self._gain2[:n].reshape(nc, 2 * c))
        if len(self._lim_cache) >= 8:
            self._lim_cache.clear()
        self._lim_cache[n] = v
        return v

    @property
    def active_oscillators(self) -> int:
        return self._k
