import numpy as np
import pytest

from sonify.encoders.tonal import SEED_FREQUENCIES_HZ, TonalEncoder, TonalParams, level_db, pitch_ladder, row_frequencies
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import build


def grid_with(cells, rows=15, cols=16, conf=1.0, t=0.0):
    d = np.full((rows, cols), np.inf, np.float32)
    for (r, c), z in cells.items():
        d[r, c] = z
    return DepthGrid(d, np.full((rows, cols), conf), 60.0, 45.0, t=t)


def test_default_ladder_is_do_mi_sol_over_octaves_2_to_6():
    ladder = pitch_ladder(TonalParams())
    assert len(ladder) == 15
    assert ladder[0] == pytest.approx(65.406, rel=1e-4)       # C2
    assert ladder[-1] == pytest.approx(1567.98, rel=1e-4)      # G6
    assert ladder[10] == pytest.approx(659.255, rel=1e-4)      # E5
    assert 440.0 not in ladder and pitch_ladder(TonalParams(scale="major"))[19] == pytest.approx(440.0)


def test_seed_list_and_custom_ladders():
    assert tuple(pitch_ladder(TonalParams(scale="seed-list"))) == SEED_FREQUENCIES_HZ
    assert list(pitch_ladder(TonalParams(scale="custom", frequencies_hz=(200.0, 300.0)))) == [200.0, 300.0]


def test_top_row_is_highest_and_other_row_counts_map_proportionally():
    p = TonalParams()
    f15 = row_frequencies(p, 15)
    assert np.all(np.diff(f15) < 0)
    f5 = row_frequencies(p, 5)
    assert f5[0] == f15[0] and f5[-1] == f15[-1] and np.all(np.diff(f5) < 0)
    assert len(set(row_frequencies(p, 30))) == 15


@pytest.mark.parametrize("z, expected", [(0.1, 0.0), (0.3, 0.0), (2.65, -15.0), (5.0, -30.0)])
def test_level_law_linear_in_db(z, expected):
    assert level_db(TonalParams(), np.array([z]))[0] == pytest.approx(expected)


@pytest.mark.parametrize("z", [5.01, np.inf, np.nan])
def test_beyond_range_free_and_unknown_are_silent(z):
    assert level_db(TonalParams(), np.array([z]))[0] == -np.inf


def test_one_cell_one_voice_at_its_place():
    enc = TonalEncoder()
    g = grid_with({(3, 12): 1.0})
    cues = enc.encode(g, enc.new_state())
    (v,) = cues.voices
    assert v.key == ("cell", 3, 12)
    assert v.freq_hz == pytest.approx(row_frequencies(enc.params, 15)[3])
    assert v.azimuth_deg == pytest.approx(g.azimuths_deg()[12])
    assert 20 * np.log10(v.gain) == pytest.approx(-30 * 0.7 / 4.7)


def test_confidence_weights_amplitude():
    enc = TonalEncoder()
    (v,) = enc.encode(grid_with({(0, 0): 0.3}, conf=0.5), {}).voices
    assert v.gain == pytest.approx(0.5)
    (v,) = TonalEncoder(TonalParams(confidence_weight=False)).encode(grid_with({(0, 0): 0.3}, conf=0.5), {}).voices
    assert v.gain == pytest.approx(1.0)


def test_max_voices_keeps_the_loudest():
    cells = {(r, 0): 0.5 + 0.2 * r for r in range(10)}
    cues = TonalEncoder(TonalParams(max_voices=3)).encode(grid_with(cells), {})
    assert sorted(v.key[1] for v in cues.voices) == [0, 1, 2]


def test_all_unknown_raises_no_depth_event_and_repeats():
    enc = TonalEncoder()
    state = enc.new_state()
    d = np.full((15, 16), np.nan, np.float32)
    times = np.arange(0, 5, 0.5)
    events = []
    for t in times:
        cues = enc.encode(DepthGrid(d, np.zeros((15, 16)), 60, 45, t=float(t)), state)
        assert not cues.voices
        events += [e.t for e in cues.events if e.name == "no_depth"]
    assert events == [0.0, 2.0, 4.0]
    cues = enc.encode(grid_with({}), state)
    assert not cues.events and state["unknown_cells"] == 0


