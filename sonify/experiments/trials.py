"""Trial tables: one CSV row per stimulus, parsed and checked; and the trial-list maker.

Columns (header row required; empty cells mean "not given"; column order free):

- ``trial_id`` (required, unique; letters, digits, ``-``, ``_``, ``.``: it names the output files)
- ``preset`` (required): a shipped preset name or a preset ``.toml`` (relative to the table)
- the stimulus, exactly one of:

  - an **object** in an empty scene: ``azimuth_deg`` (negative = left), ``elevation_deg``
    (positive = up), both relative to the preset camera's optical axis (default 0; the edges of
    the view, e.g. +-30 deg for a 60 deg view, count as the outermost cells; an angle on a boundary
    between cells belongs to the cell right of / below it, so 0 deg with 16 columns is column 8),
    and ``distance_m`` (the
    depth of its front face along that axis: what a stereo camera measures and the encoder maps to
    loudness); optional ``size_m`` (edge of the square face; by default the object is half the size
    of the cell the angles fall in and sits at its centre, so it sounds as exactly that cell),
    ``approach_mps`` (speed towards the walker, along the ground)
    and ``lateral_mps`` (speed to the right);
  - ``scene``: a scene file (``.toml``); ``grid``: a grid file (``.npz``);
  - a **stereo pair**: ``left``, ``right`` and optionally ``calib`` (image and calibration files);
  - ``belt_pattern``: ``left``, ``centre``, ``right`` (the free side) or ``blocked``, with
    ``distance_m`` for the obstacles that block the rest: the Varde belt's training patterns,
    built as obstacles filling the thirds of the camera's view;

- ``duration_s`` (default: 1 s for objects and belt patterns, the input's own otherwise),
  ``ramp_ms`` (raised-cosine onset and offset, default 10 ms, 0 = none), ``fps`` (default 15),
- ``level_db``: the reference level in dBFS (the peak of a 0 dB voice, i.e. the nearest object,
  panned hard to one side; the encoder's level law works below it), or ``level_spl``: that level
  in dB SPL (needs ``--calibration``); default the preset's ``audio.master_gain_db``,
- ``seed`` (integer >= 0; recorded and hashed; inputs with noise use it),
- ``set.<section>.<key>``: overrides a preset value (``set.encoder.max_distance_m``,
  ``set.audio.pan_law``), the value parsed as TOML like ``--set``,
- ``meta.<anything>``: free text carried into the manifest (condition labels, repetition numbers),
- ``expect_silence`` (``true``/``false``, default false): a trial whose rendered stimulus is
  digital silence (e.g. an object beyond the preset's ``max_distance_m``) is refused, naming its
  row, unless the table asks for silence with ``expect_silence = true`` (a catch trial).

Every error names the table, the row (data rows counted from 1, the header is not a row), the
trial, the column and what is allowed, in one line.
"""

from __future__ import annotations

import csv
import os
import hashlib
import io
import itertools
import math
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from sonify.errors import InputError, ParameterError
from sonify.csvcells import from_cell, safe_row
from sonify.params import parse_value

OBJECT_COLUMNS = ("azimuth_deg", "elevation_deg", "distance_m", "size_m", "approach_mps", "lateral_mps")
FILE_COLUMNS = ("scene", "grid", "left", "right", "calib")
PATTERN_COLUMNS = ("belt_pattern",)
COMMON_COLUMNS = ("trial_id", "preset", "duration_s", "ramp_ms", "fps", "level_db", "level_spl", "seed",
                  "expect_silence")
COLUMNS = COMMON_COLUMNS + OBJECT_COLUMNS + FILE_COLUMNS + PATTERN_COLUMNS
PREFIXES = ("set.", "meta.")
REQUIRED = ("trial_id", "preset")
BELT_PATTERNS = ("left", "centre", "right", "blocked")
DEFAULT_RAMP_MS = 10.0
DEFAULT_FPS = 15.0
DEFAULT_OBJECT_DURATION_S = 1.0
_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,79}$")

#: (column, lowest, highest) for the numeric columns; bounds inclusive.
_RANGES = {
    "azimuth_deg": (-89.0, 89.0), "elevation_deg": (-89.0, 89.0), "distance_m": (0.05, 100.0),
    "size_m": (0.001, 100.0), "approach_mps": (-50.0, 50.0), "lateral_mps": (-50.0, 50.0),
    "duration_s": (0.01, 600.0), "ramp_ms": (0.0, 1000.0), "fps": (1.0, 1000.0),
    "level_db": (-80.0, 0.0), "level_spl": (0.0, 140.0),
}


