"""The timeline picture of a whole render (``OUT.timeline.png`` beside ``--png OUT.png``), drawn with cv2.

Time runs left to right over the render, one column of pixels per time bin (at most
:data:`sonify.render.trace.TRACE_BINS`; short renders get wider columns). From the top:

- a lane per pitch that sounded (a semitone, labelled with its note): the loudest voice at that
  pitch in each bin, darker = louder, -40 dB (white) to 0 dB (black) re the engine's reference;
- a lane per belt motor (belt presets): the highest duty in each bin as a filled column, 0..100 %;
- every event as a red line across the lanes, its name written under them (labels that would
  overlap the one before on the same row are left out of the drawing, never out of the sidecar);
- a time axis in seconds.

The caption drawn at the top and the sidecar entry (:func:`draw_timeline`'s facts) say the same.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import cv2
import numpy as np

from sonify.render.picture_parts import DUTY_BGR, FONT, text_band
from sonify.render.snapshot_facts import note_name

LABEL_W = 64
VOICE_LANE, MOTOR_LANE, EVENT_ROWS, ROW_H = 10, 24, 3, 14
#: Most pitch lanes drawn (the loudest kept when more pitches sounded).
MAX_LANES = 48
EVENT_BGR = (0, 0, 220)


def motor_bins(schedule: Any, bins: int, duration_s: float) -> np.ndarray:
    """(motors, bins): each motor's highest duty within each time bin of the belt schedule."""
    edges = np.arange(bins) * duration_s / bins
    out = np.zeros((schedule.motors, bins))
    for m in range(schedule.motors):
        ts, ds = schedule.motor_rows(m)
        if ts.size == 0:
            continue
        k = np.searchsorted(ts, edges, side="right") - 1
        out[m] = np.where(k >= 0, ds[np.maximum(k, 0)], 0.0)  # the duty carried into each bin
        b = np.clip((ts / duration_s * bins).astype(np.int64), 0, bins - 1)
        np.maximum.at(out[m], b, ds)
    return out


def _time_ticks(duration_s: float) -> list[float]:
    for step in (0.1, 0.2, 0.5, 1, 2, 5, 10, 30, 60, 120, 300, 600, 1800, 3600, 7200):
        if duration_s / step <= 10:
            return [k * step for k in range(int(duration_s / step + 1e-9) + 1)]
    return [0.0, duration_s]


def draw_timeline(trace: Any, schedule: Any, events: Sequence[dict], duration_s: float,
                  title: str = "") -> tuple[np.ndarray, dict]:
    """(BGR image, facts for the sidecar) of the whole render. ``trace``: a
    :class:`sonify.render.trace.VoiceTrace` (or None); ``schedule``: the belt schedule (its
    ``motors`` may be 0); ``events``: the sidecar's events (``t`` in s from the start)."""
    bins = trace.bins if trace is not None else 400
    px = max(1, math.ceil(400 / bins))  # pixels per bin
    plot_w = bins * px
    width = LABEL_W + plot_w + 16
    used = trace.used() if trace is not None else np.zeros(0, np.int64)
    if used.size > MAX_LANES:
        loud = trace.level.max(axis=0)[used]
        used = np.sort(used[np.argsort(-loud, kind="stable")[:MAX_LANES]])
    motors = motor_bins(schedule, bins, duration_s) if schedule is not None and schedule.motors else np.zeros((0, bins))
    lanes_h = used.size * VOICE_LANE + motors.shape[0] * MOTOR_LANE + (4 if used.size and motors.size else 0)
    lanes_h = max(lanes_h, 20)
    plot = np.full((lanes_h, width, 3), 255, np.uint8)
    y = 0
    for n in used[::-1]:  # high pitches on top
        g = trace.level[:, n].astype(float)
        with np.errstate(divide="ignore"):
            frac = np.clip((20 * np.log10(np.maximum(g, 1e-9)) + 40) / 40, 0, 1)
        shade = (255 * (1 - frac)).astype(np.uint8).repeat(px)
        plot[y:y + VOICE_LANE - 1, LABEL_W:LABEL_W + plot_w] = shade[None, :, None]
        cv2.putText(plot, note_name(440.0 * 2 ** ((n - 57) / 12)), (2, y + VOICE_LANE - 1), FONT, 0.3, (0, 0, 0), 1)
        y += VOICE_LANE
    if used.size and motors.size:
        y += 4
    for m in range(motors.shape[0]):
        h = np.round(np.clip(motors[m], 0, 1) * (MOTOR_LANE - 4)).astype(int).repeat(px)
        base = y + MOTOR_LANE - 2
        for x in np.flatnonzero(h):
            plot[base - h[x]:base, LABEL_W + x] = DUTY_BGR
        cv2.line(plot, (LABEL_W, base), (LABEL_W + plot_w, base), (0, 0, 0), 1)
        cv2.putText(plot, f"m{m}", (2, base - 4), FONT, 0.35, (0, 0, 0), 1)
        y += MOTOR_LANE
    if not used.size and not motors.size:
        cv2.putText(plot, "no voices sounded and no belt motors", (LABEL_W, 14), FONT, 0.4, (0, 0, 0), 1)

    def x_of(t: float) -> int:
        return LABEL_W + int(np.clip(t / duration_s * plot_w, 0, plot_w - 1))

    strip = np.full((EVENT_ROWS * ROW_H + 4, width, 3), 255, np.uint8)
    right_end = [-1] * EVENT_ROWS
    labelled = 0
    for i, e in enumerate(events):
        x = x_of(float(e["t"]))
        plot[:, x] = EVENT_BGR
        row = i % EVENT_ROWS
        w = cv2.getTextSize(e["name"], FONT, 0.33, 1)[0][0]
        if x > right_end[row] + 3 and x + w < width:
            cv2.line(strip, (x, 0), (x, row * ROW_H + 4), EVENT_BGR, 1)
            cv2.putText(strip, e["name"], (x, (row + 1) * ROW_H), FONT, 0.33, EVENT_BGR, 1)
            right_end[row] = x + w
            labelled += 1
    axis = np.full((22, width, 3), 255, np.uint8)
    cv2.line(axis, (LABEL_W, 0), (LABEL_W + plot_w, 0), (0, 0, 0), 1)
    for t in _time_ticks(duration_s):
        x = x_of(t) if t < duration_s else LABEL_W + plot_w - 1
        cv2.line(axis, (x, 0), (x, 4), (0, 0, 0), 1)
        cv2.putText(axis, f"{t:g} s", (max(0, x - 8), 16), FONT, 0.33, (0, 0, 0), 1)
    facts = {"duration_s": round(duration_s, 6), "bins": bins,
             "voice_groups": [note_name(440.0 * 2 ** ((n - 57) / 12)) for n in used[::-1]],
             "motors": int(motors.shape[0]),
             "events": [{"t_s": e["t"], "name": e["name"]} for e in events], "events_labelled": labelled}
    facts["caption"] = [
        (f"{title}: " if title else "") + f"timeline, 0 to {duration_s:g} s left to right",
        (f"{used.size} pitch lanes (note at left; darker = louder, white -40 dB to black 0 dB)" if used.size
         else "no voices sounded")
        + (f"; {motors.shape[0]} belt motor lanes m0.. (filled height = highest duty in the time bin)"
           if motors.size else ""),
        f"{len(events)} events marked in red, named under the lanes"
        + (f" ({len(events) - labelled} names left out where they would overlap)" if labelled < len(events) else "")]
    head = text_band(facts["caption"], width)
    return np.concatenate([head, plot, strip, axis], axis=0), facts
