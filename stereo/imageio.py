"""Decoding an image file with OpenCV, safely: the one place stereo inputs, calibration views
and depth frames are decoded.

The file must be a regular file (a FIFO is refused at once, never waited on); a PNG whose header
claims more than 100 M pixels is refused before the decoder allocates it; OpenCV's own refusals
(its pixel limit, a damaged stream), which it raises as ``cv2.error``, become one
:class:`sonify.errors.InputError` line naming the file.
"""

from __future__ import annotations

import os

import cv2
import numpy as np

from sonify.errors import InputError
from sonify.files import read_image_bytes


def decode_image(path: str | os.PathLike, flags: int, what: str = "image file") -> np.ndarray | None:
    """``cv2.imdecode`` of a regular image file (a FIFO is refused, not waited on), its PNG header
    checked against the 100 M pixel limit first; None when OpenCV cannot decode it. A decoder
    refusal (OpenCV's own pixel limit, a damaged stream) is a one-line InputError naming the file."""
    data = np.frombuffer(read_image_bytes(path, what), dtype=np.uint8)
    if not data.size:
        return None
    try:
        return cv2.imdecode(data, flags)
    except cv2.error:  # its text is a source location and an assertion: not for a screen reader
        raise InputError(f"{path}: not an image OpenCV can read (its decoder refused it: too large or damaged)") from None
