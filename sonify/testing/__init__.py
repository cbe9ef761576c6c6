"""Conformance checks for encoder plug-ins: call :func:`check_encoder` from a plug-in's own tests.

``check_encoder(MyEncoder)`` builds the encoder from its ``Params`` defaults (or from a preset
table, or takes an instance) and checks the plug-in contract of ``docs/encoders.md`` rule by rule.
A broken rule raises ``AssertionError("check_encoder(<name>): rule '<rule>': <what went wrong>")``;
a pass returns an :class:`EncoderReport` (what was tried, what the encoder refused, its speed).

The rules, in the order they are checked:

``class``          an :class:`~sonify.encoders.base.Encoder` subclass, not abstract.
``name``           ``name`` a short lower-case word (``[a-z0-9][a-z0-9_-]*``, as presets and entry
                   points spell it); ``description`` one non-empty line.
``params``         ``Params`` a frozen dataclass; every field has a default, was made with
                   :func:`sonify.params.param` with a ``doc``, and has a type a TOML table can fill
                   (bool, int, float, str or ``tuple[<one of those>, ...]``).
``validate``       (1) ``validate()``, if Params has one, passes on the defaults.
``table``          built from a table as presets are (:func:`sonify.params.build`): the defaults
                   survive a round trip through a table, a misspelt key and a value of the wrong
                   type are refused with a one-line :class:`~sonify.errors.ParameterError`.
``no-synthesis``   the encoder's module imports no audio library nor sonify's renderers.
``imports``        of sonify, the encoder's module imports only the leaves (sonify.grid, .cues,
                   .params, .errors, .scene, .files, .objects) and sonify.encoders modules.
``grids``          15x16 and 32x40 grids are always encoded; a 1x1 grid and other odd shapes may be
                   refused, but only with a one-line ParameterError (a grid too coarse for a region).
``cues``           a Cues at the grid's time, for every grid: all unknown (NaN), all free (+inf),
                   a wall at 1 m, a pole at 0.5 m, a ground ramp, random mixes (one with random
                   confidence), a hole mask, the wall and the pole with unknown cells beside them, far (50 m) and tiny (1 cm) distances, at three fields
                   of view (60x45, 120x90 and 10x8 degrees).
``voices``         every voice's frequency finite and within 20 Hz..20 kHz, its gain within 0..1
                   (1 = the engine's reference level: louder only drives the limiter).
``haptic``         a HapticFrame: duty values within 0..1, pulse rates finite and >= 0, and the same
                   number of motors and the same layout in every frame (the belt is fixed hardware).
``events``         names the audio engine has an earcon for, or declared in ``event_names``; never
                   the session's own names (preset, sensor_lost, sensor_resumed, heartbeat); times
                   finite and within the last second up to the frame; data JSON-able, <= 1 KB.
``engine``         the default AudioEngine accepts every frame's cues (known timbres) and needs at
                   most ``max_oscillators`` (256) oscillators (distinct partial pitches) for it.
``unknown``        unknown is never free: an all-unknown view does not give the cues of a free one.
``obstacle``       a wall at 1 m and a pole at 0.5 m straight ahead each give some cue (a voice, a
                   vibration or an event), also with unknown (NaN) cells beside them (the wall with
                   one cell unknown, the pole with an unknown column either side): an encoder that
                   takes ``np.argmin`` over distances with NaN gets NaN and goes silent there.
``state``          ``new_state()`` gives independent states: two 60-frame walks interleaved on one
                   encoder give what each gives alone.
``deterministic``  a second instance, fed the same frames, gives the same cues bit for bit.
``row-labels``     ``row_frequencies_hz(rows)``, when not None, one audible frequency per row.
``validate``       (2) every value at the edges of each field's declared limits (no limits: 0, -1
                   and 10**6) is either refused by ``build`` (limits, then ``validate()``) with a
                   ParameterError, or encodes standard grids into valid cues: whatever a preset
                   may say, ``encode`` never fails on a standard grid.
``time``           the median time per frame on 15x16 grids at most ``max_time_ratio`` (120) times
                   that of a reference pass (a minimal vectorised encoder) timed in the same run, so
                   machine speed cancels out; the report also gives the milliseconds against
                   :data:`FRAME_BUDGET_MS` (2 ms), a target that is reported, not asserted.
"""

