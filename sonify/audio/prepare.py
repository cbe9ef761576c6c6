"""New Cues made ready for the engine: pan gains, voices pooled by pitch, oscillator tables.

Voices are pooled by frequency: every partial of every voice at the same frequency (quantised to
1 mHz) shares one oscillator, so the engine's cost grows with the number of *distinct pitches*
(15 for the Visual System ladder), not with the number of sounding cells. Everything here
allocates, and reads only the parameters and its own caches, never the engine's rendering state:
it may run on another thread than the audio callback (live: the pipeline thread), one thread at a
time. The engine's ``apply`` then only copies a :class:`Prepared` into preallocated arrays.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numpy as np

from sonify.audio.binaural import ear_delays_s
from sonify.audio.pan import BINAURAL_LAWS, PanSettings, pan_gains
from sonify.audio.timbres import TIMBRE_PARTIALS, TIMBRES
from sonify.cues import Cues, Event
from sonify.errors import ParameterError


class Prepared(NamedTuple):  # immutable like a frozen dataclass, and built in a fraction of its time
    """New Cues made ready for :meth:`AudioEngine.apply`: per distinct pitch (quantised to 1 mHz)
    its key, complex (left, right) target gain and exponential-table columns; earcon waveforms.
    ``all_sound``: every pitch has a non-zero gain (then, once applied, no oscillator is silent and
    the next :meth:`AudioEngine.apply` need not look for ones to free). ``delays``: pan law
    ``itd_ild`` only, per pitch the (left, right) delay in samples of its gain glides: the
    Woodworth delay of its voices (their amplitude-weighted mean when voices at different azimuths
    share the pitch), else None."""

    keys: list
    gains: np.ndarray
    columns: list
    waves: list
    all_sound: bool = False
    delays: np.ndarray | None = None


class Preparer:
    """Turns Cues into :class:`Prepared` for an engine of ``sample_rate`` Hz and ``block`` samples.

    ``ref``: the linear peak of a 0 dB voice panned hard to one side; ``max_oscillators``: the
    engine's capacity (the column cache keeps up to four times as many pitches); ``earcon``: the
    stereo waveform of an event (:meth:`EarconBank.stereo`).
    """

    def __init__(self, pan: PanSettings, sample_rate: int, block: int, ref: float, max_oscillators: int,
                 earcon: Callable[[Event], np.ndarray]) -> None:
        self.pan = pan
        self.sr = int(sample_rate)
        self.block = int(block)
        self._ref = ref
        self._max_columns = 4 * int(max_oscillators)
        self._earcon = earcon
        self._n = np.arange(self.block + 1, dtype=np.float64)
        self._col_cache: dict[int, tuple[np.ndarray, complex]] = {}
        self._last_columns: tuple[list | None, list] = (None, [])
        self._layouts: dict[int, tuple] = {}  # per-layout pan and pitch tables
        self._ahead: dict[int, tuple] = {}  # per bank (id): (bank, keys, gains) pooled by pool_ahead

    def prepare(self, cues: Cues) -> Prepared:
        """Pan gains, pooling voices by pitch, the exponential-table columns of their oscillators
        (cached per pitch), earcon waveforms."""
        p = self.pan
        bank = cues.bank
        if len(bank) and bank.layout is not None and p.pan_law not in BINAURAL_LAWS:
            hit = self._ahead.pop(id(bank), None) if self._ahead else None
            keys, gains = hit[1:] if hit is not None and hit[0] is bank else self._pool_layout(bank)
            keys, columns = self._columns_of(keys)
            return Prepared(keys, gains, columns, [self._earcon(ev) for ev in cues.events], all_sound=True)
        qs, ls, rs, ws, azs = [], [], [], [], []
        delayed = p.pan_law == "itd_ild"
        if len(bank):
            per_partial = p.pan_law in BINAURAL_LAWS
            if not per_partial:
                gl, gr = pan_gains(p, bank.azimuth_deg)
            amp = bank.gain * self._ref
            if isinstance(bank.timbre, str):
                groups = [(bank.timbre, slice(None))]
            else:
                names = np.array(bank.timbre)
                groups = [(t, names == t) for t in sorted(set(bank.timbre))]
            for timbre, sel in groups:
                if timbre not in TIMBRE_PARTIALS:
                    raise ParameterError(f"unknown timbre {timbre!r}; allowed: {', '.join(TIMBRES)}")
                f0, a0, az0 = bank.freq_hz[sel], amp[sel], bank.azimuth_deg[sel]
                if not per_partial:
                    l0, r0 = gl[sel], gr[sel]
                for h, a in TIMBRE_PARTIALS[timbre]:
                    f = f0 * h if h != 1 else f0
                    if per_partial:
                        l0, r0 = pan_gains(p, az0, f)
                    ok = f < 0.45 * self.sr
                    w = a0 * a
                    qs.append(np.rint(f[ok] * 1000.0).astype(np.int64))
                    ls.append(np.asarray(w * l0)[ok])
                    rs.append(np.asarray(w * r0)[ok])
                    if delayed:
                        ws.append(np.broadcast_to(np.abs(w), f.shape)[ok])
                        azs.append(np.broadcast_to(az0, f.shape)[ok])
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
        delays = None
        if delayed:
            delays = np.zeros((len(keys), 2))
            if qs:
                delays = self._delays(np.concatenate(azs), np.concatenate(ws), inv, len(keys))
        key_list, columns = self._columns_of(keys.tolist())
        waves = [self._earcon(ev) for ev in cues.events]
        return Prepared(key_list, gains, columns, waves, all_sound=bool(np.all(np.any(gains != 0, axis=1))),
                        delays=delays)

    def _delays(self, az: np.ndarray, w: np.ndarray, inv: np.ndarray, n: int) -> np.ndarray:
        """(n, 2): per pooled pitch, the mean (left, right) Woodworth delay of the partials pooled
        into it (azimuths ``az``, weighted by their amplitudes ``w``), in samples (fractional)."""
        total = np.bincount(inv, weights=w, minlength=n)
        out = np.zeros((n, 2))
        for ch, d in enumerate(ear_delays_s(az)):
            s = np.bincount(inv, weights=w * d, minlength=n)
            out[:, ch] = np.divide(s, total, out=np.zeros(n), where=total > 0) * self.sr
        return out

    def _pool_layout(self, bank) -> tuple[list, np.ndarray]:
        """Voices drawn from a fixed layout (one per cell): the pan gains and every cell's partial
        pitches are worked out once per layout; per frame only the sounding cells' gains are
        pooled by pitch (a few vector operations instead of a sort per frame)."""
        entry = self._layout_entry(bank.layout)
        keys = entry[1]
        n = len(keys)
        pooled = self._pooled(entry, bank.index, bank.gain, None, 2 * n).reshape(n, 2)
        both = pooled.view(np.complex128).reshape(n)  # left + i·right: non-zero iff either is
        if np.count_nonzero(both) == n:
            return keys.tolist(), pooled.astype(np.complex128)
        on = both.nonzero()[0]  # (flatnonzero and fancy indexing cost several times more here)
        return keys.take(on).tolist(), pooled.take(on, axis=0).astype(np.complex128)

    def pool_ahead(self, cues: list) -> None:
        """Pool the layout voices of a chunk of Cues now, for their :meth:`prepare` to take (an
        offline walk encodes a chunk of frames ahead): one bincount per partial over the frames of
        one layout, each frame's pitches in bins of their own (``frame·2n + bin``), so every bin
        sums the same weights in the same order as :meth:`_pool_layout` of that frame alone, and
        gives its keys and gains bit for bit. What an earlier call pooled and no prepare took is
        dropped. Not for the live path (one thread calls ``prepare``; this keeps a chunk of work)."""
        self._ahead.clear()
        if self.pan.pan_law in BINAURAL_LAWS:
            return
        banks = [c.bank for c in cues]
        banks = [b for b in banks if len(b) and b.layout is not None]
        i = 0
        while i < len(banks):
            j = i + 1
            while j < len(banks) and banks[j].layout is banks[i].layout:
                j += 1
            if j - i > 1:
                self._pool_run(banks[i:j])
            i = j

    def _pool_run(self, banks: list) -> None:
        """:meth:`_pool_layout` of each of ``banks`` (one layout), kept in ``_ahead``."""
        entry = self._layout_entry(banks[0].layout)
        keys = entry[1]
        nf, n = len(banks), len(keys)
        frame = np.repeat(np.arange(nf) * (2 * n), [len(b) for b in banks])[:, None]
        pooled = self._pooled(entry, np.concatenate([b.index for b in banks]),
                              np.concatenate([b.gain for b in banks]), frame, 2 * n * nf).reshape(nf * n, 2)
        on = (pooled.view(np.complex128).reshape(nf * n) != 0).nonzero()[0]  # left + i·right: non-zero iff either is
        gains = pooled.take(on, axis=0).astype(np.complex128)    # each frame's rows: a view of its slice
        keys_on = keys.take(on % n).tolist()
        bounds = np.searchsorted(on, np.arange(nf + 1) * n).tolist()
        for f, b in enumerate(banks):
            lo, hi = bounds[f], bounds[f + 1]
            self._ahead[id(b)] = (b, keys_on[lo:hi], gains[lo:hi])

    def _pooled(self, entry: tuple, idx: np.ndarray, gain: np.ndarray, offset: np.ndarray | None,
                bins: int) -> np.ndarray:
        """The voices ``idx`` (layout indices) at ``gain`` pooled into ``bins`` float64 bins: the
        (left, right) weight of every sounding cell; the pitch of partial p of cell i, channel c,
        is bin 2·key + c (+ ``offset``, per voice: a chunk's frames in bins of their own), so one
        bincount pools both channels (each bin sums in voice order, as two per-channel bincounts
        would)."""
        _, _, glr, partials = entry
        w = glr.take(idx, axis=0)  # take: several times faster than fancy indexing here
        w *= (gain * self._ref)[:, None]
        pooled = None
        for cell_bin, ok, a in partials:
            sel = cell_bin.take(idx, axis=0)
            if offset is not None:
                sel += offset
            wa = w if a == 1.0 else w * a
            if ok is not None:
                keep = ok.take(idx)
                sel, wa = sel[keep], wa[keep]
            pooled_p = np.bincount(sel.reshape(-1), weights=wa.reshape(-1), minlength=bins)
            pooled = pooled_p if pooled is None else pooled + pooled_p
        return pooled

    def _layout_entry(self, layout) -> tuple:
        """The layout's pan and pitch tables (cached per layout)."""
        entry = self._layouts.get(id(layout))
        if entry is not None and entry[0] is layout:
            return entry
        if len(self._layouts) >= 8:
            self._layouts.clear()
        gl, gr = pan_gains(self.pan, layout.azimuth_deg)
        per_partial = []
        for h, a in TIMBRE_PARTIALS[layout.timbre]:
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
            if len(self._col_cache) >= self._max_columns:
                self._col_cache.clear()
            w = 2 * math.pi * (key / 1000.0) / self.sr
            cols = np.empty((self.block + 1, 4), dtype=np.float32)
            cols[:, 0] = np.cos(w * self._n)
            cols[:, 1] = np.sin(w * self._n)
            np.multiply(cols[:, 0:2], self._n[:, None] + 1.0, out=cols[:, 2:4], casting="unsafe")
            hit = (cols, complex(math.cos(w * self.block), math.sin(w * self.block)))
            self._col_cache[key] = hit
        return hit
