"""sonify.testing.check_encoder: every built-in passes, and every rule fails on an encoder that
breaks it (a conforming toy encoder with one edit of its source per case)."""

import importlib.util
import itertools
import sys

import numpy as np
import pytest

from sonify.encoders import available
from sonify.testing import FRAME_BUDGET_MS, check_encoder

TOY = '''"""A toy encoder that keeps the plug-in contract."""
from dataclasses import dataclass

import numpy as np

from sonify.encoders import Cues, Encoder, Event, HapticFrame, ParameterError, VoiceArrays, param


@dataclass(frozen=True)
class ToyParams:
    max_distance_m: float = param(4.0, gt=0, max=100, doc="nearer than this sounds, m")
    min_distance_m: float = param(0.5, gt=0, max=100, doc="full level here and nearer, m")
    freq_hz: float = param(440.0, min=20, max=10000, doc="pitch of the voices, Hz")
    motors: int = param(4, min=1, max=16, doc="belt motors, left to right")
    label: str = param("toy", doc="a name")

    def validate(self):
        if self.min_distance_m >= self.max_distance_m:
            raise ParameterError("min_distance_m must be < max_distance_m")


class ToyEncoder(Encoder):
    name = "toy"
    description = "Toy: one voice per near column, a belt of the nearest per sector"
    Params = ToyParams
    event_names = {"toy_close": "something nearer than min_distance_m"}

    def new_state(self):
        return {"close": False}

    def encode(self, grid, state):
        p = self.params
        d = grid.distance
        known = ~np.isnan(d)
        near = np.where(known, d, np.inf).min(axis=0)
        cols = np.flatnonzero(near <= p.max_distance_m)
        span = p.max_distance_m - p.min_distance_m
        gain = 1.0 - (np.clip(near[cols], p.min_distance_m, p.max_distance_m) - p.min_distance_m) / span
        gain = 0.1 + 0.9 * gain
        az = grid.azimuths_deg()[cols]
        voices = VoiceArrays([("col", int(c)) for c in cols], np.full(len(cols), p.freq_hz), gain, az)
        sectors = np.array_split(near, p.motors)
        duty = tuple(float(s.min() <= p.max_distance_m) if len(s) else 0.0 for s in sectors)
        events = []
        if not known.any():
            events.append(Event("no_depth", grid.t))
        close = bool(near.min() <= p.min_distance_m)
        if close and not state["close"]:
            events.append(Event("toy_close", grid.t, {"distance_m": float(near.min())}))
        state["close"] = close
        return Cues(grid.t, voices, HapticFrame(duty), events)
'''