@dataclass(frozen=True)
class Trial:
    """One checked row. ``kind`` is object, scene, grid, stereo or pattern; file paths are absolute."""

    row: int
    trial_id: str
    preset: str
    kind: str
    duration_s: float | None
    ramp_ms: float = DEFAULT_RAMP_MS
    fps: float = DEFAULT_FPS
    level_db: float | None = None
    level_spl: float | None = None
    seed: int | None = None
    azimuth_deg: float | None = None
    elevation_deg: float | None = None
    distance_m: float | None = None
    size_m: float | None = None
    approach_mps: float = 0.0
    lateral_mps: float = 0.0
    scene: str | None = None
    grid: str | None = None
    left: str | None = None
    right: str | None = None
    calib: str | None = None
    belt_pattern: str | None = None
    overrides: tuple[str, ...] = ()
    meta: tuple[tuple[str, str], ...] = ()
    table: str = ""
    expect_silence: bool = False

    def where(self) -> str:
        return f"{self.table} row {self.row} (trial {self.trial_id})"

    def spec(self) -> dict[str, Any]:
        """What defines the stimulus and its record (not the row number or the table's path):
        hashed for resuming, so moving a row re-renders nothing and changing a meta column
        rewrites that trial's sidecar."""
        d = asdict(self)
        for k in ("row", "table"):
            d.pop(k)
        d["overrides"] = list(self.overrides)
        d["meta"] = [list(m) for m in self.meta]
        return d


