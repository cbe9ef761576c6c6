"""scan encoder: the contract, the column schedule, and a single obstacle's tone at the time in the
scan its column implies, measured on rendered WAVs (onsets against the scan-start clicks)."""

import numpy as np
import pytest
import soundfile as sf

from sonify.encoders.scan import ScanEncoder, ScanParams
from sonify.encoders.tonal import TonalParams, row_frequencies
from sonify.grid import DepthGrid
from sonify.testing import check_encoder

ROWS, COLS, FPS, SR = 15, 16, 15, 48000


def test_scan_keeps_the_encoder_contract():
    report = check_encoder(ScanEncoder)
    assert "no_depth" in report.events and "hole" in report.events


@pytest.mark.parametrize("fps", [10.0, 15.0, 30.0, 60.0])
@pytest.mark.parametrize("direction", ["left-to-right", "right-to-left"])
def test_every_column_sounds_once_per_scan_in_order(fps, direction):
    enc = ScanEncoder(ScanParams(direction=direction))
    seen = []
    for k in range(int(fps)):                      # one 1 s scan
        seen.extend(enc.columns_at(k / fps, 0.0, 1.0 / fps, COLS).tolist())
    order = list(dict.fromkeys(seen))
    want = list(range(COLS)) if direction == "left-to-right" else list(range(COLS))[::-1]
    assert order == want                           # every column, none skipped, in scan order
    if fps <= 16:
        assert len(seen) == COLS                   # each once when frames are longer than a slot


def envelope(x, f, hop=48, win=480):
    """dB magnitude of frequency f over time (mono), 10 ms Blackman windows every 1 ms."""
    mono = x.sum(axis=1)
    frames = np.lib.stride_tricks.sliding_window_view(mono, win)[::hop]
    w = np.blackman(win)
    basis = np.exp(-2j * np.pi * f * np.arange(win) / SR) * w
    t = np.arange(len(frames)) * hop / SR + win / 2 / SR
    return t, 20 * np.log10(np.abs(frames @ basis) / (w.sum() / 2) + 1e-12)


def onsets(t, db, gap_s=0.3):
    """Times where the envelope rises through 12 dB below its peak, at least gap_s apart."""
    on = db >= db.max() - 12
    rise = np.flatnonzero(on[1:] & ~on[:-1]) + 1
    out = []
    for i in rise:
        if not out or t[i] - out[-1] >= gap_s:
            out.append(float(t[i]))
    return out


@pytest.mark.parametrize("col, direction", [(0, "left-to-right"), (5, "left-to-right"), (11, "left-to-right"),
                                            (15, "left-to-right"), (3, "right-to-left"), (12, "right-to-left")])
def test_an_obstacle_sounds_at_its_columns_time_in_the_scan(tmp_path, run_cli, col, direction):
    row = 7
    d = np.full((ROWS, COLS), np.inf, np.float32)
    d[row, col] = 1.5
    DepthGrid(d, np.ones((ROWS, COLS)), 60.0, 45.0).save(tmp_path / "g.npz")
    code, _, err = run_cli("render", tmp_path / "g.npz", "-o", tmp_path / "o.wav", "--preset", "scan",
                           "--duration", "3.2", "--fps", str(FPS), "--set", f"encoder.direction=\"{direction}\"")
    assert code == 0, err
    x, sr = sf.read(str(tmp_path / "o.wav"), dtype="float64")
    assert sr == SR
    clicks = onsets(*envelope(x, 3000.0))
    tone = onsets(*envelope(x, float(row_frequencies(TonalParams(), ROWS)[row])))
    assert len(clicks) == 4 and np.allclose(np.diff(clicks), 1.0, atol=1.5 / FPS)   # one click per 1 s scan
    slot = col if direction == "left-to-right" else COLS - 1 - col
    block = 1.0 / FPS                                  # the offline engine renders one block per frame
    for c in clicks[:3]:
        mine = [o for o in tone if c - 0.5 * block <= o < c + 1.0 - 0.5 * block]
        assert len(mine) == 1, (clicks, tone)          # the tone once per scan
        assert mine[0] - c == pytest.approx(slot * 1.0 / COLS, abs=block), (mine[0] - c, slot)


def test_nearer_is_louder_and_the_period_is_the_presets(tmp_path, run_cli):
    levels = []
    for z in (0.5, 2.0, 4.0):
        d = np.full((ROWS, COLS), np.inf, np.float32)
        d[4, 8] = z
        DepthGrid(d, np.ones((ROWS, COLS)), 60.0, 45.0).save(tmp_path / "g.npz")
        assert run_cli("render", tmp_path / "g.npz", "-o", tmp_path / "o.wav", "--preset", "scan",
                       "--duration", "2.1", "--set", "encoder.period_s=0.5")[0] == 0
        x, _ = sf.read(str(tmp_path / "o.wav"), dtype="float64")
        t, db = envelope(x, float(row_frequencies(TonalParams(), ROWS)[4]))
        levels.append(db.max())
        assert len(onsets(t, db, gap_s=0.2)) == 4                  # a 0.5 s period: 4 scans in 2.1 s
    assert levels[0] > levels[1] > levels[2]
    assert levels[0] - levels[2] == pytest.approx(30 * (4.0 - 0.5) / (5.0 - 0.3), abs=1.5)   # the tonal law


def test_a_tall_wall_column_is_as_loud_as_a_pole_at_the_same_distance():
    enc = ScanEncoder()
    wall = np.full((ROWS, COLS), 2.0, np.float32)
    pole = np.full((ROWS, COLS), np.inf, np.float32)
    pole[7, :] = 2.0
    powers = []
    for d in (wall, pole):
        cues = enc.encode(DepthGrid(d, np.ones((ROWS, COLS)), 60.0, 45.0, t=0.5), enc.new_state())
        g = np.array([v.gain for v in cues.voices if v.key != ("click",)])
        powers.append(float(np.sum(g ** 2)))
    assert 10 * np.log10(powers[0] / powers[1]) == pytest.approx(0.0, abs=0.1)
