"""The live belt (sonify.live.belt, sonify.live.belt_out): the offline renderer's rows sent to a
driver as they fall due. In-process, through a paced JACK dummy server: gpiozero's mock PWM pins
follow the schedule; a stalled source and a failing pipeline switch the motors off; the optional
extras missing are one line naming them; the spec's mistakes are one line."""

import sys
import time

import numpy as np
import pytest

from sonify.errors import DeviceError, ParameterError
from sonify.haptics.params import BeltParams
from sonify.live.belt import LiveBelt
from sonify.live.belt_out import handshake, open_belt_out, parse_belt_out

from livetools import wall_scene


def read_rows(path):
    lines = path.read_text().splitlines()
    assert lines[0] == "t_s,motor,duty"
    return [(float(t), int(m), float(d)) for t, m, d in (line.split(",") for line in lines[1:])]


def session(tmp_path, **kw):
    from sonify.live.session import LiveOptions, LiveSession

    opts = dict(source=f"scene:{wall_scene(tmp_path / 'wall.toml', kw.pop('scene_s', 4.0))}", device="JACK",
                preset="varde-belt", fps=15.0, belt_record=str(tmp_path / "belt.csv"))
    source = kw.pop("source", None)
    opts.update(kw)
    return LiveSession(LiveOptions(**opts), source=source, log=lambda line: None)


