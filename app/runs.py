"""Headless runs and sweeps shared by the CLI and the REST API (one implementation).

Both faces call these functions, so a CSV written by ``cbf-lab run`` and one served by
``POST /api/lessons/{id}/runs`` are the same text, and a sweep table has the same rows. The
functions a server runs in its worker processes (``run_to_file``, ``probe_metrics``) live here
too: they import nothing of a web framework, so a worker starts fast.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TextIO

import numpy as np

from lessons import get_lesson
from lessons.core.lesson import Lesson
from lessons.core.params import ParamError, ParamSet
from lessons.version import VERSION

from . import jobs
from .jobs import LessonRef


def build_lesson(lesson_id: str, values: Mapping[str, Any]) -> Lesson:
    """A lesson ready to run; separate from ``run_lesson`` so a server can inspect its size
    (``n_steps``, columns) before spending the time."""
    return get_lesson(lesson_id)(**values)


def run_lesson(lesson_id: str, values: Mapping[str, Any]) -> Lesson:
    """Build a lesson from validated values and run it to the end."""
    lesson = build_lesson(lesson_id, values)
    lesson.run()
    return lesson


def run_csv(lesson: Lesson) -> str:
    """The CSV of a finished run, headed by the values that reproduce it."""
    return lesson.history.to_csv(lesson.metadata())


def run_json_file(lesson: Lesson) -> str:
    """The JSON file of ``cbf-lab run --out FILE.json``: rows plus metadata and metrics."""
    return lesson.history.to_json({**lesson.metadata(), "metrics": lesson.metrics()})


def planned_steps(lesson_id: str, values: Mapping[str, Any]) -> int:
    """Steps a run will take, known before anything is built or allocated.

    Mirrors ``Lesson.reset`` (which allocates the whole history up front), so a caller can refuse
    an oversized run before paying for it. Raises ``ParamError`` for invalid values.
    """
    cls = get_lesson(lesson_id)
    return cls.planned_steps(ParamSet(cls.PARAMS, dict(values)).values)


def probe_metrics(ref: LessonRef, values: Mapping[str, Any]) -> list[str]:
    """The metric names a run with these values reports, from the shortest allowed run.

    Lets a sweep reject a misspelt metric before it spends minutes on the real runs.
    """
    cls = ref.load()
    ps = ParamSet(cls.PARAMS, dict(values))
    dur = ps.by_name["duration"]
    short = max(ps["dt"], dur.min or 0.0)
    if dur.max is not None:
        short = min(short, dur.max)
    lesson = cls(**{**ps.values, "duration": short})
    lesson.run()
    return list(lesson.metrics())


def metric_names(lesson_id: str, values: Mapping[str, Any]) -> list[str]:
    return probe_metrics(LessonRef.of(get_lesson(lesson_id)), values)


class AnswerTooLarge(ValueError):
    """A run whose answer would exceed the caller's cell limit (raised before it runs)."""

    def __init__(self, cells: int, rows: int, limit: int) -> None:
        super().__init__(f"the answer would have {cells} cells ({rows} rows); the API allows "
                         f"{limit}")
        self.cells, self.rows, self.limit = cells, rows, limit

    def __reduce__(self) -> tuple:  # crosses from a worker process intact
        return (AnswerTooLarge, (self.cells, self.rows, self.limit))


@dataclass(frozen=True)
class RunFile:
    """A finished run written to ``path`` (by a worker; the server streams and deletes it)."""

    path: str
    media_type: str
    rows: int


def run_to_file(ref: LessonRef, values: Mapping[str, Any], fmt: str, path: str,
                max_cells: int) -> RunFile:
    """Build, check the answer's size, run, and write CSV or the API's JSON document to
    ``path`` a block of rows at a time (a 50 MB answer never sits in memory as one string)."""
    lesson = ref.load()(**values)
    cells = lesson.n_steps * (len(lesson.history.columns) + 1)
    if cells > max_cells:
        raise AnswerTooLarge(cells, lesson.n_steps, max_cells)
    lesson.run()
    with open(path, "w", encoding="utf-8") as out:
        if fmt == "csv":
            out.write(run_csv(lesson))
            media = "text/csv; charset=utf-8"
        else:
            write_run_json(lesson, out)
            media = "application/json"
    return RunFile(path, media, len(lesson.history))


def check_metrics(wanted: Sequence[str], known: Sequence[str],
                  label: str = "metrics") -> list[str]:
    """The metrics to report: all when none are asked for; ``ParamError`` names a wrong one
    under ``label`` (the option or field the caller used)."""
    for m in wanted:
        if m not in known:
            shown = m if len(m) <= 40 else m[:39] + "…"
            raise ParamError(label, f"unknown metric {shown!r}; known: " + ", ".join(known))
    return list(wanted) or list(known)


