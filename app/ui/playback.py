"""The playback of one tab's run, and the frame loop that drives it.

``Playback`` is the clock of a lesson: play, pause, speed, the Step button, reset, and the
work of one frame: ``speed × frame`` of simulated time, cut short when the steps use more
than ``STEP_BUDGET`` of the frame (a slow lesson slows down instead of building a backlog),
or a slice of a pending seek. It knows nothing of viser; the session calls it under its lock
and guards it (an exception from the lesson propagates to the caller).

Seeking is deterministic (backward restarts and replays, forward steps) but not free: 30 s of
the human replay take a few seconds to recompute. ``Seeker`` therefore does the work in
slices within a time budget per frame: the tab keeps drawing (the run fast-forwards
visibly), other tabs are never blocked, and a newer target simply replaces the old one.
Every slice is a ``lesson.seek`` call, so a lesson that seeks in its own smarter way is
respected.

The same slices recompute a run after an edit (``recompute``): a finished or paused run whose
parameters changed restarts and replays to where it was, so what is drawn follows every edit
without pressing Play.

A newly loaded lesson *waits* (``waiting``) until its page has rendered (``start``, from the
page bridge) or ``start_after`` seconds have passed, so a run does not finish before the
student can read the page.

``FrameLoop`` is the thread that calls the session's ``tick`` ``FPS`` times a second.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

from lessons.core.lesson import Lesson

# Frames a second of a tab where something moves. Every frame redraws the scene and wakes
# viser's event loop, so a playing tab's server CPU is nearly proportional to it: 20 (the rate
# replays export at) still moves smoothly and costs a sixth less than 24, a third less than 30.
FPS = 20.0
IDLE_PERIOD = 0.25  # a tab where nothing moves draws this often (a wake-up draws at once)
STEP_BUDGET = 0.5  # share of a frame the simulation may use before it slows down instead
SEEK_BUDGET = 0.6  # share of a frame a seek may use (the rest draws the fast-forward)
RECOMPUTE_BUDGET = 0.85  # ... and a recompute after an edit (its frames draw less often)
STEP_BUTTON_S = 0.01  # "Step" advances this much simulated time (at least one dt)
SLICE_STEPS = 32  # steps per lesson.seek call while seeking
SPEED_RANGE = (0.25, 4.0)


class Seeker:
    """A pending seek target and the sliced work to reach it."""

    def __init__(self) -> None:
        self.target: float | None = None

    @property
    def active(self) -> bool:
        return self.target is not None

    def request(self, t: float) -> None:
        self.target = max(0.0, float(t))

    def cancel(self) -> None:
        self.target = None

    def work(self, lesson: Lesson, deadline: float) -> bool:
        """Seek toward the target until ``deadline`` (perf_counter); True when it is reached
        (or the run ends before it)."""
        target = self.target
        if target is None:
            return True
        target = min(target, lesson.n_steps * lesson.p["dt"])
        dt = lesson.p["dt"]
        if target < lesson.t - 1e-12:  # backward: restart and replay the first slice
            lesson.seek(min(target, SLICE_STEPS * dt))
        while not self._reached(lesson, target) and time.perf_counter() < deadline:
            lesson.seek(min(target, lesson.t + SLICE_STEPS * dt))
        if self._reached(lesson, target):
            self.target = None
            return True
        return False

    @staticmethod
    def _reached(lesson: Lesson, target: float) -> bool:
        return lesson.t >= target - 1e-12 or lesson.done


class Playback:
    """Where one lesson's run is and how it moves on. ``lesson`` is replaced by ``load``."""

    def __init__(self, lesson: Lesson) -> None:
        self.lesson = lesson
        self.playing = True
        self.speed = 1.0
        self.lagging = False  # the last frame could not simulate all it wanted
        self.seeker = Seeker()
        self.recomputing = False  # the pending seek replays the run after an edit
        self.waiting_until: float | None = None  # monotonic time to start a waiting lesson
        self._carry = 0.0  # fraction of a step owed to the next frame

    def load(self, lesson: Lesson, start_after: float | None = None) -> None:
        """A newly opened lesson; the speed carries over. It plays at once, or with
        ``start_after`` waits (paused, ``waiting``) for ``start`` or that many seconds."""
        self.lesson = lesson
        self.playing = start_after is None or start_after <= 0
        self.waiting_until = None if self.playing else time.monotonic() + float(start_after)
        self.lagging = False
        self.recomputing = False
        self._carry = 0.0
        self.seeker.cancel()

    @property
    def waiting(self) -> bool:
        return self.waiting_until is not None

    def start(self) -> bool:
        """A waiting lesson starts playing (its page has rendered); False if none waited."""
        if self.waiting_until is None:
            return False
        self.waiting_until = None
        self.playing = True
        return True

    @property
    def seeking(self) -> float | None:
        """The target of a seek under way, else None."""
        return self.seeker.target

    # -- what the transport buttons do ----------------------------------------------------------
    def toggle(self) -> None:
        """Play or pause; a finished run starts again."""
        if self.start():
            return
        if self.lesson.done:
            self._restart()
            self.playing = True
        else:
            self.playing = not self.playing

    def pause(self) -> None:
        """Pause; a lesson still waiting for its page then stays paused when it renders."""
        self.playing = False
        self.waiting_until = None

    def step(self, seconds: float = STEP_BUTTON_S) -> int:
        """Pause and advance ``seconds`` of simulated time (at least one step)."""
        self.waiting_until = None
        self.playing = False
        return self._steps(max(1, round(seconds / self.lesson.p["dt"])))

    def rewind(self) -> None:
        """Back to t = 0; a run that had finished starts again, a paused one stays paused."""
        finished = self.lesson.done
        self._restart()
        self.playing = self.playing or finished

    def set_speed(self, speed: float) -> None:
        lo, hi = SPEED_RANGE
        self.speed = float(min(max(speed, lo), hi))

    def seek(self, t: float) -> None:
        self.seeker.request(t)
        self.recomputing = False

    @property
    def target(self) -> float:
        """Where the run is headed now: a pending seek's target, else the current time."""
        target = self.seeker.target
        return self.lesson.t if target is None else min(target, self.lesson.duration)

    @property
    def finished(self) -> bool:
        """The run is over, or a pending seek takes it to its end."""
        return self.lesson.done or self.target >= self.lesson.duration - 1e-12

    def recompute(self, t: float, restart: bool = True) -> None:
        """The drawn run no longer matches the parameters: replay it from the start to time
        ``t`` in slices (``restart`` False: the lesson has already restarted itself). Playing
        stays as it was; a run recomputed to its end is finished."""
        if restart:
            self.lesson.reset()
        self._carry = 0.0
        self.seeker.request(min(t, self.lesson.duration))
        self.recomputing = True

    def restarted(self) -> None:
        """The lesson restarted itself (a start parameter changed): show its run at once."""
        self.waiting_until = None
        self.playing = True
        self.seeker.cancel()
        self.recomputing = False

    def halt(self) -> None:
        """Stop where it is and drop a pending seek (an error stopped the session)."""
        self.playing = False
        self.waiting_until = None
        self.seeker.cancel()
        self.recomputing = False

    # -- one frame ----------------------------------------------------------------------------
    def advance(self, frame_s: float) -> bool:
        """The simulation work of one frame of ``frame_s`` seconds; True if the lesson moved."""
        if self.waiting_until is not None and time.monotonic() >= self.waiting_until:
            self.start()  # no page said it rendered (a client without the page script)
        if self.seeker.active:
            self._seek_slice(frame_s)
            return True
        if self.playing:
            return self._play(frame_s)
        return False

    def _play(self, frame_s: float) -> bool:
        want = self.speed * frame_s / self.lesson.p["dt"] + self._carry
        n = int(want)
        self._carry = want - n
        done = self._steps(n, deadline=time.perf_counter() + STEP_BUDGET * frame_s)
        self.lagging = done < n
        if self.lagging:
            self._carry = 0.0  # slow down rather than build up a backlog
        if self.lesson.done:
            self.playing = False
        return done > 0 or self.lesson.done

    def _seek_slice(self, frame_s: float) -> None:
        budget = RECOMPUTE_BUDGET if self.recomputing else SEEK_BUDGET
        reached = self.seeker.work(self.lesson, time.perf_counter() + budget * frame_s)
        self._carry = 0.0
        if reached:
            self.recomputing = False
        if reached and self.lesson.done:
            self.playing = False

    def _steps(self, n: int, deadline: float | None = None) -> int:
        """Up to ``n`` steps, fewer when the run ends or ``deadline`` (perf_counter) passes."""
        lesson = self.lesson
        for i in range(n):
            if not lesson.step():
                return i
            if deadline is not None and (i & 15) == 15 and time.perf_counter() > deadline:
                return i + 1
        return n

    def _restart(self) -> None:
        self.lesson.reset()
        self._carry = 0.0


