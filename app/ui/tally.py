"""Incremental counts of the filter's per-step status, for the status bar and plot markers.

History keeps one status string per step; recounting a long run ten times a second would cost
more than the simulation, so the tally reads only the steps added since its last look and
starts over when the lesson starts a new History (a reset).
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from lessons.core.records import History
from lessons.core.safety_filter import BAD


class StatusTally:
    def __init__(self) -> None:
        self._history: History | None = None
        self.counts: Counter[str] = Counter()
        self.first_bad_t: float | None = None
        self._bad = np.zeros(1024, dtype=bool)
        self.n = 0

    def update(self, history: History) -> None:
        if history is not self._history or len(history) < self.n:
            self.__init__()
            self._history = history
        new = history.status[self.n:]
        if not new:
            return
        self.counts.update(new)
        end = self.n + len(new)
        if end > len(self._bad):
            self._bad = np.concatenate([self._bad, np.zeros(max(end, len(self._bad)), bool)])
        flags = np.fromiter((s in BAD for s in new), dtype=bool, count=len(new))
        self._bad[self.n:end] = flags
        if self.first_bad_t is None and flags.any():
            self.first_bad_t = float(history["t"][self.n + int(flags.argmax())])
        self.n = end

    @property
    def bad(self) -> np.ndarray:
        """Per-step flag: the filter was infeasible (or invalid) at that step."""
        return self._bad[: self.n]

    @property
    def bad_count(self) -> int:
        return sum(self.counts[s] for s in BAD)
