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

    def verdict(self, x: float) -> str:
        """"holds" or "violated", for a value of ``metric``."""
        if math.isnan(x):
            return "no value"
        return "violated" if self.violated(x) else "holds"


def squared_gap_tolerance(gap_mm: float, r_sum: float) -> float:
    """The h = d² - r² that a surface overlap of ``gap_mm`` stands for at radius sum r_sum:
    h = (r - g)² - r² for a gap of -g."""
    g = gap_mm * 1e-3
    return r_sum**2 - (r_sum - g) ** 2
