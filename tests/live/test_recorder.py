"""The live recorder: blocks teed by the callback reach the WAV intact across ring wraps; a stalled
disk loses the oldest samples as zeros (counted) without changing the length; a failed session
leaves no file; the sidecar carries the measured peak and RMS."""

import json
import threading

import numpy as np
import pytest
import soundfile as sf

from sonify.live.recorder import Recorder

SR = 8000
BLOCK = 64


def blocks(n, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-0.5, 0.5, (BLOCK, 2)).astype(np.float32) for _ in range(n)]


def test_blocks_survive_ring_wraps_in_order(tmp_path):
    rec = Recorder(tmp_path / "r.wav", SR, BLOCK, ring_s=0.05)  # 400 samples: 6 blocks (384)
    assert len(rec.ring) == 6 * BLOCK
    rec.open()
    out = np.zeros((BLOCK, 2), np.float32)  # the callback's buffer, reused every block
    data = blocks(40)
    for k, b in enumerate(data):
        out[:] = b
        rec.tee(out, BLOCK)
        if k % 5 == 4:  # the recorder thread runs now and then, never a full ring behind
            rec.drain()
    rec.drain()
    rec.finish({})
    x, sr = sf.read(str(tmp_path / "r.wav"), dtype="float32")
    assert sr == SR and rec.overflow == 0
    np.testing.assert_array_equal(x, np.concatenate(data))


def test_a_partial_block_straddling_the_ring_end(tmp_path):
    rec = Recorder(tmp_path / "r.wav", SR, BLOCK, ring_s=0.02)  # 2 blocks: 128 samples
    rec.open()
    data = [np.full((n, 2), k + 1, np.float32) * 0.01 for k, n in enumerate((100, 50, 64, 13))]
    for d in data:
        rec.tee(d, len(d))
        rec.drain()
    rec.finish({})
    x, _ = sf.read(str(tmp_path / "r.wav"), dtype="float32")
    np.testing.assert_array_equal(x, np.concatenate(data))


def test_overflow_becomes_zeros_of_the_same_length_and_is_counted(tmp_path):
    rec = Recorder(tmp_path / "r.wav", SR, BLOCK, ring_s=0.05)  # 384 samples
    rec.open()
    data = blocks(10)  # 640 samples teed with the disk stalled: the first 256 are lost
    for b in data:
        rec.tee(b, BLOCK)
    rec.drain()
    rec.finish({})
    x, _ = sf.read(str(tmp_path / "r.wav"), dtype="float32")
    assert rec.overflow == 256 and len(x) == 640
    assert not x[:256].any()
    np.testing.assert_array_equal(x[256:], np.concatenate(data)[256:])


def test_the_thread_drains_until_stopped_then_once_more(tmp_path):
    rec = Recorder(tmp_path / "r.wav", SR, BLOCK)
    rec.open()
    stop = threading.Event()
    th = threading.Thread(target=rec.run, args=(stop, 0.01))
    th.start()
    data = blocks(30)
    for b in data:
        rec.tee(b, BLOCK)
    stop.set()
    th.join(2.0)
    assert not th.is_alive() and rec.drained == rec.written == 30 * BLOCK
    assert rec.duration_s == pytest.approx(30 * BLOCK / SR)


def test_finish_publishes_with_peak_and_rms_and_abort_leaves_nothing(tmp_path):
    rec = Recorder(tmp_path / "r.wav", SR, BLOCK)
    rec.open()
    tone = (0.5 * np.sin(2 * np.pi * 500 * np.arange(SR) / SR)).astype(np.float32)
    rec.tee(np.stack([tone, tone], axis=1), SR)
    rec.drain()
    rec.finish({"live": {"source": "test"}})
    side = json.loads((tmp_path / "r.json").read_text())
    assert side["channels"] == 2 and side["live"] == {"source": "test"}
    assert side["peak_dbfs"] == pytest.approx(-6.02, abs=0.01)
    assert side["rms_dbfs"] == pytest.approx(-9.03, abs=0.01)  # a sine's RMS is 3.01 dB under its peak

    silent = Recorder(tmp_path / "s.wav", SR, BLOCK)
    silent.open()
    silent.tee(np.zeros((BLOCK, 2), np.float32), BLOCK)
    silent.drain()
    silent.finish({})
    side = json.loads((tmp_path / "s.json").read_text())
    assert side["peak_dbfs"] is None and side["rms_dbfs"] is None

    failed = Recorder(tmp_path / "f.wav", SR, BLOCK)
    failed.open()
    failed.tee(np.ones((BLOCK, 2), np.float32), BLOCK)
    failed.drain()
    failed.abort()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "r.wav", "s.json", "s.wav"]
