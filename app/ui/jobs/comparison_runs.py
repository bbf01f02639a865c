"""The comparison runs of one tab: γ-comparison trails (Figures 3 and 4) computed off the
simulation thread. (Their chart is ``widgets/comparison_plot.py``.)

A comparison runs whole headless copies of the lesson, one per compared value: 0.1–0.3 s each
for most lessons, ~3 s each for the human replay. Each value is its own job, asked once the
previous one is in, so a tab that closes (or asks again) leaves at most one run going on and
never starts the rest; every value's result is shared on disk (``app/cache.py``) by every tab
whose other parameters agree. Run on a thread, that pure-Python work would hold the GIL
against the live simulation, so by default it goes to the shared job runner (``app/jobs.py``:
one process pool for CLI, API and UI); classes that cannot be imported by name fall back to
its thread.
Requests are debounced (a slider drag sends many) and tagged with a generation number: only
the newest result is delivered, and a newer request stops the wait for an older one.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

from lessons.core.lesson import Comparison, Lesson

from ... import jobs

log = logging.getLogger(__name__)

DEBOUNCE_S = 0.3
Trails = list[Comparison]
Deliver = Callable[[int, Trails], None]


class ComparisonWorker:
    """One coordinating thread per session; ``request`` never blocks the caller."""

    def __init__(self, deliver: Deliver, on_error: Callable[[BaseException], None],
                 processes: bool = True) -> None:
        self.deliver = deliver
        self.on_error = on_error
        self.processes = processes
        self.generation = 0
        self.asked = 0  # jobs asked of the runner so far (tests)
        self._job: tuple[int, type[Lesson], dict[str, Any], float] | None = None
        self._cv = threading.Condition()
        self._stop = False
        self.thread = threading.Thread(target=self._run, name="cbf-comparison", daemon=True)
        self.thread.start()

    def request(self, cls: type[Lesson], values: dict[str, Any]) -> int:
        """Ask for trails of a lesson class at these parameter values; returns the
        generation that the result will carry."""
        with self._cv:
            self.generation += 1
            self._job = (self.generation, cls, dict(values), time.monotonic() + DEBOUNCE_S)
            self._cv.notify()
            return self.generation

    def cancel(self) -> None:
        """Forget pending work; results still running will be stale on arrival."""
        with self._cv:
            self.generation += 1
            self._job = None
            self._cv.notify()

    def stop(self, timeout: float = 2.0) -> None:
        with self._cv:
            self._stop = True
            self._job = None
            self._cv.notify()
        self.thread.join(timeout)

    def _next(self) -> tuple[int, type[Lesson], dict[str, Any]] | None:
        with self._cv:
            while not self._stop:
                if self._job is None:
                    self._cv.wait()
                    continue
                gen, cls, values, due = self._job
                wait = due - time.monotonic()
                if wait > 0:
                    self._cv.wait(wait)  # a newer request may replace the job meanwhile
                    continue
                self._job = None
                return gen, cls, values
            return None

    def _run(self) -> None:
        while (job := self._next()) is not None:
            gen, cls, values = job
            try:
                trails = self._compute(gen, cls, values)
            except Exception as exc:  # a lesson bug must not kill the worker
                log.error("comparison failed", exc_info=exc)
                self.on_error(exc)
                continue
            if trails is not None and gen == self.generation:
                self.deliver(gen, trails)

    def _compute(self, gen: int, cls: type[Lesson], values: dict[str, Any]) -> Trails | None:
        """The trails, one compared value at a time (one job each, the next asked only once
        the last is in), or None when a newer request or a closed tab made them pointless:
        then the values not yet asked are never asked."""
        param = cls.compare_param
        assert param is not None
        trails: Trails = []
        for v in cls.compare_values:
            if self._stale(gen):
                return None
            one = {**values, param: v}
            if not self.processes:
                trails += cls(**values).comparison([v])
                continue
            self.asked += 1
            run = self._await(gen, jobs.runner().submit_lesson(jobs.lesson_compare_run, cls,
                                                               one))
            if run is None:
                return None
            trails += run
        return trails

    def _stale(self, gen: int) -> bool:
        return gen != self.generation or self._stop

    def _await(self, gen: int, future: Future) -> Trails | None:
        while True:
            try:
                return future.result(timeout=0.1)
            except TimeoutError:
                if self._stale(gen):
                    future.cancel()  # stops it only if it has not started
                    return None
