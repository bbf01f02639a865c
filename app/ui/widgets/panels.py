"""The lesson-specific part of a tab's GUI, built from one lesson's class attributes.

``LessonPanels`` fills the shell's homes (``shell.py``) when a lesson opens and is torn down
when another one opens: the timeline, the parameter controls, the comparison switch, the
sweep, the files, the lesson text, the live QP and the plots. It also says how the live run
is shown (``show_run`` ten times a second, ``show_text`` five times), so the session only
decides when. The Study tab (``study_panel.py``) is one more home, built from the lesson's guide.
"""

from __future__ import annotations

import html
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import viser

from lessons.core.lesson import Comparison, Lesson
from lessons.core.scene import Color, Scene
from lessons.study import GUIDES

from ..files import EXPORTS, MAX_UPLOAD_BYTES
from ..jobs.sweep_runs import plan_sweep
from ..tally import StatusTally
from .comparison_plot import ComparisonPlot
from .controls import Control, LogControl, OnChange, build_control
from .live_plots import LivePlots
from .mathml import markdown_with_math
from .readouts import equation_html, extra_html, legend_html, metrics_html
from .shell import Shell
from .study_panel import StudyPanel, StudyProgress
from .sweep_panel import SweepPanel
from .timeline import Timeline
from .xy_plots import XYPlots


@dataclass
class PanelActions:
    """What the lesson panels' widgets do; the session provides these."""

    on_change: OnChange
    on_compare: Callable[[bool], None]
    on_sweep: Callable[[], None]
    on_seek: Callable[[float], None]
    on_upload: Callable[[str, str, bytes], None]  # parameter, file name, content
    on_download: Callable[[str], None]  # "CSV" or "JSON"
    on_trails: Callable[[bool], None] = lambda on: None  # the trails toggle
    on_check: Callable[[str, str], None] = lambda exercise, prediction: None
    on_reset_study: Callable[[], None] = lambda: None
    on_replay: Callable[[], None] = lambda: None  # "Export replay"


def lesson_markdown(lesson: Lesson, opened: int = 0) -> str:
    """Title, summary and text of a lesson, math typeset, in a div the stylesheet targets;
    ``data-open`` tells the page script which opening of a lesson this text belongs to (it
    reports back once it has rendered, and the run starts)."""
    return (f'<div class="cbf-text" data-open="{int(opened)}">\n\n'
            f'<h3 class="cbf-title">{html.escape(lesson.title)}</h3>'
            f'\n\n<p class="cbf-summary">{html.escape(lesson.summary)}</p>\n\n'
            f"{markdown_with_math(lesson.text)}\n\n</div>\n")


def _discrete(lesson: Lesson) -> bool:
    """Whether the lesson's rows are discrete-time ones (ref. [10]), which the equation panel
    heads with the difference quotient instead of ḣ."""
    return bool(getattr(getattr(lesson, "condition", None), "discrete", False))


