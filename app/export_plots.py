"""The lesson's plots for an exported replay, as static SVG drawn once from its run.

Why: viser's scene serializer records scene messages only, so a replay showed the 3-D view
without the h, gap and input curves a tab shows beside it. The run is deterministic and over
by the time the page is written, so each of the lesson's ``Plot``s is drawn once with
matplotlib over the run up to the last frame (symmetric-log or log axes as the tab's) and
inlined in a collapsible panel over the replay. The page still fetches nothing.
"""

from __future__ import annotations

import html
import io

import numpy as np

from lessons.core.lesson import Lesson, Plot

MAX_POINTS = 2000  # per series: min/max pairs keep every spike of a long run


def _decimated(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """At most MAX_POINTS points, each bucket's minimum and maximum kept (a dip survives)."""
    if len(t) <= MAX_POINTS:
        return t, y
    edges = np.linspace(0, len(t), MAX_POINTS // 2 + 1).astype(int)
    ts, ys = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b <= a:
            continue
        lo, hi = a + int(np.nanargmin(y[a:b])), a + int(np.nanargmax(y[a:b]))
        for k in sorted({lo, hi}):
            ts.append(t[k])
            ys.append(y[k])
    return np.asarray(ts), np.asarray(ys)


def _svg(lesson: Lesson, plot: Plot) -> str | None:
    from matplotlib.figure import Figure  # only when a replay is written

    h = lesson.history
    shown = [s for s in plot.series if s in h.index]
    if not shown or not len(h):
        return None
    fig = Figure(figsize=(4.6, 2.2), dpi=100)
    ax = fig.add_subplot()
    t = h["t"]
    for i, name in enumerate(shown):
        label = plot.labels[i] if i < len(plot.labels) else name
        color = None
        if i < len(plot.colors):
            color = tuple(c / 255 for c in plot.colors[i])
        ax.plot(*_decimated(t, np.asarray(h[name], float)), label=label, lw=1.2, color=color)
    if plot.log_y:
        ax.set_yscale("log")
    elif plot.symlog > 0:
        ax.set_yscale("symlog", linthresh=plot.symlog)
        ax.axhline(0.0, color="0.6", lw=0.8, ls="--")
    ax.set_title(plot.title, fontsize=9)
    ax.set_xlabel("t [s]", fontsize=8)
    ax.set_ylabel(plot.unit, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    out = io.StringIO()
    fig.savefig(out, format="svg")
    text = out.getvalue()
    return text[text.index("<svg"):]  # inline: no XML prolog inside HTML


def plots_panel(lesson: Lesson) -> str:
    """A collapsible panel with every plot of the run so far ("" when there are none)."""
    figures = [svg for plot in lesson.plots if (svg := _svg(lesson, plot)) is not None]
    if not figures:
        return ""
    body = "".join(f'<div class="cbf-replay-plot">{svg}</div>' for svg in figures)
    title = html.escape(f"Plots of the run, 0 to {lesson.t:g} s ({len(figures)})")
    return ("<style>.cbf-replay-plot svg{width:100%;height:auto;display:block}</style>"
            '<details class="cbf-replay-plots" open style="position:fixed;right:8px;top:8px;'
            "z-index:1000;width:min(460px,36vw);max-height:80vh;overflow:auto;"
            "background:rgba(255,255,255,0.95);"
            'border-radius:6px;padding:4px 6px;font:12px sans-serif;box-shadow:0 1px 4px '
            f'rgba(0,0,0,0.25)"><summary>{title}</summary>{body}</details>')