from __future__ import annotations

import dataclasses
import json
import statistics
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from sonify.audio.earcons import earcon_waveform
from sonify.audio.engine import AudioEngine, AudioParams
from sonify.cues import Cues, Event, HapticFrame, VoiceArrays, VoiceLayout
from sonify.encoders.base import Encoder
from sonify.errors import ParameterError
from sonify.grid import DepthGrid
from sonify.params import build
from sonify.testing.static import (LEAVES, SYNTHESIS_MODULES, Checker, check_class, check_imports, check_table,
                                   edge_values, field_kinds)
from sonify.testing.views import (FOVS, FPS, ODD_SHAPES, STANDARD_SHAPES, audible, canonical, content_grids, grid,
                                  stream)

__all__ = ["AUDIBLE_HZ", "FRAME_BUDGET_MS", "LEAVES", "MAX_GAIN", "MAX_TIME_RATIO", "SESSION_EVENTS",
           "SYNTHESIS_MODULES", "EncoderReport", "canonical", "check_encoder", "content_grids", "grid",
           "has_earcon", "stream"]

#: Voice frequencies an encoder may ask for, Hz.
AUDIBLE_HZ = (20.0, 20000.0)
#: Largest voice gain (linear, re the engine's reference level).
MAX_GAIN = 1.0
#: Event names the live session raises itself; an encoder must not.
SESSION_EVENTS = ("preset", "sensor_lost", "sensor_resumed", "heartbeat")
#: The per-frame time an encoder may take on a 15x16 grid on the 2-core reference machine (ms):
#: at 15 fps a frame lasts 66.7 ms, of which the stereo front end takes 30-50 ms and the audio side
#: about 1 ms; the encoder gets this share. Reported, not asserted (wall time depends on the machine).
FRAME_BUDGET_MS = 2.0
#: Default bound on (encoder time / reference pass time): the reference pass takes about 17 us
#: per 15x16 frame on the reference machine, so 120x is about the 2 ms budget there (the built-in
#: encoders measure 2-5x).
MAX_TIME_RATIO = 120.0


@dataclass
class EncoderReport:
    """What :func:`check_encoder` tried and measured (all rules passed)."""

    name: str
    grids: int = 0                      # grids encoded
    parameter_sets: int = 0             # parameter sets built and encoded (rule 'validate')
    refused_shapes: list = field(default_factory=list)      # odd shapes refused with a ParameterError
    events: set = field(default_factory=set)                # event names seen
    encode_ms: float = float("nan")     # median per 15x16 frame
    reference_ms: float = float("nan")  # the reference pass, same frames, same run
    time_ratio: float = float("nan")
    notes: list = field(default_factory=list)

    @property
    def within_budget(self) -> bool:
        return self.encode_ms <= FRAME_BUDGET_MS

    def __str__(self) -> str:
        return (f"{self.name}: {self.grids} grids, {self.parameter_sets} parameter sets; refused shapes "
                f"{self.refused_shapes or 'none'}; events {sorted(self.events) or 'none'}; "
                f"{self.encode_ms:.3f} ms per 15x16 frame ({self.time_ratio:.1f}x the reference pass, budget "
                f"{FRAME_BUDGET_MS:g} ms{'' if self.within_budget else ' EXCEEDED on this machine'})")


_FALLBACK_EARCON: np.ndarray | None = None


def has_earcon(name: str, sr: int = 16000) -> bool:
    """Whether the audio engine sounds events ``name`` with an earcon of their own (not the
    generic alert beep every other name gets)."""
    global _FALLBACK_EARCON
    if _FALLBACK_EARCON is None:
        _FALLBACK_EARCON = earcon_waveform(Event("\0no such event", 0.0), sr)
    wave = earcon_waveform(Event(name, 0.0), sr)
    return not (wave.shape == _FALLBACK_EARCON.shape and np.array_equal(wave, _FALLBACK_EARCON))


