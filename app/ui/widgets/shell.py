"""The persistent part of a tab's GUI: navigator, transport, clock, status and empty homes.

Built once per tab and kept when the user opens another lesson: the lesson navigator, the
transport (play, step, reset, speed), the time read-out, the status bar, an optional link to
the REST API, and the empty homes the lesson panels (``panels.py``) fill: the timeline, the
control panel (right), the lesson text (left, top), the plots (left, bottom) and the floating
live QP. The page address follows the open lesson (``?lesson=ID``, kept by the page script).
"""

from __future__ import annotations

import html
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import viser

from ..tally import StatusTally
from .readouts import status_html, time_html
from .style import CSS

QP_WIDTH_PX = 460
CONTROLS_PX, SIDE_PX = 360, 440  # the docked panels' widths on a wide window
NARROW_PX = 1100  # below this window width the panels shrink and the live QP starts minimized
QP_RESERVE_PX = 320  # the bottom strip of the canvas the floating live-QP window covers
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


def api_html(api_url: str) -> str:
    url = html.escape(api_url.rstrip("/") + "/docs", quote=True)
    return (f'<div class="cbf-api">REST API: <a href="{url}" target="_blank" '
            f'rel="noopener">{url}</a></div>')


class Shell:
    """Navigator, transport, clock and status, and the homes the lesson panels go into."""

    def __init__(self, gui: viser.GuiApi, titles: Mapping[str, str], current: str,
                 actions: ShellActions, api_url: str | None = None) -> None:
        self.gui = gui
        gui.main_panel.dock_right()
        gui.main_panel.set_width(CONTROLS_PX)
        self._ids_by_title = {title: lid for lid, title in titles.items()}
        gui.add_html(CSS, order=0)
        self.nav = gui.add_dropdown("Lesson", tuple(titles.values()), order=1,
                                    initial_value=titles[current],
                                    hint="Each lesson is one example of the tutorial")
        self.nav.on_update(lambda e: actions.open_lesson(self._ids_by_title[e.target.value]))
        self._transport(gui, actions)
        self.time = gui.add_html("", order=5)
        self.timeline_home = gui.add_folder(None, order=6)
        self.status = gui.add_html("", order=7)
        self.controls_home = gui.add_folder(None, order=10)
        self.api_link = None if not api_url else gui.add_html(api_html(api_url), order=100)
        self._side_panels(gui)

    def _transport(self, gui: viser.GuiApi, actions: ShellActions) -> None:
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

    def _side_panels(self, gui: viser.GuiApi) -> None:
        self.side = gui.add_panel()
        self.side.dock_left()
        self.side.set_width(SIDE_PX)
        self.text_tab = self.side.add_tab("Lesson", viser.Icon.BOOK)
        self.study_tab = self.side.add_tab("Study", viser.Icon.SCHOOL)
        self.plot_panel = gui.add_panel()
        self.plot_panel.dock_below(self.side)
        self.plot_tab = self.plot_panel.add_tab("Plots", viser.Icon.CHART_LINE)
        # The live QP floats over the bottom of the canvas, where a flat view keeps a margin
        # (the camera framing leaves QP_RESERVE_PX free for it).
        self.qp_panel = gui.add_panel()
        self.qp_panel.float(x=12, y=-12, width=QP_WIDTH_PX, height=QP_RESERVE_PX - 24)
        self.qp_tab = self.qp_panel.add_tab("Live QP", viser.Icon.MATH_FUNCTION)

    def fit(self, width: float) -> None:
        """Fit the docked panels to a browser window ``width`` px wide (the page reports it):
        on a narrow window they shrink, so the 3-D view keeps a useful share, and the
        floating live QP starts minimized (its bar reopens it)."""
        if not NARROW_PX > width > 0:
            return
        self.gui.main_panel.set_width(max(240, min(CONTROLS_PX, round(0.3 * width))))
        self.side.set_width(max(260, min(SIDE_PX, round(0.34 * width))))
        self.qp_panel.minimize()

    def select(self, title: str) -> None:
        """Show ``title`` in the navigator (a lesson opened from Python or a link)."""
        if self.nav.value != title:
            self.nav.value = title

    def show_playing(self, playing: bool, finished: bool) -> None:
        label = PAUSE if playing else (REPLAY if finished else PLAY)
        if self.play.label != label:
            self.play.label = label
            self.play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    def show_clock(self, t: float, duration: float, playing: bool, lagging: bool,
                   seeking: float | None, phase: str | None = None) -> None:
        self.time.content = time_html(t, duration, playing, lagging, seeking, phase)

    def show_status(self, tally: StatusTally) -> None:
        self.status.content = status_html(tally)

    def new_home(self, parent: viser.GuiFolderHandle | viser.GuiTabHandle | None
                 ) -> viser.GuiFolderHandle:
        """An empty borderless folder for lesson content (in a tab or a shell folder; None:
        the control panel)."""
        with parent if parent is not None else self.controls_home:
            return self.gui.add_folder(None)
