"""sonify.guard in-process: what counts as a broken contract, and who is blamed for it (a plug-in's
distribution in one line; sonify's own encoder as a bug of ours, except for the time budget)."""

import numpy as np
import pytest

from sonify import guard
from sonify.cues import Cues, Event, Voice, VoiceArrays
from sonify.encoders.base import Encoder
from sonify.encoders.registry import Origin
from sonify.errors import ParameterError, PluginError
from sonify.grid import DepthGrid

PLUGIN = Origin("some-plug", "1.2.3", "some:Enc")
OURS = Origin("sonify", "9.9", "encoders.tonal:TonalEncoder")


def grid(t=0.5):
    d = np.full((3, 4), np.inf, np.float32)
    d[1, 2] = 1.5
    return DepthGrid(d, np.ones((3, 4)), 60.0, 45.0, t=t, masks={"hole": np.zeros((3, 4), bool)},
                     columns={"ground_clear_m": np.full(4, 5.0)})


class Fn(Encoder):
    name = "fn"

    def __init__(self, fn):
        super().__init__()
        self.fn = fn

    def encode(self, g, state):
        return self.fn(g)


def run(fn, origin=PLUGIN, budget_s=None, g=None):
    return guard.encode(Fn(fn), "fn", origin, g or grid(), {}, budget_s)


def test_a_valid_frame_passes_through_unchanged():
    cues = Cues(0.5, [Voice("a", 440.0, 0.5)], None, [Event("hole", 0.5, {"distance_m": 1.5})])
    assert run(lambda g: cues) is cues


def test_the_digest_sees_every_kind_of_change():
    g = grid()
    before = guard.digest(g)
    assert guard.digest(g) == before and guard.digest(grid()) == before
    for change in (lambda: g.distance.setflags(write=True) or g.distance.__setitem__((0, 0), 2.0),
                   lambda: g.masks.__setitem__("extra", np.zeros((3, 4), bool)),
                   lambda: object.__setattr__(g, "t", 7.0)):
        change()
        assert guard.digest(g) != before
        before = guard.digest(g)


@pytest.mark.parametrize("fn, broke", [
    (lambda g: 1 / 0, "raised ZeroDivisionError: division by zero on the frame at t = 0.500 s"),
    (lambda g: (_ for _ in ()).throw(SystemExit(3)), "raised SystemExit: 3"),
    (lambda g: None, "returned None instead of a Cues"),
    (lambda g: "cues", "returned a str instead of a Cues"),
    (lambda g: Cues(g.t, [Voice("a", 440.0, 0.1)], None, ["hole"]), "emitted an event of type str"),
    (lambda g: Cues(g.t, (), None, [Event("sensor_lost", g.t)]), "which only the session itself raises"),
    (lambda g: Cues(g.t, (), None, [Event("hole", float("nan"))]), "not a finite time"),
    (lambda g: Cues(g.t, (), None, [Event("hole", g.t, {"x": "y" * 2000})]), "bytes of data (at most 1024)"),
    (lambda g: Cues(g.t, (), None, [Event(3, g.t)]), "is not a non-empty string"),
])
def test_each_broken_rule_names_the_plugin(fn, broke):
    with pytest.raises(PluginError) as e:
        run(fn)
    text = str(e.value)
    assert text.startswith("encoder 'fn' from plug-in some-plug 1.2.3 ") and broke in text, text
    assert "\n" not in text and text.endswith("report it to the authors of some-plug")


def test_a_plugins_own_refusal_is_named_too():
    def refuse(g):
        raise ParameterError("the grid is too coarse for the corridor")

    with pytest.raises(PluginError, match="from plug-in some-plug 1.2.3 refused the frame at t = 0.500 s: the grid"):
        run(refuse)


def test_sonify_s_own_encoder_breaking_the_contract_is_a_bug_of_ours():
    with pytest.raises(guard.EncoderBug, match="sonify's own encoder 'fn' \\(sonify 9.9\\) returned None") as e:
        run(lambda g: None, OURS)
    assert not isinstance(e.value, PluginError)
    with pytest.raises(guard.EncoderBug) as e:
        run(lambda g: [][1], OURS)
    assert isinstance(e.value.__cause__, IndexError)  # the traceback shows where it failed
    with pytest.raises(ParameterError, match="too coarse"):  # its one-line refusals stay what they were
        run(lambda g: (_ for _ in ()).throw(ParameterError("too coarse")), OURS)


def test_the_budget_names_the_measured_time_for_anyone():
    import time

    def slow(g):
        time.sleep(0.06)
        return Cues(g.t)

    for origin, who in ((PLUGIN, "encoder 'fn' from plug-in some-plug 1.2.3"), (OURS, "sonify's own encoder 'fn'")):
        with pytest.raises(PluginError) as e:
            run(slow, origin, budget_s=0.02)
        took = float(str(e.value).split(" took ")[1].split(" ms")[0])
        assert str(e.value).startswith(who) and took >= 55 and "over the budget of 20 ms per frame" in str(e.value)
    assert run(slow, PLUGIN, budget_s=None).t == 0.5  # no budget (live): no limit


def test_constructor_and_new_state_failures_are_named():
    with pytest.raises(PluginError, match="some-plug 1.2.3 failed in new_state\\(\\): it raised KeyError"):
        guard.call("fn", PLUGIN, "new_state()", lambda: {}["k"])
    assert guard.call("fn", PLUGIN, "new_state()", dict) == {}


