"""Live uPlot charts, one per lesson ``Plot``: time on x, min/max-decimated, infeasible steps
marked.

The data of a chart is bounded (``decimate.Buckets``: at most 800 points per series over
the run's whole span, each bucket's min and max, so spikes survive) and pushed only when the
run moved. A chart carries two extra series only while it needs them, because every series is
resent whole on each push:

- the *rug*, on its own fixed 0..1 scale: NaN except in buckets holding an infeasible step,
  where it is a red point along the bottom edge; added when the first infeasible step appears;
- the hidden *range ramp* (``charts.RANGE_SERIES``), needed only when a series starts with
  NaN (uPlot's auto-range then fails) or the axis is logarithmic.

The x range is pinned to [0, duration], so a run draws left to right. A ``Plot`` may give the
scene's colours and a symmetric-log axis (uPlot's ``asinh`` distribution) that makes a dip of
a few mm below zero visible next to values of a metre.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from lessons.core.lesson import Plot
from lessons.core.records import History
from lessons.core.scene import PALETTE

from ..decimate import Buckets
from .charts import RANGE_SERIES, chart_options, css, line_series, range_ramp, unranged

INFEASIBLE_COLOR = "#dc322f"
RUG_Y = 0.03  # height of the infeasible markers on their 0..1 scale


@dataclass(frozen=True)
class Layout:
    """Which extra series a chart carries now."""

    rug: bool = False
    ramp: bool = False


def needs_ramp(ys: list[np.ndarray], plot: Plot) -> bool:
    return plot.log_y or any(len(y) and not np.isfinite(y[0]) for y in ys)


def plot_arrays(history: History, plot: Plot, bad: np.ndarray,
                span: float) -> tuple[tuple[np.ndarray, ...], Layout]:
    """(t, series..., [rug], [range ramp]) for one chart over a run of ``span`` seconds, and
    the layout those arrays have."""
    n = len(history)
    t = history["t"]
    buckets = Buckets(t, span)
    ys = [buckets.series(history[c]) for c in plot.series]
    flags = np.asarray(bad[:n], bool) if len(bad) >= n else np.zeros(n, bool)
    layout = Layout(rug=bool(flags.any()), ramp=needs_ramp(ys, plot))
    out = [buckets.x(t), *ys]
    if layout.rug:
        out.append(np.where(buckets.any(flags), RUG_Y, np.nan))
    if layout.ramp:
        out.append(range_ramp(len(buckets), ys, plot.log_y))
    return tuple(out), layout


def plot_series(plot: Plot, layout: Layout) -> tuple[dict[str, Any], ...]:
    labels = plot.labels or plot.series
    colors = plot.colors or PALETTE
    lines = []
    for i, lab in enumerate(labels):
        line = line_series(lab, css(colors[i % len(colors)]))
        lines.append(unranged(line) if layout.ramp else line)
    extra: list[dict[str, Any]] = []
    if layout.rug:
        extra.append({"label": "infeasible", "stroke": INFEASIBLE_COLOR, "width": 0,
                      "scale": "flag", "auto": False,
                      "points": {"show": True, "size": 7, "fill": INFEASIBLE_COLOR,
                                 "stroke": INFEASIBLE_COLOR}})
    if layout.ramp:
        extra.append(RANGE_SERIES)
    return ({"label": "t [s]"}, *lines, *extra)


def y_scale(plot: Plot) -> dict[str, Any]:
    scale: dict[str, Any] = {"auto": True}
    if plot.log_y:
        scale["distr"] = 3
    elif plot.symlog > 0:
        scale |= {"distr": 4, "asinh": float(plot.symlog)}
    return scale


def nbytes(arrays: tuple[np.ndarray, ...]) -> int:
    return sum(int(np.asarray(a).size) * 8 for a in arrays)  # viser sends float64


class LivePlots:
    """The charts of one lesson, refreshed from its History."""

    def __init__(self, gui: viser.GuiApi, plots: tuple[Plot, ...], duration: float) -> None:
        self.plots = plots
        self.duration = duration
        self.layouts = [Layout() for _ in plots]
        self.handles = [self._add(gui, p, duration) for p in plots]
        self._last: tuple[int, int, int] | None = None

    @staticmethod
    def _add(gui: viser.GuiApi, plot: Plot, duration: float) -> viser.GuiUplotHandle:
        empty = tuple(np.zeros(0) for _ in range(len(plot.series) + 1))
        title = f"{plot.title} [{plot.unit}]" if plot.unit else plot.title
        return gui.add_uplot(
            empty, plot_series(plot, Layout()), title=title, height=165,
            scales={"x": {"time": False, "range": (0.0, float(duration))}, "y": y_scale(plot),
                    "flag": {"auto": False, "range": (0.0, 1.0)}},
            **chart_options(),
        )

    def set_duration(self, duration: float) -> None:
        if duration != self.duration:
            self.duration = duration
            for h in self.handles:
                h.scales = {**h.scales, "x": {"time": False, "range": (0.0, float(duration))}}

    def update(self, history: History, bad: np.ndarray) -> int:
        """Push new data if the run moved; returns the bytes sent (0: nothing changed)."""
        n = len(history)
        key = (id(history), n, int(np.count_nonzero(bad[:n])) if len(bad) >= n else 0)
        if key == self._last:
            return 0
        self._last = key
        sent = 0
        for i, (plot, handle) in enumerate(zip(self.plots, self.handles, strict=True)):
            arrays, layout = plot_arrays(history, plot, bad, self.duration)
            if layout != self.layouts[i]:  # a series comes or goes: restyle before the data
                handle.series = plot_series(plot, layout)
                self.layouts[i] = layout
            handle.data = arrays
            sent += nbytes(arrays)
        return sent

    def remove(self) -> None:
        for h in self.handles:
            h.remove()
