"""The GUI of one browser tab: a persistent shell plus the panels of the open lesson.

``Shell`` is built once per tab: the lesson navigator, the transport (play, step, reset,
speed), the time read-out, an optional link to the REST API and empty homes — the timeline,
the control panel (right), the lesson text with its live QP (left, top) and the plots (left,
bottom). ``LessonPanels`` fills those homes from one lesson's class attributes and is torn down
when the user opens another lesson.
"""

from __future__ import annotations

import html
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import viser

from lessons.core.lesson import Lesson

from .compare_plot import ComparisonPlot
from .controls import Control, LogControl, OnChange, build_control
from .files import EXPORTS, MAX_UPLOAD_BYTES
from .math import markdown_with_math
from .plots import LivePlots
from .style import CSS, TITLE_HTML, log_slider_css
from .sweep import plan_sweep
from .sweep_panel import SweepPanel
from .timeline import Timeline
from .xy_plots import XYPlots

QP_WIDTH_PX = 460
QP_RESERVE_PX = 320
SPEEDS = ("0.25×", "0.5×", "1×", "2×", "4×")
PLAY, PAUSE, REPLAY = "Play", "Pause", "Play again"


def speed_value(label: str) -> float:
    return float(label.rstrip("×"))


@dataclass
class ShellActions:
    """What the shell's widgets do; the session provides these."""

    open_lesson: Callable[[str], None]
    play_pause: Callable[[], None]
    step: Callable[[], None]
    reset: Callable[[], None]
    set_speed: Callable[[float], None]


@dataclass
class PanelActions:
    """What the lesson panels' widgets do; the session provides these."""

    on_change: OnChange
    on_compare: Callable[[bool], None]
    on_sweep: Callable[[], None]
    on_seek: Callable[[float], None]
    on_upload: Callable[[str, str, bytes], None]  # parameter, file name, content
    on_download: Callable[[str], None]  # "CSV" or "JSON"


def api_html(api_url: str) -> str:
    url = html.escape(api_url.rstrip("/") + "/docs", quote=True)
    return (f'<div class="cbf-api">REST API: <a href="{url}" target="_blank" '
            f'rel="noopener">{url}</a></div>')


class Shell:
    """Navigator, transport and the empty homes the lesson panels go into."""

    def __init__(self, gui: Any, titles: Mapping[str, str], current: str,
                 actions: ShellActions, api_url: str | None = None) -> None:
        self.gui = gui
        gui.main_panel.dock_right()
        gui.main_panel.set_width(360)
        self._ids_by_title = {title: lid for lid, title in titles.items()}
        gui.add_html(CSS + TITLE_HTML, order=0)
        self.nav = gui.add_dropdown("Lesson", tuple(titles.values()), order=1,
                                    initial_value=titles[current],
                                    hint="Each lesson is one example of the tutorial")
        self.nav.on_update(lambda e: actions.open_lesson(self._ids_by_title[e.target.value]))
        self.play = gui.add_button(PLAY, icon=viser.Icon.PLAYER_PLAY, order=2)
        self.play.on_click(lambda _: actions.play_pause())
        self.run = gui.add_button_group("Run", ("Step", "Reset"), order=3,
                                        hint="Step: advance a few milliseconds. "
                                             "Reset: start the run again.")
        self.run.on_click(lambda e: actions.step() if e.target.value == "Step"
                          else actions.reset())
        self.speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1×", order=4,
                                      hint="Simulated seconds per wall-clock second")
        self.speed.on_update(lambda e: actions.set_speed(speed_value(e.target.value)))
        self.time = gui.add_html("", order=5)
        self.timeline_home = gui.add_folder(None, order=6)
        self.status = gui.add_html("", order=7)
        self.controls_home = gui.add_folder(None, order=10)
        self.api_link = None if not api_url else gui.add_html(api_html(api_url), order=100)
        self.side = gui.add_panel()
        self.side.dock_left()
        self.side.set_width(440)
        self.text_tab = self.side.add_tab("Lesson", viser.Icon.BOOK)
        self.plot_panel = gui.add_panel()
        self.plot_panel.dock_below(self.side)
        self.plot_tab = self.plot_panel.add_tab("Plots", viser.Icon.CHART_LINE)
        # The live QP floats over the bottom of the canvas, where a flat view keeps a margin
        # (the camera framing leaves QP_RESERVE_PX free for it).
        self.qp_panel = gui.add_panel()
        self.qp_panel.float(x=12, y=-12, width=QP_WIDTH_PX, height=QP_RESERVE_PX - 24)
        self.qp_tab = self.qp_panel.add_tab("Live QP", viser.Icon.MATH_FUNCTION)

    def show_playing(self, playing: bool, finished: bool) -> None:
        label = PAUSE if playing else (REPLAY if finished else PLAY)
        if self.play.label != label:
            self.play.label = label
            self.play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    def new_home(self, parent: Any | None) -> Any:
        """An empty borderless folder for lesson content (in a tab or a shell folder; None:
        the control panel)."""
        with parent if parent is not None else self.controls_home:
            return self.gui.add_folder(None)


