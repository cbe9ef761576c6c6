"""Budgets: sizes taken from an input (its header, its scene table, the preset) are checked here
before anything is allocated, so an input that asks for terabytes is one line, exit 2, not an
out-of-memory kill after some outputs were half made.

Each limit is far above any real use and far below what the machine would need to die: the
numbers and what they cost are in the constants' comments (and docs/reliability.md). Imports
only :mod:`sonify.errors` (numpy lazily, for reading an .npz header).
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib

from sonify.errors import InputError, ParameterError

#: Longest render or recording, s: 24 h (as --duration); 24 h of float stereo at 48 kHz is 33 GB
#: in memory, and a streamed render takes about 90 s of CPU per hour.
MAX_DURATION_S = 24 * 3600.0
#: Cells of one grid: 256 x 256. The engine holds a voice per sounding cell; the preset allows 64 x 64.
MAX_GRID_CELLS = 256 * 256
#: Values of a whole grid file (frames x cells, per array): 2^27, 1 GiB of float64 distances.
MAX_GRID_VALUES = 2 ** 27
#: Pixels of a snapshot picture: 60 M (180 MB as 8-bit BGR; a 2000 x 2000 grid would need 23 GB).
MAX_PICTURE_PIXELS = 60_000_000
#: Objects in one scene: labels are int16 (sky -1, ground 0, hole -2, objects 1..N), and each
#: object costs one pass over the rays; 4096 is a crowded street many times over.
MAX_SCENE_OBJECTS = 4096
#: Supersampled rays of one scene frame (rows x cols x supersample^2): 2^21, about 370 MB of ray
#: state (~176 bytes a ray measured: 32 x 32 supersampling of 256 x 256 took 11.8 GB).
MAX_RAYS_PER_FRAME = 2 ** 21
#: Longest WAV prompt of a remote map, s, at the engine's rate after resampling: 10 minutes
#: (a prompt says a preset's name in a second or two; an 80 kB WAV declared at 1 Hz would have
#: resampled to 23.9 GB). Checked from the WAV header before it is decoded or resampled.
MAX_PROMPT_S = 600.0
#: Samples (frames x channels) a WAV prompt may decode to before it is mixed to mono: 2^25,
#: 256 MiB of float64.
MAX_PROMPT_SAMPLES = 2 ** 25
#: Inner corners of a calibration chessboard, per side: 3 (OpenCV's minimum) to 64.
PATTERN_SIDE = (3, 64)

#: Pixel layout of :func:`sonify.render.picture.draw_snapshots` (cell size, per-band caption and
#: margins, fixed title and legend, the widths beside the two grid-wide panels: row labels, gaps,
#: distance scale and up to 32 duty bars) and its default number of snapshot bands in a render.
_CELL, _BAND_EXTRA, _FIXED_H, _FIXED_W, _BANDS = 24, 150, 120, 1100, 4
_MIN_BODY = 140


def check_duration(seconds: float, what: str = "the duration") -> float:
    if not (math.isfinite(seconds) and 0 < seconds <= MAX_DURATION_S):
        raise ParameterError(f"{what} is {seconds:g} s: more than the 24 h limit (or not > 0); "
                             "render a part with --duration")
    return seconds


def check_grid_cells(shape: tuple[int, int], what: str = "the grid") -> None:
    rows, cols = int(shape[0]), int(shape[1])
    if rows * cols > MAX_GRID_CELLS:
        raise ParameterError(f"{what} is {rows}x{cols} = {rows * cols} cells: more than the {MAX_GRID_CELLS} "
                             "(256x256) limit")


def picture_pixels(shape: tuple[int, int], bands: int = _BANDS) -> int:
    """Pixels of a snapshot picture of ``bands`` grids of ``shape`` (rows, cols)."""
    rows, cols = int(shape[0]), int(shape[1])
    return (bands * (max(rows * _CELL, _MIN_BODY) + _BAND_EXTRA) + _FIXED_H) * (2 * cols * _CELL + _FIXED_W)


def check_picture(shape: tuple[int, int], bands: int = _BANDS) -> None:
    px = picture_pixels(shape, bands)
    if px > MAX_PICTURE_PIXELS:
        raise ParameterError(f"a picture of {shape[0]}x{shape[1]} grids would be {px / 1e6:.0f} M pixels: more "
                             f"than the {MAX_PICTURE_PIXELS / 1e6:.0f} M limit; leave out --png")


def check_scene_objects(n: int, where: str = "the scene") -> None:
    if n > MAX_SCENE_OBJECTS:
        raise InputError(f"{where} has {n} objects: more than the {MAX_SCENE_OBJECTS} limit")


def check_rays(rows: int, cols: int, supersample: int) -> None:
    rays = int(rows) * int(cols) * int(supersample) ** 2
    if rays > MAX_RAYS_PER_FRAME:
        raise ParameterError(f"grid {rows}x{cols} with grid.supersample = {supersample} casts {rays} rays a frame: "
                             f"more than the {MAX_RAYS_PER_FRAME} limit; lower grid.supersample")


def check_pattern(cols: int, rows: int) -> None:
    lo, hi = PATTERN_SIDE
    if not (lo <= cols <= hi and lo <= rows <= hi):
        raise ParameterError(f"--pattern {cols}x{rows} is not allowed: each side must be {lo} to {hi} inner corners")


def check_grid_file(path: str | os.PathLike) -> None:
    """From the header of the .npz's ``distance`` array alone (nothing decompressed): one grid or
    a sequence within :data:`MAX_GRID_CELLS` per frame and :data:`MAX_GRID_VALUES` in all.
    Unreadable files are left to the loader (which names what is wrong)."""
    import numpy as np

    from sonify.reading import open_regular

    try:
        with open_regular(path, "grid file") as raw, zipfile.ZipFile(raw) as z, z.open("distance.npy") as f:
            version = np.lib.format.read_magic(f)
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape = read(f)[0]
    except zlib.error as e:  # a damaged deflate stream
        raise InputError(f"{path}: not a readable .npz grid file (damaged: {e})") from None
    except Exception:  # unreadable, or not an npz at all: the loader names what is wrong
        return
    if len(shape) in (2, 3):
        check_grid_cells(shape[-2:], f"{path}: a grid")
        if math.prod(shape) > MAX_GRID_VALUES:
            raise InputError(f"{path}: {shape[0]} grids of {shape[1]}x{shape[2]} are {math.prod(shape)} values: "
                             f"more than the {MAX_GRID_VALUES} limit")


def check_prompt(path, frames: int, channels: int, rate: float, sr: int) -> None:
    """A WAV prompt's size from its header (``frames`` at ``rate`` Hz, ``channels``) against
    :data:`MAX_PROMPT_SAMPLES` decoded and :data:`MAX_PROMPT_S` seconds once resampled to the
    engine's ``sr`` Hz, before anything is decoded or resampled."""
    if not (rate >= 1 and math.isfinite(rate)):
        raise InputError(f"{path}: the WAV prompt declares {rate:g} Hz; a prompt needs a rate of at least 1 Hz")
    if frames * channels > MAX_PROMPT_SAMPLES:
        raise InputError(f"{path}: the WAV prompt holds {frames} frames x {channels} channels: more than the "
                         f"{MAX_PROMPT_SAMPLES} samples a prompt may hold")
    seconds = frames / rate
    if seconds > MAX_PROMPT_S:
        raise InputError(f"{path}: the WAV prompt lasts {seconds:g} s at its declared {rate:g} Hz "
                         f"({math.ceil(frames * sr / rate)} samples at {sr} Hz): more than the "
                         f"{MAX_PROMPT_S:g} s a prompt may last")


