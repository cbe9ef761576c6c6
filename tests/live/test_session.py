"""The live path through real PortAudio (a paced JACK dummy server started by the fixture):
the recording carries the scene's tones, a scripted Program Change switches presets on time with
its earcon, a stalled source brings the sensor-lost cue, pipeline errors do not stop the audio.
Plus the callback side on its own: no sample-sized allocation while rendering."""

import json
import time

import mido
import numpy as np
import pytest
import soundfile as sf

from sonify.encoders.tonal import TonalParams, row_frequencies
from sonify.grid import DepthGrid
from sonify.live.sources import DEFAULT_FPS
from sonify.remote.script import write_midi_script

from measure import allocations
from livetools import MemoryPort, band_envelope, expected_voices, onset, tone_levels_db, write_scene

pytestmark = pytest.mark.live
SR = 48000
BLOCK_S = 256 / SR
ROW7_HZ = float(row_frequencies(TonalParams(), 15)[7])  # the one obstacle cell of the test grids (E4)


def session(tmp_path, **kw):
    from sonify.live.session import LiveOptions, LiveSession

    opts = dict(source=f"scene:{write_scene(tmp_path / 'scene.toml', kw.pop('scene_s', 3.0))}", device="JACK",
                record=str(tmp_path / "rec.wav"), stats=str(tmp_path / "stats.json"))
    source = kw.pop("source", None)
    port = kw.pop("port", None)
    opts.update(kw)
    return LiveSession(LiveOptions(**opts), source=source, port=port, log=lambda line: None)


def read(tmp_path):
    x, sr = sf.read(str(tmp_path / "rec.wav"), dtype="float64")
    side = json.loads((tmp_path / "rec.json").read_text())
    stats = json.loads((tmp_path / "stats.json").read_text())
    return x, sr, side, stats


def test_scene_live_recording_carries_the_scene_tones(tmp_path, jack_server):
    st = session(tmp_path, duration_s=2.5).run()
    x, sr, side, stats = read(tmp_path)
    assert sr == SR and abs(len(x) / sr - 2.5) < 0.5
    assert stats["frames"]["applied"] > 0.8 * 2.5 * 15 and stats["callbacks"] > 300  # 15 fps, the default
    assert stats["callback_load"]["p99"] is not None and stats["latency_s"]["p50"] > 0
    assert side["live"]["stats"]["underruns"] == st["underruns"]  # reported, never asserted zero
    assert len(stats["underrun_at_s"]) == min(st["underruns"], 16)
    assert all(0 <= t <= stats["wall_s"] + 0.1 for t in stats["underrun_at_s"])
    # the threads feeding the audio go real-time exactly when the audio thread is (and may)
    rt = stats["realtime"]
    assert set(rt["workers"]) >= {"source", "pipeline", "record", "main"}
    if not rt["audio_thread"]:
        assert not any(rt["workers"].values())
    voices = expected_voices(tmp_path / "scene.toml")
    seg = x[int(0.5 * sr):int(2.0 * sr)]
    levels = tone_levels_db(seg, sr, voices)
    loudest = max(max(v) for v in levels.values())
    strong = [f for f, (l, r) in voices.items() if max(l, r) > 0.1 * max(max(v) for v in voices.values())]
    assert len(strong) >= 3
    for f in strong:  # every strong voice is there, within 20 dB of the loudest
        assert max(levels[f]) > loudest - 20, f
    off = tone_levels_db(seg, sr, [f * 1.06 for f in strong])  # and not in between
    assert all(max(off[f * 1.06]) < max(levels[f]) - 20 for f in strong)


def test_no_realtime_workers_keeps_every_feeding_thread_at_ordinary_priority(tmp_path, jack_server):
    """``--no-realtime-workers``: no thread is moved below the audio thread, and the scene still plays."""
    session(tmp_path, duration_s=1.0, realtime_workers=False).run()
    x, sr, side, stats = read(tmp_path)
    assert stats["realtime"]["workers"] == {}
    assert stats["frames"]["applied"] > 5 and np.abs(x[int(0.5 * sr):]).max() > 1e-3


