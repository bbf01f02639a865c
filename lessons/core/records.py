"""A run's time series: preallocated columns, CSV and JSON export.

Steps append into preallocated numpy columns (no per-step Python lists of dicts), so a 10 k step
run stays cheap and plots can read slices without copying the whole history.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


class History:
    """Numeric columns plus one ``status`` column, grown in chunks."""

    def __init__(self, columns: Sequence[str], capacity: int = 1024) -> None:
        self.columns = tuple(columns)
        self.index = {c: i for i, c in enumerate(self.columns)}
        self._data = np.empty((max(capacity, 16), len(self.columns)))
        self._status: list[str] = []
        self.n = 0
        self._paths: dict[tuple, tuple[np.ndarray, int]] = {}  # points(): buffer, rows copied

    @classmethod
    def of(cls, columns: Sequence[str], data: np.ndarray, status: Sequence[str]) -> History:
        """A history holding these rows (a copy taken elsewhere, e.g. to write its file in
        another process)."""
        h = cls(columns, capacity=len(data))
        h._data = np.asarray(data, dtype=float)
        h._status = list(status)
        h.n = len(h._status)
        return h

    def append(self, values: Sequence[float], status: str) -> None:
        if self.n == len(self._data):
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
        self._data[self.n] = values
        self._status.append(status)
        self.n += 1

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, column: str) -> np.ndarray:
        if column == "status":
            return np.array(self._status, dtype=object)
        return self._data[: self.n, self.index[column]]

    @property
    def status(self) -> list[str]:
        return self._status

    def points(self, *columns: str, z: float = 0.0) -> np.ndarray:
        """The run's path through two or three columns as an (n, 3) array (``z`` for a third
        column of two). Lessons draw their trail from it every frame: only the rows added
        since the last call are copied, where restacking the whole run cost more than the
        rest of the scene. Rows already returned never change (the run only grows)."""
        key = (*columns, z)
        buf, done = self._paths.get(key, (None, 0))
        done = done if done <= self.n else 0
        if buf is None or len(buf) < self.n:
            grown = np.full((max(2 * self.n, 1024), 3), float(z))
            if buf is not None:
                grown[:done] = buf[:done]
            buf = grown
        if done < self.n:
            buf[done:self.n, :len(columns)] = self._data[done:self.n,
                                                         [self.index[c] for c in columns]]
        self._paths[key] = (buf, self.n)
        return buf[: self.n]

    def matrix(self) -> np.ndarray:
        return self._data[: self.n]

    def last(self) -> dict[str, float]:
        return dict(zip(self.columns, self._data[self.n - 1], strict=True)) if self.n else {}

    def to_csv(self, header: Mapping[str, Any] | None = None) -> str:
        """CSV with ``# name = value`` lines first, so the file says how to reproduce it."""
        buf = io.StringIO()
        for key, value in (header or {}).items():
            buf.write(f"# {key} = {_fmt(value)}\n")
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([*self.columns, "status"])
        if any(_needs_quotes(s) for s in set(self._status)):
            for i, row in enumerate(self.matrix().tolist()):
                w.writerow([*(f"{x:.9g}" for x in row), self._status[i]])
            return buf.getvalue()
        # One %-format per row: the same text as csv.writer over f"{x:.9g}" fields (numbers
        # and plain status words need no quoting), at a fraction of the cost.
        line = ",".join(["%.9g"] * len(self.columns)) + ",%s\n"
        rows = self.matrix().tolist()
        buf.write("".join([line % (*row, s) for row, s in zip(rows, self._status, strict=True)]))
        return buf.getvalue()

    def to_json(self, meta: Mapping[str, Any] | None = None) -> str:
        data = self.matrix().astype(object)
        data[~np.isfinite(self.matrix())] = None  # JSON has no NaN; null says "undefined here"
        rows = [[*data[i].tolist(), self._status[i]] for i in range(self.n)]
        doc = {"meta": dict(meta or {}), "columns": [*self.columns, "status"], "rows": rows}
        return json.dumps(doc, default=_jsonable, allow_nan=False)


def _needs_quotes(text: str) -> bool:
    """Whether csv.writer would quote this field."""
    return any(c in text for c in ',"\r\n')


def _fmt(value: Any) -> str:
    if isinstance(value, (tuple, list)):
        return ",".join(_fmt(v) for v in value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.12g}"
    return str(value)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)
