"""What one frame of a tab sends: the scene if it changed, then the widgets that are due.

Each kind of widget refresh has its own clock (``widgets/cadence.py``): the clock and the
timeline ten times a second, the charts on a byte budget, the HTML read-outs five times a
second. While a run is recomputed after an edit, the scene and the charts are redrawn only
every ``BUSY_PERIOD`` (the frames' time goes to the recompute; the clock says what happens).
Everything one frame sends leaves in one atomic batch. Called under the session lock.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

import viser

from lessons.core.lesson import Comparison, Lesson
from lessons.core.scene import Scene

from .playback import Playback
from .scene.view import SceneView
from .widgets.cadence import Cadence
from .widgets.panels import LessonPanels
from .widgets.shell import Shell

BUSY_PERIOD = 0.3
SUMMARY_PERIOD = 1.0  # a playing run's summary numbers (medians, minima) are this often


def phase(pb: Playback) -> str | None:
    """What the clock says besides running/paused/finished: the tab waits for its page, or
    recomputes its run after an edit."""
    if pb.waiting:
        return "loading"
    if pb.recomputing and pb.seeking is not None:
        return "recomputing"
    return None


class FrameDrawer:
    """Draws frames for one tab."""

    def __init__(self, client: viser.ClientHandle, view: SceneView, shell: Shell) -> None:
        self.client = client
        self.view = view
        self.shell = shell
        self.cadence = Cadence()
        self.wake: Callable[[], None] = lambda: None  # the frame loop's, once it exists
        self._next_busy = 0.0
        self._redraws = 0
        self._text_key: tuple | None = None
        self._next_summary = 0.0

    def invalidate(self) -> None:
        """Something to draw (the user acted, a result arrived): redraw the scene, push the
        charts on the next frame, and wake a resting frame loop."""
        self.view.invalidate()
        self.cadence.plots_now()
        self.wake()

    def idle(self, pb: Playback) -> bool:
        """Nothing moves: the frame loop may rest (read without the lock: a hint)."""
        return not (pb.playing or pb.seeking is not None or self.view.stale)

    def draw(self, lesson: Lesson, pb: Playback, panels: LessonPanels,
             comparison: list[Comparison] | None, force: bool = False) -> None:
        now = time.monotonic()

        def scene() -> Scene:
            return lesson.scene(comparison=comparison)

        busy = phase(pb) == "recomputing" and not force
        if busy and now < self._next_busy:
            with self._atomic():
                self._clock(lesson, pb, panels, now, force)
            return
        self._next_busy = now + BUSY_PERIOD
        with self._atomic():
            drawn = self.view.draw(scene, throttle=pb.playing and not force, force=force)
            if drawn is not None:
                panels.scene_drawn(drawn)
                self.cadence.redrawn(now)
                self._redraws += 1
            self._clock(lesson, pb, panels, now, force)
            if self.cadence.plots_due(now, force):
                self.cadence.plots_sent(now, panels.show_run(lesson, comparison))
            if self.cadence.text_due(now, force):
                stale = phase(pb) == "recomputing"
                # the read-outs change only with the run or the scene: a paused tab skips them
                key = (id(panels), id(lesson.history), len(lesson.history), self._redraws,
                       stale)
                if force or key != self._text_key:
                    self._text_key = key
                    panels.show_text(lesson, self.view.legend, stale=stale,
                                     summary=self._summary_due(pb, now, force))

    def _summary_due(self, pb: Playback, now: float, force: bool) -> bool:
        """The run's summary numbers follow at once when it stops, else every
        ``SUMMARY_PERIOD`` while it plays (each recomputation reads the whole run)."""
        if force or not pb.playing or now >= self._next_summary:
            self._next_summary = now + SUMMARY_PERIOD
            return True
        return False

    def _clock(self, lesson: Lesson, pb: Playback, panels: LessonPanels, now: float,
               force: bool) -> None:
        self.shell.show_playing(pb.playing, lesson.done)  # only a changed label is sent
        if self.cadence.clock_due(now, force):
            self.shell.show_clock(lesson.t, float(lesson.duration), pb.playing, pb.lagging,
                                  pb.seeking, phase(pb))
            if pb.seeking is None:
                panels.follow(lesson.t)

    @contextlib.contextmanager
    def _atomic(self) -> Iterator[None]:
        """One frame's messages leave together: the client applies them at once, and the
        server wakes its event loop once per frame instead of once per message (that wake-up
        was half the cost of moving three robots)."""
        atomic: Callable[[], Any] | None = getattr(self.client, "atomic", None)
        with atomic() if atomic is not None else contextlib.nullcontext():
            yield
