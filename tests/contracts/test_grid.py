import numpy as np
import pytest

from sonify.errors import InputError, ParameterError
from sonify.grid import DepthGrid, cell_angles_deg, load_grids, save_grids


def make(rows=3, cols=4, **kw):
    d = np.full((rows, cols), np.inf, np.float32)
    d[1, 2] = 2.0
    d[0, 0] = np.nan
    return DepthGrid(distance=d, confidence=np.ones((rows, cols)), hfov_deg=60, vfov_deg=45, **kw)


def test_three_kinds_of_cell():
    g = make()
    assert g.obstacle[1, 2] and not g.free[1, 2]
    assert g.unknown[0, 0] and not g.free[0, 0] and not g.obstacle[0, 0]  # unknown is never free
    assert g.free.sum() == 10


def test_arrays_are_read_only_copies():
    d = np.full((2, 2), 3.0, np.float32)
    g = DepthGrid(d, np.ones((2, 2)), 60, 45)
    d[0, 0] = 1.0
    assert g.distance[0, 0] == 3.0
    with pytest.raises(ValueError):
        g.distance[0, 0] = 1.0


@pytest.mark.parametrize("n, fov", [(16, 60.0), (15, 45.0), (1, 90.0), (7, 120.0)])
def test_cell_angles_are_symmetric_and_inside_fov(n, fov):
    a = cell_angles_deg(n, fov)
    assert np.allclose(a, -a[::-1])
    assert np.all(np.diff(a) > 0) or n == 1
    assert np.all(np.abs(a) < fov / 2)


def test_azimuth_left_negative_and_elevation_top_positive():
    g = make(rows=5, cols=6)
    assert g.azimuths_deg()[0] < 0 < g.azimuths_deg()[-1]
    assert g.elevations_deg()[0] > 0 > g.elevations_deg()[-1]


@pytest.mark.parametrize("bad, message", [
    (dict(distance=np.ones((3,), np.float32)), "2-D"),
    (dict(distance=np.ones((2, 2), np.int32)), "floating"),
    (dict(distance=-np.ones((2, 2), np.float32)), "> 0"),
    (dict(confidence=np.ones((3, 3))), "shape"),
    (dict(confidence=np.full((2, 2), 2.0)), "0..1"),
    (dict(hfov_deg=0), "hfov_deg"),
    (dict(max_range_m=np.inf), "max_range_m"),
])
def test_bad_grids_are_refused(bad, message):
    kw = dict(distance=np.ones((2, 2), np.float32), confidence=np.ones((2, 2)), hfov_deg=60, vfov_deg=45)
    kw.update(bad)
    with pytest.raises(ParameterError, match=message):
        DepthGrid(**kw)


def test_single_grid_round_trip(tmp_path):
    g = make(t=1.5, max_range_m=7.0, masks={"hole": np.eye(3, 4, dtype=bool)})
    g.save(tmp_path / "g.npz")
    back = DepthGrid.load(tmp_path / "g.npz")
    assert back.same_as(g)
    assert list(tmp_path.iterdir()) == [tmp_path / "g.npz"]  # no temporary left behind


def test_sequence_round_trip(tmp_path):
    grids = [make(t=t) for t in (0.0, 0.1, 0.2)]
    save_grids(tmp_path / "s.npz", grids)
    with np.load(tmp_path / "s.npz") as z:
        assert z["distance"].shape == (3, 3, 4) and z["t"].shape == (3,)
    back = load_grids(tmp_path / "s.npz")
    assert len(back) == 3 and all(a.same_as(b) for a, b in zip(back, grids))
    with pytest.raises(InputError, match="sequence"):
        DepthGrid.load(tmp_path / "s.npz")


def test_corrupt_and_missing_files(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"this is not a zip file")
    with pytest.raises(InputError, match="bad.npz"):
        load_grids(bad)
    with pytest.raises(InputError, match="no such grid file"):
        load_grids(tmp_path / "missing.npz")


def test_wrong_dtype_in_file(tmp_path):
    np.savez(tmp_path / "i.npz", distance=np.ones((2, 2), np.int16), confidence=np.ones((2, 2)),
             hfov_deg=60.0, vfov_deg=45.0)
    with pytest.raises(InputError, match="dtype"):
        load_grids(tmp_path / "i.npz")


def test_sequence_times_must_increase(tmp_path):
    np.savez(tmp_path / "t.npz", distance=np.ones((2, 2, 2), np.float32), confidence=np.ones((2, 2, 2)),
             hfov_deg=60.0, vfov_deg=45.0, t=np.array([1.0, 0.5]))
    with pytest.raises(InputError, match="increase"):
        load_grids(tmp_path / "t.npz")