def test_a_plugin_that_writes_its_grid_is_caught_and_ours_are_not_digested(monkeypatch):
    def write(g):
        g.distance.setflags(write=True)
        g.distance[0, 0] = 0.5
        return Cues(g.t)

    with pytest.raises(PluginError, match="changed its input grid on the frame at t = 0.500 s"):
        run(write)
    for field in ("freq_hz", "gain"):  # the min/max form of the voice check
        for bad in (float("nan"), float("inf"), -1.0):
            def spoil(g):
                cues = Cues(g.t, [Voice("a", 440.0, 0.5), Voice("b", 440.0, 0.5)])
                getattr(cues.bank, field)[1] = bad
                return cues

            with pytest.raises(PluginError, match="not finite positive numbers"):
                run(spoil)
    calls = []
    monkeypatch.setattr(guard, "digest", lambda g: calls.append(g) or b"")
    run(lambda g: Cues(g.t), OURS)
    assert calls == []  # sonify's own encoders only read: no hashing of the grid per frame
    run(lambda g: Cues(g.t), PLUGIN)
    assert len(calls) == 2


@pytest.mark.parametrize("name", ["tonal", "scan", "objects", "nearest", "freespace", "varde-belt", "ring-belt",
                                  "lechal"])
def test_sonify_s_own_encoders_never_change_their_grid(name):
    """Why the guard may skip the digest for them: every built-in, on the conformance views and a
    walk with ground evidence (the walkable-space paths), leaves the grid as it found it."""
    from importlib.resources import files

    from sonify.encoders.registry import available, origin
    from sonify.scene import Scene
    from sonify.testing import content_grids, stream

    assert guard.is_builtin(origin(name))
    enc = available()[name]()
    scene = Scene.load(str(files("sonify") / "data" / "demo-street.toml"))
    grids = list(content_grids((15, 16), (60.0, 45.0)).values()) + stream()[:20]
    grids += [scene.grid(15, 16, t) for t in (0.0, 1.0, 2.0)]
    state = enc.new_state()
    for g in grids:
        before = guard.digest(g)
        enc.encode(g, state)
        assert guard.digest(g) == before


class Many(Fn):
    """An encoder offering encode_many: ``many(grids, state)`` is what it returns for a chunk."""

    def __init__(self, many):
        super().__init__(lambda g: Cues(g.t))
        self.many = many

    def encode_many(self, grids, state):
        return self.many(grids, state)


def run_many(many, origin=PLUGIN, budget_s=None, frames=3):
    return guard.encode_many(Many(many), "fn", origin, [grid(0.5 + i) for i in range(frames)], {}, budget_s)


def test_encode_many_is_checked_frame_by_frame():
    assert [c.t for c in run_many(lambda gs, s: [Cues(g.t) for g in gs])] == [0.5, 1.5, 2.5]
    with pytest.raises(PluginError, match="some-plug 1.2.3 returned 2 results from encode_many for 3 frames"):
        run_many(lambda gs, s: [Cues(g.t) for g in gs[:2]])
    with pytest.raises(PluginError, match="returned a NoneType from encode_many"):
        run_many(lambda gs, s: None)
    with pytest.raises(PluginError, match="returned None instead of a Cues on the frame at t = 1.500 s"):
        run_many(lambda gs, s: [Cues(gs[0].t), None, Cues(gs[2].t)])
    def bad_gain(gs, s):
        banks = [VoiceArrays(["a"], [440.0], [0.5], [0.0]) for _ in gs]
        banks[2].gain[0] = float("nan")                     # (set after the constructor's own check)
        return [Cues(g.t, b) for g, b in zip(gs, banks)]
    with pytest.raises(PluginError, match="frequencies or gains that are not finite positive numbers on the frame at t = 2.500"):
        run_many(bad_gain)
    with pytest.raises(PluginError, match="emitted the event 'preset', which only the session .* at t = 1.500 s"):
        run_many(lambda gs, s: [Cues(g.t, [Voice("a", 440.0, 0.5)], None, [Event("preset", g.t)] if i else [])
                                for i, g in enumerate(gs)])
    with pytest.raises(PluginError, match="raised KeyError: 'k' in encode_many on the frames at t = 0.500 .. 2.500 s"):
        run_many(lambda gs, s: {}["k"])
    with pytest.raises(PluginError, match="refused the frames at t = 0.500 .. 2.500 s: the grid"):
        run_many(lambda gs, s: (_ for _ in ()).throw(ParameterError("the grid")))

    def write(gs, s):
        gs[1].distance.setflags(write=True)
        gs[1].distance[0, 0] = 7.0
        return [Cues(g.t) for g in gs]
    with pytest.raises(PluginError, match="changed its input grid on the frame at t = 1.500 s"):
        run_many(write)
    with pytest.raises(guard.EncoderBug, match="sonify's own encoder 'fn' .* returned None instead of a Cues"):
        run_many(lambda gs, s: [None] * 3, OURS)


def test_encode_many_budget_is_per_frame_and_one_frame_is_encode():
    import time

    def slow(gs, s):
        time.sleep(0.03 * len(gs))
        return [Cues(g.t) for g in gs]
    assert len(run_many(slow, budget_s=0.05)) == 3          # 90 ms for 3 frames: within 50 ms each
    with pytest.raises(PluginError, match="on the 3 frames at t = 0.500 .. 2.500 s, over the budget of 20 ms per frame"):
        run_many(slow, budget_s=0.02)
    seen = []
    guard.encode_many(Many(lambda gs, s: seen.append(len(gs))), "fn", PLUGIN, [grid()], {})
    assert seen == []                                         # one frame: encode itself