def test_scripted_program_change_switches_on_time_with_its_earcon(tmp_path, jack_server):
    script = tmp_path / "switch.mid"
    t_switch = 1.5
    write_midi_script(script, [(t_switch, mido.Message("program_change", program=1))])
    rmap = tmp_path / "map.toml"
    rmap.write_text('[remote]\npresets = ["visual-system", "quiet"]\n')
    session(tmp_path, duration_s=3.0, remote_script=str(script), remote_map=str(rmap)).run()
    x, sr, side, stats = read(tmp_path)
    assert stats["preset"] == {"start": "visual-system", "end": "quiet", "switches": 1}
    frame = 1 / DEFAULT_FPS  # the scene source's frame period
    ev = [e for e in side["events"] if e["name"] == "preset"]
    assert len(ev) == 1 and ev[0]["index"] == 2
    assert t_switch - frame <= ev[0]["t"] <= t_switch + frame + 2 * BLOCK_S
    # the voices stop there (crossfade <= 100 ms) and the earcon beeps "2" at 880 Hz after it
    f_voice = max(expected_voices(tmp_path / "scene.toml").items(), key=lambda kv: max(kv[1]))[0]
    tv, dv = band_envelope(x, sr, f_voice, win=1024)
    before = dv[(tv > 0.5) & (tv < t_switch - 0.1)].mean()
    after = dv[(tv > ev[0]["t"] + 0.1) & (tv < ev[0]["t"] + 1.0)].max()
    assert before - after > 40
    t8, d8 = band_envelope(x, sr, 880.0, win=1024)
    peak = d8.max()
    start = onset(t8, d8, peak - 6, after=0.5)
    assert start is not None and t_switch - frame <= start <= ev[0]["t"] + 0.1 + 0.03
    beeps = np.diff((d8 > peak - 10).astype(int))
    assert np.count_nonzero(beeps == 1) == 2  # two beeps: preset number 2


def test_sensor_lost_when_the_source_stalls_and_resumed_after(tmp_path, jack_server):
    grid = DepthGrid(np.where(np.arange(240).reshape(15, 16) == 120, 1.0, np.inf).astype(np.float32),
                     np.ones((15, 16)), 60.0, 45.0)

    class Stalling:
        identity = {"kind": "test", "stall": "1.0..2.2 s"}

        def __iter__(self):
            t0 = time.perf_counter()
            for t in np.arange(0, 3.0, 1 / 30):
                if 1.0 <= t < 2.2:
                    continue
                wait = t0 + t - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                yield time.perf_counter(), grid.replace(t=float(t))

    session(tmp_path, duration_s=3.0, source=Stalling()).run()
    x, sr, side, stats = read(tmp_path)
    lost = [e for e in side["events"] if e["name"] == "sensor_lost"]
    resumed = [e for e in side["events"] if e["name"] == "sensor_resumed"]
    assert stats["sensor_lost"] == 1 and len(lost) == 1 and len(resumed) == 1
    assert 1.0 + 0.5 - 0.05 <= lost[0]["t"] <= 1.0 + 0.5 + 0.1
    assert 2.2 - 0.05 <= resumed[0]["t"] <= 2.2 + 0.1
    f_voice = ROW7_HZ
    tv, dv = band_envelope(x, sr, f_voice, win=2048, window=np.blackman)
    playing = dv[(tv > 0.3) & (tv < 0.9)].mean()
    soon = np.median(dv[(tv > lost[0]["t"] + 0.1 + 0.025) & (tv < lost[0]["t"] + 0.2)])
    assert playing - soon > 40  # faded out within 100 ms (the window is 43 ms long)
    assert playing - dv[(tv > lost[0]["t"] + 0.35) & (tv < resumed[0]["t"] - 0.05)].max() > 40
    assert dv[(tv > resumed[0]["t"] + 0.1) & (tv < 2.9)].mean() > playing - 1
    t6, d6 = band_envelope(x, sr, 660.0, win=1024)  # the sensor-lost earcon: 660 Hz then 440 Hz
    assert onset(t6, d6, d6.max() - 6, after=1.0) == pytest.approx(lost[0]["t"] + 0.05, abs=0.06)


def test_pipeline_errors_are_counted_and_the_audio_goes_on(tmp_path, jack_server):
    grid = DepthGrid(np.where(np.arange(240).reshape(15, 16) == 120, 1.0, np.inf).astype(np.float32),
                     np.ones((15, 16)), 60.0, 45.0)

    class Faulty:
        identity = {"kind": "test"}

        def __iter__(self):
            t0 = time.perf_counter()
            for k in range(60):
                time.sleep(max(0.0, t0 + k / 30 - time.perf_counter()))
                yield time.perf_counter(), ("not a grid" if k in (20, 21, 22) else grid.replace(t=k / 30))

    session(tmp_path, duration_s=2.2, source=Faulty()).run()
    x, sr, side, stats = read(tmp_path)
    assert stats["errors"]["pipeline"] == 3 and stats["sensor_lost"] == 0
    tv, dv = band_envelope(x, sr, ROW7_HZ)
    steady = dv[(tv > 0.3) & (tv < 1.9)]
    assert steady.max() - steady.min() < 1.0


