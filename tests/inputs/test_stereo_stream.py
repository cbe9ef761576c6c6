"""A stereo input renders as a stream: its times are known before the front end runs, and the
front end runs frame by frame as the render pulls the grids, so no list of grids is held."""

import gc
import inspect
import shutil
import weakref
from pathlib import Path

import numpy as np
import pytest

from sonify.grid import DepthGrid
from sonify.inputs.open import open_input
from sonify.pipeline import resolve
from sonify.preset import load_preset
from sonify.render.offline import render_offline

STEREO = Path(__file__).resolve().parents[2] / "samples" / "stereo"
CALIB = str(STEREO / "street_calib.json")


def _pairs(tmp_path: Path, n: int, times: list[float] | None = None) -> Path:
    d = tmp_path / "pairs"
    (d / "left").mkdir(parents=True)
    (d / "right").mkdir()
    for i in range(n):
        shutil.copy(STEREO / "street_left.png", d / "left" / f"{i:03d}.png")
        shutil.copy(STEREO / "street_right.png", d / "right" / f"{i:03d}.png")
    if times is not None:
        (d / "timestamps.csv").write_text("stem,t_s\n" + "".join(f"{i:03d},{t}\n" for i, t in enumerate(times)))
    return d


@pytest.fixture(scope="module")
def resolved():
    return resolve(load_preset("visual-system"))


def _counting(timeline, monkeypatch) -> tuple[list[int], list[weakref.ref]]:
    """Count the front end's frames and keep a weak reference to every grid it makes."""
    done: list[int] = [0]
    refs: list[weakref.ref] = []
    cls = type(timeline.frontend)
    real = cls.process

    def process(self, frame):
        grid = real(self, frame)
        done[0] += 1
        refs.append(weakref.ref(grid))
        gc.collect()
        done.append(sum(r() is not None for r in refs))   # grids alive while this frame is made
        return grid

    monkeypatch.setattr(cls, "process", process)
    return done, refs


def test_a_pairs_directory_is_timed_before_the_front_end_runs_and_streamed_when_rendered(tmp_path, resolved,
                                                                                      monkeypatch):
    from sonify.pipeline import ENCODE_CHUNK

    n = ENCODE_CHUNK + 12
    tl = open_input(str(_pairs(tmp_path, n)), resolved, fps=12.0, calib=CALIB)
    done, refs = _counting(tl, monkeypatch)
    assert tl.frames is None and inspect.isgeneratorfunction(tl.grids)
    assert tl.t0 == 0.0 and tl.duration_s == pytest.approx(n / 12.0) and tl.identity["frames"] == n
    assert done[0] == 0                      # nothing processed before rendering starts
    out = render_offline(tl, resolved)
    assert done[0] == n and out.rendered.frames > 0
    alive = done[1:]
    # the render encodes up to ENCODE_CHUNK frames ahead (sonify.pipeline): never the whole list
    assert len(alive) == n and max(alive) <= ENCODE_CHUNK + 3 < n
    gc.collect()
    assert sum(r() is not None for r in refs) <= 2


def test_a_timestamps_gap_and_a_duration_are_timed_from_the_csv(tmp_path, resolved, monkeypatch):
    times = [0.5, 0.6, 0.7, 2.8, 2.9]
    tl = open_input(str(_pairs(tmp_path, 5, times)), resolved, calib=CALIB)
    done, _ = _counting(tl, monkeypatch)
    assert tl.t0 == 0.5 and tl.duration_s == pytest.approx(2.5) and done[0] == 0
    assert [g.t for g in tl.grids()] == times and done[0] == 5
    short = open_input(str(tmp_path / "pairs"), resolved, calib=CALIB, duration_s=2.35)
    assert short.identity["frames"] == 4 and short.duration_s == 2.35
    grids = list(short.grids())
    assert [g.t for g in grids] == times[:4] and all(isinstance(g, DepthGrid) for g in grids)


def test_a_second_pass_starts_afresh(tmp_path, resolved):
    tl = open_input(str(_pairs(tmp_path, 3)), resolved, fps=10.0, calib=CALIB)
    a, b = list(tl.grids()), list(tl.grids())
    assert [g.t for g in a] == [g.t for g in b]
    for x, y in zip(a, b):
        assert np.array_equal(x.distance, y.distance, equal_nan=True)
        assert np.array_equal(x.confidence, y.confidence)
