"""One browser tab: its own lesson, GUI, scene and simulation loop; a small coordinator.

Public surface (what a face, a tool or a test may call):

    Session(client, lesson_id=None, *, registry=None, start_loop=True, api_url=None)
    session.lock                     the RLock guarding the lesson (hold it to read state)
    session.lesson                   the open lesson (``playback.lesson``)
    session.open_lesson(lesson_id)
    session.play_pause() / step_once() / reset() / set_speed(x) / seek(t)
    session.apply(changes, on_refused=None) -> bool      validated through the lesson
    session.upload(param, filename, content) -> bool
    session.download(kind) -> (filename, content)        "CSV" or "JSON"
    session.start_sweep() -> bool
    session.tick(frame_s)            one frame (the loop calls it; tests call it directly)
    session.redraw()                 draw and show everything now, whatever is due
    session.close() / session.alive

and its collaborators, each testable alone, to read: ``playback`` (clock, speed, stepping,
seeking), ``view`` (renderer, backdrop, camera), ``shell`` and ``panels`` (widgets),
``jobs`` (comparison runs, sweep), ``notifier`` (errors, notifications, the failed pause),
``files`` (uploads, downloads).

Threads. viser calls GUI and scene callbacks on its thread pool; the frame loop runs on its
own thread (``playback.FrameLoop``); comparison and sweep results arrive on the jobs'
threads. Everything that touches the lesson, the playback or the widgets of a lesson runs
under ``session.lock``, one re-entrant lock per session: re-entrant because setting a
widget from Python runs its callback on the same thread (``_open`` sets the navigator, whose
callback is ``open_lesson``) and public methods call each other. Nothing waits while holding
it but the lesson's own work; a download is sent after releasing it. Sessions share nothing
but the process-wide job runner (``app/jobs.py``).

Where what comes next plugs in: auto-recompute of a finished run after an edit goes in
``_changed``; a "loading" state before a tab plays in ``Playback.load``; exercises and hints
panels in ``LessonPanels``; a link per lesson in ``Shell`` and ``widgets/page.py``; a replay
export in ``files.py``; leaner plot and trail updates in ``LessonPanels.show_run`` and
``scene/elements.py`` (timing in ``widgets/cadence.py``); keyboard shortcuts through the JS
bridge that replaces ``widgets/page.py``, calling the same public methods as the buttons.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

import numpy as np
import viser

import lessons
from lessons.core.lesson import Lesson
from lessons.core.params import ParamError
from lessons.core.scene import Scene

from .files import Refused, TabFiles, export_run
from .jobs.tab_jobs import TabJobs
from .notifier import Notifier
from .playback import FrameLoop, Playback
from .scene.drag import DragSpec, Limits, drag_changes, drag_limits
from .scene.view import SceneView
from .widgets.cadence import Cadence
from .widgets.panels import LessonPanels, PanelActions
from .widgets.shell import QP_RESERVE_PX, Shell, ShellActions
from .widgets.style import apply_theme

log = logging.getLogger(__name__)


class Session:
    """The state and loop of one client. ``client`` needs ``gui``, ``scene`` and ideally
    ``camera``, ``add_notification``, ``atomic`` and ``send_file_download`` (a viser
    ClientHandle has them all)."""

    def __init__(self, client: viser.ClientHandle, lesson_id: str | None = None, *,
                 registry: Mapping[str, type[Lesson]] | None = None,
                 start_loop: bool = True, api_url: str | None = None) -> None:
        self.client = client
        self.registry = dict(registry or lessons.REGISTRY)
        self.lock = threading.RLock()
        apply_theme(client.gui)
        first = lesson_id or next(iter(self.registry))
        with self.lock:
            self.notifier = Notifier(client, on_stop=lambda: self.playback.halt())
            self.view = SceneView(client, self._on_drag, self._drag_limits, QP_RESERVE_PX)
            self.jobs = TabJobs(self.lock, on_result=self.view.invalidate,
                                on_error=self.notifier.report)
            self.files = TabFiles(client, self.notifier)
            titles = {lid: cls.title for lid, cls in self.registry.items()}
            self.shell = Shell(client.gui, titles, first, ShellActions(
                self.open_lesson, self.play_pause, self.step_once, self.reset, self.set_speed),
                api_url=api_url)
            self.cadence = Cadence()
            self.panels: LessonPanels | None = None
            self.playback = Playback(self.registry[first]())
            self._open(self.playback.lesson)
        self.loop = FrameLoop(self.tick, name=f"cbf-session-{getattr(client, 'client_id', '?')}")
        if start_loop:
            self.loop.start()

    @property
    def lesson(self) -> Lesson:
        return self.playback.lesson

    # -- lifecycle -----------------------------------------------------------------------------
    def close(self, timeout: float = 2.0) -> None:
        """Stop the loop, the comparison runs and any sweep."""
        self.loop.stop(timeout)
        self.jobs.close(timeout)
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
            except Exception as exc:
                self.notifier.fail(exc, "Could not open the lesson")

    def _open(self, lesson: Lesson) -> None:
        if self.panels is not None:
            self.panels.remove()
        self.jobs.cancel()
        self.playback.load(lesson)  # before the navigator shows it: its callback sees it open
        self.panels = LessonPanels(self.shell, lesson, self._panel_actions(),
                                   self.jobs.compare_on)
        self.shell.select(lesson.title)
        self.notifier.clear()
        self.view.open(lesson.scene())
        self.jobs.request_comparison(lesson)
        self.redraw()

    def _panel_actions(self) -> PanelActions:
        return PanelActions(on_change=lambda name, value: self.apply({name: value}),
                            on_compare=self._on_compare,
                            on_sweep=self.start_sweep, on_seek=self.seek,
                            on_upload=self.upload, on_download=self.download)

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
            self.notifier.guard(action)
            self.view.invalidate()

    # -- parameters and drags -------------------------------------------------------------------
    def apply(self, changes: dict[str, Any], on_refused: Refused | None = None) -> bool:
        """Set parameters through the lesson; on refusal, say why and put the controls back.
        ``on_refused(message)``, when given, reports a refusal instead of the usual
        notification, and any error of the lesson counts as a refusal (an uploaded file
        the lesson chokes on must not stop the run). True if the lesson accepted."""
        with self.lock:
            try:
                restarted = self.lesson.set(**changes)
            except Exception as exc:
                self._refused(changes, exc, on_refused)
                return False
            self.notifier.clear()
            if restarted:
                self.playback.restarted()
            self._changed(changes, restarted)
            return True

    def _refused(self, changes: dict[str, Any], exc: Exception,
                 on_refused: Refused | None) -> None:
        invalid = isinstance(exc, ParamError)
        if on_refused is not None:
            if not invalid:
                log.warning("change refused by an error", exc_info=exc)
            on_refused(exc.message if invalid else f"{type(exc).__name__}: {exc}")
        elif invalid:
            self.notifier.notify(f"{exc.name}: value refused", exc.message, color="red")
        else:
            self.notifier.fail(exc, "The lesson failed to apply the change")
        self._show_params(changes)

    def _changed(self, changes: dict[str, Any], restarted: bool) -> None:
        """The lesson accepted ``changes``: show them and recompute what depends on them.
        (Auto-recompute of a finished run after a live edit would restart it here.)"""
        self._show_params(changes)
        L = self.lesson
        if restarted and self.panels is not None:  # the run's length may have changed
            self.panels.set_duration(float(L.duration), float(L.p["dt"]))
        if set(changes) - {L.compare_param}:
            self.jobs.request_comparison(L)
        self.view.invalidate()

    def _show_params(self, names: Iterable[str]) -> None:
        if self.panels is not None:
            self.panels.show_values(self.lesson.p, names)

    def _drag_limits(self, spec: DragSpec) -> Limits:
        return drag_limits(spec, self.lesson.params.by_name)

    def _on_drag(self, element: str, spec: DragSpec, position: np.ndarray) -> None:
        """An element was dragged: write its coordinates into the parameter(s), clamped to
        their ranges (an out-of-range drag stops at the edge instead of failing)."""
        with self.lock:
            changes = drag_changes(spec, position, self.lesson.params.by_name)
            if any(self.lesson.p[k] != v for k, v in changes.items()):
                self.apply(changes)

    # -- files and background jobs --------------------------------------------------------------
    def upload(self, name: str, filename: str, content: bytes) -> bool:
        """A file for path parameter ``name``; a refusal keeps the current run and file."""
        with self.lock:
            return self.files.upload(self.lesson, name, filename, content, self.apply)

    def download(self, kind: str) -> tuple[str, bytes]:
        """Send the run so far to the browser as a CSV or JSON file; returns what was sent."""
        with self.lock:
            name, data = export_run(self.lesson, kind)
        self.files.send(name, data)
        return name, data

    def start_sweep(self) -> bool:
        """Start "find where it breaks" in the background; False if it cannot start now."""
        with self.lock:
            try:
                panel = self.panels.sweep if self.panels is not None else None
                return self.jobs.start_sweep(self.lesson, panel)
            except ParamError as err:
                self.notifier.notify(f"{err.name}: cannot sweep", err.message, color="red")
                return False

    def _on_compare(self, on: bool) -> None:
        with self.lock:
            self.jobs.set_compare(on, self.lesson)
            self.view.invalidate()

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
        if self.playback.advance(frame_s):
            self.view.invalidate()

    def _scene(self) -> Scene:
        return self.lesson.scene(comparison=self.jobs.shown)

    def _render(self, force: bool = False) -> None:
        L, pb, panels = self.lesson, self.playback, self.panels
        assert panels is not None
        now = time.monotonic()
        with self._atomic():
            drawn = self.view.draw(self._scene, throttle=pb.playing and not force, force=force)
            if drawn is not None:
                panels.scene_drawn(drawn)
                self.cadence.redrawn(now)
            self.shell.show_playing(pb.playing, L.done)  # cheap: only a changed label is sent
            if self.cadence.plots_due(now, force):
                panels.show_run(L, self.jobs.shown, follow_time=pb.seeking is None)
                self.shell.show_clock(L.t, float(L.duration), pb.playing, pb.lagging,
                                      pb.seeking)
            if self.cadence.text_due(now, force):
                panels.show_text(L, self.view.legend)

    @contextlib.contextmanager
    def _atomic(self) -> Iterator[None]:
        """One frame's messages leave together: the client applies them at once, and the
        server wakes its event loop once per frame instead of once per message (that wake-up
        was half the cost of moving three robots)."""
        atomic = getattr(self.client, "atomic", None)
        with atomic() if atomic is not None else contextlib.nullcontext():
            yield
