"""Live uPlot charts, one per lesson ``Plot``: time on x, downsampled, infeasible steps marked.

Each chart gets one extra series on its own fixed 0..1 scale: NaN everywhere except at
infeasible steps, where it is a red point along the bottom edge (a rug). Its own scale keeps
the NaNs out of the y auto-range, and the canvas skips drawing at NaN. The x range is pinned
to [0, duration], so a run draws left to right.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

from lessons.core.lesson import Plot
from lessons.core.records import History
from lessons.core.scene import PALETTE

from ..numeric import downsample_indices
from .charts import RANGE_SERIES, chart_options, css, line_series, range_ramp, unranged

MAX_PLOT_POINTS = 1000
INFEASIBLE_COLOR = "#dc322f"
RUG_Y = 0.03  # height of the infeasible markers on their 0..1 scale


def bucket_any(flags: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """For each kept sample, whether any step between it and the next kept one is flagged,
    so a short infeasible burst still shows after downsampling."""
    if len(idx) == 0:
        return np.zeros(0, bool)
    return np.logical_or.reduceat(flags, idx) if len(flags) else np.zeros(len(idx), bool)


def plot_arrays(history: History, plot: Plot, bad: np.ndarray) -> tuple[np.ndarray, ...]:
    """(t, series..., infeasible marker, range ramp) for one chart, at most MAX_PLOT_POINTS
    long."""
    n = len(history)
    idx = downsample_indices(n, MAX_PLOT_POINTS)
    t = history["t"][idx]
    ys = [history[c][idx] for c in plot.series]
    flags = bucket_any(bad[:n], idx) if len(bad) >= n else np.zeros(len(idx), bool)
    marker = np.where(flags, RUG_Y, np.nan)
    return (t, *ys, marker, range_ramp(len(t), ys, plot.log_y))


def _series(plot: Plot) -> tuple[dict[str, Any], ...]:
    labels = plot.labels or plot.series
    lines = tuple(unranged(line_series(lab, css(PALETTE[i % len(PALETTE)])))
                  for i, lab in enumerate(labels))
    marker = {"label": "infeasible", "stroke": INFEASIBLE_COLOR, "width": 0, "scale": "flag",
              "points": {"show": True, "size": 7, "fill": INFEASIBLE_COLOR,
                         "stroke": INFEASIBLE_COLOR}}
    return ({"label": "t [s]"}, *lines, marker, RANGE_SERIES)


class LivePlots:
    """The charts of one lesson, refreshed from its History."""

    def __init__(self, gui: viser.GuiApi, plots: tuple[Plot, ...], duration: float) -> None:
        self.plots = plots
        self.duration = duration
        self.handles = [self._add(gui, p, duration) for p in plots]
        self._last: tuple[int, int] | None = None

    @staticmethod
    def _add(gui: viser.GuiApi, plot: Plot, duration: float) -> viser.GuiUplotHandle:
        empty = tuple(np.zeros(0) for _ in range(len(plot.series) + 3))
        y_scale: dict[str, Any] = {"auto": True}
        if plot.log_y:
            y_scale["distr"] = 3
        title = f"{plot.title} [{plot.unit}]" if plot.unit else plot.title
        return gui.add_uplot(
            empty, _series(plot), title=title, height=165,
            scales={"x": {"time": False, "range": (0.0, float(duration))}, "y": y_scale,
                    "flag": {"auto": False, "range": (0.0, 1.0)}},
            **chart_options(),
        )

    def set_duration(self, duration: float) -> None:
        if duration != self.duration:
            self.duration = duration
            for h in self.handles:
                h.scales = {**h.scales, "x": {"time": False, "range": (0.0, float(duration))}}

    def update(self, history: History, bad: np.ndarray) -> bool:
        """Push new data if the run moved; True if anything was sent. (Every chart gets its
        whole downsampled run each time; a leaner push would send only what changed.)"""
        key = (id(history), len(history))
        if key == self._last:
            return False
        self._last = key
        for plot, handle in zip(self.plots, self.handles, strict=True):
            handle.data = plot_arrays(history, plot, bad)
        return True

    def remove(self) -> None:
        for h in self.handles:
            h.remove()