def _number(text: str, column: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{where}: {column} = {text!r} is not a number") from None
    lo, hi = _RANGES[column]
    if not math.isfinite(v) or not lo <= v <= hi:
        raise InputError(f"{where}: {column} = {text!r} is not allowed: must be within {lo:g}..{hi:g}")
    return v


def _path(text: str, column: str, where: str, base: Path) -> str:
    p = Path(text)
    if not p.is_absolute():
        p = base / p
    if not os.path.lexists(p):
        raise InputError(f"{where}: {column} = {text!r}: no such file ({p})")
    from sonify.reading import regular_file

    try:
        regular_file(p, f"{column} file")  # a folder, a FIFO (it would block), a symlink loop
    except InputError as e:
        raise InputError(f"{where}: {column} = {text!r}: {e}") from None
    return str(p.resolve())


def read_rows(path: str | Path) -> tuple[list[str], list[dict[str, str]]]:
    """Header and rows of a CSV file (UTF-8, BOM tolerated); blank lines skipped."""
    path = Path(path)
    from sonify.reading import read_bytes

    try:
        text = read_bytes(path, "trial table").decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text; a trial table is a CSV file") from None
    return parse_csv_text(text, str(path))


def parse_csv_text(text: str, name: str) -> tuple[list[str], list[dict[str, str]]]:
    reader = csv.reader(io.StringIO(text))
    try:
        rows = [r for r in reader if any(c.strip() for c in r)]
    except csv.Error as e:
        raise InputError(f"{name}: not a readable CSV file ({e})") from None
    if not rows:
        raise InputError(f"{name}: empty trial table; the first row must name the columns")
    rows = [[from_cell(c.strip()) for c in r] for r in rows]  # a leading ' that rows_to_csv added
    header = [h.strip() for h in rows[0]]
    out = []
    for i, r in enumerate(rows[1:], start=1):
        if len(r) != len(header):
            raise InputError(f"{name} row {i}: {len(r)} cells, but the header has {len(header)} columns")
        out.append({h: c.strip() for h, c in zip(header, r)})
    return header, out


def check_header(header: Sequence[str], name: str) -> None:
    seen = set()
    for h in header:
        if not h:
            raise InputError(f"{name}: a column has no name in the header row")
        if h in seen:
            raise InputError(f"{name}: column {h!r} appears twice")
        seen.add(h)
        if h in COLUMNS:
            continue
        if h.startswith("set."):
            parts = h[4:].split(".")
            if len(parts) != 2 or not all(parts):
                raise InputError(f"{name}: column {h!r}: a preset override is set.<section>.<key>, "
                                 "e.g. set.encoder.max_distance_m")
            continue
        if h.startswith("meta.") and len(h) > 5:
            continue
        raise InputError(f"{name}: unknown column {h!r}; allowed: {', '.join(COLUMNS)}, "
                         "set.<section>.<key>, meta.<name>")
    for r in REQUIRED:
        if r not in seen:
            raise InputError(f"{name}: missing column {r!r} (every table needs {', '.join(REQUIRED)})")


def parse_row(cells: dict[str, str], row: int, name: str, base: Path) -> Trial:
    tid = cells.get("trial_id", "")
    where = f"{name} row {row}" + (f" (trial {tid})" if tid else "")
    if not tid:
        raise InputError(f"{where}: trial_id is empty")
    if not _ID_RE.match(tid):
        raise InputError(f"{where}: trial_id = {tid!r} is not allowed: letters, digits, '.', '-', '_' "
                         "(it names the output files), at most 80 characters")
    preset = cells.get("preset", "")
    if not preset:
        raise InputError(f"{where}: preset is empty")
    if preset.endswith(".toml") and not Path(preset).is_absolute():
        preset = str((base / preset).resolve()) if (base / preset).is_file() else preset
    given = {k: v for k, v in cells.items() if v != ""}
    num = {k: _number(v, k, where) for k, v in given.items() if k in _RANGES}
    kinds = []
    if any(k in given for k in OBJECT_COLUMNS) and "belt_pattern" not in given:
        kinds.append("object")
    for k in ("scene", "grid"):
        if k in given:
            kinds.append(k)
    if "left" in given or "right" in given:
        kinds.append("stereo")
    if "belt_pattern" in given:
        kinds.append("pattern")
    if not kinds:
        raise InputError(f"{where}: no stimulus: give azimuth_deg/elevation_deg/distance_m, scene, grid, "
                         "left+right (a stereo pair) or belt_pattern")
    if len(kinds) > 1:
        raise InputError(f"{where}: more than one stimulus ({' and '.join(kinds)}); give exactly one per row")
    kind = kinds[0]
    files: dict[str, str] = {}
    if kind == "object":
        if "distance_m" not in num:
            raise InputError(f"{where}: an object stimulus needs distance_m (azimuth_deg and elevation_deg "
                             "default to 0, the optical axis)")
        num.setdefault("azimuth_deg", 0.0)
        num.setdefault("elevation_deg", 0.0)
    elif kind == "pattern":
        pat = given["belt_pattern"]
        if pat not in BELT_PATTERNS:
            raise InputError(f"{where}: belt_pattern = {pat!r} is not allowed: must be one of {', '.join(BELT_PATTERNS)}")
        if "distance_m" not in num:
            raise InputError(f"{where}: a belt_pattern needs distance_m (how far the blocking obstacles are)")
        stray = [k for k in ("azimuth_deg", "elevation_deg", "size_m", "approach_mps", "lateral_mps") if k in given]
        if stray:
            raise InputError(f"{where}: {stray[0]} does not apply to a belt_pattern stimulus")
    elif kind == "stereo":
        for k in ("left", "right"):
            if k not in given:
                raise InputError(f"{where}: a stereo pair needs both left and right")
        for k in ("left", "right", "calib"):
            if k in given:
                files[k] = _path(given[k], k, where, base)
    else:
        files[kind] = _path(given[kind], kind, where, base)
    if kind != "stereo" and "calib" in given:
        raise InputError(f"{where}: calib applies to stereo pairs only")
    if "level_db" in num and "level_spl" in num:
        raise InputError(f"{where}: give level_db or level_spl, not both")
    seed = None
    if "seed" in given:
        if not re.fullmatch(r"\d{1,18}", given["seed"]):
            raise InputError(f"{where}: seed = {given['seed']!r} is not allowed: must be an integer >= 0")
        seed = int(given["seed"])
    duration = num.get("duration_s")
    if duration is None and kind in ("object", "pattern"):
        duration = DEFAULT_OBJECT_DURATION_S
    ramp = num.get("ramp_ms", DEFAULT_RAMP_MS)
    if duration is not None and 2 * ramp * 1e-3 > duration + 1e-12:
        raise InputError(f"{where}: ramp_ms = {ramp:g} is not allowed: onset and offset ramps must fit in "
                         f"duration_s = {duration:g} (ramp_ms <= {duration * 500:g})")
    overrides = []
    for k in sorted(given):
        if k.startswith("set."):
            value = given[k]
            parse_value(value)  # any TOML value or a bare string; the preset checks it
            overrides.append(f"{k[4:]}={value}")
    meta = tuple((k[5:], given[k]) for k in sorted(given) if k.startswith("meta."))
    silence = given.get("expect_silence", "false").strip().lower()
    if silence not in ("true", "false", "1", "0", "yes", "no", ""):
        raise InputError(f"{where}: expect_silence = {given['expect_silence']!r} is not allowed: true or false")
    return Trial(expect_silence=silence in ("true", "1", "yes"), row=row, trial_id=tid, preset=preset, kind=kind, duration_s=duration, ramp_ms=ramp,
                 fps=num.get("fps", DEFAULT_FPS), level_db=num.get("level_db"), level_spl=num.get("level_spl"),
                 seed=seed, azimuth_deg=num.get("azimuth_deg"), elevation_deg=num.get("elevation_deg"),
                 distance_m=num.get("distance_m"), size_m=num.get("size_m"),
                 approach_mps=num.get("approach_mps", 0.0), lateral_mps=num.get("lateral_mps", 0.0),
                 belt_pattern=given.get("belt_pattern"), overrides=tuple(overrides), meta=meta, table=name,
                 **files)


def check_table(path: str | Path) -> tuple[list[Trial], list[str]]:
    """(the good rows' trials, one line per bad row) of a trial table, for ``sonify trials check``:
    every row is checked, not only up to the first bad one. A missing file, a bad header or a table
    without rows still raises at once (there are no rows to list)."""
    path = Path(path)
    header, rows = read_rows(path)
    name = str(path)
    check_header(header, name)
    if not rows:
        raise InputError(f"{name}: the table has a header but no trials")
    trials, errors, seen = [], [], {}
    for i, cells in enumerate(rows, start=1):
        try:
            t = parse_row(cells, i, name, path.parent)
        except (InputError, ParameterError) as e:
            errors.append(str(e))
            continue
        if t.trial_id in seen:
            errors.append(f"{name} row {t.row}: trial_id {t.trial_id!r} already used in row {seen[t.trial_id]}")
            continue
        seen[t.trial_id] = t.row
        trials.append(t)
    return trials, errors


def parse_table(path: str | Path, text: str | None = None, name: str | None = None) -> list[Trial]:
    """Every row of a trial table, checked; the first bad row raises a one-line InputError."""
    path = Path(path)
    if text is None:
        header, rows = read_rows(path)
        name = name or str(path)
    else:
        name = name or str(path)
        header, rows = parse_csv_text(text, name)
    check_header(header, name)
    base = path.parent if text is None else Path(".")
    trials = [parse_row(cells, i, name, base) for i, cells in enumerate(rows, start=1)]
    if not trials:
        raise InputError(f"{name}: the table has a header but no trials")
    seen: dict[str, int] = {}
    for t in trials:
        if t.trial_id in seen:
            raise InputError(f"{name} row {t.row}: trial_id {t.trial_id!r} already used in row {seen[t.trial_id]}")
        seen[t.trial_id] = t.row
    return trials


# --- the trial-list maker ----------------------------------------------------------------------------

def parse_factor(text: str) -> tuple[str, list[str]]:
    """``name=v1,v2,...`` -> (name, values); the name must be a trial-table column."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not name or not values.strip():
        raise ParameterError(f"--factor {text!r}: expected NAME=V1,V2,... e.g. distance_m=0.3,1,2,3")
    _check_column(name, f"--factor {text!r}")
    vals = [v.strip() for v in values.split(",")]
    if any(not v for v in vals):
        raise ParameterError(f"--factor {text!r}: an empty value")
    if len(set(vals)) != len(vals):
        raise ParameterError(f"--factor {text!r}: a value appears twice")
    return name, vals


def _check_column(name: str, what: str) -> None:
    if name in ("trial_id",):
        raise ParameterError(f"{what}: trial_id is made by the maker")
    if name in COLUMNS or (name.startswith("meta.") and len(name) > 5) or \
            (name.startswith("set.") and len(name[4:].split(".")) == 2 and all(name[4:].split("."))):
        return
    raise ParameterError(f"{what}: unknown column {name!r}; allowed: {', '.join(c for c in COLUMNS if c != 'trial_id')}, "
                         "set.<section>.<key>, meta.<name>")


PARTICIPANT_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,40}")


def participant_seed(seed: int, participant: str) -> int:
    """The order seed of a participant: the first 8 bytes of SHA-256 of ``"<seed>:<participant>"``
    (UTF-8), read as a big-endian unsigned integer and shifted right by one bit (so 0 <= value <
    2**63). The order is then ``numpy.random.default_rng(value)``'s ``permutation``: of the whole
    list for ``shuffled``, of each repetition block in turn for ``shuffled-blocks``
    (:func:`make_trials`). Any tool can reproduce it; different participants get unrelated orders,
    the same one always the same."""
    digest = hashlib.sha256(f"{int(seed)}:{participant}".encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def participant_ids(n: int) -> list[str]:
    """``P01`` .. ``Pnn`` (at least two digits) for ``--participants n``."""
    if not 1 <= n <= 1000:
        raise ParameterError(f"--participants {n} is not allowed: must be within 1..1000")
    width = max(2, len(str(n)))
    return [f"P{i:0{width}d}" for i in range(1, n + 1)]


def make_trials(factors: Sequence[tuple[str, list[str]]], reps: int = 1, seed: int = 0,
                order: str = "blocked", constants: Sequence[tuple[str, str]] = (),
                preset: str = "visual-system", prefix: str = "t",
                participant: str | None = None) -> tuple[list[str], list[dict[str, str]]]:
    """A full factorial of ``factors`` repeated ``reps`` times, as (header, rows).

    ``order``: ``blocked`` (each repetition is one block, the factorial in the order given),
    ``shuffled-blocks`` (blocks kept, trials shuffled within each) or ``shuffled`` (all trials
    shuffled). Shuffling uses ``numpy.random.default_rng(seed)``: the same arguments give the same
    list. Each trial gets its own ``seed`` (derived from ``seed``) and ``meta.rep``.

    With ``participant`` (an id), the shuffle uses ``default_rng(participant_seed(seed, id))``
    instead, the rows get ``meta.participant``, and each trial's ``seed`` belongs to its condition
    and repetition (not its position), so every participant hears the same stimuli in their own order.
    """
    if participant is not None and not PARTICIPANT_ID.fullmatch(participant):
        raise ParameterError(f"--participant {participant!r} is not allowed: letters, digits, '.', '-', '_'")
    if not factors:
        raise ParameterError("trials make needs at least one --factor NAME=V1,V2,...")
    if not 1 <= reps <= 10000:
        raise ParameterError(f"--reps {reps} is not allowed: must be within 1..10000")
    if not 0 <= seed < 2 ** 63:
        raise ParameterError(f"--seed {seed} is not allowed: must be an integer >= 0")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,40}", prefix):
        raise ParameterError(f"--prefix {prefix!r} is not allowed: letters, digits, '.', '-', '_' (it starts trial ids)")
    if order not in ("blocked", "shuffled-blocks", "shuffled"):
        raise ParameterError(f"order {order!r} is not allowed: blocked, shuffled-blocks or shuffled")
    names = [n for n, _ in factors]
    const = dict(constants)
    for n, _ in constants:
        _check_column(n, f"--const {n}")
    dup = [n for n in names if names.count(n) > 1 or n in const]
    if dup:
        raise ParameterError(f"column {dup[0]!r} is given twice (as a factor and/or a constant)")
    if "preset" not in names and "preset" not in const:
        const = {"preset": preset, **const}
    cells = list(itertools.product(*[v for _, v in factors]))
    if len(cells) * reps > 100000:
        raise ParameterError(f"{len(cells) * reps} trials is too many (at most 100000)")
    rng = np.random.default_rng(seed if participant is None else participant_seed(seed, participant))
    blocks = []
    for rep in range(1, reps + 1):
        block = [(rep, c, (rep - 1) * len(cells) + k) for k, c in enumerate(cells)]
        if order == "shuffled-blocks":
            block = [block[i] for i in rng.permutation(len(block))]
        blocks.append(block)
    trials = [t for b in blocks for t in b]
    if order == "shuffled":
        trials = [trials[i] for i in rng.permutation(len(trials))]
    seeds = np.random.SeedSequence(seed).generate_state(len(trials), dtype=np.uint32)
    width = max(3, len(str(len(trials))))
    header = ["trial_id"] + list(const) + names + ["seed", "meta.rep"]
    if participant is not None:
        header.append("meta.participant")
    rows = []
    for i, (rep, values, canon) in enumerate(trials, start=1):
        row = {"trial_id": f"{prefix}{i:0{width}d}", **const, **dict(zip(names, values)),
               "seed": str(int(seeds[i - 1 if participant is None else canon])), "meta.rep": str(rep)}
        if participant is not None:
            row["meta.participant"] = participant
        rows.append(row)
    return header, rows


def rows_to_csv(header: Sequence[str], rows: Iterable[dict[str, str]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(header), lineterminator="\n")
    w.writerow(safe_row({h: h for h in header}))
    for r in rows:
        w.writerow(safe_row(r))
    return buf.getvalue()