class _Frames:
    """Per-stream checks of each frame's cues (motor count and layout stay fixed)."""

    def __init__(self, ck: Checker, enc: Encoder, report: EncoderReport, engine: AudioEngine) -> None:
        self.ck, self.enc, self.report, self.engine = ck, enc, report, engine
        self.belt: tuple | None = None
        self.own = dict(getattr(type(enc), "event_names", {}) or {})

    def check(self, cues: Any, grid: DepthGrid, what: str) -> Cues:
        ck = self.ck
        ck.require(isinstance(cues, Cues), "cues", lambda: f"{what}: encode returned {type(cues).__name__}, not Cues")
        ck.require(cues.t == grid.t, "cues", lambda: f"{what}: Cues.t = {cues.t} differs from the grid's t = {grid.t}")
        self.report.grids += 1
        b = cues.bank
        if len(b):
            f, g = b.freq_hz, b.gain
            ck.require(bool(np.all(np.isfinite(f)) and f.min() >= AUDIBLE_HZ[0] and f.max() <= AUDIBLE_HZ[1]),
                       "voices", lambda: f"{what}: frequency {f.min():.6g}..{f.max():.6g} Hz outside "
                       f"{AUDIBLE_HZ[0]:g}..{AUDIBLE_HZ[1]:g} Hz")
            ck.require(bool(np.all(np.isfinite(g)) and g.min() >= 0 and g.max() <= MAX_GAIN), "voices",
                       lambda: f"{what}: gain {g.min():.6g}..{g.max():.6g} outside 0..{MAX_GAIN:g}")
        h = cues.haptic
        if h is not None:
            ck.require(isinstance(h, HapticFrame), "haptic", f"{what}: haptic is {type(h).__name__}, not HapticFrame")
            ck.require(all(0.0 <= x <= 1.0 for x in h.duty), "haptic", lambda: f"{what}: duty {h.duty} outside 0..1")
            ck.require(h.pulse_hz is None or all(np.isfinite(x) and x >= 0 for x in h.pulse_hz), "haptic",
                       lambda: f"{what}: pulse_hz {h.pulse_hz} not finite rates >= 0 Hz")
            belt = (len(h.duty), h.layout)
            if self.belt is None:
                self.belt = belt
            ck.require(belt == self.belt, "haptic", lambda: f"{what}: {belt[0]} {belt[1]} motors after "
                       f"{self.belt[0]} {self.belt[1]} motors in an earlier frame (the belt is fixed hardware)")
        for e in cues.events:
            ck.require(isinstance(e, Event), "events", f"{what}: an event is {type(e).__name__}, not Event")
            ck.require(e.name not in SESSION_EVENTS, "events",
                       f"{what}: event {e.name!r} is the session's own ({', '.join(SESSION_EVENTS)})")
            ck.require(has_earcon(e.name) or e.name in self.own, "events",
                       f"{what}: event {e.name!r} has no earcon and is not declared in {type(self.enc).__name__}"
                       ".event_names")
            ck.require(np.isfinite(e.t) and grid.t - 1.0 <= e.t <= grid.t + 1e-9, "events",
                       f"{what}: event {e.name!r} at t = {e.t} s, not within the second up to the frame "
                       f"(t = {grid.t} s)")
            try:
                text = json.dumps(e.as_json())
            except (TypeError, ValueError) as err:
                ck.fail("events", f"{what}: event {e.name!r} data is not JSON-able ({err})")
            ck.require(len(text) <= 1024, "events",
                       f"{what}: event {e.name!r} data is {len(text)} bytes of JSON; keep it small (<= 1 KB, no samples)")
            self.report.events.add(e.name)
        try:
            prepared = self.engine.prepare(cues)
        except ParameterError as err:
            ck.fail("engine", f"{what}: the audio engine refuses the cues: {err}")
        limit = self.engine.params.max_oscillators
        ck.require(len(prepared.keys) <= limit, "engine",
                   lambda: f"{what}: {len(prepared.keys)} oscillators (distinct partial pitches) > max_oscillators = {limit}")
        return cues


def _validate_defaults(ck: Checker, P: type) -> None:
    check = getattr(P, "validate", None)
    if check is not None:
        ck.require(callable(check), "validate", f"{P.__name__}.validate is not a method")
        try:
            P().validate()
        except ParameterError as err:
            ck.fail("validate", f"the defaults fail their own validate(): {err}")
        except Exception as err:  # noqa: BLE001
            ck.fail("validate", f"validate() on the defaults raised {type(err).__name__}: {err}")


