"""Headphone calibration and hearing safety for stimuli: dBFS to dB SPL, and the SPL ceiling.

Conventions
-----------
- dBFS here is the peak-of-a-sine convention the engine uses: a sine whose peak is full scale is
  0 dBFS (its RMS is -3.01 dB re full scale).
- A headphone calibration gives, per channel, the dB SPL a full-scale (0 dBFS) sine produces at
  the ear (measured with an artificial ear or coupler). A sine of peak P dBFS then plays at
  ``cal + P`` dB SPL, and any signal at ``cal + rms_dbfs + 3.01`` dB SPL.
- Calibration file (JSON)::

      {"headphone": "Sennheiser HD 650 on coupler X", "db_spl_at_0dbfs": {"left": 101.5, "right": 100.8},
       "date": "2026-12-01", "note": "1 kHz sine"}

  ``db_spl_at_0dbfs`` may also be one number (both channels). Only these keys are allowed.
- With a calibration, the louder channel is trimmed down to the quieter one (``channel_trim_db``,
  recorded in every sidecar), so a stimulus reaches both ears at the level it asks for and the
  interaural level differences are the pan law's, not the headphone's.

Level vocabulary (sidecar ``levels``, manifest columns, PNG caption), after IEC 61672-1:

- ``LZFmax`` / ``LAFmax``: the maximum of the *fast* (F, exponential, time constant 125 ms)
  time-weighted level, unweighted (Z) and A-weighted (A), in dB SPL re 20 µPa. Columns
  ``lzfmax_left_db``, ``lzfmax_right_db``, ``lafmax_left_db``, ``lafmax_right_db`` per ear, and
  ``lzfmax_db``, ``lafmax_db`` binaural: the maximum of the two ears' time-weighted mean squares
  averaged (an energetic mean, so a signal identical in both ears reads its per-ear level).
- A-weighting: the standard analog filter (poles at 20.6, 107.7, 737.9 and 12194 Hz, four zeros
  at 0 Hz), bilinear-transformed to the sample rate by scipy.signal and normalised to 0 dB at
  1 kHz. At 48 kHz it reads within 0.1 dB of the standard's table up to 5 kHz, 0.6 dB lower at
  8 kHz and 1.2 dB lower at 10 kHz (the bilinear transform's frequency warping).
- Without a calibration the dB SPL columns are empty and only dBFS peak and RMS are reported.

Safety: ITU-T H.870 allows 80 dB(A) for 40 h a week (adults; 75 for children). The ceiling
(default 80 dB(A)) is checked on the rendered signal as it goes to the headphone: a stimulus whose
LAFmax in either ear exceeds it is refused. Nothing is ever normalised to fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sonify.errors import InputError, ParameterError
from sonify.files import sha256_file

DEFAULT_CEILING_SPL = 80.0
SINE_RMS_DB = 20 * math.log10(math.sqrt(0.5))  # -3.0103: RMS of a 0 dBFS-peak sine, dB re full scale
FAST_WINDOW_S = 0.125
_KEYS = ("headphone", "db_spl_at_0dbfs", "date", "note")


@dataclass(frozen=True)
class Calibration:
    """dB SPL at 0 dBFS for the left and right channel, and where it came from."""

    left: float
    right: float
    headphone: str = ""
    path: str = ""
    sha256: str = ""

    @property
    def effective(self) -> float:
        """The calibration both channels share after trimming (the quieter channel's)."""
        return min(self.left, self.right)

    @property
    def channel_trim_db(self) -> tuple[float, float]:
        """Gain (<= 0 dB) per channel that matches the louder channel to the quieter one."""
        e = self.effective
        return (round(e - self.left, 6), round(e - self.right, 6))

    def as_json(self) -> dict[str, Any]:
        return {"path": self.path, "sha256": self.sha256, "headphone": self.headphone,
                "db_spl_at_0dbfs": {"left": self.left, "right": self.right},
                "channel_trim_db": list(self.channel_trim_db)}


def _level(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not 40.0 <= value <= 160.0:
        raise InputError(f"{where} = {value!r} is not allowed: must be a number of dB SPL within 40..160")
    return float(value)


def load_calibration(path: str | Path) -> Calibration:
    """Read and check a calibration file; every error is one line naming the file and key."""
    from sonify.reading import read_json

    path = Path(path)
    data = read_json(path, "calibration file")
    if not isinstance(data, dict):
        raise InputError(f"{path}: a calibration is a JSON object with db_spl_at_0dbfs")
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise InputError(f"{path}: unknown key {unknown[0]!r}; allowed keys: {', '.join(_KEYS)}")
    if "db_spl_at_0dbfs" not in data:
        raise InputError(f"{path}: missing db_spl_at_0dbfs (dB SPL of a full-scale sine, per channel)")
    cal = data["db_spl_at_0dbfs"]
    if isinstance(cal, dict):
        extra = sorted(set(cal) - {"left", "right"})
        if extra or set(cal) != {"left", "right"}:
            raise InputError(f"{path}: db_spl_at_0dbfs needs exactly the keys left and right")
        left = _level(cal["left"], f"{path}: db_spl_at_0dbfs.left")
        right = _level(cal["right"], f"{path}: db_spl_at_0dbfs.right")
    else:
        left = right = _level(cal, f"{path}: db_spl_at_0dbfs")
    head = data.get("headphone", "")
    if not isinstance(head, str):
        raise InputError(f"{path}: headphone must be a string")
    return Calibration(left=left, right=right, headphone=head, path=str(path), sha256=sha256_file(path))


def check_ceiling(ceiling_spl: float) -> float:
    if not (math.isfinite(ceiling_spl) and 40.0 <= ceiling_spl <= 120.0):
        raise ParameterError(f"--ceiling-spl {ceiling_spl} is not allowed: must be within 40..120 dB(A) (LAFmax per ear)")
    return float(ceiling_spl)


# IEC 61672-1 A-weighting: pole frequencies (Hz) of the analog filter (two double poles)
_A_POLES_HZ = (20.598997, 20.598997, 107.65265, 737.86223, 12194.217, 12194.217)
_A_CACHE: dict[int, np.ndarray] = {}


def a_weighting_sos(sample_rate: int) -> np.ndarray:
    """Second-order sections of the A-weighting filter at ``sample_rate`` Hz: the analog zpk
    (four zeros at 0 Hz, the poles above), bilinear transform (scipy.signal.bilinear_zpk), gain
    normalised to exactly 0 dB at 1 kHz."""
    from scipy import signal

    sos = _A_CACHE.get(int(sample_rate))
    if sos is None:
        poles = [-2 * math.pi * f for f in _A_POLES_HZ]
        z, p, k = signal.bilinear_zpk([0.0] * 4, poles, (2 * math.pi * _A_POLES_HZ[-1]) ** 2, sample_rate)
        _, h = signal.freqz_zpk(z, p, k, worN=[1000.0], fs=sample_rate)
        sos = _A_CACHE[int(sample_rate)] = signal.zpk2sos(z, p, k / abs(h[0]))
    return sos


def a_weighting_db(freq_hz: np.ndarray, sample_rate: int = 48000) -> np.ndarray:
    """The A-weighting filter's gain in dB at ``freq_hz`` (0 dB at 1 kHz), at ``sample_rate``."""
    from scipy import signal

    _, h = signal.sosfreqz(a_weighting_sos(sample_rate), worN=np.atleast_1d(np.asarray(freq_hz, float)), fs=sample_rate)
    return 20 * np.log10(np.maximum(np.abs(h), 1e-30))


def fast_weighted_ms(x: np.ndarray, sample_rate: int, weighting: str = "Z") -> np.ndarray:
    """The fast (exponential, 125 ms) time-weighted mean square of a mono signal, per sample:
    y[n] = y[n-1] + (x[n]^2 - y[n-1]) (1 - exp(-1 / (0.125 s * sample_rate))), from silence.
    ``weighting`` "A" filters ``x`` with :func:`a_weighting_sos` first, "Z" leaves it as it is."""
    from scipy import signal

    x = np.asarray(x, dtype=np.float64)
    if weighting == "A":
        x = signal.sosfilt(a_weighting_sos(sample_rate), x)
    elif weighting != "Z":
        raise ValueError(f"weighting {weighting!r}: A or Z")
    a = math.exp(-1.0 / (FAST_WINDOW_S * sample_rate))
    return signal.lfilter([1.0 - a], [1.0, -a], x * x)


def _db(ms: float) -> float:
    """A mean square as dBFS in the peak-of-a-sine convention (a steady sine of peak P reads P)."""
    return 10 * math.log10(ms) - SINE_RMS_DB if ms > 0 else -math.inf


def fast_max_dbfs(x: np.ndarray, sample_rate: int, weighting: str = "Z") -> float:
    """Maximum fast time-weighted level of a mono signal, dBFS (peak-of-sine convention, so a
    steady sine of peak P dBFS reads P): LZFmax or, ``weighting`` "A", LAFmax before calibration."""
    x = np.asarray(x, dtype=np.float64)
    if not x.size or not np.any(x):
        return -math.inf
    return _db(float(fast_weighted_ms(x, sample_rate, weighting).max()))


def level_report(audio: np.ndarray, sample_rate: int, cal: Calibration) -> dict[str, float | None]:
    """LZFmax and LAFmax in dB SPL per ear (``lzfmax_left_db`` ...) and binaural (``lzfmax_db``,
    ``lafmax_db``: the ears' time-weighted mean squares averaged), of ``audio`` as it goes to the
    headphone (after the trims), rounded to 0.01 dB; None for a silent channel."""
    out: dict[str, float | None] = {}
    for w in ("Z", "A"):
        ms = [fast_weighted_ms(audio[:, ch], sample_rate, w) for ch in (0, 1)]
        tag = f"l{w.lower()}fmax"
        for name, m, c in (("left", ms[0], cal.left), ("right", ms[1], cal.right)):
            out[f"{tag}_{name}_db"] = _spl(_db(float(m.max())) + c if m.size else -math.inf)
        both = (ms[0] * 10 ** (cal.left / 10) + ms[1] * 10 ** (cal.right / 10)) / 2 if ms[0].size else ms[0]
        out[f"{tag}_db"] = _spl(_db(float(both.max())) if both.size else -math.inf)
    return out


LEVEL_COLUMNS = ("lzfmax_left_db", "lzfmax_right_db", "lzfmax_db", "lafmax_left_db", "lafmax_right_db", "lafmax_db")
LEVEL_DEFINITION = ("LZFmax/LAFmax: maximum fast (IEC 61672-1 exponential, 125 ms) time-weighted level, "
                    "Z (unweighted) / A-weighted, dB SPL re 20 uPa at the ear per the headphone calibration; "
                    "_left/_right per ear, no suffix binaural (the ears' time-weighted mean squares averaged)")


def _spl(v: float) -> float | None:
    return round(v, 2) if math.isfinite(v) else None


def loudest_lafmax(report: dict[str, float | None]) -> tuple[float, str]:
    """The larger per-ear LAFmax (dB(A)) and its ear: what the safety ceiling is checked on."""
    ears = [(v, ear) for ear in ("left", "right") if (v := report.get(f"lafmax_{ear}_db")) is not None]
    return max(ears) if ears else (-math.inf, "left")


def level_law(resolved, distance_m: float | None, reference_dbfs: float, cal: Calibration | None) -> dict[str, Any]:
    """How the stimulus's level follows from the trial: the reference level (dBFS and, calibrated,
    dB SPL: the peak of a 0 dB voice panned hard to one ear), the encoder's distance -> level law
    (from its parameters, when it has the usual ``level_near_db``/``level_far_db`` law) and the
    law's value at the trial's distance."""
    p = getattr(resolved.encoder, "params", None)
    ref_spl = None if cal is None else round(reference_dbfs + cal.effective, 3)
    law: dict[str, Any] = {
        "reference_dbfs": reference_dbfs, "reference_spl": ref_spl,
        "reference": "the peak level of a 0 dB voice panned hard to one ear; a centred voice reaches each "
                     "ear 3.01 dB lower under equal_power, 6.02 dB under linear",
    }
    names = ("min_distance_m", "max_distance_m", "level_near_db", "level_far_db")
    if p is not None and all(hasattr(p, n) for n in names):
        near, far, ln, lf = (float(getattr(p, n)) for n in names)
        law["distance_law"] = (f"level re reference = {ln:g} dB at {near:g} m and nearer, falling linearly in dB "
                               f"to {lf:g} dB at {far:g} m ({(lf - ln) / (far - near):.3g} dB/m), silent beyond {far:g} m")
        if distance_m is not None:
            d = min(max(float(distance_m), near), far)
            at = ln + (d - near) / (far - near) * (lf - ln) if float(distance_m) <= far else None
            law["db_re_reference_at_distance"] = None if at is None else round(at, 3)
    else:
        law["distance_law"] = f"the {getattr(resolved.encoder, 'name', 'encoder')} encoder's own law (see its parameters)"
    return law