def sweep(lesson_id: str, base: Mapping[str, Any], name: str, values: Sequence[Any],
          parallel: bool = True) -> list[tuple[Any, dict[str, float]]]:
    """One headless run per value of ``name``: on the shared job runner's worker processes
    when there are several runs (a run is pure CPU, so threads would not help)."""
    cls = get_lesson(lesson_id)
    cls(**{**base, name: values[0]}) if values else None  # validate before starting anything
    points = [{**base, name: v} for v in values]
    if not parallel or len(points) <= 1:
        results = [run_lesson(lesson_id, p).metrics() for p in points]
    else:
        runner = jobs.runner()
        futures = [runner.submit_lesson(jobs.lesson_metrics, cls, p) for p in points]
        results = [f.result() for f in futures]
    return list(zip(values, results, strict=True))


def sweep_table(lesson_id: str, base: Mapping[str, Any], name: str, values: Sequence[Any],
                metrics: Sequence[str] = (), label: str = "metrics",
                parallel: bool = True) -> tuple[list[str], list[list[Any]], list[str]]:
    """A sweep as a table: metric names, ``[value, metric...]`` rows and each run's verdict.

    Asked-for metrics are checked on a one-step probe first, so a typo costs milliseconds;
    with none asked for, every metric of the first run is reported.
    """
    if metrics:
        check_metrics(metrics, metric_names(lesson_id, {**base, name: values[0]}), label)
    table = sweep(lesson_id, base, name, values, parallel=parallel)
    names = list(metrics) or list(table[0][1])
    return names, sweep_rows(table, names), sweep_verdicts(get_lesson(lesson_id), table)


def sweep_verdicts(cls: type[Lesson], table: Sequence[tuple[Any, Mapping[str, float]]]
                   ) -> list[str]:
    """Each run's verdict ("holds" / "violated"), from the lesson's own ``Tolerance``: the
    one judge every face prints, whichever metrics the caller asked to see."""
    tol = cls.tolerance
    return [tol.verdict_of(m) if tol is not None else "no verdict" for _, m in table]


def sweep_rows(table: Sequence[tuple[Any, Mapping[str, float]]],
               metrics: Sequence[str]) -> list[list[Any]]:
    """``[value, metric...]`` per run; a metric a run did not report is NaN, not a crash."""
    return [[v, *(float(res.get(m, math.nan)) for m in metrics)] for v, res in table]


def finite(x: Any) -> Any:
    """JSON has no NaN or infinity: an undefined number is null."""
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    return x


def jsonable(values: Mapping[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else finite(v) for k, v in values.items()}


def write_run_json(lesson: Lesson, out: TextIO, block: int = 2000) -> None:
    """The API's answer for a run: lesson, params, columns, rows (null where a number is
    undefined), summary of metrics."""
    h = lesson.history
    head = {"cbf_lab_version": VERSION, "lesson": lesson.id, "params": jsonable(lesson.p),
            "columns": [*h.columns, "status"]}
    out.write(json.dumps(head, allow_nan=False, separators=(",", ":"))[:-1] + ',"rows":[')
    data, status = h.matrix(), h.status
    for start in range(0, len(h), block):
        part = data[start:start + block]
        cells = part.astype(object) if not np.all(np.isfinite(part)) else part
        if cells is not part:
            cells[~np.isfinite(part)] = None
        rows = cells.tolist()
        for row, s in zip(rows, status[start:start + block], strict=True):
            row.append(s)
        text = json.dumps(rows, allow_nan=False, separators=(",", ":"))[1:-1]
        out.write(("," if start else "") + text)
    summary = {k: finite(v) for k, v in lesson.metrics().items()}
    out.write('],"summary":' + json.dumps(summary, allow_nan=False, separators=(",", ":"))
              + "}")


def show_value(value: Any) -> str:
    """A parameter value as the CLI writes it: vectors as ``1,2``, booleans as ``true``."""
    if isinstance(value, (tuple, list)):
        return ",".join(f"{v:g}" for v in value)
    return str(value).lower() if isinstance(value, bool) else str(value)


def sweep_csv(name: str, metrics: Sequence[str], rows: Sequence[Sequence[Any]],
              verdicts: Sequence[str] | None = None) -> str:
    """The sweep table as CSV (``cbf-lab sweep --out FILE.csv`` and the API's text/csv), with
    the lesson's verdict per run as the last column when given."""
    lines = [",".join([name, *metrics, *(["verdict"] if verdicts is not None else [])])]
    for i, r in enumerate(rows):
        cells = [f'"{show_value(r[0])}"', *(f"{x:.9g}" for x in r[1:])]
        lines.append(",".join(cells + ([verdicts[i]] if verdicts is not None else [])))
    return "\n".join(lines) + "\n"
