"""The conductor: remote actions at frame boundaries, mute, failing frames, the grid to make."""

import numpy as np
import pytest

from sonify.cues import Cues, Event
from sonify.preset import GridParams
from sonify.session.slots import build_slots

from session.sessiontools import Driver, one_cell_grid


class Failing:
    def encode(self, grid, state):
        raise ValueError("bad frame")


def test_a_failing_encoder_is_counted_said_once_and_the_audio_goes_on():
    d = Driver(["visual-system"])
    lines = []
    d.conductor.log = lines.append
    d.play(0.2)
    d.slots[0].resolved.encoder = Failing()
    x = d.play(0.3)  # 30 frames, all failing
    assert d.conductor.counts["encoder_errors"] == 30 and d.conductor.counts["errors"] == 0 and len(lines) == 1
    assert lines[0].startswith("sonify: warning: sonify's own encoder 'tonal' (sonify ")
    assert "raised ValueError: bad frame on the frame at t = " in lines[0]
    assert lines[0].endswith("the last good cues go on (the failures are counted)")
    assert np.abs(x[-4800:]).max() > 0.05  # the last good frame still sounds
    assert d.conductor.step((0.0, one_cell_grid())) is None


def test_a_failing_frame_elsewhere_is_counted_logged_at_most_every_5_s_and_the_audio_goes_on():
    d = Driver(["visual-system"])
    lines = []
    d.conductor.log = lines.append
    d.play(0.2)

    def failing(cues):
        raise ValueError("bad frame")

    d.slots[0].engine.prepare = failing
    x = d.play(0.3)  # 30 frames, all failing after the encoder
    assert d.conductor.counts["errors"] == 30 and d.conductor.counts["encoder_errors"] == 0 and len(lines) == 1
    assert "pipeline error (ValueError: bad frame); audio continues" in lines[0]
    assert np.abs(x[-4800:]).max() > 0.05


def test_mute_silences_the_voices_keeps_the_alerts_and_turns_the_belt_off():
    d = Driver(["visual-system"])
    real = d.slots[0].resolved.encoder

    class Alerting:
        def new_state(self):
            return real.new_state()

        def encode(self, grid, state):
            c = real.encode(grid, state)
            return Cues(c.t, c.bank, c.haptic, (Event("no_free_path", grid.t),))

    d.slots[0].resolved.encoder = Alerting()
    d.state.muted = True
    h = d.conductor.step((0.0, one_cell_grid()))
    assert h.quiet and [e.name for e in h.events] == ["no_free_path"]
    assert len(h.prepared.waves) == 1 and not np.any(h.prepared.gains)  # the alert's earcon, no voice gain
    assert d.conductor.haptic is None


def test_a_switch_resets_the_new_presets_encoder_state_and_grids_follow_the_current_preset():
    d = Driver(["visual-system", "varde-belt", "quiet"])
    assert d.conductor.grid_params().rows == 15
    old = d.slots[1].state
    d.press_program(1)
    d.play(0.02)
    assert d.state.index == 1 and d.conductor.counts["switches"] == 1
    assert d.slots[1].state is not old
    assert d.conductor.grid_params().rows == 12  # varde-belt's [grid]
    d.press_program(2)
    d.play(0.02)
    assert d.slots[2].quiet and d.conductor.grid_params().rows == 15  # quiet: the first real preset's


def test_a_session_of_quiet_alone_grids_with_the_defaults():
    from sonify.remote.control import ControlState
    from sonify.session.conductor import Conductor
    from sonify.session.mixer import Mixer

    slots = build_slots(["quiet"], [], 256)
    cond = Conductor(slots, Mixer(slots, 0), ControlState(n_presets=1))
    assert cond.grid_params() == GridParams()
    h = cond.step((0.0, one_cell_grid()))
    assert h.quiet and h.prepared is slots[0].empty and h.frame


@pytest.mark.parametrize("frame", [False, True])
def test_a_control_change_without_a_frame_hands_over_only_when_something_changed(frame):
    d = Driver(["visual-system", "quiet"])
    assert d.conductor.step(None) is None  # nothing pending: nothing handed over
    d.press_program(1)
    h = d.conductor.step((0.0, one_cell_grid()) if frame else None)
    assert h is not None and h.slot == 1 and h.frame is frame