@pytest.mark.parametrize("table, message", [
    ({"max_distance_m": -1}, "max_distance_m = -1"),
    ({"octave_low": 6, "octave_high": 2}, "octave_high"),
    ({"scale": "blues"}, "scale = 'blues'"),
    ({"wobble": 1}, "unknown key 'wobble'"),
    ({"min_distance_m": 6.0}, "max_distance_m"),
    ({"frequencies_hz": [300.0, 200.0], "scale": "custom"}, "increase"),
    ({"timbre": 3}, "timbre = 3"),
])
def test_bad_parameters_are_one_clear_line(table, message):
    with pytest.raises(ParameterError, match=message) as e:
        build(TonalParams, table, "x.toml [encoder]")
    assert str(e.value).startswith("x.toml [encoder]") and "\n" not in str(e.value)


def test_a_flagged_hole_raises_a_hole_event_at_its_side():
    enc = TonalEncoder()
    state = enc.new_state()
    d = np.full((15, 16), np.inf, np.float32)
    d[13, 12:14] = 2.5
    hole = np.zeros((15, 16), bool)
    hole[13, 12:14] = True
    names = []
    for t in (0.0, 0.5, 2.0):
        cues = enc.encode(DepthGrid(d, np.ones((15, 16)), 60, 45, t=t, masks={"hole": hole}), state)
        names += [(e.name, e.t, e.data["azimuth_deg"] > 0) for e in cues.events]
        assert len(cues.voices) == 2  # the hole also sounds, as an obstacle at its distance
    assert names == [("hole", 0.0, True), ("hole", 2.0, True)]
    assert not enc.encode(grid_with({}), state).events


# --- per-object loudness (measured on the engine's output) ------------------------------------------
def _rms_db(cues, block=4800, blocks=10, unlimited=True):
    from sonify.audio.engine import AudioEngine, AudioParams

    eng = AudioEngine(AudioParams(), block=block)
    eng.set_cues(cues)
    eng.render(block)                          # past the 20 ms onset ramp
    out = np.concatenate([eng.render(block).copy() for _ in range(blocks)])
    assert eng.limited_blocks == 0 or not unlimited
    return 10 * np.log10(np.mean(out.astype(np.float64) ** 2))


@pytest.mark.parametrize("timbre", ["sine", "harmonic"])
def test_a_40_cell_wall_and_a_1_cell_pole_at_the_same_distance_sound_within_3_db(timbre):
    enc = TonalEncoder(TonalParams(timbre=timbre))
    wall = grid_with({(r, c): 2.0 for r in range(4, 9) for c in range(4, 12)})
    pole = grid_with({(6, 8): 2.0})
    lw, lp = _rms_db(enc.encode(wall, {})), _rms_db(enc.encode(pole, {}))
    assert abs(lw - lp) <= 3.0, (lw, lp)
    cell = TonalEncoder(TonalParams(timbre=timbre, loudness="cell"))
    assert _rms_db(cell.encode(wall, {}), unlimited=False) - _rms_db(cell.encode(pole, {})) > 10   # per cell: size = loudness


def test_an_objects_level_follows_the_law_for_its_nearest_distance():
    enc = TonalEncoder()
    levels = []
    for z in (1.0, 2.0, 3.0, 4.0):
        g = grid_with({(r, c): z + 0.02 * c for r in range(3, 12) for c in range(5, 11)})
        levels.append(_rms_db(enc.encode(g, {})))
    law = [float(level_db(enc.params, np.array([z]))[0]) for z in (1.0, 2.0, 3.0, 4.0)]
    assert np.allclose(np.diff(levels), np.diff(law), atol=1.0), (levels, law)


def test_two_objects_keep_their_own_levels_and_near_cells_stay_louder_inside_one():
    enc = TonalEncoder()
    g = grid_with({**{(r, 2): 1.0 for r in range(5, 10)}, **{(r, c): 3.0 for r in range(5, 10) for c in range(10, 15)}})
    v = enc.encode(g, {}).voices
    gains = {k[1:]: gain for k, gain in zip(v.keys, v.gains)} if hasattr(v, "keys") else {x.key[1:]: x.gain for x in v}
    near = sum(gains[(r, 2)] for r in range(5, 10))
    assert near > 3 * max(gains[(r, c)] for r in range(5, 10) for c in range(10, 15))
    ramp = grid_with({(7, c): 1.0 + 0.1 * c for c in range(16)})           # one object, nearer on the left
    v = enc.encode(ramp, {}).voices
    seq = [x.gain for x in sorted(v, key=lambda x: x.key[2])]
    assert all(a > b for a, b in zip(seq, seq[1:]))