def test_garbage_from_a_live_port_changes_nothing_and_a_valid_press_still_works(tmp_path, jack_server):
    port = MemoryPort("test remote")
    rng = np.random.default_rng(5)
    live = session(tmp_path, duration_s=1.5, port=port)
    import threading

    def press():
        time.sleep(0.4)
        for _ in range(50):
            raw = rng.integers(0, 256, size=int(rng.integers(1, 8))).tolist()
            if raw[0] in (0xC0, 0xC1) or 0xC0 <= raw[0] <= 0xCF or 0x90 <= raw[0] <= 0x9F or 0xB0 <= raw[0] <= 0xBF:
                raw[0] = 0xF8  # keep the garbage free of real presses (clock instead)
            port.send_raw(raw)
            port.send_raw([0xF0] + rng.integers(0, 128, size=5).tolist() + [0xF7])
        port.send(mido.Message("program_change", program=1))

    threading.Thread(target=press, daemon=True).start()
    stats = live.run()
    assert stats["preset"]["end"] == "default" and stats["preset"]["switches"] == 1
    assert stats["remote"]["actions"] == 1 and stats["remote"]["unmapped"] >= 50


def test_the_callback_side_allocates_no_sample_buffers():
    """Mixer.render + AudioEngine.apply in steady state: the peak of the temporaries each block
    makes (tracemalloc), not only what they leave behind."""
    from sonify.remote.control import ControlState
    from sonify.scene import Scene
    from sonify.session.conductor import Conductor
    from sonify.session.mixer import Mixer
    from sonify.session.slots import build_slots
    from livetools import STATIC_SCENE

    scene = Scene.from_table(__import__("tomllib").loads(STATIC_SCENE.format(duration=3.0)))
    slots = build_slots(["visual-system", "default"], [], 256)
    mixer = Mixer(slots, 0)
    cond = Conductor(slots, mixer, ControlState(n_presets=2))
    out = np.zeros((256, 2), np.float32)
    grids = [scene.grid(15, 16, k / 30) for k in range(4)]
    now = 0.0
    for k in range(40):  # warm up: oscillators, earcons, caches
        cond.step((now, grids[k % 4]))
        mixer.render(256, out, now)
        now += BLOCK_S
    handoffs = []
    for k in range(200):
        cond.step((now, grids[k % 4]))
        handoffs.append(mixer.handoff)
    k_now = [0, now]

    def block():
        mixer.handoff = handoffs[k_now[0]]
        mixer.render(256, out, k_now[1])
        k_now[0] += 1
        k_now[1] += BLOCK_S

    # per block the temporaries peak at 2544 B (measured); bound: that plus about 20 %, so a
    # block-sized float64 temporary (4 KB) fails it; nothing accumulates over 200 blocks
    worst, retained = allocations(block, 200)
    assert worst <= 3 * 1024, f"{worst} B of temporaries in one block (measured 2544 B)"
    assert retained < 1024, f"{retained} B accumulated over 200 blocks"
    assert np.all(np.isfinite(out)) and np.abs(out).max() > 0


