"""A grid sequence streamed from its file: the same grids as load_grids, validated once as whole
arrays (never frame by frame), bad files refused before anything plays."""

import numpy as np
import pytest

from sonify.errors import InputError
from sonify.grid import DepthGrid, load_grids, save_grids
from sonify.inputs import grid_stream
from sonify.inputs.grid_stream import GridSequenceFile
from sonify.inputs.timeline import grid_file_timeline


def _grids(n=40, rows=5, cols=6):
    rng = np.random.default_rng(3)
    out = []
    for k in range(n):
        d = rng.uniform(0.5, 9.0, (rows, cols)).astype(np.float32)
        d[0, k % cols] = np.nan
        d[1, (k + 2) % cols] = np.inf
        out.append(DepthGrid(d, rng.uniform(0, 1, (rows, cols)), 60.0, 45.0, t=0.1 * k, max_range_m=9.5,
                             masks={"hole": d > 8.5}, columns={"ground_clear_m": rng.uniform(1, 9, cols)},
                             camera_height_m=1.2 + 0.01 * k, camera_pitch_deg=10.0, camera_roll_deg=0.5))
    return out


def test_the_streamed_grids_are_the_loaded_ones(tmp_path, monkeypatch):
    save_grids(tmp_path / "s.npz", _grids())
    monkeypatch.setattr(grid_stream, "BLOCK_FRAMES", 7)  # blocks that do not divide the frame count
    seq = GridSequenceFile(tmp_path / "s.npz")
    got, want = list(seq.grids()), load_grids(tmp_path / "s.npz")
    assert len(got) == len(want) == seq.frames == 40
    assert all(a.same_as(b) for a, b in zip(got, want))
    assert not got[3].distance.flags.writeable and not got[3].masks["hole"].flags.writeable
    assert list(seq.grids())[5].same_as(want[5])  # each call is a fresh pass


def test_frames_are_not_validated_one_by_one(tmp_path, monkeypatch):
    """Building a sequence's frames calls DepthGrid.__post_init__ zero times (it was once per frame)."""
    save_grids(tmp_path / "s.npz", _grids())
    calls = []
    real = DepthGrid.__post_init__
    monkeypatch.setattr(DepthGrid, "__post_init__", lambda self: (calls.append(1), real(self))[1])
    tl = grid_file_timeline(tmp_path / "s.npz", 15.0, None)
    assert len(list(tl.grids())) == 40 and calls == []


@pytest.mark.parametrize("spoil, message", [
    (lambda a: a["distance"].__setitem__((7, 1, 1), -1.0), "must be > 0 m"),
    (lambda a: a["distance"].__setitem__((39, 0, 0), -np.inf), "must be > 0 m"),
    (lambda a: a["confidence"].__setitem__((20, 2, 2), 1.5), "within 0..1"),
    (lambda a: a["confidence"].__setitem__((20, 2, 2), np.nan), "within 0..1"),
    (lambda a: a["t"].__setitem__(30, a["t"][29]), "increase strictly"),
    (lambda a: a["col_ground_clear_m"].__setitem__((3, 1), 50.0), "ground_clear_m"),
    (lambda a: a["camera_height_m"].__setitem__(4, -1.0), "camera_height_m"),
    (lambda a: a.__setitem__("hfov_deg", np.float64(200.0)), "hfov_deg"),
    (lambda a: a.__setitem__("mask_hole", a["mask_hole"].astype(np.uint8)), "mask 'hole'"),
])
def test_a_bad_sequence_is_refused_as_load_grids_refuses_it(tmp_path, spoil, message):
    save_grids(tmp_path / "s.npz", _grids())
    with np.load(tmp_path / "s.npz") as z:
        arrays = {k: z[k].copy() for k in z.files}
    spoil(arrays)
    np.savez_compressed(tmp_path / "bad.npz", **arrays)
    with pytest.raises(InputError, match=message):
        load_grids(tmp_path / "bad.npz")
    with pytest.raises(InputError, match=message):
        GridSequenceFile(tmp_path / "bad.npz")