@pytest.mark.parametrize("spec, message", [
    ("serial:", "must be serial:PORT[,baud]"),
    ("serial:/dev/ttyACM0,fast", "the baud rate must be a whole number"),
    ("gpio:12,,13", "the pins must be named once each"),
    ("gpio:12,12", "the pins must be named once each"),
    ("usb:3", "must be serial:PORT[,baud]"),
])
def test_a_belt_out_spec_that_names_nothing_is_one_line(spec, message):
    with pytest.raises(ParameterError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_belt_out(spec)
    assert parse_belt_out("serial:/dev/ttyACM0") == ("serial", ("/dev/ttyACM0", 115200))
    assert parse_belt_out("serial:loop://,9600") == ("serial", ("loop://", 9600))
    assert parse_belt_out("gpio:12,13,GPIO18") == ("gpio", [12, 13, "GPIO18"])


@pytest.mark.parametrize("module, spec, extra", [("serial", "serial:/dev/ttyACM0", "sonify[belt-serial]"),
                                                 ("gpiozero", "gpio:12", "sonify[belt-gpio]")])
def test_a_missing_extra_is_one_line_naming_it(monkeypatch, module, spec, extra):
    monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    with pytest.raises(DeviceError) as e:
        open_belt_out(spec)
    assert f"pip install '{extra}'" in str(e.value) and "\n" not in str(e.value)


def test_a_serial_port_that_cannot_open_is_one_line():
    pytest.importorskip("serial", reason="pyserial is the belt-serial extra (pip install 'sonify[belt-serial]')")
    with pytest.raises(DeviceError, match=r"--belt-out serial:/no/such/tty: cannot open the port"):
        open_belt_out("serial:/no/such/tty")


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Lines:
    name, error = "test", None

    def __init__(self):
        self.got = []

    def rows(self, rows):
        self.got += [("row",) + tuple(r) for r in rows]
        return True

    def keepalive(self):
        self.got.append(("k",))

    def all_off(self):
        self.got.append(("off",))

    def close(self):
        self.got.append(("close",))


def test_the_renderer_runs_on_the_wall_clock_between_frames_and_a_timeout_switches_off():
    """Kick and minimum on-time end between frames (advanced by the clock, not by the next frame);
    no frame for the timeout: every motor off; a keep-alive at least every 100 ms; stop: off, closed."""
    from sonify.cues import HapticFrame

    clock, drv = Clock(), Lines()
    belt = LiveBelt(drv, BeltParams(kick_ms=20.0, min_on_ms=30.0), None, 0.5, lambda line: None, clock=clock)
    belt.feed(100.0, HapticFrame((0.25, 0.0)))
    assert [r[1:] for r in drv.got] == [(0.0, 0, 1.0), (0.0, 1, 0.0)]  # the kick first
    clock.t = 100.025
    belt.tick()
    assert drv.got[-1][1:] == (pytest.approx(0.02), 0, 0.25)  # the kick ended at its time on the clock, no frame
    sent = [100.025]
    while clock.t < 100.49:  # the belt thread's ticks, every 5 ms
        clock.t += 0.005
        n = len(drv.got)
        belt.tick()
        if len(drv.got) > n:
            sent.append(clock.t)
    assert drv.got[3:] == [("k",)] * 4 and max(np.diff(sent)) <= 0.1 + 0.0051  # a line at least every 100 ms
    while clock.t < 100.51:
        clock.t += 0.005
        belt.tick()
    rows = [r for r in drv.got if r[0] == "row"]
    assert rows[-1][2:] == (0, 0.0) and 0.5 < rows[-1][1] <= 0.51 and belt.counts["sensor_lost"] == 1
    belt.feed(100.7, HapticFrame((0.0, 1.0)))
    assert drv.got[-1][1:] == (pytest.approx(0.7), 1, 1.0)  # back on when frames return
    belt.stop()
    assert drv.got[-2:] == [("off",), ("close",)]
    rows = [r for r in drv.got if r[0] == "row"]
    assert rows[-1][2:] == (1, 0.0) and rows[-1][1] == pytest.approx(0.73)  # held its 30 ms, then off
    assert belt.schedule().rows() == [r[1:] for r in rows]  # the record is what was sent
    belt.stop()
    assert drv.got.count(("close",)) == 1


def mock_pins():
    gz = pytest.importorskip("gpiozero", reason="gpiozero is the belt-gpio extra (pip install 'sonify[belt-gpio]')")
    from gpiozero.pins.mock import MockFactory, MockPWMPin

    old = gz.Device.pin_factory
    gz.Device.pin_factory = MockFactory(pin_class=MockPWMPin)
    return gz, old


@pytest.mark.live
def test_gpio_pins_follow_the_schedule_and_go_off_at_the_end(tmp_path, jack_server):
    gz, old = mock_pins()
    pins = [12, 13, 18, 19]
    try:
        st = session(tmp_path, belt_out="gpio:" + ",".join(map(str, pins))).run()
        states = {m: gz.Device.pin_factory.pin(p).states for m, p in enumerate(pins)}
    finally:
        gz.Device.pin_factory.close()
        gz.Device.pin_factory = old
    rows = read_rows(tmp_path / "belt.csv")
    assert st["belt"]["out"] == "gpio:12,13,18,19" and st["belt"]["rows"] == len(rows)
    assert {m for _, m, _ in rows} == {0, 1, 2, 3} and any(0 < d < 1 for _, _, d in rows)
    for m in range(4):
        mine = [(t, d) for t, mm, d in rows if mm == m]
        changes = [(t, d) for (t, d), prev in zip(mine, [0.0] + [d for _, d in mine]) if d != prev]
        got = [float(s.state) for s in states[m]]
        assert got == [0.0] + [d for _, d in changes], (m, got, changes)  # each pin: the schedule's duties
        assert got[-1] == 0.0 and len(got) >= 3  # on at some point, off at the end
        # ... at the schedule's times (MockPin stamps each change with the seconds since the one before)
        gaps = [s.timestamp for s in states[m]][2:]
        assert np.all(np.abs(np.array(gaps) - np.diff([t for t, _ in changes])) < 0.25), (gaps, changes)


class Stalling:
    """The wall scene's grids at 15 fps until ``stall_s``, then nothing until closed (a camera
    unplugged); ``identity`` as a source has one."""

    identity = {"kind": "given"}

    def __init__(self, scene, stall_s):
        from sonify.scene import Scene

        self.scene, self.stall_s, self.closed = Scene.load(scene), stall_s, False

    def close(self):
        self.closed = True

    def __iter__(self):
        start = time.perf_counter()
        i = 0
        while not self.closed:
            t = i / 15
            if t >= self.stall_s:
                time.sleep(0.01)
                continue
            wait = start + t - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            yield start + t, self.scene.grid(12, 16, t)
            i += 1


@pytest.mark.live
@pytest.mark.parametrize("how", ["sensor lost", "pipeline failing"])
def test_motors_go_off_when_frames_stop_coming(tmp_path, jack_server, monkeypatch, how):
    """The sensor lost (no frame) or the pipeline failing on every frame: every motor off within
    the timeout (0.5 s) plus 0.2 s of the last frame fed, while the audio goes on."""
    scene = wall_scene(tmp_path / "w.toml", 8.0)
    if how == "sensor lost":
        s = session(tmp_path, source=Stalling(scene, 3.6), duration_s=5.0)
    else:
        s = session(tmp_path, source=Stalling(scene, 60.0), duration_s=5.0)
        step = s.conductor.step

        def failing(frame, force=False):
            if frame is not None and frame[1].t >= 3.6:
                raise RuntimeError("broken")
            return step(frame, force)

        monkeypatch.setattr(s.conductor, "step", failing)
    st = s.run()
    rows = read_rows(tmp_path / "belt.csv")
    on = [(t, m) for t, m, d in rows if d > 0 and t < 3.6]
    assert on, rows  # the wall at 1.6 m: motors were on before
    last_frame = 3.6 - 1 / 15
    off = [t for t, m, d in rows if t > last_frame]
    assert off and all(d == 0.0 for t, m, d in rows if t > last_frame), rows
    assert last_frame + 0.5 <= min(off) <= last_frame + 0.5 + 0.2, (off, rows)
    assert st["callbacks"] > 5.0 * 48000 / 256 * 0.8  # the audio went on
    if how == "pipeline failing":
        assert st["errors"]["pipeline"] > 10
    else:
        assert st["belt"]["sensor_lost"] == 1


def test_the_handshake_names_the_version_and_the_timeouts():
    assert handshake() == "sonify-belt 1 keepalive_ms=100 timeout_ms=300"


@pytest.mark.live
def test_a_crash_of_the_session_switches_the_motors_off(tmp_path, jack_server, monkeypatch):
    """An exception in the session's main loop (a bug) still ends with every motor off and the
    driver closed, and leaves no --belt-record behind."""
    import sonify.live.belt_out as belt_out

    drv = Lines()
    monkeypatch.setattr(belt_out, "open_belt_out", lambda spec, pwm_hz=200.0: drv)
    s = session(tmp_path, belt_out="serial:test", scene_s=8.0)
    check = s._check_pace

    def crash(wall, final=False):
        if wall > 1.5:
            raise RuntimeError("a bug")
        check(wall, final)

    monkeypatch.setattr(s, "_check_pace", crash)
    with pytest.raises(RuntimeError, match="a bug"):
        s.run()
    rows = [r[1:] for r in drv.got if r[0] == "row"]
    assert any(d > 0 for _, _, d in rows)  # the wall 7 - 1.5 * 1.5 = 4.75 m ahead: a motor on
    last = {m: d for _, m, d in rows}
    assert all(d == 0.0 for d in last.values()) and drv.got[-2:] == [("off",), ("close",)]
    assert not (tmp_path / "belt.csv").exists()
