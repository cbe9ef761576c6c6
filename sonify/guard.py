"""An encoder's code contained: whatever it does wrong is one line naming it, never a crash of ours.

An encoder may come from anyone's distribution (``docs/encoders.md``). Everything sonify calls of
it — the constructor, ``new_state()``, ``encode()`` — goes through here, so that

- an exception (also ``SystemExit``), a result that is not a :class:`~sonify.cues.Cues`, voices
  that are not voices, an invalid event (not an :class:`~sonify.cues.Event`, a name that is not a
  string or is the session's own, a time that is not finite, data that is not a small JSON-able
  mapping) or a change to the input grid (its arrays, masks, column arrays or scalars, compared by
  a digest taken before and after the call: the arrays are read-only, but a plug-in can set them
  writable again) becomes a :class:`~sonify.errors.PluginError`: one line naming the encoder, its
  distribution and version (``importlib.metadata``, as :mod:`sonify.encoders.registry` reads it),
  what it broke and on which frame (s);
- offline, a frame that takes longer than the per-frame budget (``--encoder-budget-ms``, default
  :data:`DEFAULT_BUDGET_MS`, measured with ``time.perf_counter`` around the call) ends the run with
  one line giving the measured milliseconds: a render of hours is refused after one slow frame.
  Live has no budget (it never stops the walker's sound; the session keeps the last good cues).

sonify's own encoders are held to the same checks but one: their input grid is not digested (two
hashes of the whole grid per frame, 10-20 us on 15x16 and 2 ms on 256x256, 3-4 % of a render's
encoder time; they only read it, and its arrays are read-only, which none of them undoes — a test
holds every built-in to that on a grid sequence). A built-in that breaks a check is a bug of ours,
not the user's: it is raised as :class:`EncoderBug` (a traceback and "please report it"),
except for the budget, which only says the machine (or the budget) is too slow: one line, like a
plug-in's.

:func:`encode_many` does the same for a chunk of frames through an encoder's optional
``encode_many`` (offline renders): each frame's Cues checked, a plug-in's grids digested, the
budget per frame.

Dependency direction: -> the contracts (``sonify.cues``, ``sonify.grid``, ``sonify.errors``); the
caller passes who the encoder is (an :class:`Origin`-like object with ``distribution``/``version``).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from sonify.cues import Cues, Event, HapticFrame
from sonify.errors import PluginError, SonifyError
from sonify.grid import DepthGrid

#: The default offline per-frame budget of one ``encode`` call, ms: 15 times a whole 15 fps frame
#: (66.7 ms) and 500 times the contract's 2 ms target, so only an encoder that is broken (sleeping,
#: looping) meets it, and a 2-minute render at 15 fps cannot take more than half an hour.
DEFAULT_BUDGET_MS = 1000.0
#: Event names the live session raises itself; an encoder must not.
SESSION_EVENTS = ("preset", "sensor_lost", "sensor_resumed", "heartbeat")
#: The most JSON an event's data may take (bytes): events are logged in every sidecar.
MAX_EVENT_JSON = 1024
#: The name sonify's own encoders are registered under (``encoders.registry.BUILTIN_DIST``).
BUILTIN_DIST = "sonify"

_budget_s: float | None = DEFAULT_BUDGET_MS / 1000.0


class EncoderBug(RuntimeError):
    """One of sonify's own encoders broke its contract: a bug of ours (the traceback is shown)."""


def set_offline_budget(ms: float | None) -> None:
    """The per-frame budget offline renders hold every encoder to (ms; None: no budget). The
    command line sets it for each command (``--encoder-budget-ms``); forked workers inherit it."""
    global _budget_s
    _budget_s = None if ms is None else float(ms) / 1000.0


def offline_budget_s() -> float | None:
    """The current offline per-frame budget, seconds (None: none)."""
    return _budget_s


def who(name: str, origin: Any) -> str:
    """How messages name an encoder: its name, distribution and version."""
    if origin is None:
        return f"encoder {name!r}"
    if origin.distribution == BUILTIN_DIST:
        return f"sonify's own encoder {name!r} (sonify {origin.version})"
    return f"encoder {name!r} from plug-in {origin.distribution} {origin.version}"


def is_builtin(origin: Any) -> bool:
    return origin is not None and origin.distribution == BUILTIN_DIST


def _fail(name: str, origin: Any, what: str, cause: BaseException | None = None) -> Exception:
    """The exception for a broken contract: PluginError for a plug-in, EncoderBug for ours."""
    if is_builtin(origin):
        return EncoderBug(f"{who(name, origin)} {what}")
    report = f"; report it to the authors of {origin.distribution}" if origin is not None else ""
    return PluginError(f"{who(name, origin)} {what}{report}")


