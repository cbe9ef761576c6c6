"""The tonal encoder's per-frame steps for a chunk of frames at once (its ``encode_many``): the voice
cap (:func:`sonify.encoders.tonal.cap_by_object`) and the loudness per object
(:func:`sonify.encoders._voices.per_object_gains`) over the sounding voices of F frames.

Exactness: each frame's voices keep their order (frames one after another, ascending layout index
within one), every object is keyed by (frame, label) so that no sum, minimum or sort mixes two
frames, and every operation is the per-frame one on the same values (sums of integer counts are
exact, weighted sums run per bin in input order, stable sorts keep the per-frame tie order), so
each frame's result is the per-frame function's, bit for bit (tests/encoders/test_encode_many.py).

Private to the encoders package; imports only numpy.
"""

from __future__ import annotations

import numpy as np


def _firsts(counts: np.ndarray) -> np.ndarray:
    """Where each group of ``counts`` (consecutive) starts."""
    return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)


def cap_many(frame: np.ndarray, amp: np.ndarray, depth: np.ndarray, lab: np.ndarray, cap: int,
             frames: int) -> np.ndarray:
    """:func:`sonify.encoders.tonal.cap_by_object` for the voices of many frames: per voice its
    ``frame`` (ascending), its law amplitude ``amp``, its depth (m) and its object label ``lab``
    (>= 0, per frame). Returns which voices to keep (bool), each frame capped at ``cap``."""
    width = int(lab.max(initial=0)) + 1
    key = frame * width + lab
    per_label = np.bincount(key, minlength=frames * width)
    objs = np.flatnonzero(per_label)                      # per frame, labels ascending
    inv = (np.cumsum(per_label > 0) - 1)[key]
    size = per_label[objs]
    ofr = objs // width                                   # each object's frame
    near = np.full(objs.size, np.inf)
    np.minimum.at(near, inv, depth)
    order = np.lexsort((-size, near, ofr))                # per frame: nearest, then larger, then label
    first = _firsts(np.bincount(ofr, minlength=frames))
    order = order[np.arange(order.size) - first[ofr[order]] < cap]
    of = ofr[order]
    chosen = np.zeros(objs.size, bool)
    chosen[order] = True
    total = np.bincount(of, weights=size[order], minlength=frames)   # integer sums: exact
    share = size[order] / total[of] * cap
    quota = np.zeros(objs.size, np.int64)
    quota[order] = np.maximum(1, np.floor(share)).astype(np.int64)
    spare = cap - np.bincount(of, weights=quota[order], minlength=frames).astype(np.int64)
    # the per-frame loop: by falling remainder (stable), each object still short of its size takes
    # one more voice while spare ones last
    by = np.lexsort((-(share - np.floor(share)), of))
    cand, cf = order[by], of[by]
    short = quota[cand] < size[cand]
    shorts = np.cumsum(short) - short                     # eligible ones before, over all frames
    before = shorts - shorts[_firsts(np.bincount(cf, minlength=frames))[cf]] if cand.size else shorts
    quota[cand[short & (before < spare[cf])]] += 1
    quota = np.minimum(quota, size)
    rank = np.empty(lab.size, np.int64)
    by = np.lexsort((-amp, inv))                          # per object, loudest (nearest) first
    starts = _firsts(np.bincount(inv, minlength=objs.size))
    rank[by] = np.arange(lab.size) - starts[inv[by]]
    return chosen[inv] & (rank < quota[inv])


def object_gains_many(frame: np.ndarray, lab: np.ndarray, nobj: np.ndarray, pitch: np.ndarray, npitch: int,
                      amp: np.ndarray, distance: np.ndarray, law_amp: np.ndarray) -> np.ndarray:
    """:func:`sonify.encoders._voices.per_object_gains` (with ``law_amp``) for the voices of many
    frames: per voice its ``frame`` (ascending) and object label ``lab`` (0..``nobj[frame]``)."""
    first = _firsts(nobj + 1)
    g = first[frame] + lab                                # (frame, label) -> one object index
    n = int(first[-1] + nobj[-1] + 1) if nobj.size else 0
    s = np.bincount(g * npitch + pitch, weights=amp, minlength=n * npitch)
    power = (s * s).reshape(n, npitch).sum(axis=1)
    nearest = np.full(n, np.inf)
    np.minimum.at(nearest, g, distance)
    target = np.zeros(n)
    at = distance == nearest[g]
    target[g[at]] = law_amp[at]
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(power > 0, target / np.sqrt(power), 0.0)
    return amp * k[g]