def _check_edges(ck: Checker, cls: type, kinds: dict[str, Any], where: str, report: EncoderReport,
                 engine: AudioEngine) -> None:
    """Rule 'validate': each field at the edges of its limits is refused or encodes (see above)."""
    P = cls.Params
    views = [content_grids(STANDARD_SHAPES[0], FOVS[0])[k] for k in ("unknown", "wall-1m", "pole-0.5m", "mixed")]
    fields = {f.name: f for f in dataclasses.fields(P)}
    for name, kind in kinds.items():
        for value in edge_values(fields[name], kind):
            what = f"{name} = {value!r}"
            try:
                params = build(P, {name: value}, where)
            except ParameterError:
                continue  # refused with a one-line message: what a user would see
            except Exception as err:  # noqa: BLE001
                ck.fail("validate", f"{what}: building the parameters raised {type(err).__name__} ({err}); "
                        "validate() must raise ParameterError")
            enc, frames = cls(params), None
            frames = _Frames(ck, enc, report, engine)
            state = enc.new_state()
            for g in views:
                try:
                    cues = enc.encode(g, state)
                except Exception as err:  # noqa: BLE001
                    ck.fail("validate", f"{what} is accepted, but encode() then raised {type(err).__name__} "
                            f"({err}) on a {g.rows}x{g.cols} grid: refuse it in validate()")
                frames.check(cues, g, what)
            report.parameter_sets += 1


def _run(enc: Encoder, grids: Sequence[DepthGrid], state: Any = None) -> list[Cues]:
    state = enc.new_state() if state is None else state
    return [enc.encode(g, state) for g in grids]


def _reference_pass(layout: VoiceLayout, grid: DepthGrid) -> Cues:
    """A minimal vectorised encoder (a level law per cell) to time the plug-in against."""
    d = grid.distance.reshape(-1)
    with np.errstate(invalid="ignore"):
        near = np.isfinite(d) & (d <= 5.0)
    level = -30.0 * (np.clip(d, 0.3, 5.0) - 0.3) / 4.7
    amp = np.where(near, 10.0 ** (level / 20.0), 0.0) * grid.confidence.reshape(-1)
    on = np.flatnonzero(amp > 0)
    return Cues(grid.t, VoiceArrays.from_layout(layout, on, amp[on]))


def _median_ms(fn: Callable[[DepthGrid, Any], Any], grids: Sequence[DepthGrid], new_state: Callable[[], Any],
               passes: int = 3) -> float:
    best = [float("inf")] * len(grids)
    for _ in range(passes):
        state = new_state()
        for i, g in enumerate(grids):
            t0 = time.perf_counter()
            fn(g, state)
            best[i] = min(best[i], time.perf_counter() - t0)
    return 1000.0 * statistics.median(best)


