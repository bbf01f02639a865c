"""What one filter step decided: its status, the answer and the numbers behind it, and the
tolerances that decide when a constraint "holds" (shared by every stage of the filter)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

SHORTCUT = "shortcut"
SOLVED = "solved"
INFEASIBLE = "infeasible"
INVALID = "invalid"
UNCERTIFIED = "uncertified"  # clarabel's answer, applied, but its optimality could not be checked
STATUSES = (SHORTCUT, SOLVED, INFEASIBLE, INVALID, UNCERTIFIED)
BAD = (INFEASIBLE, INVALID, UNCERTIFIED)  # what a lesson or a face counts as a bad step

FEAS_TOL = 1e-9  # relative primal tolerance: C u - d >= -FEAS_TOL (1 + |d|) "holds"
DUAL_TOL = 1e-9  # relative multiplier tolerance: λ >= -DUAL_TOL (1 + max |λ|)
SLACK_WEIGHT = 1e6  # ρ of the infeasible fallback's slack penalty
ROUNDOFF_VIOLATION = 1e-7  # a fallback answer violating rows by less than this is solved


@dataclass(slots=True)
class FilterResult:
    """What one filter step decided, and what it cost.

    ``active`` and ``slack`` are derived from the row margins A u - b only when read, so the
    1 kHz hot path does not pay for them."""

    u: np.ndarray
    status: str
    margin: np.ndarray  # A u - b per barrier row: >= 0 where the row holds
    b: np.ndarray
    time_us: float
    iterations: int = 0  # clarabel interior-point iterations spent on this step

    @property
    def active(self) -> np.ndarray:
        """Bool per row: the row holds with equality, so it shapes u."""
        return self.margin <= 1e-6 * (1.0 + np.abs(self.b))

    @property
    def slack(self) -> np.ndarray:
        """Per row, how much it is violated (nonzero only for infeasible steps)."""
        return np.maximum(-self.margin, 0.0)

    @property
    def ok(self) -> bool:
        return self.status in (SHORTCUT, SOLVED)


def tolerance(d: np.ndarray) -> np.ndarray:
    """What "C u - d >= 0 holds" allows per constraint: FEAS_TOL relative to |d|."""
    return FEAS_TOL * (1.0 + np.abs(d))


def within(g: list[float], d: np.ndarray, rel: float = FEAS_TOL) -> bool:
    """C u - d >= -rel (1 + |d|) for every constraint, in plain floats: the tolerance is
    looked at only where a constraint is below -rel, the most negative one first (on a hard
    or infeasible step it decides). ``g`` is finite: every caller has checked its inputs."""
    worst = min(g, default=0.0)
    if worst >= -rel:  # within the smallest tolerance of all
        return True
    d_l = d.tolist()
    if worst < -rel * (1.0 + abs(d_l[g.index(worst)])):
        return False
    return all(x >= -rel * (1.0 + abs(d_l[i])) for i, x in enumerate(g) if x < -rel)


def holds(margin: np.ndarray, b: np.ndarray) -> bool:
    """All rows hold up to a relative round-off tolerance (scale computed only if needed)."""
    if margin.size <= 16:  # as plain floats (NaN fails the test, as numpy's min would)
        return holds_floats(margin.tolist(), b.tolist())
    if float(margin.min()) >= 0.0:
        return True
    return bool((margin >= -FEAS_TOL * (1.0 + np.abs(b))).all())


def holds_floats(ms: list[float], b: list[float]) -> bool:
    """``holds`` for plain floats (NaN fails the test)."""
    if all([x >= 0.0 for x in ms]):
        return True
    # the first row beyond round-off settles it (hard steps fail fast)
    return all(x >= -FEAS_TOL * (1.0 + abs(bi)) for x, bi in zip(ms, b, strict=True))


def elapsed_us(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e6