def lesson_markdown(lesson: Lesson) -> str:
    """Title, summary and text of a lesson, math typeset, in a div the stylesheet targets."""
    return (f'<div class="cbf-text">\n\n<h3 class="cbf-title">{html.escape(lesson.title)}</h3>'
            f'\n\n<p class="cbf-summary">{html.escape(lesson.summary)}</p>\n\n'
            f"{markdown_with_math(lesson.text)}\n\n</div>\n")


class LessonPanels:
    """Everything lesson-specific: timeline, parameter controls, sweep, files, text, live QP,
    plots, legend."""

    def __init__(self, shell: Shell, lesson: Lesson, actions: PanelActions,
                 compare_on: bool) -> None:
        gui = shell.gui
        self.homes = [shell.new_home(shell.timeline_home), shell.new_home(None),
                      shell.new_home(shell.text_tab), shell.new_home(shell.qp_tab),
                      shell.new_home(shell.plot_tab)]
        timeline, controls, text, qp, plots = self.homes
        duration, dt = float(lesson.duration), float(lesson.p["dt"])
        with timeline:
            self.timeline = Timeline(gui, duration, dt, actions.on_seek)
        self.controls: dict[str, Control] = {}
        with controls:
            self._build_controls(gui, lesson, actions.on_change)
            self.compare = self._build_compare(gui, lesson, actions.on_compare, compare_on)
            self.legend = gui.add_html("")
            self.sweep = (SweepPanel(gui, lesson, actions.on_sweep)
                          if plan_sweep(lesson) is not None else None)
            self.uploads = self._build_files(gui, lesson, actions)
        with text:
            self.text = gui.add_markdown(lesson_markdown(lesson))
        with qp:
            self.equations = gui.add_html("")
            self.extra = gui.add_html("")
            self.metrics = gui.add_html("")
        with plots:
            self.plots = LivePlots(gui, lesson.plots, duration)
            self.compare_plot = (ComparisonPlot(gui, lesson, duration)
                                 if lesson.compare_signal and lesson.compare_param else None)
            self.xy = XYPlots(gui, lesson.xy_plots())
        slider_ids = [c.slider._impl.uuid for c in self.controls.values()
                      if isinstance(c, LogControl)]
        with controls:
            gui.add_html(log_slider_css(slider_ids))

    def set_duration(self, duration: float, dt: float) -> None:
        self.plots.set_duration(duration)
        self.timeline.set_duration(duration, dt)
        if self.compare_plot is not None:
            self.compare_plot.set_duration(duration)

    @staticmethod
    def _build_files(gui: Any, lesson: Lesson, actions: PanelActions) -> dict[str, Any]:
        """An upload button per path parameter, and the run's CSV/JSON downloads."""
        uploads: dict[str, Any] = {}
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
        return uploads

    def _build_controls(self, gui: Any, lesson: Lesson, on_change: OnChange) -> None:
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
    def _build_compare(gui: Any, lesson: Lesson, on_compare: Callable[[bool], None],
                       value: bool) -> Any | None:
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


def _upload_handler(name: str, on_upload: Callable[[str, str, bytes], None]) -> Any:
    def handler(event: Any) -> None:
        file = event.target.value
        on_upload(name, str(file.name), bytes(file.content))
    return handler


def error_modal(gui: Any, title: str, message: str) -> Any:
    """A modal that says what is wrong with something the user gave (it stays until closed,
    unlike a notification, because the message says how to fix the file)."""
    with gui.add_modal(title) as modal:
        gui.add_html(f'<div class="cbf-error">{html.escape(message)}</div>')
        gui.add_button("Close").on_click(lambda _: modal.close())
    return modal
