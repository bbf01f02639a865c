"""The "Find where it breaks" controls: a button, a progress bar that advances per finished
run, and a chart of the sweep metric against the swept parameter (log axis), one curve per
variant and a zero line. Whether a run held is the lesson's verdict (its ``Tolerance``), carried
in the result; the panel never decides it from the sign of a number.
"""

from __future__ import annotations

import html
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from lessons.core.lesson import Lesson
from lessons.core.scene import PALETTE

from ..jobs.sweep_runs import SweepPlan, SweepResult, plan_sweep
from .charts import RANGE_SERIES, chart_options, css, line_series, range_ramp, unranged
from .readouts import num

START_LABEL = "Find where it breaks"
AGAIN_LABEL = "Sweep again"
ZERO_COLOR = "#868e96"


def variant_list(names: list[str]) -> str:
    """"a", "a and b", "a, b and c"; when a name carries a comma itself ("energy CBF,
    discrete") every name is quoted, so the list reads as three names, not four."""
    if any("," in n for n in names):
        names = [f"“{n}”" for n in names]
    names = [html.escape(n) for n in names]
    if len(names) < 2:
        return "".join(names)
    return ", ".join(names[:-1]) + " and " + names[-1]


def describe(plan: SweepPlan, display: str) -> str:
    which = "" if len(plan.variants) == 1 else f" for the {variant_list(plan.names)}"
    tol = plan.cls.tolerance
    judge = (f"the lesson judges each run by its tolerance ({html.escape(tol.describe())})"
             if tol is not None else "the lesson states no tolerance")
    return (f'<div class="cbf-hint">Runs the lesson to the end for {len(plan.values)} values '
            f"of {html.escape(display)} from {plan.values[0]:g} to {plan.values[-1]:g}{which},"
            f" with the other parameters as set now, and plots the smallest "
            f"{html.escape(plan.metric)} of each run; {judge}.</div>")


def sweep_series(plan: SweepPlan, display: str) -> tuple[dict[str, Any], ...]:
    curves = []
    for i, name in enumerate(plan.names):
        color = css(PALETTE[i % len(PALETTE)])
        curves.append({"label": name, "stroke": color, "width": 2.0, "auto": False,
                       "points": {"show": True, "size": 6, "fill": color, "stroke": color}})
    zero = unranged(line_series("0", ZERO_COLOR, width=1.0, dash=(4.0, 3.0)))
    return ({"label": display}, *curves, zero, RANGE_SERIES)


def sweep_arrays(result: SweepResult) -> tuple[np.ndarray, ...]:
    """(values, one curve per variant (NaN until its run finished), zero line, range)."""
    x = np.asarray(result.plan.values, float)
    ys = [result.curves[n].copy() for n in result.plan.names]
    zero = np.zeros(len(x))
    return (x, *ys, zero, range_ramp(len(x), [*ys, zero]))


def summary(result: SweepResult, display: str) -> str:
    """Where each curve is first judged violated, in the lesson's words: the verdicts
    come from its ``Tolerance`` (``SweepResult.verdicts``); this panel only shows them."""
    parts = []
    for name in result.plan.names:
        y, verdicts = result.curves[name], result.verdicts[name]
        bad = [i for i, v in enumerate(verdicts) if v == "violated"]
        lowest = num(float(np.nanmin(y))) if np.isfinite(y).any() else "—"
        where = (f"violated from {display} = {result.plan.values[bad[0]]:g}"
                 if bad else "holds at every value")
        where += f" (lowest {lowest})"
        parts.append(f"<b>{html.escape(name)}</b>: {where}")
    return f'<div class="cbf-hint">{"; ".join(parts)}.</div>'


class SweepPanel:
    """Widgets of one lesson's sweep; the session starts the runs and feeds progress back."""

    def __init__(self, gui: viser.GuiApi, lesson: Lesson, on_start: Callable[[], None]) -> None:
        plan = plan_sweep(lesson)
        assert plan is not None
        self.display = lesson.params.by_name[plan.param].display
        self.folder = gui.add_folder(START_LABEL, expand_by_default=True)
        log_x = all(v > 0 for v in plan.values)
        with self.folder:
            self.hint = gui.add_html(describe(plan, self.display))
            self.button = gui.add_button(START_LABEL, icon=viser.Icon.ZOOM_EXCLAMATION,
                                         hint="Runs in the background; the live run goes on")
            self.button.on_click(lambda _: on_start())
            self.progress = gui.add_progress_bar(0.0, visible=False, color=(38, 110, 220))
            self.status = gui.add_html("")
            x_scale: dict[str, Any] = {"time": False, "auto": True}
            if log_x:
                x_scale |= {"distr": 3, "log": 10}
            self.plot = gui.add_uplot(
                sweep_arrays(SweepResult.empty(plan)), sweep_series(plan, self.display),
                title=f"smallest {plan.metric} against {self.display}", height=210,
                scales={"x": x_scale, "y": {"auto": True}}, visible=False,
                **chart_options(self.display, plan.metric))
        self.result: SweepResult | None = None

    @property
    def running(self) -> bool:
        return bool(self.button.disabled)

    def started(self, total: int) -> None:
        self.button.disabled = True
        self.button.label = f"Sweeping… 0/{total}"
        self.progress.value = 0.0
        self.progress.visible = True
        self.status.content = ""

    def advanced(self, result: SweepResult) -> None:
        """One more run finished: progress, and the curves so far."""
        self.result = result
        self.progress.value = float(100.0 * result.done / max(result.total, 1))
        self.plot.data = sweep_arrays(result)
        self.plot.visible = True
        if result.done < result.total:
            self.button.label = f"Sweeping… {result.done}/{result.total}"
        else:
            self._finish(summary(result, self.display))

    def failed(self, message: str) -> None:
        self._finish(f'<div class="cbf-hint cbf-bad">{html.escape(message)}</div>')

    def _finish(self, status: str) -> None:
        self.button.disabled = False
        self.button.label = AGAIN_LABEL
        self.progress.visible = False
        self.status.content = status

    def remove(self) -> None:
        self.folder.remove()