class LessonPanels:
    """Everything lesson-specific: timeline, parameter controls, sweep, files, text, live QP,
    plots, legend."""

    def __init__(self, shell: Shell, lesson: Lesson, actions: PanelActions,
                 compare_on: bool, opened: int = 0, trails: bool | None = None,
                 progress: StudyProgress | None = None) -> None:
        """``trails``: the state of the trails toggle, None for a lesson without trails;
        ``progress``: the tab's exercise verdicts."""
        gui = shell.gui
        self._metrics: dict[str, float] | None = None  # the summary numbers last shown
        self.homes = [shell.new_home(shell.timeline_home), shell.new_home(None),
                      shell.new_home(shell.text_tab), shell.new_home(shell.qp_tab),
                      shell.new_home(shell.plot_tab), shell.new_home(shell.study_tab)]
        timeline, controls, text, qp, plots, study = self.homes
        duration, dt = float(lesson.duration), float(lesson.p["dt"])
        with timeline:
            self.timeline = Timeline(gui, duration, dt, actions.on_seek)
        self.controls: dict[str, Control] = {}
        with controls:
            self._build_controls(gui, lesson, actions.on_change)
            self.compare = self._build_compare(gui, lesson, actions.on_compare, compare_on)
            self.trails = None
            if trails is not None:
                self.trails = gui.add_checkbox(
                    "Show trails", trails, hint="Draw the paths the run leaves behind")
                self.trails.on_update(lambda e: actions.on_trails(bool(e.target.value)))
            self.legend = gui.add_html("")
            self.sweep = (SweepPanel(gui, lesson, actions.on_sweep)
                          if plan_sweep(lesson) is not None else None)
            self.uploads = self._build_files(gui, lesson, actions)
        with text:
            self.text = gui.add_markdown(lesson_markdown(lesson, opened))
        guide = GUIDES.get(lesson.id)
        self.study: StudyPanel | None = None
        with study:
            if guide is None:
                gui.add_markdown("No exercises for this lesson yet.")
            else:
                self.study = StudyPanel(gui, lesson.id, guide, progress or StudyProgress(),
                                        actions.on_check, actions.on_reset_study)
        with qp:
            self.equations = gui.add_html("")
            self.extra = gui.add_html("")
            self.metrics = gui.add_html("")
        with plots:
            self.plots = LivePlots(gui, lesson.plots, duration)
            self.compare_plot = (ComparisonPlot(gui, lesson, duration)
                                 if lesson.compare_signal and lesson.compare_param else None)
            self.xy = XYPlots(gui, lesson.xy_plots())
        self.tally = StatusTally()  # the filter's status counts of this lesson's run
        self._shell = shell

    @property
    def log_slider_labels(self) -> list[str]:
        """Labels of the logarithmic sliders: the page script hides their index boxes."""
        return [c.slider.label for c in self.controls.values() if isinstance(c, LogControl)]

    # -- showing the live run ---------------------------------------------------------------
    def show_values(self, values: Mapping[str, Any], names: Iterable[str]) -> None:
        """Put the lesson's current values of ``names`` on their controls (a refused value
        reverts, a drag moves its boxes) without reporting them back."""
        for name in names:
            control = self.controls.get(name)
            if control is not None and name in values:
                control.show(values[name])

    def set_duration(self, duration: float, dt: float) -> None:
        self.plots.set_duration(duration)
        self.timeline.set_duration(duration, dt)
        if self.compare_plot is not None:
            self.compare_plot.set_duration(duration)

    def scene_drawn(self, scene: Scene) -> None:
        """The scene was redrawn: the comparison chart takes its colours from the trails."""
        if self.compare_plot is not None:
            self.compare_plot.follow_colors(scene)

    def show_run(self, lesson: Lesson, comparison: Sequence[Comparison] | None) -> int:
        """The charts (time plots, comparison, XY), each only if its data changed; returns
        the bytes sent, which set when the next push is due (``cadence.py``)."""
        self.tally.update(lesson.history)
        sent = self.plots.update(lesson.history, self.tally.bad)
        if self.compare_plot is not None and lesson.compare_param is not None:
            sent += self.compare_plot.update(comparison, lesson.history,
                                             float(lesson.p[lesson.compare_param]))
        sent += self.xy.update(lesson.xy_plots, (id(lesson.history), len(lesson.history)))
        return sent

    def follow(self, t: float) -> None:
        """The timeline follows the live time."""
        self.timeline.follow(t)

    def show_text(self, lesson: Lesson, legend: Sequence[tuple[str, Color]],
                  stale: bool = False, summary: bool = True) -> None:
        """The HTML read-outs: costly for the browser, five times a second (an unchanged text
        is not resent). ``stale``: the run is being recomputed, its numbers are partial.
        ``summary`` False keeps the run's summary numbers as they were: ``lesson.metrics()``
        reads the whole run (medians, minima), which costs more than the rest of the read-outs
        together, so a playing tab recomputes it less often."""
        if summary or self._metrics is None:
            self._metrics = lesson.metrics()
            self.metrics.content = metrics_html(self._metrics, stale)
        self.tally.update(lesson.history)  # the charts' clock may not have run since the last step
        self._shell.show_status(self.tally)
        self.equations.content = equation_html(lesson.live.rows, lesson.live.result,
                                               self._metrics.get("filter_us_median"),
                                               reason=lesson.live_reason(),
                                               discrete=_discrete(lesson),
                                               note=lesson.live_note())
        self.extra.content = extra_html(lesson.live.extra)
        self.legend.content = legend_html(legend)

    # -- building -----------------------------------------------------------------------------

    @staticmethod
    def _build_files(gui: viser.GuiApi, lesson: Lesson,
                     actions: PanelActions) -> dict[str, viser.GuiUploadButtonHandle]:
        """An upload button per recording parameter, and the run's CSV/JSON downloads."""
        uploads: dict[str, viser.GuiUploadButtonHandle] = {}
        with gui.add_folder("Files", expand_by_default=True):
            for p in lesson.PARAMS:
                if p.kind != "recording":
                    continue
                button = gui.add_upload_button(
                    f"Load your own {p.display}", icon=viser.Icon.FILE_UPLOAD,
                    hint=f"{p.meaning} (at most {MAX_UPLOAD_BYTES / 2**20:g} MiB); a file the "
                         "lesson cannot use is refused and the current one kept")
                button.on_upload(_upload_handler(p.name, actions.on_upload))
                uploads[p.name] = button
            down = gui.add_button_group("Download run", EXPORTS,
                                        hint="The run so far, as the plots show it, with the "
                                             "parameters that reproduce it")
            down.on_click(lambda e: actions.on_download(str(e.target.value)))
            replay = gui.add_button("Export replay", icon=viser.Icon.MOVIE,
                                    hint="One HTML file that replays this run's scene in "
                                         "any browser, offline, with no server")
            replay.on_click(lambda _: actions.on_replay())
        return uploads

    def _build_controls(self, gui: viser.GuiApi, lesson: Lesson, on_change: OnChange) -> None:
        live = [p for p in lesson.PARAMS if not p.resets]
        start = [p for p in lesson.PARAMS if p.resets]
        with gui.add_folder("Parameters"):
            for p in live:
                self.controls[p.name] = build_control(gui, p, lesson.p[p.name], on_change)
        if start:
            with gui.add_folder("Start & timing (restart the run)", expand_by_default=True):
                for p in start:
                    self.controls[p.name] = build_control(gui, p, lesson.p[p.name], on_change)

    @staticmethod
    def _build_compare(gui: viser.GuiApi, lesson: Lesson, on_compare: Callable[[bool], None],
                       value: bool) -> viser.GuiCheckboxHandle | None:
        if lesson.compare_param is None or not lesson.compare_values:
            return None
        name = lesson.params.by_name[lesson.compare_param].display
        values = ", ".join(f"{v:g}" for v in lesson.compare_values)
        box = gui.add_checkbox(f"Compare {name}", value,
                               hint=f"Overlay whole runs for {name} = {values} "
                                    "(recomputed when parameters change)")
        box.on_update(lambda e: on_compare(bool(e.target.value)))
        return box

    def remove(self) -> None:
        for home in self.homes:
            home.remove()


def _upload_handler(name: str, on_upload: Callable[[str, str, bytes], None]
                    ) -> Callable[[viser.GuiEvent], None]:
    def handler(event: viser.GuiEvent) -> None:
        file = event.target.value
        on_upload(name, str(file.name), bytes(file.content))
    return handler
