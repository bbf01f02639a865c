"""Min/max decimation of time series for the charts: bounded data that keeps what matters.

A chart is a few hundred pixels wide, a run up to hundreds of thousands of samples long. Picking
every k-th sample (what the charts did) hides a one-step spike and most infeasible steps. Here
the run's time span is cut into ``buckets`` fixed intervals (fixed in time, so a finished
bucket never changes while the run grows: the line does not shimmer), and each bucket sends two
points per series: its smallest and largest value, in the order they occurred. A line through
them covers exactly the vertical extent the raw samples cover in that bucket, so every series'
minimum and maximum survive, and a flag series (infeasible steps) is marked in every bucket that
holds a flagged step. The x of the two points are the bucket's first and last sample times.

Pure numpy, O(samples × series) per call; no viser.
"""

from __future__ import annotations

import numpy as np

BUCKETS = 400  # two points each: 800 points per series, about two per pixel column


class Buckets:
    """The decimation plan for one time column: where each non-empty bucket starts and ends.
    With no more samples than points it keeps every sample (``raw``)."""

    def __init__(self, t: np.ndarray, span: float, buckets: int = BUCKETS) -> None:
        t = np.asarray(t, float)
        self.n = len(t)
        self.raw = self.n <= 2 * buckets or not span > 0
        if self.raw:
            self.starts = np.arange(self.n)
            self.ends = self.starts
            return
        b = np.clip(np.floor(t / span * buckets), 0, buckets - 1).astype(np.int64)
        self.starts = np.concatenate([[0], np.flatnonzero(np.diff(b)) + 1])
        self.ends = np.append(self.starts[1:] - 1, self.n - 1)

    def __len__(self) -> int:
        """Points per series."""
        return self.n if self.raw else 2 * len(self.starts)

    def _pair(self, first: np.ndarray, second: np.ndarray) -> np.ndarray:
        out = np.empty(2 * len(first))
        out[0::2], out[1::2] = first, second
        return out

    def x(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        return t.copy() if self.raw else self._pair(t[self.starts], t[self.ends])

    def series(self, y: np.ndarray) -> np.ndarray:
        """Each bucket's min and max of ``y`` (NaN ignored; NaN where a bucket has no value),
        the earlier of the two first."""
        y = np.asarray(y, float)
        if self.raw:
            return y.copy()
        lo = np.fmin.reduceat(y, self.starts)
        hi = np.fmax.reduceat(y, self.starts)
        counts = self.ends - self.starts + 1
        idx = np.arange(self.n)
        at_lo = np.minimum.reduceat(np.where(y == np.repeat(lo, counts), idx, self.n),
                                    self.starts)
        at_hi = np.minimum.reduceat(np.where(y == np.repeat(hi, counts), idx, self.n),
                                    self.starts)
        lo_first = at_lo <= at_hi
        return self._pair(np.where(lo_first, lo, hi), np.where(lo_first, hi, lo))

    def any(self, flags: np.ndarray) -> np.ndarray:
        """Per point, whether its bucket holds a flagged sample (the first point of the bucket
        carries it; the second is False, so a marker is drawn once per bucket)."""
        flags = np.asarray(flags, bool)[: self.n]
        if self.raw:
            return flags.copy()
        hit = np.logical_or.reduceat(flags, self.starts) if self.n else np.zeros(0, bool)
        out = np.zeros(2 * len(self.starts), bool)
        out[0::2] = hit
        return out
