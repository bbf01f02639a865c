"""What every figure shares: sizes, colours, the cache of headless runs, the figure spec."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from lessons import REGISTRY
from lessons.core.lesson import Lesson
from lessons.core.scene import BLACK, GREEN, PALETTE

from ..runs import run_lesson

DPI = 150
SIZE = (7.2, 4.8)  # inches: 1080 x 720 px at 150 dpi
LIGHT_BLUE = (90, 180, 240)

matplotlib.rcParams.update({"svg.hashsalt": "cbf-lab", "font.size": 10,
                            "axes.grid": True, "grid.alpha": 0.3})


def rgb(color: tuple[int, int, int]) -> tuple[float, float, float]:
    """The lessons' 0-255 colours (shared with the UI) in matplotlib's 0-1 form."""
    return (color[0] / 255, color[1] / 255, color[2] / 255)


def palette(i: int) -> tuple[float, float, float]:
    return rgb(PALETTE[i % len(PALETTE)])


class Runs:
    """Headless runs keyed by (lesson, values), each done once: Figures 13 and 14 share
    theirs. ``used`` lists the runs of the figure being drawn, for its caption."""

    def __init__(self) -> None:
        self._done: dict[tuple, Lesson] = {}
        self.used: list[tuple[str, dict[str, Any]]] = []

    def get(self, lesson_id: str, **values: Any) -> Lesson:
        key = (lesson_id, tuple(sorted(values.items())))
        if key not in self._done:
            self._done[key] = run_lesson(lesson_id, values)
        self.used.append((lesson_id, values))
        return self._done[key]


Draw = Callable[[Figure, Runs], str]


@dataclass(frozen=True)
class FigureSpec:
    """One figure: which lesson draws it, how, and its caption; the article's number, or for
    lessons beyond the article (``beyond``) a name of its own."""

    number: int
    lesson: str
    stem: str
    caption: str
    draw: Draw
    size: tuple[float, float] = SIZE
    beyond: str = ""  # for a lesson past the article: the figure's own name, not a number

    @property
    def name(self) -> str:
        """"Figure 8" for the article's figures, "Lesson 7 · deadlock" for the others."""
        return self.beyond or f"Figure {self.number}"

    @property
    def anchor(self) -> str:
        return f"fig{self.number}" if not self.beyond else self.stem

    @property
    def pixels(self) -> tuple[int, int]:
        """PNG width and height: fixed, because figures are saved without tight cropping."""
        return (round(self.size[0] * DPI), round(self.size[1] * DPI))

    @property
    def files(self) -> tuple[str, str]:
        return (f"{self.stem}.png", f"{self.stem}.svg")


def compare_values(lesson_id: str, fallback: tuple[float, ...]) -> tuple[float, ...]:
    return REGISTRY[lesson_id].compare_values or fallback


def finish(ax: Any, title: str, legend: bool = True, **legend_kw: Any) -> None:
    ax.set_title(title)
    if legend:
        ax.legend(**legend_kw)


def zoom(ax: Any, bounds: list[float], xlim: tuple[float, float],
          ylim: tuple[float, float] | None = None) -> None:
    """An inset repeating the axes' lines around where h nears zero: the interesting part
    is a few mm² on a scale of tenths."""
    ins = ax.inset_axes(bounds)
    lo, hi = math.inf, -math.inf
    for line in ax.get_lines():
        x, y = (np.asarray(a, dtype=float) for a in line.get_data())
        if x.size <= 2:  # axhline: its x is in axes fractions; redrawn below
            continue
        ins.plot(x, y, color=line.get_color(), ls=line.get_linestyle(), lw=line.get_linewidth())
        inside = (x >= xlim[0]) & (x <= xlim[1])
        if inside.any():
            lo, hi = min(lo, float(y[inside].min())), max(hi, float(y[inside].max()))
    ins.axhline(0.0, color=rgb(BLACK), lw=1)
    pad = 0.08 * (hi - lo) if hi > lo else 1e-3
    ins.set_xlim(*xlim)
    ins.set_ylim(*(ylim or (lo - pad, hi + pad)))
    ins.tick_params(labelsize=7)
    ins.set_title("zoom", fontsize=7, pad=2)
    ax.indicate_inset_zoom(ins, edgecolor="0.45")


def plane(ax: Any, start: Any, target: Any) -> None:
    """A plane robot's start and target, equal axes in metres (Figure 4, lesson 7)."""
    ax.plot(*start, "s", color=rgb(BLACK), ms=5, label="start")
    ax.plot(*target, "*", color=rgb(GREEN), ms=14, mec=rgb(BLACK), label="target")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def mm(x: float) -> str:
    text = f"{x * 1e3:.2f}"
    return ("0.00" if text == "-0.00" else text) + " mm"


