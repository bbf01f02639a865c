"""What a guided lesson asks: points to notice, and exercises whose answer the lesson itself
computes.

A student commits a prediction first; then the check runs the lesson headless (in a worker
process, from a face) and says whether the prediction holds, with the numbers. An exercise's
scenario is fixed (usually the article's), so its answer does not depend on where the sliders
happen to be, and a test can assert it. Predictions come from browsers: ``Exercise.parse``
refuses anything but one of the choices or a finite number in range.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from ..core.verdict import Margin, Tolerance, banded

Kind = Literal["choice", "number"]


class PredictionError(ValueError):
    """A prediction that is not one of the choices, or not a number in range."""


@dataclass(frozen=True)
class Notice:
    """One thing to notice: what, where the article shows it, and the control that shows it
    here (a parameter name of the lesson, or a UI feature in words)."""

    text: str
    cite: str
    control: str


@dataclass(frozen=True)
class Outcome:
    """The verdict on a prediction, the true answer and the numbers behind it (Markdown).

    ``margins`` are the quantities that decided the true answer and how far each lies from
    the edge that would flip it; an exercise whose answer hangs on a hair is a bad exercise,
    and the tests refuse it (``clear``)."""

    correct: bool
    answer: str
    detail: str
    margins: tuple[Margin, ...] = ()

    @property
    def clear(self) -> bool:
        """True when the answer was decided, every deciding quantity with margin."""
        return bool(self.margins) and all(m.clear for m in self.margins)


@dataclass(frozen=True)
class Exercise:
    """A question about the lesson; ``solve`` runs the lesson and judges a prediction."""

    id: str
    prompt: str
    cite: str
    kind: Kind
    solve: Callable[[Any], Outcome]
    choices: tuple[str, ...] = ()
    unit: str = ""
    low: float = -math.inf
    high: float = math.inf

    def parse(self, prediction: Any) -> Any:
        """The prediction in canonical form, or PredictionError."""
        if self.kind == "choice":
            if isinstance(prediction, str) and prediction in self.choices:
                return prediction
            raise PredictionError(f"choose one of: {', '.join(self.choices)}")
        if isinstance(prediction, bool):
            raise PredictionError("enter a number")
        try:
            x = float(prediction)
        except (TypeError, ValueError, OverflowError):
            raise PredictionError("enter a number") from None
        if not (math.isfinite(x) and self.low <= x <= self.high):
            raise PredictionError(f"enter a number from {self.low:g} to {self.high:g}"
                                  + (f" {self.unit}" if self.unit else ""))
        return x

    def check(self, prediction: Any) -> Outcome:
        return self.solve(self.parse(prediction))


@dataclass(frozen=True)
class Guide:
    notices: tuple[Notice, ...]
    exercises: tuple[Exercise, ...]

    def exercise(self, exercise_id: str) -> Exercise:
        for e in self.exercises:
            if e.id == exercise_id:
                return e
        raise KeyError(exercise_id)


# -- judging ------------------------------------------------------------------------------------
def choice(prediction: str, truth: str, detail: str, *margins: Margin) -> Outcome:
    return Outcome(prediction == truth, truth, detail, margins)


def first_failure(prediction: float, grid: Sequence[float], values: Sequence[float],
                  tolerance: Tolerance, unit: str, detail: str) -> Outcome:
    """"The smallest value at which it fails": right when the prediction lies between the last
    value that held and the first that failed (the grid cannot resolve more). ``values`` are
    the runs' metric, judged by the lesson's ``tolerance``; the answer rests on those two
    runs, so their margins are the answer's."""
    failed = [tolerance.violated(v) for v in values]
    k = next((i for i, bad in enumerate(failed) if bad), None)
    if k is None:
        margins = (tolerance.margin(values[-1], f"{grid[-1]:g} {unit}"),)
        return Outcome(False, f"it never failed up to {grid[-1]:g} {unit}", detail, margins)
    margins = tuple(tolerance.margin(values[i], f"{grid[i]:g} {unit}")
                    for i in (k - 1, k) if i >= 0)
    lo = grid[k - 1] if k > 0 else -math.inf
    ok = lo < prediction <= grid[k]
    span = f"between {lo:g} and {grid[k]:g} {unit}" if k > 0 else f"at most {grid[k]:g} {unit}"
    return Outcome(ok, span, detail, margins)


def near(prediction: float, truth: float, rel: float, unit: str, detail: str) -> Outcome:
    """Right within ``rel`` of the truth (a prediction, not a measurement)."""
    ok = abs(prediction - truth) <= rel * abs(truth)
    return Outcome(ok, f"{truth:.3g} {unit} (within {rel:.0%} counts)", detail)


MM_BANDS = ("more than 3 mm", "0.3–3 mm", "0.03–0.3 mm", "less than 0.03 mm")
MM_EDGES = (3.0, 0.3, 0.03)


def band(value: float, labels: Sequence[str] = MM_BANDS,
         edges: Sequence[float] = MM_EDGES) -> str:
    """The label of the band ``value`` falls in; ``edges`` decrease, one fewer than labels."""
    for label, edge in zip(labels, edges, strict=False):
        if value >= edge:
            return label
    return labels[-1]


def band_margin(value: float, what: str, edges: Sequence[float] = MM_EDGES) -> Margin:
    """How far ``value`` lies from the nearest edge of the bands ``band`` sorts it into."""
    return banded(value, tuple(edges), what)


def table(rows: Sequence[tuple[Any, ...]], head: Sequence[str]) -> str:
    """A small Markdown table of the runs an answer rests on."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_cell(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def _cell(x: Any) -> str:
    return f"{x:.4g}" if isinstance(x, float) else str(x)
