"""What "below zero" means for a lesson: a stated tolerance, and the verdict it gives.

A barrier value a hair below zero is not always a failure of the filter: a sampled loop and a
simulated plant can carry round-off or integration noise that no filter removes. Each lesson
states how much it forgives, why, and, where its barrier is a distance, the same amount as a
surface gap in millimetres. Sweeps, summaries, guides and tests all judge with it, so they
cannot disagree with each other or with the lesson text.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tolerance:
    """``metric`` below ``-value`` (in ``unit``) is a violation; ``gap_mm`` is the same bound
    as a gap between surfaces (None where the barrier is not a distance). ``columns`` are the
    History columns, in the same unit, whose smallest value the metric is: a face draws the
    line at ``-value`` on their plots and marks the steps below it (``below``)."""

    metric: str
    value: float
    unit: str
    why: str
    gap_mm: float | None = None
    columns: tuple[str, ...] = ()

    def violated(self, x: float) -> bool:
        """True when x is below the tolerance (NaN, a run that did not report, is not)."""
        return not math.isnan(x) and x < -self.value

    def below(self, history) -> np.ndarray:
        """Per step: True where any of ``columns`` is below the tolerance."""
        if not len(history) or not self.columns:
            return np.zeros(len(history), bool)
        return np.any([history[c] < -self.value for c in self.columns], axis=0)

    def judge(self, metrics: Mapping[str, float]) -> bool:
        """True when the run's ``metric`` stayed within the tolerance."""
        return not self.violated(float(metrics.get(self.metric, math.nan)))

    def describe(self) -> str:
        """One line for a face: "h_min below -4e-05 m² (a 0.1 mm overlap) counts as violated"."""
        gap = f" (an overlap of {self.gap_mm:g} mm)" if self.gap_mm is not None else ""
        return (f"{self.metric} below −{self.value:.3g} {self.unit}{gap} counts as a violation: "
                f"{self.why}")

    def margin(self, x: float, what: str) -> Margin:
        """How clearly x is judged: a violation by how many tolerances it lies beyond the edge
        at -value; a hold by how many times its dip below zero fits into the tolerance (a run
        that never dips holds as clearly as it can). Both must reach MARGIN_NEED."""
        v = self.value
        if self.violated(x):
            ratio = (-x - v) / v
        else:
            dip = max(-x, 0.0)
            ratio = math.inf if dip == 0.0 or math.isnan(x) else v / dip
        return Margin(what, x, ratio, MARGIN_NEED, self.verdict(x))

    def verdict_of(self, metrics: Mapping[str, float]) -> str:
        """The verdict on one run's metrics: what every face (sweep tables, the sweep panel,
        summaries) prints, so no face compares a number with zero on its own."""
        return self.verdict(float(metrics.get(self.metric, math.nan)))

    def verdict(self, x: float) -> str:
        """"holds" or "violated", for a value of ``metric``."""
        if math.isnan(x):
            return "no value"
        return "violated" if self.violated(x) else "holds"


MARGIN_NEED = 3.0  # a verdict stands when its quantity is 3 tolerances past the edge
RELATIVE_NEED = 0.2  # a comparison or a band stands when 20 % away from its boundary


@dataclass(frozen=True)
class Margin:
    """How far the quantity that decides one verdict lies from the edge that would flip it.

    ``ratio`` is in the verdict's own unit of doubt (tolerances, or a fraction of the value
    for comparisons and bands); the verdict stands clear when ``ratio >= need``. A library's
    round-off moves results by far less than that, so a verdict with margin cannot flip on a
    fresh install; tests assert it for every exercise and every claim."""

    what: str
    value: float
    ratio: float
    need: float
    verdict: str

    @property
    def clear(self) -> bool:
        return self.ratio >= self.need

    def describe(self) -> str:
        return (f"{self.what}: {self.verdict} at {self.value:.4g}, margin {self.ratio:.3g} "
                f"(needs {self.need:g})")


def compared(a: float, b: float, what: str) -> Margin:
    """The margin of "a differs from b": their difference as a fraction of the larger."""
    scale = max(abs(a), abs(b))
    ratio = 0.0 if scale == 0.0 else abs(a - b) / scale
    return Margin(what, a - b, ratio, RELATIVE_NEED, "larger" if a > b else "smaller")


def against(x: float, edge: float, what: str) -> Margin:
    """The margin of "x is above (or below) a positive threshold": the factor between them."""
    x = abs(x)
    ratio = math.inf if x == 0.0 else max(x / edge, edge / x)
    return Margin(what, x, ratio, MARGIN_NEED, "above" if x > edge else "below")


def banded(x: float, edges: tuple[float, ...] | list[float], what: str) -> Margin:
    """The margin of "x lies in its band": its distance to the nearest band edge as a
    fraction of that edge."""
    ratio = min((abs(x - e) / abs(e) for e in edges if e != 0.0), default=math.inf)
    return Margin(what, x, ratio, RELATIVE_NEED, "in its band")


def squared_gap_tolerance(gap_mm: float, r_sum: float) -> float:
    """The h = d² - r² that a surface overlap of ``gap_mm`` stands for at radius sum r_sum:
    h = (r - g)² - r² for a gap of -g."""
    g = gap_mm * 1e-3
    return r_sum**2 - (r_sum - g) ** 2