#: rule -> (text in TOY, its replacement) that breaks only that rule (checked before it in order).
BREAKS = {
    "class": ("class ToyEncoder(Encoder):", "class ToyEncoder:"),
    "class/abstract": ("    def encode(self, grid, state):", "    def encode_(self, grid, state):"),
    "name": ('name = "toy"', 'name = "My Toy"'),
    "name/description": ('description = "Toy:', 'description = "Toy\\n:'),
    "params": ("@dataclass(frozen=True)", "@dataclass"),
    "params/doc": ('label: str = param("toy", doc="a name")', 'label: str = param("toy")'),
    "params/type": ('label: str = param("toy", doc="a name")', 'label: list = param(None, doc="a name")'),
    "params/default": ('    label: str = param("toy", doc="a name")\n', ""),  # see below
    "table": ('label: str = param("toy", doc="a name")', 'label: str = param(None, doc="a name")'),
    "validate": ("raise ParameterError(\"min_distance_m", "raise ValueError(\"min_distance_m"),
    "validate/encode": ("        span = p.max_distance_m - p.min_distance_m\n",
                        "        span = p.max_distance_m - p.min_distance_m\n        1 / (p.motors - 1)\n"),
    "validate/defaults": ("if self.min_distance_m >= self.max_distance_m:", "if self.min_distance_m < self.max_distance_m:"),
    "grids": ("        cols = np.flatnonzero(", "        edge = near[1]  # a bug on one-column grids\n        cols = np.flatnonzero("),
    "grids/refused": ("        p = self.params\n", "        p = self.params\n        if grid.rows > 2:\n"
                      "            raise ParameterError('too fine a grid')\n"),
    "cues": ("return Cues(grid.t, voices", "return Cues(grid.t + 0.001, voices"),
    "voices": ("np.full(len(cols), p.freq_hz)", "np.full(len(cols), p.freq_hz / 30)"),
    "voices/gain": ("gain = 0.1 + 0.9 * gain", "gain = 0.1 + 1.9 * gain"),
    "haptic": ("sectors = np.array_split(near, p.motors)", "sectors = np.array_split(near, max(1, grid.cols // 4))"),
    "events": ('Event("toy_close"', 'Event("toy_near"'),
    "events/session": ('Event("no_depth", grid.t)', 'Event("sensor_lost", grid.t)'),
    "events/samples": ('{"distance_m": float(near.min())}', '{"wave": [0.0] * 1000}'),
    "events/time": ('Event("toy_close", grid.t,', 'Event("toy_close", grid.t + 1,'),
    "engine": ("np.full(len(cols), p.freq_hz), gain, az)", "np.full(len(cols), p.freq_hz), gain, az, timbre='noise')"),
    "engine/oscillators": ('voices = VoiceArrays([("col", int(c)) for c in cols], np.full(len(cols), p.freq_hz), gain, az)',
                           'voices = VoiceArrays([("n", i) for i in range(300)], 100.0 + np.arange(300), np.full(300, 0.1), '
                           'np.zeros(300))'),
    "unknown": ("        if not known.any():\n            events.append(Event(\"no_depth\", grid.t))\n", ""),
    "obstacle": ("near = np.where(known, d, np.inf)", "near = np.where(known, np.inf, np.inf)"),
    "state": ('if close and not state["close"]:', 'if close and not getattr(self, "was", False):'),
    "state/shared": ('        return {"close": False}', '        return SHARED'),
    "deterministic": ("gain = 0.1 + 0.9 * gain", "gain = 0.1 + 0.9 * gain * self.k"),
    "row-labels": ("    def new_state(self):", "    def row_frequencies_hz(self, rows):\n        return [440.0]\n\n"
                   "    def new_state(self):"),
    "no-synthesis": ("import numpy as np\n", "import numpy as np\nimport soundfile\n"),
    "imports": ("import numpy as np\n", "import numpy as np\nimport sonify.preset\n"),
    "time": ("        p = self.params\n", "        p = self.params\n        import time\n        time.sleep(0.03)\n"),
}
#: extra edits a case needs besides its break (module-level helpers)
EXTRA = {
    "state": ('state["close"] = close', 'state["close"] = close\n        self.was = close'),
    "state/shared": ("class ToyEncoder(Encoder):", 'SHARED = {"close": False}\n\n\nclass ToyEncoder(Encoder):'),
    "deterministic": ("    def new_state(self):", "    COUNT = itertools.count(1)\n\n    def __init__(self, params=None):\n"
                      "        super().__init__(params)\n        self.k = 1.0 / next(self.COUNT)\n\n"
                      "    def new_state(self):"),
    "params/default": ("    max_distance_m: float = param(4.0,", "    label: str\n    max_distance_m: float = param(4.0,"),
}
_counter = itertools.count()


def load_toy(tmp_path, source=TOY):
    """Import ``source`` as a fresh module from a file (so inspect can read its imports)."""
    name = f"toy_encoder_{next(_counter)}"
    path = tmp_path / f"{name}.py"
    path.write_text(source.replace("import numpy as np\n", "import itertools\n\nimport numpy as np\n", 1))
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module.ToyEncoder


@pytest.mark.parametrize("name", sorted(available()))
def test_every_builtin_encoder_passes(name):
    report = check_encoder(available()[name])
    assert report.grids > 300 and report.parameter_sets > 10
    assert report.time_ratio > 0 and report.encode_ms > 0
    print(report)