def test_volume_steps_change_the_level_and_the_ceiling_stays_a_hard_cap():
    """Offline through the same session code: volume up/down by the map's step; at the top the
    limiter's ceiling still holds; mute leaves only the heartbeat."""
    from sonify.remote.control import ControlState, RemoteControl
    from sonify.remote.map import RemoteMap
    from sonify.session.conductor import Conductor
    from sonify.session.mixer import Mixer
    from sonify.session.slots import build_slots

    grid = DepthGrid(np.where(np.arange(240).reshape(15, 16) == 120, 1.0, np.inf).astype(np.float32),
                     np.ones((15, 16)), 60.0, 45.0)
    rmap = RemoteMap.from_table({"remote": {"presets": ["visual-system"]}, "cc": {"20": "volume_up", "21": "volume_down"},
                                 "notes": {"64": "mute"}, "volume": {"min_db": -30, "max_db": 24, "step_db": 6}}, "m")
    slots = build_slots(["visual-system"], [], 480)
    mixer = Mixer(slots, 0)
    rc = RemoteControl(rmap)
    cond = Conductor(slots, mixer, ControlState.for_map(rmap, 1), rc)
    out = np.zeros((480, 2), np.float32)
    t = 0.0

    def play(seconds):
        nonlocal t
        chunks = []
        for _ in range(int(seconds * 100)):
            cond.step((t, grid.replace(t=t)))
            mixer.render(480, out, t)
            chunks.append(out.copy())
            t += 0.01
        return np.concatenate(chunks)

    base = play(0.5)[SR // 4:]
    rc.feed(mido.Message("control_change", control=21, value=127))
    down = play(0.5)[SR // 4:]
    assert 20 * np.log10(np.abs(down).max() / np.abs(base).max()) == pytest.approx(-6.0, abs=0.1)
    for _ in range(10):  # far past the ceiling: +24 dB on a voice at -12 dBFS
        rc.feed(mido.Message("control_change", control=20, value=127))
    loud = play(0.5)
    ceiling = 10 ** (slots[0].engine.params.ceiling_dbfs / 20)
    assert np.abs(loud).max() <= ceiling * (1 + 1e-6) and np.abs(loud[SR // 4:]).max() > 0.9 * ceiling
    rc.feed(mido.Message("note_on", note=64, velocity=100))
    muted = play(4.5)
    tv, dv = band_envelope(muted, SR, ROW7_HZ)
    assert dv[tv > 0.3].max() < dv.max() - 40  # the voice is gone ...
    tt, dt = band_envelope(muted, SR, 1500.0, win=512, hop=128)
    ticks = np.count_nonzero(np.diff((dt > dt.max() - 10).astype(int)) == 1)
    assert ticks == 2  # ... and the heartbeat ticks every 2 s (at 2 s and 4 s)


def test_a_handoff_the_renderer_did_not_take_loses_neither_voices_nor_alerts():
    """Latest wins, but an unconsumed frame's earcons carry into the next frame, and a control
    change (volume) on top of an unconsumed frame keeps that frame's voices."""
    from sonify.cues import Cues, Event
    from sonify.remote.control import ControlState, RemoteControl
    from sonify.remote.map import Action, RemoteMap
    from sonify.session.conductor import Conductor
    from sonify.session.mixer import Mixer
    from sonify.session.slots import build_slots

    class Enc:  # frame k: one voice, an alert on frame 1 only
        def encode(self, grid, state):
            ev = [Event("no_free_path", grid.t)] if grid.t == 1 else []
            return Cues(grid.t, [], events=ev)

    grid = DepthGrid(np.full((15, 16), np.inf, np.float32), np.ones((15, 16)), 60.0, 45.0)
    slots = build_slots(["visual-system"], [], 256)
    rm = RemoteMap.from_table({"remote": {"presets": ["visual-system"]}}, "m")
    rc = RemoteControl(rm)
    mixer = Mixer(slots, 0)
    cond = Conductor(slots, mixer, ControlState.for_map(rm, 1), rc)
    real, slots[0].resolved.encoder = slots[0].resolved.encoder, Enc()
    cond.step((0.0, grid.replace(t=1)))   # with an alert; not rendered yet ...
    cond.step((0.0, grid.replace(t=2)))   # ... replaced by the next frame
    assert len(mixer.handoff.prepared.waves) == 1 and [e.name for e in mixer.handoff.events] == ["no_free_path"]
    slots[0].resolved.encoder = real      # the tonal encoder again, for voices
    one = np.full((15, 16), np.inf, np.float32)
    one[7, 8] = 1.0
    mixer.render(256, np.zeros((256, 2), np.float32), 0.0)
    cond.step((0.0, grid.replace(distance=one, t=3)))
    voices = mixer.handoff.prepared
    rc._actions.append(Action("volume_down"))
    cond.step(None)                        # a control change before the renderer took the frame
    assert mixer.handoff.prepared is voices and mixer.handoff.frame
    assert cond.counts["replaced"] == 2


def test_an_exception_in_the_callback_is_counted_and_the_stream_goes_on(tmp_path, jack_server):
    live = session(tmp_path, duration_s=1.5)
    render = live.mixer.render
    calls = {"n": 0}

    def flaky(*args):
        calls["n"] += 1
        if 50 <= calls["n"] < 53:
            raise RuntimeError("injected")
        return render(*args)

    live.mixer.render = flaky
    stats = live.run()
    assert stats["callback_errors"] == 3 and stats["callbacks"] > 200
    x, sr, side, _ = read(tmp_path)
    tail = x[int(0.8 * sr):int(1.4 * sr)]
    assert np.abs(tail).max() > 0.01  # still sounding after the errors
