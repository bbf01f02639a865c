"""One browser tab: its own lesson instance, simulation loop thread, GUI and scene.

Everything that touches the lesson runs under ``self.lock`` (viser calls GUI callbacks on a
thread pool, the loop runs on its own thread, comparisons and sweeps report from others). A
failure inside the lesson is caught, logged, shown to this tab's user and pauses the run; it
never reaches the server or other tabs. Seeking on the timeline is done by the loop thread,
a slice per frame; uploads, downloads and sweeps live in ``session_tools``.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

import lessons
from lessons.core.lesson import Lesson
from lessons.core.params import ParamError

from .compare_plot import trail_colors
from .comparison import ComparisonWorker, Trails
from .drag import DragSpec, Limits, drag_changes, drag_limits
from .files import UploadStore
from .panels import QP_RESERVE_PX, LessonPanels, PanelActions, Shell, ShellActions
from .readouts import (
    equation_html,
    extra_html,
    legend_html,
    metrics_html,
    status_html,
    time_html,
)
from .render import SceneRenderer
from .session_tools import SessionTools
from .style import apply_theme
from .sweep import SweepRunner
from .tally import StatusTally
from .timeline import Seeker
from .view import Backdrop, Canvas, client_canvas, set_camera

log = logging.getLogger(__name__)

FPS = 30.0
STEP_BUDGET = 0.5  # share of a frame the simulation may use before it slows down instead
PLOT_PERIOD = 0.1
TEXT_PERIOD = 0.2
REFRAME_S = 4.0  # after a lesson opens, follow canvas-size changes while the layout settles
STEP_BUTTON_S = 0.01  # "Step" advances this much simulated time (at least one dt)
SEEK_BUDGET = 0.6  # share of a frame a seek may use (the rest draws the fast-forward)
# Shadow maps are redrawn whenever anything moves: with software WebGL (no GPU, remote
# desktops, CI) a frame of the cobot lesson then takes ~600 ms instead of ~15 ms, and the
# whole page stalls. The floor grid and the lighting give enough depth without them.
CAST_SHADOWS = False
Refused = Callable[[str], None]


class Session(SessionTools):
    """The state and loop of one client. ``client`` needs ``gui``, ``scene`` and ideally
    ``camera``, ``add_notification``, ``atomic`` and ``send_file_download`` (a viser
    ClientHandle has them all)."""

    def __init__(self, client: Any, lesson_id: str | None = None, *,
                 registry: Mapping[str, type[Lesson]] | None = None,
                 start_loop: bool = True, playing: bool = True,
                 api_url: str | None = None) -> None:
        self.client = client
        self.registry = dict(registry or lessons.REGISTRY)
        self.lock = threading.RLock()
        self.playing = playing
        self.speed = 1.0
        self.compare_on = True
        self.comparison: Trails | None = None
        self.notifications: list[tuple[str, str]] = []
        self.errors: list[BaseException] = []
        self.lagging = False
        self.failed = False  # set by an error; cleared by any user action
        self.frame_ms: deque[float] = deque(maxlen=300)  # recent frame costs (diagnostics)
        self._carry = 0.0
        self._dirty = True
        self._next_plot = self._next_text = 0.0
        self._canvas = Canvas(reserve_bottom=QP_RESERVE_PX)  # what the camera was framed for
        self._reframe_until = 0.0
        self._stop = threading.Event()
        self.tally = StatusTally()
        self.worker = ComparisonWorker(self._deliver_comparison, self._comparison_failed)
        self.sweeper = SweepRunner()
        self.seeker = Seeker()
        self.uploads = UploadStore()
        self._compare_colors: list[tuple[int, int, int]] = []
        apply_theme(client.gui)
        client.scene.configure_default_lights(enabled=True, cast_shadow=CAST_SHADOWS)
        first = lesson_id or next(iter(self.registry))
        with self.lock:
            titles = {lid: cls.title for lid, cls in self.registry.items()}
            self.shell = Shell(client.gui, titles, first, ShellActions(
                self.open_lesson, self.play_pause, self.step_once, self.reset, self.set_speed),
                api_url=api_url)
            self.renderer = SceneRenderer(client, self._on_drag, self._drag_limits)
            self.backdrop = Backdrop(client.scene)
            self.panels: LessonPanels | None = None
            self.lesson: Lesson = self._open(first)
        self.thread: threading.Thread | None = None
        if start_loop:
            self.thread = threading.Thread(target=self._loop, daemon=True,
                                           name=f"cbf-session-{getattr(client, 'client_id', '?')}")
            self.thread.start()

    # -- lifecycle -----------------------------------------------------------------------------
    def close(self, timeout: float = 2.0) -> None:
        """Stop the loop, the comparison worker and any sweep; delete the tab's uploads."""
        self._stop.set()
        self.sweeper.cancel()
        self.worker.stop(timeout)
        if self.thread is not None and self.thread is not threading.current_thread():
            self.thread.join(timeout)
        self.uploads.cleanup()

    @property
    def alive(self) -> bool:
        return self.thread is not None and self.thread.is_alive()

    def open_lesson(self, lesson_id: str) -> None:
        with self.lock:
            if self.lesson.id == lesson_id:
                return
            try:
                self.lesson = self._open(lesson_id)
            except Exception as exc:
                self._fail(exc, "Could not open the lesson")

    def _open(self, lesson_id: str) -> Lesson:
        cls = self.registry[lesson_id]
        lesson = cls()
        if self.panels is not None:
            self.panels.remove()
        self.worker.cancel()
        self.sweeper.cancel()
        self.seeker.cancel()
        self.comparison = None
        self.renderer.clear()
        self.backdrop.clear()
        self.lesson = lesson
        self.tally = StatusTally()
        self.panels = LessonPanels(self.shell, lesson, self._panel_actions(), self.compare_on)
        if self.shell.nav.value != cls.title:
            self.shell.nav.value = cls.title
        self.playing = True
        self.failed = False
        self._carry = 0.0
        self._canvas = client_canvas(self.client, QP_RESERVE_PX, self._canvas)
        set_camera(self.client, lesson.scene(), self._canvas)
        self._reframe_until = time.monotonic() + REFRAME_S
        self._request_comparison()
        self._render(force=True)
        return lesson

    def _panel_actions(self) -> PanelActions:
        return PanelActions(on_change=self.on_param, on_compare=self._on_compare,
                            on_sweep=self.start_sweep, on_seek=self.seek,
                            on_upload=self.upload,
                            on_download=self._download_clicked)

    # -- transport -----------------------------------------------------------------------------
    def play_pause(self) -> None:
        with self.lock:
            self.failed = False
            if self.lesson.done:
                self._safe_reset()
                self.playing = True
            else:
                self.playing = not self.playing
            self._dirty = True

    def step_once(self) -> None:
        with self.lock:
            self.failed = False
            self.playing = False
            n = max(1, round(STEP_BUTTON_S / self.lesson.p["dt"]))
            self._guarded(lambda: self._advance_steps(n))
            self._dirty = True

    def reset(self) -> None:
        """Back to t = 0; a run that had finished starts again, a paused one stays paused."""
        with self.lock:
            self.failed = False
            finished = self.lesson.done
            self._safe_reset()
            self.playing = self.playing or finished
            self._dirty = True

    def set_speed(self, speed: float) -> None:
        with self.lock:
            self.speed = float(min(max(speed, 0.25), 4.0))

    def _safe_reset(self) -> None:
        self._guarded(self.lesson.reset)
        self._carry = 0.0

    # -- parameters and drags -------------------------------------------------------------------
    def on_param(self, name: str, value: Any) -> bool:
        """A control changed: validate through the lesson; on refusal, say why and put the
        control back. True if the lesson accepted the value."""
        return self.apply({name: value})

    def apply(self, changes: dict[str, Any], on_refused: Refused | None = None) -> bool:
        """``on_refused(message)``, when given, reports a refusal instead of the usual
        notification, and any error of the lesson counts as a refusal (an uploaded file
        the lesson chokes on must not stop the run)."""
        with self.lock:
            try:
                restarted = self.lesson.set(**changes)
            except ParamError as err:
                if on_refused is not None:
                    on_refused(err.message)
                else:
                    self.notify(f"{err.name}: value refused", err.message, color="red")
                self._show_params(changes)
                return False
            except Exception as exc:
                if on_refused is not None:
                    log.warning("change refused by an error", exc_info=exc)
                    on_refused(f"{type(exc).__name__}: {exc}")
                else:
                    self._fail(exc, "The lesson failed to apply the change")
                self._show_params(changes)
                return False
            self.failed = False
            if restarted:
                self.playing = True  # a new start point: show its run at once
                self.seeker.cancel()
            self._show_params(changes)
            if restarted and self.panels is not None:  # the run's length may have changed
                self.panels.set_duration(float(self.lesson.duration),
                                         float(self.lesson.p["dt"]))
            if set(changes) - {self.lesson.compare_param}:
                self._request_comparison()
            self._dirty = True
            return True

    def _show_params(self, names: Any) -> None:
        if self.panels is None:
            return
        for name in names:
            control = self.panels.controls.get(name)
            if control is not None and name in self.lesson.p:
                control.show(self.lesson.p[name])

    def _drag_limits(self, spec: DragSpec) -> Limits:
        return drag_limits(spec, self.lesson.params.by_name)

    def _on_drag(self, element: str, spec: DragSpec, position: np.ndarray) -> None:
        """An element was dragged: write its coordinates into the parameter(s), clamped to
        their ranges (an out-of-range drag stops at the edge instead of failing)."""
        with self.lock:
            changes = drag_changes(spec, position, self.lesson.params.by_name)
            if any(self.lesson.p[k] != v for k, v in changes.items()):
                self.apply(changes)

    # -- timeline ------------------------------------------------------------------------------
    def seek(self, t: float) -> None:
        """Move the run to time t; the loop thread does the work in slices (see Seeker)."""
        with self.lock:
            self.failed = False
            self.seeker.request(t)
            self._dirty = True

    def _seek_slice(self, frame_s: float) -> None:
        done = self.seeker.work(self.lesson, time.perf_counter() + SEEK_BUDGET * frame_s)
        self._carry = 0.0
        self._dirty = True
        if done and self.lesson.done:
            self.playing = False

    # -- comparison ----------------------------------------------------------------------------
    def _on_compare(self, on: bool) -> None:
        with self.lock:
            self.compare_on = on
            if on:
                self._request_comparison()
            else:
                self.worker.cancel()
                self.comparison = None
            self._dirty = True

    def _request_comparison(self) -> None:
        L = self.lesson
        if self.compare_on and L.compare_param is not None and L.compare_values:
            self.worker.request(type(L), dict(L.p))

    def _deliver_comparison(self, generation: int, trails: Trails) -> None:
        with self.lock:
            if generation == self.worker.generation and self.compare_on:
                self.comparison = trails
                self._dirty = True

    def _comparison_failed(self, exc: BaseException) -> None:
        with self.lock:
            self._fail(exc, "The comparison runs failed", stop=False)

    # -- the loop ------------------------------------------------------------------------------
    def _loop(self) -> None:
        period = 1.0 / FPS
        last = time.perf_counter()
        while not self._stop.is_set():
            start = time.perf_counter()
            self.tick(min(start - last, 4 * period))
            last = start
            cost = time.perf_counter() - start
            self._stop.wait(max(0.0, period - cost))

    def tick(self, frame_s: float) -> None:
        """One frame: advance the simulation by ``speed × frame_s`` and redraw what changed."""
        with self.lock:
            if self.failed:
                return
            t0 = time.perf_counter()
            if self.seeker.active:
                self._guarded(lambda: self._seek_slice(frame_s))
            elif self.playing:
                self._guarded(lambda: self._advance(frame_s))
            self._guarded(self._render)
            self.frame_ms.append(1000 * (time.perf_counter() - t0))

    def _advance(self, frame_s: float) -> None:
        L = self.lesson
        want = self.speed * frame_s / L.p["dt"] + self._carry
        n = int(want)
        self._carry = want - n
        done = self._advance_steps(n, deadline=time.perf_counter() + STEP_BUDGET * frame_s)
        self.lagging = done < n
        if self.lagging:
            self._carry = 0.0  # slow down rather than build up a backlog
        if L.done:
            self.playing = False
            self._dirty = True

    def _advance_steps(self, n: int, deadline: float | None = None) -> int:
        L = self.lesson
        for i in range(n):
            if not L.step():
                return i
            if deadline is not None and (i & 15) == 15 and time.perf_counter() > deadline:
                return i + 1
        if n:
            self._dirty = True
        return n

    @contextlib.contextmanager
    def _atomic(self) -> Iterator[None]:
        """One frame's messages leave together: the client applies them at once, and the
        server wakes its event loop once per frame instead of once per message (that wake-up
        was half the cost of moving three robots)."""
        atomic = getattr(self.client, "atomic", None)
        with atomic() if atomic is not None else contextlib.nullcontext():
            yield

    def _render(self, force: bool = False) -> None:
        with self._atomic():
            self._render_now(force)

    def _render_now(self, force: bool) -> None:
        now = time.monotonic()
        L = self.lesson
        if now < self._reframe_until:
            self._follow_canvas()
        if self._dirty or force:
            scene = L.scene(comparison=self.comparison if self.compare_on else None)
            self.renderer.update(scene, throttle=self.playing and not force)
            self.backdrop.update(scene, self._canvas, self.renderer.floor_z)
            self._compare_colors = trail_colors(scene)
            self._dirty = False
            self._next_text = min(self._next_text, now + 0.05)
        self.shell.show_playing(self.playing, L.done)  # cheap: only a changed label is sent
        if force or now >= self._next_plot:
            self._next_plot = now + PLOT_PERIOD
            self._update_fast()
        if force or now >= self._next_text:
            self._next_text = now + TEXT_PERIOD
            self._update_slow()

    def _follow_canvas(self) -> None:
        """Re-frame when the canvas size changed (panels docking, first layout)."""
        canvas = client_canvas(self.client, QP_RESERVE_PX, self._canvas)
        if canvas.key() != self._canvas.key():
            self._canvas = canvas
            set_camera(self.client, self.lesson.scene(), canvas)
            self._dirty = True

    def _update_fast(self) -> None:
        L, panels = self.lesson, self.panels
        assert panels is not None
        self.tally.update(L.history)
        panels.plots.update(L.history, self.tally.bad)
        if panels.compare_plot is not None and L.compare_param is not None:
            panels.compare_plot.update(self.comparison if self.compare_on else None, L.history,
                                       self._compare_colors, float(L.p[L.compare_param]))
        seeking = self.seeker.target
        self.shell.time.content = time_html(L.t, float(L.duration), self.playing,
                                            self.lagging, seeking)
        if seeking is None:
            panels.timeline.follow(L.t)

    def _update_slow(self) -> None:
        L, panels = self.lesson, self.panels
        assert panels is not None
        metrics = L.metrics()
        self.shell.status.content = status_html(self.tally)
        panels.equations.content = equation_html(L.live.rows, L.live.result,
                                                 metrics.get("filter_us_median"))
        panels.extra.content = extra_html(L.live.extra)
        panels.metrics.content = metrics_html(metrics)
        panels.legend.content = legend_html(self.renderer.legend)
        if panels.xy.handles:
            panels.xy.update(L.xy_plots())

    # -- errors --------------------------------------------------------------------------------
    def _guarded(self, fn: Any) -> None:
        try:
            fn()
        except Exception as exc:
            self._fail(exc, "The simulation stopped")

    def _fail(self, exc: BaseException, title: str, stop: bool = True) -> None:
        """Log, record and tell this tab's user; ``stop`` pauses the session until the user
        acts (so a persistent error is reported once, not thirty times a second)."""
        log.error("%s (session %s)", title, getattr(self.client, "client_id", "?"),
                  exc_info=exc)
        self.errors.append(exc)
        if stop:
            self.playing = False
            self.failed = True
            self.seeker.cancel()
        self.notify(title, f"{type(exc).__name__}: {exc}", color="red")

    def notify(self, title: str, body: str, color: str = "blue") -> None:
        self.notifications.append((title, body))
        add = getattr(self.client, "add_notification", None)
        if add is None:
            return
        try:
            add(title, body, auto_close_seconds=6.0, color=color)
        except Exception:  # a closing connection must not turn one error into two
            log.debug("notification not delivered", exc_info=True)

