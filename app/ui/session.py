"""One browser tab: its own lesson, GUI, scene and simulation loop; a small coordinator.

Public surface (what a face, a tool or a test may call):

    Session(client, lesson_id=None, *, registry=None, start_loop=True, api_url=None,
            start_after=START_AFTER_S, link=None)
    session.lock                     the RLock guarding the lesson (hold it to read state)
    session.lesson                   the open lesson (``playback.lesson``)
    session.open_lesson(lesson_id)
    session.play_pause() / step_once() / reset() / set_speed(x) / seek(t)
    session.apply(changes, on_refused=None) -> bool      validated through the lesson
    session.upload(param, filename, content) -> bool
    session.download(kind) -> bool                        "CSV" or "JSON", written by a worker
    session.export_replay() -> bool                       the whole run as offline HTML
    session.check_exercise(exercise_id, prediction) -> bool   Study tab, in the background
    session.reset_study()                                 forget the tab's verdicts
    session.start_sweep() -> bool
    session.bridge.receive(text)     a message as the page script sends it (``bridge.py``)
    session.tick(frame_s)            one frame (the loop calls it; tests call it directly)
    session.redraw()                 draw and show everything now, whatever is due
    session.close() / session.alive

and its collaborators, each testable alone: ``playback`` (clock, speed, stepping, seeking,
recomputing, waiting for the page), ``view`` (renderer, backdrop, camera), ``shell`` and
``panels`` (widgets), ``frames`` (what a frame sends, when), ``bridge`` (the page script),
``jobs`` (comparison runs, sweep), ``study`` (exercise checks and progress), ``notifier`` (errors),
``files`` (uploads, downloads, replays).

A lesson opens *waiting* and plays once the page says its text has rendered (or after
``start_after`` seconds: clients without the page script). ``link`` is the page address's
query from the websocket handshake: the tab is built on the lesson it names
(``session_page.py``). Every accepted edit asks ``edits.py`` whether the run on screen must
be recomputed. Files, Study checks and the sweep are thin hand-overs (``session_work.py``).

Threads. viser calls GUI and scene callbacks on its thread pool; the frame loop runs on its
own thread (``playback.FrameLoop``, resting while nothing moves); job results arrive on the
jobs' threads. Whatever touches the lesson, the playback or a lesson's widgets runs under
``session.lock``, re-entrant (a widget set from Python runs its callback on the same thread;
public methods call each other). Nothing waits while holding it but the lesson's own work.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import viser

import lessons
from lessons.core.lesson import Lesson
from lessons.core.scene import Polyline

from .bridge import PageActions, PageBridge
from .edits import Before, check_budget, recompute_to, scene_params
from .files import Refused, TabFiles
from .frames import FrameDrawer
from .jobs.study_checks import TabStudy
from .jobs.tab_jobs import TabJobs
from .notifier import Notifier
from .playback import FrameLoop, Playback
from .scene.drag import parameter_drags
from .scene.view import SceneView
from .session_page import PAGE_START_AFTER_S, PageSide, linked_lesson
from .session_work import TabWork
from .widgets.panels import LessonPanels, PanelActions
from .widgets.shell import QP_RESERVE_PX, Shell, ShellActions
from .widgets.style import apply_theme

log = logging.getLogger(__name__)

START_AFTER_S = 4.0  # a tab whose page never says it rendered starts playing after this


class Session(PageSide, TabWork):
    """The state and loop of one client. ``client`` needs ``gui``, ``scene`` and ideally
    ``camera``, ``add_notification``, ``atomic`` and ``send_file_download`` (a viser
    ClientHandle has them all)."""

    def __init__(self, client: viser.ClientHandle, lesson_id: str | None = None, *,
                 registry: Mapping[str, type[Lesson]] | None = None,
                 start_loop: bool = True, api_url: str | None = None,
                 start_after: float = START_AFTER_S, link: str | None = None) -> None:
        self.client = client
        self.registry = dict(registry or lessons.REGISTRY)
        self.lock = threading.RLock()
        # a handshake with the page's link cookie: the page script is there and says ready
        self.start_after = start_after if link is None else max(start_after,
                                                                PAGE_START_AFTER_S)
        self.opened = 0  # lessons opened so far: the page's ready names the one it rendered
        self._scene_params: frozenset[str] = frozenset()
        apply_theme(client.gui)
        lesson, self._linked, refused = linked_lesson(
            self.registry, lesson_id or next(iter(self.registry)), link)
        first = lesson.id
        with self.lock:
            self.notifier = Notifier(client, on_stop=lambda: self.playback.halt())
            self.view = SceneView(client, *parameter_drags(
                lambda: self.lesson.params.by_name, lambda: self.lesson.p, self.apply),
                reserve_bottom=QP_RESERVE_PX)
            self.jobs = TabJobs(self.lock, on_result=self._invalidate,
                                on_error=self.notifier.report)
            self.files = TabFiles(client, self.notifier)
            self.study = TabStudy(self.lock, self._study_panel,
                                  lambda exc, what: self.notifier.fail(exc, what, stop=False))
            titles = {lid: cls.title for lid, cls in self.registry.items()}
            self.shell = Shell(client.gui, titles, first, ShellActions(
                self.open_lesson, self.play_pause, self.step_once, self.reset, self.set_speed),
                api_url=api_url)
            self.bridge = PageBridge(client.gui, PageActions(
                self.registry, self.open_lesson, self._apply_link, self._fit, self._page_ready,
                {"space": self.play_pause, "reset": self.reset, "step": self.step_once,
                 "back": self._step_back}, self._unknown_lesson))
            self.frames = FrameDrawer(client, self.view, self.shell)
            self.panels: LessonPanels | None = None
            self.playback = Playback(lesson)
            self._open(lesson)
            self._link_refused(refused)
        self.loop = FrameLoop(self.tick, name=f"cbf-session-{getattr(client, 'client_id', '?')}",
                              idle=lambda: self.frames.idle(self.playback))
        self.frames.wake = self.loop.wake
        if start_loop:
            self.loop.start()

    @property
    def lesson(self) -> Lesson:
        return self.playback.lesson

    def _invalidate(self) -> None:
        """Something to draw (the user acted, a result arrived): ``frames.invalidate``."""
        self.frames.invalidate()

    # -- lifecycle -----------------------------------------------------------------------------
    def close(self, timeout: float = 2.0) -> None:
        """Stop the loop, the page's pending messages, the comparison runs and any sweep."""
        self.bridge.close()
        self.loop.stop(timeout)
        self.jobs.close(timeout)
        self.study.close()
        self.files.close()

    @property
    def alive(self) -> bool:
        return self.loop.alive

    def open_lesson(self, lesson_id: str) -> None:
        with self.lock:
            if self.lesson.id == lesson_id:
                return
            try:
                self._open(self.registry[lesson_id]())
                self._linked = None  # the tab's link named another lesson
            except Exception as exc:
                self.notifier.fail(exc, "Could not open the lesson")

    def _open(self, lesson: Lesson) -> None:
        if self.panels is not None:
            self.panels.remove()
        self.jobs.cancel()
        self.opened += 1
        # before the navigator shows it: its callback sees it open
        self.playback.load(lesson, start_after=self.start_after)
        scene = lesson.scene()
        self._scene_params = scene_params(scene.elements)
        trails = any(isinstance(e, Polyline) and e.trail for e in scene.elements)
        self.panels = LessonPanels(self.shell, lesson, self._panel_actions(),
                                   self.jobs.compare_on, opened=self.opened,
                                   trails=self.view.renderer.show_trails if trails else None,
                                   progress=self.study.progress)
        self.shell.select(lesson.title)
        self.notifier.clear()
        self.view.open(scene)
        self.jobs.request_comparison(lesson)
        self._show_state()
        self.redraw()

    def _panel_actions(self) -> PanelActions:
        return PanelActions(on_change=lambda name, value: self.apply({name: value}),
                            on_compare=self._on_compare,
                            on_sweep=self.start_sweep, on_seek=self.seek,
                            on_upload=self.upload, on_download=self.download,
                            on_trails=self._on_trails, on_check=self.check_exercise,
                            on_reset_study=self.reset_study, on_replay=self.export_replay)

    # -- transport: each is a user action, so each clears a failed pause ------------------------
    def play_pause(self) -> None:
        self._user(self.playback.toggle)

    def step_once(self) -> None:
        self._user(self.playback.step)

    def reset(self) -> None:
        """Back to t = 0; a run that had finished starts again, a paused one stays paused."""
        self._user(self.playback.rewind)

    def seek(self, t: float) -> None:
        """Move the run to time t; the loop thread does the work in slices (see Seeker)."""
        self._user(lambda: self.playback.seek(t))

    def set_speed(self, speed: float) -> None:
        with self.lock:
            self.playback.set_speed(speed)

    def _user(self, action: Callable[[], object]) -> None:
        with self.lock:
            self.notifier.clear()
            waiting = self.playback.waiting
            self.notifier.guard(action)
            if waiting and not self.playback.waiting:
                self._show_state()
            self._invalidate()

    # -- parameters and drags -------------------------------------------------------------------
    def apply(self, changes: dict[str, Any], on_refused: Refused | None = None) -> bool:
        """Set parameters through the lesson; on refusal, say why and put the controls back.
        ``on_refused(message)``, when given, reports a refusal instead of the usual
        notification, and any error of the lesson counts as a refusal (an uploaded file
        the lesson chokes on must not stop the run). True if the lesson accepted."""
        with self.lock:
            pb = self.playback
            before = Before(pb.finished, pb.playing, pb.target)
            values = dict(self.lesson.p)
            try:
                check_budget(type(self.lesson), {**self.lesson.p, **changes})
                restarted = self.lesson.set(**changes)
            except Exception as exc:
                self.notifier.refused_change(exc, on_refused)
                self._show_params(changes)  # the controls go back to the lesson's values
                return False
            self.notifier.clear()
            # The lesson may change more than asked (a robot switch loads its scene): show all.
            changes = {**changes, **{n: v for n, v in self.lesson.p.items()
                                     if n not in changes and values.get(n) != v}}
            self._changed(changes, restarted, before)
            return True

    def _changed(self, changes: dict[str, Any], restarted: bool, before: Before) -> None:
        """The lesson accepted ``changes``: show them, and recompute the run on screen and
        the comparison runs where they no longer match (``edits.py``)."""
        self._show_params(changes)
        L = self.lesson
        if restarted and self.panels is not None:  # the run's length may have changed
            self.panels.set_duration(float(L.duration), float(L.p["dt"]))
        t = recompute_to(before, restarted, bool(self._scene_params & set(changes)),
                         float(L.duration))
        if t is not None:
            self.playback.recompute(t, restart=not restarted)
        elif restarted:
            self.playback.restarted()
        if set(changes) - {L.compare_param}:
            self.jobs.request_comparison(L)
        self._show_state()  # the address bar follows the edit
        self._invalidate()

    def _show_params(self, names: Iterable[str]) -> None:
        if self.panels is not None:
            self.panels.show_values(self.lesson.p, names)

    # -- frames --------------------------------------------------------------------------------
    def tick(self, frame_s: float) -> None:
        """One frame: advance the simulation by ``speed × frame_s`` and redraw what changed."""
        with self.lock:
            if self.notifier.failed:
                return
            self.notifier.guard(lambda: self._advance(frame_s))
            self.notifier.guard(self._render)

    def redraw(self) -> None:
        with self.lock:
            self._render(force=True)

    def _advance(self, frame_s: float) -> None:
        waiting = self.playback.waiting
        if self.playback.advance(frame_s):
            self.view.invalidate()
        if waiting and not self.playback.waiting:  # started by the timeout
            self._show_state()

    def _render(self, force: bool = False) -> None:
        assert self.panels is not None
        self.frames.draw(self.lesson, self.playback, self.panels, self.jobs.shown, force)
