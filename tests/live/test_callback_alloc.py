"""The whole audio callback of a live session (``LiveSession._callback``: the mixer, the engine,
the handoffs, ``--record``'s tee, the load log, the counters), called by a fake stream block after
block in-process: in steady state a block without a new frame allocates nothing at all
(tracemalloc's peak over each callback, every temporary counted), and one that takes a new frame's
handoff (every sixth block) a few tens of bytes at most (measured 32-80 B): Python float objects
(24 B each: the new ``pos``, the load, the clock reading) that CPython takes from the allocator
when its float free list happens to be empty; no array, and nothing that accumulates (tracemalloc
tracebacks of the retained bytes, 80 frame blocks).

Before: 32 B a block (``mixer.pos += n`` and ``callbacks + 1``: Python ints past 256 are new
objects), 64 B a frame (the frame and latency counters), 284 B a block with ``--record`` (the
ring's slices and ``written % size``)."""

import itertools
import time
import tomllib

import numpy as np

from sonify.scene import Scene
from sonify.session.valuelog import ValueLog

from measure import allocations
from livetools import STATIC_SCENE, write_scene

BLOCK = 256


class _TimeInfo:
    """What PortAudio passes (sounddevice gives a cffi struct; its fields read as new floats)."""
    currentTime = 1.0
    outputBufferDacTime = 1.0 + 256 / 48000


class _Status:
    output_underflow = False


def _session(tmp_path):
    from sonify.live.session import LiveOptions, LiveSession

    scene = write_scene(tmp_path / "scene.toml", 3.0)
    opts = LiveOptions(source=f"scene:{scene}", device="JACK", record=str(tmp_path / "rec.wav"))
    return LiveSession(opts, log=lambda line: None)


def test_a_steady_state_callback_allocates_nothing_with_frames_arriving_and_a_recording(tmp_path):
    live = _session(tmp_path)
    scene = Scene.from_table(tomllib.loads(STATIC_SCENE.format(duration=3.0)))
    grids = [scene.grid(15, 16, k / 30) for k in range(4)]
    out = np.zeros((BLOCK, 2), np.float32)
    ti, st = _TimeInfo(), _Status()
    for k in range(120):  # warm up: oscillators, earcons, caches, the first callback's one-offs
        if k % 6 == 0:
            live.conductor.step((time.perf_counter(), grids[k % 4]))
        live._callback(out, BLOCK, ti, st)
    handoffs = []
    for k in range(120):  # new frames, prepared beforehand as the pipeline would (it allocates)
        live.conductor.step((time.perf_counter(), grids[k % 4]))
        handoffs.append(live.mixer.handoff)
    frame_due = itertools.cycle([True] + [False] * 5)  # a frame every sixth block (30 fps of 5.3 ms)
    todo = iter(handoffs)

    def callback():
        if next(frame_due):
            live.mixer.handoff = next(todo)
        live._callback(out, BLOCK, ti, st)

    before = live.mixer.frames
    worst, retained = allocations(callback, 6 * len(handoffs))
    assert live.mixer.frames - before == len(handoffs) and live.recorder.written == 720 * BLOCK + 120 * BLOCK
    assert live.mixer.lost_count == 0 and live.callback_errors == 0  # steady state: frames on time
    assert worst <= 128, f"{worst} B allocated in one callback (measured 32-80 B on a frame's block: float objects)"
    assert retained < 512
    assert np.all(np.isfinite(out)) and np.abs(out).max() > 0
    assert len(live.loads) == int(live.callbacks) == 840 and len(live.mixer.latencies()) == len(handoffs) + 20
    # the blocks between frames: nothing at all
    worst, retained = allocations(lambda: live._callback(out, BLOCK, ti, st), 100)
    assert worst == 0, f"{worst} B allocated in a callback without a new frame (was 32 B, 316 B recording)"


def test_the_value_log_keeps_the_last_values_or_the_first_ones():
    ring = ValueLog(2, 3)
    for v in range(8):
        ring.add(float(v))
    assert len(ring) == 6 and sorted(ring.kept()) == [2.0, 3.0, 4.0, 5.0, 6.0, 7.0] and ring.n == 8
    first = ValueLog(2, 3, wrap=False)
    for v in range(8):
        first.add(float(v))
    assert list(first.kept()) == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0] and first.n == 8
    worst, _ = allocations(lambda: ring.add(0.5), 1000)
    assert worst == 0
