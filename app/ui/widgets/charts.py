"""The look every uPlot chart shares: colours, line and marker series, axes, ranging.

uPlot auto-ranges badly around NaN (see ``RANGE_SERIES``), so every chart of the UI builds its
series and its hidden range series through these helpers: the live time plots, the
comparison plot, the XY plots and the sweep chart.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np


def css(color: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*color)


def finite_range(arrays: Sequence[np.ndarray], log: bool = False) -> tuple[float, float] | None:
    """Smallest and largest finite value of ``arrays`` (positive ones for a log axis)."""
    lo, hi = math.inf, -math.inf
    for a in arrays:
        a = np.asarray(a, float)
        a = a[np.isfinite(a) & (a > 0)] if log else a[np.isfinite(a)]
        if len(a):
            lo, hi = min(lo, float(a.min())), max(hi, float(a.max()))
    return (lo, hi) if lo <= hi else None


# uPlot auto-ranges a scale from the first value of each series onward: one series that
# starts with NaN (a sparse marker, a live run not started, a column of a mode not run) makes
# the range NaN and the chart blank, and binary float arrays cannot carry uPlot's null gaps.
# So every data series is left out of auto-ranging, and one hidden series, a ramp over the
# finite values of all of them, gives the scale its range instead.
RANGE_SERIES: dict[str, Any] = {"label": "range", "class": "cbf-aux", "auto": True, "width": 0,
                                "stroke": "rgba(0,0,0,0)", "points": {"show": False}}


def unranged(series: dict[str, Any]) -> dict[str, Any]:
    return {**series, "auto": False}


def range_ramp(n: int, arrays: Sequence[np.ndarray], log: bool = False) -> np.ndarray:
    """The hidden range series for ``n`` samples: from the smallest finite value of
    ``arrays`` to the largest (constant 1 when there is none)."""
    rng = finite_range(arrays, log)
    if rng is None:
        return np.ones(n)
    lo, hi = rng
    return np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)


def line_series(label: str, color: str, width: float = 1.6,
                dash: tuple[float, ...] | None = None) -> dict[str, Any]:
    """A plain line, no markers (the look shared by every chart)."""
    out: dict[str, Any] = {"label": label, "stroke": color, "width": width,
                           "points": {"show": False}}
    if dash:
        out["dash"] = dash
    return out


def point_series(label: str, color: str, size: float = 6.0) -> dict[str, Any]:
    """Markers only: for series that are mostly NaN (a live point, a sparse trail), where a
    line would have nothing to join."""
    return {"label": label, "stroke": color, "width": 0,
            "points": {"show": True, "size": size, "fill": color, "stroke": color}}


def chart_options(x_label: str | None = None, y_label: str | None = None) -> dict[str, Any]:
    """Axes, legend, cursor and padding shared by every chart (optional axis titles)."""
    x_axis: dict[str, Any] = {"size": 28, "ticks": {"size": 4}}
    y_axis: dict[str, Any] = {"size": 52, "ticks": {"size": 4}}
    if x_label:
        x_axis |= {"label": x_label, "labelSize": 16, "labelGap": 0}
    if y_label:
        y_axis |= {"label": y_label, "labelSize": 16, "labelGap": 0}
    return {"axes": (x_axis, y_axis), "legend": {"show": True, "live": False},
            "cursor": {"drag": {"x": True, "y": False}}, "padding": (6, 14, 0, 0)}