class FrameLoop:
    """Calls ``tick(frame_s)`` about ``fps`` times a second on its own daemon thread; while
    ``idle()`` says nothing moves (a paused or finished tab) only every ``IDLE_PERIOD``, until
    ``wake`` (an edit, a click) brings the next frame at once. Each frame wakes viser's event
    loop; thirty idle wake-ups a second per tab add up in a class."""

    def __init__(self, tick: Callable[[float], None], name: str, fps: float = FPS,
                 idle: Callable[[], bool] = lambda: False) -> None:
        self.tick = tick
        self.idle = idle
        self.period = 1.0 / fps
        self.frame_ms: deque[float] = deque(maxlen=300)  # recent frame costs (diagnostics)
        self._stop = threading.Event()
        self._wake = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True, name=name)

    def wake(self) -> None:
        """Draw the next frame now, idle or not."""
        self._wake.set()

    def start(self) -> None:
        self.thread.start()

    @property
    def alive(self) -> bool:
        return self.thread.is_alive()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop after the current frame (no wait when called from the loop itself)."""
        self._stop.set()
        self._wake.set()
        if self.thread.ident is not None and self.thread is not threading.current_thread():
            self.thread.join(timeout)

    def _run(self) -> None:
        last = time.perf_counter()
        while not self._stop.is_set():
            start = time.perf_counter()
            self.tick(min(start - last, 4 * self.period))
            last = start
            cost = time.perf_counter() - start
            self.frame_ms.append(1000 * cost)
            idle = self.idle()
            self._wake.wait(max(0.0, (IDLE_PERIOD if idle else self.period) - cost))
            self._wake.clear()
            if idle:  # the frame after a rest simulates one frame, not the rest
                last = time.perf_counter() - self.period
