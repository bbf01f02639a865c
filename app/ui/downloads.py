""""Download run": the run so far as CSV or JSON, written in a worker process.

Writing a long run's file is seconds of pure Python (200,000 rows of formatted numbers) and
hundreds of MB of strings; done in the UI process, five clicks slowed every other tab to a
crawl. So the tab copies its rows (a memcpy, under its lock), a job process writes the file
(``app.jobs``), and the file is sent when it is ready. One download per tab is prepared at a
time; more clicks meanwhile are told to wait. The text is the one ``cbf-lab run --out`` writes
for the same run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lessons.core.lesson import Lesson
from lessons.core.records import History


@dataclass(frozen=True)
class Snapshot:
    """What the file of a run holds, copied out of the live lesson."""

    name: str
    kind: str  # "CSV" or "JSON"
    columns: tuple[str, ...]
    data: np.ndarray
    status: tuple[str, ...]
    meta: dict[str, Any]


def snapshot(lesson: Lesson, kind: str) -> Snapshot:
    """The run so far (call under the session's lock)."""
    kind = "JSON" if kind.upper() == "JSON" else "CSV"
    history = lesson.history
    meta = lesson.metadata()
    if kind == "JSON":
        meta = {**meta, "metrics": lesson.metrics()}
    stem = f"{lesson.id}-t{lesson.t:.3f}"
    return Snapshot(f"{stem}.{kind.lower()}", kind, history.columns, history.matrix().copy(),
                    tuple(history.status), meta)


def build(snap: Snapshot) -> tuple[str, bytes]:
    """(file name, content): runs in a job process."""
    history = History.of(snap.columns, snap.data, snap.status)
    text = history.to_json(snap.meta) if snap.kind == "JSON" else history.to_csv(snap.meta)
    return snap.name, text.encode()