def check_encoder(encoder: Any, *, table: Mapping[str, Any] | None = None,
                  max_time_ratio: float = MAX_TIME_RATIO, extra_grids: Sequence[DepthGrid] = ()) -> EncoderReport:
    """Check an encoder class (built from its Params defaults, or from ``table`` as a preset's
    ``[encoder]`` table would build it) or instance against the plug-in contract (see the module
    docstring for the rules). ``extra_grids`` are encoded and checked too. Raises AssertionError
    naming the broken rule; returns the report when every rule holds."""
    cls = encoder if isinstance(encoder, type) else type(encoder)
    ck = Checker(getattr(cls, "name", "") or getattr(cls, "__name__", repr(cls)))
    check_class(ck, cls)
    where = f"check_encoder {cls.name} [encoder]"
    kinds = field_kinds(ck, cls.Params)
    _validate_defaults(ck, cls.Params)
    check_table(ck, cls.Params, kinds, where)
    if isinstance(encoder, type):
        try:
            params = build(cls.Params, table, where)
        except ParameterError as err:
            ck.fail("table", f"the table given to check_encoder is refused: {err}")
        enc = cls(params)
    else:
        ck.require(table is None, "class", "give a table or an instance, not both")
        enc = encoder
    report = EncoderReport(name=cls.name)
    engine = AudioEngine(AudioParams(sample_rate=48000), block=1024)
    note = check_imports(ck, cls)
    if note:
        report.notes.append(note)

    frames = _Frames(ck, enc, report, engine)
    for shape in STANDARD_SHAPES + ODD_SHAPES:
        for fov in FOVS:
            for view, g in content_grids(shape, fov).items():
                what = f"{shape[0]}x{shape[1]} grid '{view}', fov {fov[0]:g}x{fov[1]:g} deg"
                try:
                    cues = enc.encode(g, enc.new_state())
                except ParameterError as err:
                    ck.require(shape not in STANDARD_SHAPES, "grids", f"{what}: refused ({err}); a "
                               f"{shape[0]}x{shape[1]} grid must always be encoded")
                    ck.require("\n" not in str(err), "grids", f"{what}: the refusal is not one line: {err}")
                    if shape not in report.refused_shapes:
                        report.refused_shapes.append(shape)
                    continue
                except Exception as err:  # noqa: BLE001
                    ck.fail("grids", f"{what}: encode raised {type(err).__name__} ({err})")
                frames.check(cues, g, what)
    for i, g in enumerate(extra_grids):
        frames.check(enc.encode(g, enc.new_state()), g, f"extra grid {i}")

    views = content_grids(STANDARD_SHAPES[0], FOVS[0])
    unknown = canonical(enc.encode(views["unknown"], enc.new_state()), with_time=False)
    free = canonical(enc.encode(views["free"], enc.new_state()), with_time=False)
    ck.require(unknown != free, "unknown", "an all-unknown (NaN) view gives the same cues as an all-free one: "
               "unknown is never free (raise no_depth, or warn otherwise)")
    for view in ("wall-1m", "pole-0.5m", "wall-1m-one-unknown", "pole-0.5m-unknown-beside"):
        ck.require(audible(enc.encode(views[view], enc.new_state())), "obstacle",
                   f"the '{view}' view gives no cue at all (no voice, no vibration, no event)")

    walk, other = stream(), stream(seed=1)[::-1]
    other = [g.at_time(i / FPS) for i, g in enumerate(other)]
    alone_a, alone_b = _run(enc, walk), _run(enc, other)
    sa, sb = enc.new_state(), enc.new_state()
    for i, (ga, gb) in enumerate(zip(walk, other)):
        ca = frames.check(enc.encode(ga, sa), ga, f"walk frame {i}")
        cb = frames.check(enc.encode(gb, sb), gb, f"second walk frame {i}")
        ck.require(canonical(ca) == canonical(alone_a[i]) and canonical(cb) == canonical(alone_b[i]), "state",
                   f"frame {i}: two streams interleaved on one encoder differ from each alone: new_state() "
                   "must return a fresh object and encode() keep per-stream memory in it, not on the encoder")
    twin = cls(enc.params)
    again = _run(twin, walk)
    for i, (x, y) in enumerate(zip(alone_a, again)):
        ck.require(canonical(x) == canonical(y), "deterministic",
                   f"walk frame {i}: a second instance gave different cues for the same frames")

    for rows in (1, 15, 32):
        labels = enc.row_frequencies_hz(rows)
        if labels is not None:
            ck.require(len(labels) == rows and all(np.isfinite(f) and AUDIBLE_HZ[0] <= f <= AUDIBLE_HZ[1]
                                                   for f in labels), "row-labels",
                       f"row_frequencies_hz({rows}) = {labels}: needs {rows} frequencies within 20..20000 Hz")

    _check_edges(ck, cls, kinds, where, report, engine)
    layout = VoiceLayout([(r, c) for r in range(15) for c in range(16)], np.repeat(np.geomspace(100, 2000, 15), 16),
                         np.tile(walk[0].azimuths_deg(), 15), np.repeat(walk[0].elevations_deg(), 16))
    report.encode_ms = _median_ms(enc.encode, walk, enc.new_state)
    report.reference_ms = _median_ms(lambda g, s: _reference_pass(layout, g), walk, lambda: None)
    report.time_ratio = report.encode_ms / max(report.reference_ms, 1e-6)
    ck.require(report.time_ratio <= max_time_ratio, "time",
               lambda: f"{report.encode_ms:.3f} ms per 15x16 frame is {report.time_ratio:.0f}x the reference pass "
               f"({report.reference_ms:.3f} ms, same run); allowed {max_time_ratio:g}x")
    return report