def _exc_text(e: BaseException) -> str:
    text = " ".join(str(e).split())
    if len(text) > 200:
        text = text[:197] + "..."
    return f"{type(e).__name__}{': ' + text if text else ''}"


def call(name: str, origin: Any, what: str, fn: Callable[[], Any]) -> Any:
    """``fn()`` (the encoder's constructor or ``new_state``): an exception out of it is the
    encoder's (PluginError / EncoderBug, see the module text); a one-line error of ours it raises
    (a ParameterError from ``validate``-like checks) passes through for the built-ins."""
    return _contained(name, origin, fn, f"failed in {what}", f"failed in {what}: it raised {{}}")


def _contained(name: str, origin: Any, fn: Callable[[], Any], refused: str, raised: str) -> Any:
    """``fn()`` with its exceptions made the encoder's: a one-line error of ours becomes
    ``"{refused}: {error}"`` (and passes through unchanged for the built-ins), any other exception
    ``raised`` with its type and text in place of ``{}``."""
    try:
        return fn()
    except SonifyError as e:
        if is_builtin(origin):
            raise
        raise _fail(name, origin, f"{refused}: {e}") from None
    except (Exception, SystemExit) as e:
        raise _fail(name, origin, raised.format(_exc_text(e)), e) from e


def digest(grid: DepthGrid) -> bytes:
    """A digest of everything an encoder reads of a grid (arrays' bytes, shapes, dtypes, mask and
    column names, scalars): equal before and after ``encode`` unless the encoder changed it. About
    2 us for a 15x16 grid, 1 ms for the largest (256 x 256 with masks)."""
    h = hashlib.blake2b(digest_size=16)

    def arr(a: Any) -> None:
        a = np.asarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())

    arr(grid.distance)
    arr(grid.confidence)
    for table in (grid.masks, grid.columns):
        for k in sorted(table):
            h.update(k.encode("utf-8", "backslashreplace"))
            arr(table[k])
        h.update(b"|")
    h.update(repr((grid.t, grid.hfov_deg, grid.vfov_deg, grid.max_range_m, grid.camera_height_m,
                   grid.camera_pitch_deg, grid.camera_roll_deg)).encode())
    return h.digest()


def cues_problem(cues: Any) -> str | None:
    """What is wrong with an encoder's result (None: a valid Cues), in words for the message."""
    if not isinstance(cues, Cues):
        return "returned None instead of a Cues" if cues is None else \
            f"returned a {type(cues).__name__} instead of a Cues"
    if not (isinstance(cues.t, float) and math.isfinite(cues.t)):
        return f"returned a Cues whose time t = {cues.t!r} is not a finite number of seconds"
    try:
        bank = cues.bank
        n = len(bank)
        f, g, az = bank.freq_hz, bank.gain, bank.azimuth_deg
    except Exception as e:  # voices of the wrong type: not Voice objects nor a VoiceArrays
        return f"returned voices that are not Voice objects nor a VoiceArrays ({_exc_text(e)})"
    # min/max reductions: a NaN makes min() NaN (every comparison False), +inf fails max() < inf
    if n and not (f.shape == g.shape == az.shape == (n,) and f.min() > 0 and f.max() < math.inf
                  and g.min() >= 0 and g.max() < math.inf):
        return "returned voices with frequencies or gains that are not finite positive numbers"
    h = cues.haptic
    if h is not None and not isinstance(h, HapticFrame):
        return f"returned a haptic of type {type(h).__name__}, not a HapticFrame or None"
    for e in cues.events:
        problem = event_problem(e)
        if problem:
            return problem
    return None


def first_cues_problem(cues: Sequence[Any]) -> tuple[int, str] | None:
    """(index, problem) of the first of ``cues`` that :func:`cues_problem` refuses, None when all
    pass: the same verdicts, with the voices' numbers checked in one pass over all the frames."""
    try:
        quick = all(type(c) is Cues and type(c.t) is float and math.isfinite(c.t)
                    and (c.haptic is None or isinstance(c.haptic, HapticFrame)) for c in cues)
        banks = [c.bank for c in cues] if quick else []
        quick = quick and all(b.freq_hz.shape == b.gain.shape == b.azimuth_deg.shape == (len(b),) for b in banks)
    except Exception:  # voices of the wrong type: the frame-by-frame check names it
        quick = False
    if quick:
        f = np.concatenate([b.freq_hz for b in banks])
        g = np.concatenate([b.gain for b in banks])
        quick = not f.size or (f.min() > 0 and f.max() < math.inf and g.min() >= 0 and g.max() < math.inf)
    for i, c in enumerate(cues):
        problem = (next((p for p in map(event_problem, c.events) if p), None) if quick
                   else cues_problem(c))
        if problem is not None:
            return i, problem
    return None


