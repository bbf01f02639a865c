"""Motion-capture recordings of a tracked obstacle point, validated before a lesson replays them.

A recording is a CSV with a header naming at least the columns ``t,x,y,z`` (seconds, metres, in
the robot base frame); extra columns are ignored, ``#`` lines and blank lines are skipped.
Dropouts are *missing rows* (gaps in t), as a real tracker produces them; empty cells and NaN
are rejected, so a file never mixes two conventions for "no measurement".

Every defect gets its own ``RecordingError`` that says what is wrong and where, because the file
usually comes from a user who needs to fix it, not from a programmer reading a traceback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REQUIRED_COLUMNS = ("t", "x", "y", "z")

MAX_BYTES = 50 * 2**20  # 50 MiB; larger files are refused before they are read
MAX_ROWS = 2_000_000  # about 5.5 h at 100 Hz: far beyond any lesson, far below memory trouble
MIN_DURATION_S = 2.0
MIN_SAMPLES = 20
MAX_GAP_S = 0.5  # a longer dropout would make the obstacle teleport in the replay
MAX_MISSING_FRACTION = 0.10  # of the samples expected at the nominal (median) rate
MIN_STEP_S = 1e-6  # samples closer than this are no tracker's (and 1/dt would overflow)
MAX_ABS_COORD_M = 20.0  # larger usually means millimetres, or a tracker's "lost" sentinel


class RecordingError(ValueError):
    """A recording that cannot be replayed; the message names the source and the location."""


@dataclass
class Recording:
    """A validated obstacle track: strictly increasing times and finite positions.

    ``t`` is kept as written in the file (the shipped one starts at 0); ``p`` is (N, 3).
    """

    t: np.ndarray
    p: np.ndarray
    source: str

    @property
    def duration(self) -> float:
        """Seconds from the first to the last sample."""
        return float(self.t[-1] - self.t[0])

    @property
    def rate_hz(self) -> float:
        """Nominal sample rate: the median spacing ignores the dropouts, unlike N / duration."""
        return float(1.0 / np.median(np.diff(self.t)))

    def __len__(self) -> int:
        return int(self.t.size)


def load_recording(path: str | Path) -> Recording:
    """Read and validate a recording file the user named (the command line, tests); lessons
    take recordings by reference instead (``lessons.recordings``)."""
    file = Path(path).expanduser()
    if not file.is_file():
        if file.is_dir():
            what = "is a directory, not a file"
        elif file.exists():  # /dev/zero, /dev/null, a pipe such as /dev/stdin
            what = "is not a regular file (a device or a pipe); name a CSV file"
        else:
            what = "does not exist"
        raise RecordingError(f"{file}: {what}")
    size = file.stat().st_size
    if size > MAX_BYTES:
        raise RecordingError(
            f"{file}: too large ({size / 2**20:.1f} MiB); the limit is {MAX_BYTES / 2**20:g} MiB"
        )
    try:
        text = file.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise RecordingError(
            f"{file}: not a UTF-8 text file (undecodable byte at offset {exc.start})"
        ) from None
    return parse_recording(text, source=str(file), quote=False)


def parse_recording(text: str, source: str = "<text>", quote: bool = True) -> Recording:
    """Parse and validate CSV text; ``source`` only labels the error messages. ``quote``:
    a header that is not a recording's is quoted (the user's own upload); a file named by
    path is only said not to be a recording, so no piece of an arbitrary file is shown."""
    if len(text) > MAX_BYTES:
        raise RecordingError(
            f"{source}: too large ({len(text) / 2**20:.1f} Mi characters); "
            f"the limit is {MAX_BYTES / 2**20:g} MiB"
        )
    lines = text.removeprefix("\ufeff").splitlines()  # a BOM would hide the 't' column
    header_at = _find_header(lines, source)
    columns = _column_indices(lines[header_at], header_at + 1, source, quote)
    line_numbers, values = _read_rows(lines, header_at + 1, columns, source)
    t, p = values[:, 0], values[:, 1:]
    _check_time(t, line_numbers, source)
    _check_gaps(t, line_numbers, source)
    return Recording(t=t, p=p, source=source)


_ECHO = 40  # characters of the user's own text quoted back in a message


def _quoted(text: str) -> str:
    """A piece of the file as quoted in a message: short, whatever the file holds."""
    return repr(text) if len(text) <= _ECHO else repr(text[:_ECHO - 1]) + "…"


def _is_skipped(line: str) -> bool:
    stripped = line.strip()
    return not stripped or stripped.startswith("#")


def _find_header(lines: list[str], source: str) -> int:
    for i, line in enumerate(lines):
        if not _is_skipped(line):
            return i
    what = "empty" if not any(s.strip() for s in lines) else "only comments, no header"
    raise RecordingError(f"{source}: file is {what}; expected a header line 't,x,y,z'")


def _column_indices(header: str, line_no: int, source: str, quote: bool = True) -> list[int]:
    """Positions of t, x, y, z in the header (case and surrounding spaces do not matter)."""
    names = [name.strip().lower() for name in header.split(",")]
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing and not quote:
        raise RecordingError(
            f"{source}: not a recording (line {line_no} is not a CSV header with at least "
            "the columns t,x,y,z)"
        )
    if missing:
        found = ", ".join(_quoted(n) for n in names[:8]) + (", …" if len(names) > 8 else "")
        raise RecordingError(
            f"{source}, line {line_no}: header lacks required column(s) {', '.join(missing)} "
            f"(found: {found}); the first line that is not a comment "
            "must be a header with at least t,x,y,z"
        )
    doubled = [c for c in REQUIRED_COLUMNS if names.count(c) > 1]
    if doubled:
        raise RecordingError(
            f"{source}, line {line_no}: header names column(s) {', '.join(doubled)} twice"
        )
    return [names.index(c) for c in REQUIRED_COLUMNS]


def _read_rows(lines: list[str], start: int, columns: list[int],
               source: str) -> tuple[list[int], np.ndarray]:
    """All data rows as (line numbers, (N, 4) array of t, x, y, z)."""
    data_lines = [i for i in range(start, len(lines)) if not _is_skipped(lines[i])]
    if len(data_lines) > MAX_ROWS:
        raise RecordingError(
            f"{source}: too many rows ({len(data_lines):,}; the limit is {MAX_ROWS:,}); "
            f"the first row over the limit is line {data_lines[MAX_ROWS] + 1}"
        )
    needed = max(columns) + 1
    rows: list[list[float]] = []
    for i in data_lines:
        fields = lines[i].split(",")
        if len(fields) < needed:
            raise RecordingError(
                f"{source}, line {i + 1}: {len(fields)} field(s), the header needs {needed}"
            )
        rows.append([_number(fields[c], i + 1, name, source)
                     for c, name in zip(columns, REQUIRED_COLUMNS, strict=True)])
    if not rows:
        raise RecordingError(f"{source}: no data rows after the header (line {start})")
    return [i + 1 for i in data_lines], np.array(rows, dtype=float)


def _number(field: str, line_no: int, column: str, source: str) -> float:
    """One validated cell: a finite number, and for positions a physically plausible one."""
    where = f"{source}, line {line_no}, column {column}"
    text = field.strip()
    if not text:
        raise RecordingError(
            f"{where}: empty value; write a dropout as a missing row, not an empty cell"
        )
    try:
        value = float(text)
    except ValueError:
        raise RecordingError(f"{where}: {_quoted(text)} is not a number") from None
    if not math.isfinite(value):
        raise RecordingError(
            f"{where}: non-finite value {_quoted(text)}; write a dropout as a missing row"
        )
    if column != "t" and abs(value) > MAX_ABS_COORD_M:
        raise RecordingError(
            f"{where}: |{column}| = {abs(value):g} m exceeds {MAX_ABS_COORD_M:g} m "
            "(coordinates must be metres in the robot base frame; millimetres?)"
        )
    return value


def _check_time(t: np.ndarray, line_numbers: list[int], source: str) -> None:
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0])
        raise RecordingError(
            f"{source}, line {line_numbers[k + 1]}: t = {t[k + 1]:g} s is not after "
            f"t = {t[k]:g} s on line {line_numbers[k]}; time must be strictly increasing"
        )
    close = np.flatnonzero(np.diff(t) < MIN_STEP_S)
    if close.size:
        k = int(close[0])
        raise RecordingError(
            f"{source}, line {line_numbers[k + 1]}: t = {t[k + 1]:g} s is only "
            f"{t[k + 1] - t[k]:.3g} s after line {line_numbers[k]}; samples must be at least "
            f"{MIN_STEP_S:g} s apart"
        )
    duration = t[-1] - t[0]
    if t.size < MIN_SAMPLES or duration < MIN_DURATION_S:
        raise RecordingError(
            f"{source}: too short ({t.size} samples over {duration:g} s); need at least "
            f"{MIN_SAMPLES} samples and {MIN_DURATION_S:g} s"
        )


def _check_gaps(t: np.ndarray, line_numbers: list[int], source: str) -> None:
    dt = np.diff(t)
    k = int(np.argmax(dt))
    if dt[k] > MAX_GAP_S:
        raise RecordingError(
            f"{source}, lines {line_numbers[k]}-{line_numbers[k + 1]}: gap of {dt[k]:.3g} s "
            f"between t = {t[k]:g} s and t = {t[k + 1]:g} s; the longest allowed dropout is "
            f"{MAX_GAP_S:g} s"
        )
    step = float(np.median(dt))
    expected = round((t[-1] - t[0]) / step) + 1
    missing = max(expected - t.size, 0) / expected
    if missing > MAX_MISSING_FRACTION:
        raise RecordingError(
            f"{source}: too many dropouts, {missing:.0%} of the {expected} samples expected at "
            f"{1 / step:.4g} Hz are missing; at most {MAX_MISSING_FRACTION:.0%} allowed"
        )