def test_the_toy_encoder_passes(tmp_path):
    report = check_encoder(load_toy(tmp_path))
    assert report.events == {"no_depth", "toy_close"}
    assert report.refused_shapes == []
    assert str(FRAME_BUDGET_MS) in str(report) or f"{FRAME_BUDGET_MS:g}" in str(report)


def test_an_instance_and_a_table_are_checked_as_given(tmp_path):
    cls = load_toy(tmp_path)
    check_encoder(cls(cls.Params(freq_hz=880.0)))
    check_encoder(cls, table={"freq_hz": 660.0})
    with pytest.raises(AssertionError, match=r"rule 'table': .*unknown key 'nope'"):
        check_encoder(cls, table={"nope": 1})


@pytest.mark.parametrize("case", sorted(BREAKS))
def test_each_rule_fails_on_an_encoder_that_breaks_it(tmp_path, case):
    source = TOY
    for old, new in filter(None, (EXTRA.get(case), BREAKS[case])):
        assert old in source, f"the edit for {case} no longer applies to the toy source"
        source = source.replace(old, new, 1)
    rule = case.partition("/")[0]
    with pytest.raises(AssertionError, match=rf"check_encoder\(.*\): rule '{rule}': "):
        check_encoder(load_toy(tmp_path, source))


ARGMIN = '''"""A nearest-obstacle tone that takes np.argmin over the raw distances."""
from dataclasses import dataclass

import numpy as np

from sonify.encoders import Cues, Encoder, Event, Voice, param


@dataclass(frozen=True)
class ArgminParams:
    far_m: float = param(4.0, gt=0, max=50, doc="silent beyond this, m")


class ToyEncoder(Encoder):
    name = "argmin"
    description = "One tone toward the nearest cell, louder when nearer"
    Params = ArgminParams

    def encode(self, grid, state):
        d = grid.distance
        events = [Event("no_depth", grid.t)] if np.isnan(d).all() else []
        i = int(np.argmin(d))   # NEAREST
        nearest = float(d.flat[i])
        voices = []
        if nearest <= self.params.far_m:
            az = float(grid.azimuths_deg()[i % grid.cols])
            voices.append(Voice("nearest", 660.0, 1.0 / (1.0 + nearest), az))
        return Cues(grid.t, voices, None, events)
'''


def test_an_encoder_silenced_by_one_unknown_cell_fails_and_its_nan_safe_twin_passes(tmp_path):
    """np.argmin over distances with NaN returns a NaN cell: the tone goes silent for a 1 m wall as
    soon as one cell is unknown. The clean wall and pole still sound, so only the views with
    unknown cells beside the obstacle catch it; ignoring NaN (np.nanargmin) passes every rule."""
    with pytest.raises(AssertionError, match=r"rule 'obstacle': the 'wall-1m-one-unknown' view gives no cue"):
        check_encoder(load_toy(tmp_path, ARGMIN))
    safe = ARGMIN.replace("int(np.argmin(d))   # NEAREST",
                          "int(np.argmin(np.where(np.isnan(d), np.inf, d)))")
    assert safe != ARGMIN
    check_encoder(load_toy(tmp_path, safe))


def test_the_unknown_beside_views_keep_their_obstacle_and_an_unknown_cell():
    from sonify.testing.views import ODD_SHAPES, STANDARD_SHAPES, content_grids

    for shape in STANDARD_SHAPES + ODD_SHAPES:
        views = content_grids(shape, (60.0, 45.0))
        wall, pole = views["wall-1m-one-unknown"].distance, views["pole-0.5m-unknown-beside"].distance
        assert np.nanmin(wall) == 1.0 and np.nanmin(pole) == 0.5
        if shape[0] * shape[1] > 1:
            assert np.isnan(wall).sum() == 1
        if shape[1] >= 3:
            assert np.isnan(pole).any()