def event_problem(e: Any) -> str | None:
    """What is wrong with one event (None: valid): see the module text."""
    if not isinstance(e, Event):
        return f"emitted an event of type {type(e).__name__}, not an Event"
    if not (isinstance(e.name, str) and e.name):
        return f"emitted an event whose name {e.name!r} is not a non-empty string"
    if e.name in SESSION_EVENTS:
        return f"emitted the event {e.name!r}, which only the session itself raises"
    if not (isinstance(e.t, (int, float)) and math.isfinite(e.t)):
        return f"emitted the event {e.name!r} at t = {e.t!r}, not a finite time in seconds"
    if not isinstance(e.data, Mapping):
        return f"emitted the event {e.name!r} with data of type {type(e.data).__name__}, not a mapping"
    try:
        text = json.dumps(e.as_json(), allow_nan=False)
    except (TypeError, ValueError) as err:
        return f"emitted the event {e.name!r} with data that is not JSON ({_exc_text(err)})"
    if len(text) > MAX_EVENT_JSON:
        return f"emitted the event {e.name!r} with {len(text)} bytes of data (at most {MAX_EVENT_JSON})"
    return None


def encode(encoder: Any, name: str, origin: Any, grid: DepthGrid, state: Any,
           budget_s: float | None = None) -> Cues:
    """``encoder.encode(grid, state)`` contained (the module text): the Cues, or PluginError /
    EncoderBug naming the encoder and what it broke; ``budget_s`` (s) bounds the call's wall time.
    The grid is digested before and after for plug-ins only (the module text)."""
    before = None if is_builtin(origin) else digest(grid)
    at = f"on the frame at t = {grid.t:.3f} s"
    t0 = time.perf_counter()
    cues = _contained(name, origin, lambda: encoder.encode(grid, state), f"refused the frame at t = {grid.t:.3f} s",
                      f"raised {{}} {at}")
    took = time.perf_counter() - t0
    if before is not None and digest(grid) != before:
        raise _fail(name, origin, f"changed its input grid {at} (an encoder must only read the grid)")
    problem = cues_problem(cues)
    if problem is not None:
        raise _fail(name, origin, f"{problem} {at}")
    if budget_s is not None and took > budget_s:
        raise PluginError(f"{who(name, origin)} took {took * 1000:.0f} ms {at}, over the budget of "
                          f"{budget_s * 1000:g} ms per frame (--encoder-budget-ms)")
    return cues


def encode_many(encoder: Any, name: str, origin: Any, grids: Sequence[DepthGrid], state: Any,
                budget_s: float | None = None) -> list[Cues]:
    """The cues of ``grids`` in turn, ``state`` carried from frame to frame: the encoder's
    ``encode_many(grids, state)`` when it offers one (docs/encoders.md: the same Cues as ``encode``
    frame by frame), else :func:`encode` per frame. Contained as :func:`encode` is: an exception
    names the frames' times; each frame's Cues is checked and a plug-in's grids are digested before
    and after, each failure naming its frame; ``budget_s`` (s per frame) bounds the call's wall time
    at ``budget_s`` times the number of frames."""
    many = getattr(encoder, "encode_many", None)
    if many is None or len(grids) < 2:
        return [encode(encoder, name, origin, g, state, budget_s) for g in grids]
    before = None if is_builtin(origin) else [digest(g) for g in grids]
    span = f"t = {grids[0].t:.3f} .. {grids[-1].t:.3f} s"
    t0 = time.perf_counter()
    cues = _contained(name, origin, lambda: many(grids, state), f"refused the frames at {span}",
                      f"raised {{}} in encode_many on the frames at {span}")
    took = time.perf_counter() - t0
    if not isinstance(cues, (list, tuple)) or len(cues) != len(grids):
        got = f"{len(cues)} results" if isinstance(cues, (list, tuple)) else f"a {type(cues).__name__}"
        raise _fail(name, origin, f"returned {got} from encode_many for {len(grids)} frames at {span} "
                                  "(one Cues per frame, in order)")
    bad = first_cues_problem(cues)
    for i, g in enumerate(grids if before is not None or bad is not None else ()):  # (all good: no message)
        at = f"on the frame at t = {g.t:.3f} s"
        if before is not None and digest(g) != before[i]:
            raise _fail(name, origin, f"changed its input grid {at} (an encoder must only read the grid)")
        if bad is not None and bad[0] == i:
            raise _fail(name, origin, f"{bad[1]} {at}")
    if budget_s is not None and took > budget_s * len(grids):
        raise PluginError(f"{who(name, origin)} took {took * 1000:.0f} ms on the {len(grids)} frames at {span}, "
                          f"over the budget of {budget_s * 1000:g} ms per frame (--encoder-budget-ms)")
    return list(cues)
