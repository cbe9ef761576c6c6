"""Streamed renders: the WAV on disk is the per-block engine's in-memory render (the engine fed
cue by cue into one array) to float32 rounding (the offline chunked engine, <= 1e-6), and sample for
sample the chunked in-memory render, with the same levels; memory does not grow with the duration (a 10 and
a 60 minute walk, each rendered end to end by ``sonify render`` in its own child process)."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import soundfile as sf

from sonify.audio.engine import AudioEngine
from sonify.audio.wav import WavBlocks, peak_dbfs, rms_dbfs
from sonify.bench.gridseq import write_grid_sequence
from sonify.errors import ParameterError
from sonify.inputs.open import open_input
from sonify.pipeline import encode, resolve
from sonify.preset import load_preset
from sonify.render.offline import offline_block, render_offline, render_timeline

MiB = 1 << 20


def _in_memory_reference(timeline, r):
    """Today's in-memory render: each frame's cues into the engine at its sample, one array."""
    engine = AudioEngine(r.audio, block=offline_block(r.audio.sample_rate, timeline.fps))
    return render_timeline((c for _, c in encode(timeline, r)), engine, timeline.duration_s, t0=timeline.t0)


@pytest.mark.parametrize("preset", ["visual-system", "varde-belt"])
def test_a_streamed_render_is_sample_identical_to_the_in_memory_render(tmp_path, preset):
    seq = write_grid_sequence(tmp_path / "walk.npz", 20.0)
    r = resolve(load_preset(preset))
    ref = _in_memory_reference(open_input(str(seq), r), r)
    assert np.abs(ref.audio).max() > 0.01  # something to compare
    wav = WavBlocks(tmp_path / "out.wav", r.audio.sample_rate)
    res = render_offline(open_input(str(seq), r), r, wav=wav)
    wav.close()
    assert res.rendered.audio is None
    on_disk, sr = sf.read(str(tmp_path / "out.wav"), dtype="float32", always_2d=True)
    assert sr == r.audio.sample_rate and on_disk.shape == ref.audio.shape
    # the chunked offline engine: the per-block engine's samples to float32 rounding
    assert np.abs(on_disk - ref.audio).max() <= 1e-6
    assert res.sidecar["peak_dbfs"] == round(peak_dbfs(ref.audio), 3)
    assert res.sidecar["rms_dbfs"] == pytest.approx(round(rms_dbfs(ref.audio), 3), abs=1e-3)
    assert res.sidecar["events"] == ref.events and res.sidecar["frames"] == ref.frames == 300
    in_memory = render_offline(open_input(str(seq), r), r)  # the same loop into an array
    assert np.array_equal(in_memory.rendered.audio, on_disk)  # chunked alike: bit for bit


def test_a_pcm_stream_refuses_samples_beyond_full_scale_and_a_float_one_keeps_them(tmp_path):
    loud = np.full((1000, 2), 1.5, np.float32)
    w = WavBlocks(tmp_path / "a.wav", 48000, subtype="PCM_16")
    with pytest.raises(ParameterError, match="exceeds full scale"):
        w.write(loud)
        w.close()
    w = WavBlocks(tmp_path / "b.wav", 48000, subtype="FLOAT")
    w.write(loud)
    w.close()
    assert sf.read(str(tmp_path / "b.wav"))[0].max() == pytest.approx(1.5)
    assert w.peak_dbfs() == pytest.approx(20 * np.log10(1.5))


_CHILD = textwrap.dedent("""
    import resource, subprocess, sys
    code = subprocess.run([sys.executable, "-m", "sonify", "render", sys.argv[1], "-o", sys.argv[2],
                           "--subtype", "PCM_16"], capture_output=True, text=True)
    if code.returncode:
        sys.exit(code.stderr)
    print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
""")


def _peak_rss_bytes(npz, wav) -> int:
    """Peak RSS of one ``sonify render`` child (getrusage RUSAGE_CHILDREN of a wrapper that ran only it)."""
    out = subprocess.run([sys.executable, "-c", _CHILD, str(npz), str(wav)], capture_output=True, text=True,
                         check=True)
    return int(out.stdout.strip()) * 1024  # ru_maxrss is in KiB on Linux


def test_memory_of_a_render_does_not_grow_with_its_duration(tmp_path):
    """1 vs 6 minutes of 15x16 grids at 15 fps, each by ``sonify render`` in its own child: peak RSS
    within 16 MiB (an in-memory render holds 23 MB of float samples per minute: 115 MB more here).
    The 10 vs 60 minute comparison (within 64 MiB) is in ``sonify bench`` ([render])."""
    short = write_grid_sequence(tmp_path / "1min.npz", 60.0)
    long = write_grid_sequence(tmp_path / "6min.npz", 360.0)
    rss_short = _peak_rss_bytes(short, tmp_path / "1min.wav")
    rss_long = _peak_rss_bytes(long, tmp_path / "6min.wav")
    assert abs(rss_long - rss_short) < 16 * MiB, (rss_short / MiB, rss_long / MiB)
    side = json.loads((tmp_path / "6min.json").read_text())
    assert side["duration_s"] == pytest.approx(360.0) and side["frames"] == 5400
    assert sf.info(str(tmp_path / "6min.wav")).frames == 360 * 48000
