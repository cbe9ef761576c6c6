import json

import numpy as np
import pytest
import soundfile as sf

from sonify.errors import ParameterError
from sonify.audio.wav import WavStream, write_wav


def test_stream_writes_blocks_and_publishes_with_its_sidecar(tmp_path):
    rng = np.random.default_rng(0)
    blocks = [rng.uniform(-0.5, 0.5, (n, 2)).astype(np.float32) for n in (256, 100, 0, 999)]
    w = WavStream(tmp_path / "rec.wav", 48000)
    for b in blocks:
        w.write(b)
    assert not (tmp_path / "rec.wav").exists()  # nothing published while recording
    w.finish({"peak_dbfs": round(w.peak_dbfs(), 3)})
    x, sr = sf.read(str(tmp_path / "rec.wav"), dtype="float32")
    whole = np.concatenate(blocks)
    assert sr == 48000 and np.array_equal(x, whole)
    side = json.loads((tmp_path / "rec.json").read_text())
    assert side["peak_dbfs"] == pytest.approx(20 * np.log10(np.abs(whole).max()), abs=1e-3)
    assert w.rms_dbfs() == pytest.approx(10 * np.log10(np.mean(whole.astype(np.float64) ** 2)), abs=1e-6)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.json", "rec.wav"]


def test_aborted_stream_leaves_nothing(tmp_path):
    w = WavStream(tmp_path / "rec.wav", 48000)
    w.write(np.zeros((480, 2), np.float32))
    w.abort()
    assert list(tmp_path.iterdir()) == []


def test_same_samples_same_bytes_whole_or_streamed(tmp_path):
    x = (0.25 * np.sin(np.arange(4800) / 7.0)).astype(np.float32)[:, None].repeat(2, axis=1)
    write_wav(tmp_path / "a.wav", x, 48000)
    w = WavStream(tmp_path / "b.wav", 48000)
    w.write(x[:1000])
    w.write(x[1000:])
    w.finish()
    assert (tmp_path / "a.wav").read_bytes() == (tmp_path / "b.wav").read_bytes()


@pytest.mark.parametrize("subtype", ["PCM_16", "PCM_24"])
def test_pcm_refuses_to_clip(tmp_path, subtype):
    with pytest.raises(ParameterError, match="exceeds full scale"):
        write_wav(tmp_path / "c.wav", np.full((10, 2), 1.5, np.float32), 48000, subtype=subtype)
    assert list(tmp_path.iterdir()) == []


def test_large_blocks_give_the_file_and_levels_small_blocks_give(tmp_path):
    """WavBlocks writes a large block's whole buffers from where they are: the same bytes, peak
    and RMS as the same samples written in small blocks through its buffer."""
    from sonify.audio.wav import WavBlocks

    x = (0.4 * np.sin(np.arange(100_000)[:, None] * [0.01, 0.013])).astype(np.float32)
    levels = []
    for name, step in (("small.wav", 1000), ("large.wav", 70_000)):
        w = WavBlocks(tmp_path / name, 48000)
        for i in range(0, len(x), step):
            w.write(x[i:i + step])
        levels.append((w.peak_dbfs(), w.rms_dbfs(), w.frames))
        w.close()
    assert (tmp_path / "small.wav").read_bytes() == (tmp_path / "large.wav").read_bytes()
    assert levels[0] == levels[1]
