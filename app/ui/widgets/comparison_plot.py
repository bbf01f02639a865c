"""One chart of a lesson's ``compare_signal`` for every comparison run, plus the live run
(Figures 5, 8 and 13: "h for several γ").

The comparison runs come from ``Lesson.comparison()`` (whole headless runs, computed off the
simulation thread); the live run is read from the lesson's History. All share one time grid,
the first run's, so uPlot gets a single x array; each legend colour is the colour of the
matching trail in the scene, read from the scene's ``compare_<i>`` elements.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import viser

from lessons.core.lesson import Comparison, Lesson, Plot
from lessons.core.records import History
from lessons.core.scene import PALETTE, Color, Scene

from ..decimate import Buckets
from .charts import RANGE_SERIES, chart_options, css, line_series, range_ramp, unranged
from .live_plots import nbytes, y_scale

LIVE_COLOR = "#212529"
ZERO_COLOR = "#adb5bd"


def trail_colors(scene: Scene) -> list[Color]:
    """Colours of the comparison trails, in run order (``comparison_trails`` names them
    ``compare_0``, ``compare_1``, ...)."""
    found: dict[int, Color] = {}
    for el in scene.elements:
        head, _, tail = el.name.partition("_")
        if head == "compare" and tail.isdigit():
            found[int(tail)] = el.color
    return [found[i] for i in sorted(found)]


def _color(colors: Sequence[Color], i: int) -> str:
    return css(colors[i] if i < len(colors) else PALETTE[(i + 1) % len(PALETTE)])


def signal_plot(lesson: Lesson) -> Plot:
    """The lesson's live plot of its compare signal (its axis settings carry over): the one
    that shows the signal itself, else the one that shows it per variant (lesson 4 plots
    ``h_none``, ``h_kinematic``, ``h_energy`` and compares ``h``), else a plain one."""
    signal = str(lesson.compare_signal)
    for plot in lesson.plots:
        if signal in plot.series:
            return plot
    for plot in lesson.plots:
        if plot.series and all(s.startswith(f"{signal}_") for s in plot.series):
            return plot
    return Plot(signal, (signal,))


def live_on_grid(grid: np.ndarray, history: History, column: str) -> np.ndarray:
    """The live run's column on the comparison grid; NaN after the live run's time."""
    out = np.full(len(grid), np.nan)
    n = len(history)
    if n == 0 or column not in history.index:
        return out
    t, y = history["t"], history[column]
    upto = grid <= t[-1] + 1e-12
    out[upto] = np.interp(grid[upto], t, y)
    return out


def compare_arrays(runs: Sequence[Comparison], history: History, column: str,
                   span: float) -> tuple[np.ndarray, ...]:
    """(t, one signal per run, live signal, zero line, range ramp) on the first run's time
    grid, min/max-decimated over ``span`` seconds (``decimate.Buckets``)."""
    grid = np.asarray(runs[0].t, float)
    buckets = Buckets(grid, span)
    ys = [buckets.series(np.interp(grid, np.asarray(r.t, float), np.asarray(r.signal, float)))
          if len(r.t) else np.full(len(buckets), np.nan) for r in runs]
    live = buckets.series(live_on_grid(grid, history, column))
    zero = np.zeros(len(buckets))
    return (buckets.x(grid), *ys, live, zero, range_ramp(len(buckets), [*ys, live, zero]))


class ComparisonPlot:
    """The chart, hidden until the first comparison arrives."""

    def __init__(self, gui: viser.GuiApi, lesson: Lesson, duration: float) -> None:
        assert lesson.compare_signal is not None and lesson.compare_param is not None
        self.signal = lesson.compare_signal
        self.param = lesson.params.by_name[lesson.compare_param].display
        self.values = tuple(lesson.compare_values)
        self._key: tuple | None = None
        self.duration = float(duration)
        self.colors: list[Color] = []  # of the trails, as last drawn in the scene
        n = len(self.values) + 4
        self.handle = gui.add_uplot(
            tuple(np.zeros(0) for _ in range(n)), self._series(self.values, [], float("nan")),
            title=f"{self.signal} for several {self.param}", height=190,
            scales={"x": {"time": False, "range": (0.0, float(duration))},
                    "y": y_scale(signal_plot(lesson))},
            visible=False, **chart_options())

    def _series(self, values: Sequence[float], colors: Sequence[Color],
                live_value: float) -> tuple[dict, ...]:
        runs = [unranged(line_series(f"{self.param} = {v:g}", _color(colors, i)))
                for i, v in enumerate(values)]
        live = unranged(line_series(f"live ({self.param} = {live_value:g})", LIVE_COLOR,
                                    width=2.4, dash=(6.0, 3.0)))
        zero = unranged(line_series("0", ZERO_COLOR, width=1.0, dash=(2.0, 3.0)))
        return ({"label": "t [s]"}, *runs, live, zero, RANGE_SERIES)

    def set_duration(self, duration: float) -> None:
        self.duration = float(duration)
        self.handle.scales = {**self.handle.scales,
                              "x": {"time": False, "range": (0.0, float(duration))}}

    def follow_colors(self, scene: Scene) -> None:
        self.colors = trail_colors(scene)

    def update(self, runs: Sequence[Comparison] | None, history: History,
               live_value: float) -> int:
        """Redraw if anything changed (returns the bytes sent); hide the chart while there
        are no runs."""
        colors = self.colors
        if not runs:
            self.handle.visible = False
            self._key = None
            return 0
        values = tuple(float(r.value) for r in runs)
        key = (id(runs), id(history), len(history), values, tuple(colors), live_value)
        if key == self._key:
            return 0
        if self._key is None or self._key[3:] != key[3:]:
            self.handle.series = self._series(values, colors, live_value)
        self._key = key
        data = compare_arrays(runs, history, self.signal, self.duration)
        self.handle.data = data
        self.handle.visible = True
        return nbytes(data)

    def remove(self) -> None:
        self.handle.remove()
