"""Wrong stereo pairs are refused, not turned into a plausible grid.

Two mistakes a new user makes give output that looks fine and is not: the same image given as
left and right (every disparity 0: an all-free, silent grid), and the two cameras swapped (every
true disparity negative: the matcher, searching d >= 0, finds only noise and far texture).

- :func:`check_distinct`: the two (resized, grey) views may not be the same picture: a mean
  absolute difference under ``SAME_GREY`` grey levels is refused. Costs one subtraction a frame.
- :func:`check_orientation`: the views are matched once more, mirrored (both flipped left to
  right, which keeps a correct pair a correct pair of the mirrored scene but swaps its roles):
  when the mirrored matching finds ``SWAP_RATIO`` times the valid pixels of the matching as
  given (over the middle half of the width), the views are swapped. Measured: Middlebury
  Motorcycle 94 % as given / 20 % mirrored, swapped 19 % / 93 %; the synthetic street 83 % / 46 %,
  swapped 44 % / 90 %. It doubles one frame's matching, so the front end runs it on the first
  frame of a stream (and again until a frame passes).

Both raise :class:`sonify.errors.InputError` (one line, exit 2 offline; live: the frame is skipped
with one warning, and the walker hears the sensor-lost cue rather than a silent "all clear").
"""

from __future__ import annotations

import cv2
import numpy as np

from sonify.errors import InputError

#: mean absolute grey-level difference below which two views are the same picture
SAME_GREY = 0.5
#: mirrored matching this many times better than as given: the views are swapped
SWAP_RATIO = 1.5
#: ... and it must find at least this fraction of valid pixels
SWAP_MIN_VALID = 0.3


def check_distinct(gl: np.ndarray, gr: np.ndarray, what: str) -> None:
    """Refuse two views that are the same picture (one line naming ``what``)."""
    # mean |left − right| in grey levels: cv2.norm's exact integer L1 sum (one pass, ~20x faster
    # than numpy's int16 copies at 640x480) over the pixel count; the same value as the numpy mean
    diff = cv2.norm(gl, gr, cv2.NORM_L1) / max(gl.size, 1) if gl.shape == gr.shape and gl.dtype == gr.dtype \
        else float(np.mean(np.abs(gl.astype(np.int16) - gr.astype(np.int16))))
    if diff < SAME_GREY:
        raise InputError(f"{what}: the left and right images are the same picture (mean difference {diff:.2f} grey "
                         "levels): a stereo pair needs the views of the two cameras")


def check_orientation(matcher, ml: np.ndarray, mr: np.ndarray, raw: np.ndarray, what: str) -> None:
    """Refuse swapped views: ``raw`` is the matcher's output for (ml, mr) as given (negative =
    invalid, OpenCV's convention); the mirrored pair is matched here."""
    w = raw.shape[1]
    mid = slice(w // 4, 3 * w // 4)
    given = float(np.mean(raw[:, mid] >= 0))
    mirrored = matcher.compute(np.ascontiguousarray(ml[:, ::-1]), np.ascontiguousarray(mr[:, ::-1]))
    flipped = float(np.mean(mirrored[:, ::-1][:, mid] >= 0))
    if flipped >= SWAP_MIN_VALID and flipped >= SWAP_RATIO * given:
        raise InputError(f"{what}: the left and right images look swapped (matched the other way round {flipped:.0%} "
                         f"of pixels agree, as given {given:.0%}): give the left camera's image as the left one")
