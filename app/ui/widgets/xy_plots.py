"""Charts whose x axis is not time, one per ``XYPlot`` of ``lesson.xy_plots()`` (Figure 12's
safe set in the (ḋ, d) plane with the live point).

The lesson evaluates the plots (the UI computes nothing); this module only decides the look:
a series that is mostly NaN is a handful of points (the live point, a sparse recent trail)
and is drawn as markers; a dense one (a boundary curve) as a line.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import viser

from lessons.core.lesson import XYPlot
from lessons.core.scene import PALETTE

from .charts import (
    RANGE_SERIES,
    chart_options,
    css,
    line_series,
    point_series,
    range_ramp,
    unranged,
)

SPARSE = 0.5  # a series with fewer finite values than this share is drawn as markers


def is_sparse(y: np.ndarray) -> bool:
    y = np.asarray(y, float)
    return len(y) == 0 or np.isfinite(y).mean() < SPARSE


def xy_series(plot: XYPlot) -> tuple[dict[str, Any], ...]:
    """uPlot series for one XY plot: lines for dense series, markers for sparse ones (a
    single point, the live state, gets a bigger marker)."""
    out: list[dict[str, Any]] = [{"label": plot.x_label}]
    for i, (name, y) in enumerate(plot.series.items()):
        color = css(PALETTE[i % len(PALETTE)])
        if not is_sparse(y):
            out.append(unranged(line_series(name, color, width=2.0)))
        else:
            single = int(np.isfinite(np.asarray(y, float)).sum()) <= 1
            out.append(unranged(point_series(name, color, size=11.0 if single else 5.0)))
    return (*out, RANGE_SERIES)


def xy_arrays(plot: XYPlot) -> tuple[np.ndarray, ...]:
    """(x, each series, range ramp)."""
    ys = [np.asarray(y, float) for y in plot.series.values()]
    x = np.asarray(plot.x, float)
    return (x, *ys, range_ramp(len(x), ys))


class XYPlots:
    """The XY charts of one lesson, refreshed from fresh ``xy_plots()`` results."""

    def __init__(self, gui: viser.GuiApi, plots: Sequence[XYPlot]) -> None:
        self.handles = [self._add(gui, p) for p in plots]
        self._styles = [xy_series(p) for p in plots]
        self._key: object = None

    @staticmethod
    def _add(gui: viser.GuiApi, plot: XYPlot) -> viser.GuiUplotHandle:
        opts = chart_options(plot.x_label, plot.y_label)
        return gui.add_uplot(xy_arrays(plot), xy_series(plot), title=plot.title, height=220,
                             scales={"x": {"time": False, "auto": True}, "y": {"auto": True}},
                             **opts)

    def update(self, plots: Callable[[], Sequence[XYPlot]], key: object) -> int:
        """Re-evaluate and push the plots when ``key`` (the run's state) changed; returns the
        bytes sent."""
        if key == self._key or not self.handles:
            return 0
        self._key = key
        sent = 0
        for i, (plot, handle) in enumerate(zip(plots(), self.handles, strict=False)):
            style = xy_series(plot)
            if style != self._styles[i]:  # a series filled up (or emptied): restyle it
                handle.series = style
                self._styles[i] = style
            data = xy_arrays(plot)
            handle.data = data
            sent += sum(int(a.size) * 8 for a in data)
        return sent

    def remove(self) -> None:
        for h in self.handles:
            h.remove()