def check_grid_sequence(frames: int, shape: tuple[int, int], what: str = "the grid sequence") -> None:
    """A grid sequence ``sonify grid`` would hold and write (``frames`` grids of ``shape``) within
    :data:`MAX_GRID_VALUES` values per array, as a grid file read back must be (checked from the
    duration and frame rate before the first frame is made)."""
    total = int(frames) * int(shape[0]) * int(shape[1])
    if total > MAX_GRID_VALUES:
        raise ParameterError(f"{what} would be {frames} grids of {shape[0]}x{shape[1]} = {total} values: more "
                             f"than the {MAX_GRID_VALUES} limit of a grid file; use a lower --fps or a shorter "
                             "--duration")


def check_input_file(spec: str) -> None:
    """INPUT's own budget from its header: a grid file's frames and cells (nothing decompressed)."""
    if spec.lower().endswith(".npz") and os.path.isfile(spec):
        check_grid_file(spec)


def check_timeline(timeline, resolved, png: bool = False) -> None:
    """Refuse (one line) a render whose size taken from the input would exhaust memory, before
    any allocation: the duration (24 h, as --duration), the grid and picture sizes. ``timeline``:
    a :class:`sonify.inputs.timeline.Timeline`, ``resolved`` a :class:`sonify.pipeline.Resolved`
    (read by attribute only, so this module stays a leaf of theirs)."""
    check_duration(timeline.duration_s, "the input's duration")
    shape = (resolved.grid.rows, resolved.grid.cols)
    if timeline.frames:
        shape = timeline.frames[0].shape
    check_grid_cells(shape, "the grid")
    if timeline.scene is not None:
        check_scene_objects(len(timeline.scene.objects), f"scene {timeline.identity.get('path', '')}".strip())
        check_rays(resolved.grid.rows, resolved.grid.cols, resolved.grid.supersample)
    if png:
        check_picture(shape)
