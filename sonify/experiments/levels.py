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

Safety: ITU-T H.870 allows 80 dB(A) for 40 h a week (adults; 75 for children). The default ceiling is
80 dB SPL; a stimulus is measured per channel as its loudest 125 ms (the sound level meter's *fast*
time constant) both unweighted and A-weighted, and refused if either exceeds the ceiling. Unweighted
is the stricter figure below 1 kHz (where the Visual System's low octaves sit), A-weighted can be
up to 1.3 dB higher between 1 and 5 kHz: taking the larger of the two never under-reads.
Nothing is ever normalised to fit: a stimulus over the ceiling is refused.
"""

from __future__ import annotations

import json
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
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such calibration file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: not valid JSON ({e})") from None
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
        raise ParameterError(f"--ceiling-spl {ceiling_spl} is not allowed: must be within 40..120 dB SPL")
    return float(ceiling_spl)


def a_weighting_db(freq_hz: np.ndarray) -> np.ndarray:
    """IEC 61672 A-weighting in dB (0 dB at 1 kHz)."""
    f2 = np.square(np.asarray(freq_hz, dtype=np.float64))
    with np.errstate(divide="ignore"):
        ra = (12194.0 ** 2 * f2 ** 2) / ((f2 + 20.6 ** 2) * np.sqrt((f2 + 107.7 ** 2) * (f2 + 737.9 ** 2))
                                         * (f2 + 12194.0 ** 2))
        return 20 * np.log10(np.maximum(ra, 1e-30)) + 2.00


def fast_max_dbfs(x: np.ndarray, sample_rate: int, weighting: str = "Z") -> float:
    """Loudest 125 ms of a mono signal as the RMS level of an equivalent sine, dBFS (peak-of-sine
    convention, so a steady sine of peak P dBFS reads P). ``weighting`` "A" weights the spectrum
    first (zero-phase, in the frequency domain)."""
    x = np.asarray(x, dtype=np.float64)
    if not x.size or not np.any(x):
        return -math.inf
    if weighting == "A":
        spec = np.fft.rfft(x)
        gain = 10 ** (a_weighting_db(np.fft.rfftfreq(len(x), 1.0 / sample_rate)) / 20)
        x = np.fft.irfft(spec * gain, len(x))
    win = max(1, min(len(x), int(round(FAST_WINDOW_S * sample_rate))))
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    ms = (c[win:] - c[:-win]) / win
    peak_ms = float(ms.max())
    if peak_ms <= 0:
        return -math.inf
    return 10 * math.log10(peak_ms) - SINE_RMS_DB


def spl_report(audio: np.ndarray, sample_rate: int, cal: Calibration) -> dict[str, float]:
    """Per channel, the loudest 125 ms in dB SPL, unweighted and A-weighted (after the trims:
    ``audio`` is what goes to the headphone)."""
    out: dict[str, float] = {}
    for ch, name, c in ((0, "left", cal.left), (1, "right", cal.right)):
        for w in ("Z", "A"):
            v = fast_max_dbfs(audio[:, ch], sample_rate, w) + c
            out[f"{name}_spl_{w.lower()}_max"] = round(v, 2) if math.isfinite(v) else None  # type: ignore[assignment]
    return out


def loudest_spl(report: dict[str, float]) -> float:
    vals = [v for v in report.values() if v is not None]
    return max(vals) if vals else -math.inf
