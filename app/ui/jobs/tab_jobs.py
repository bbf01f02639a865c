"""The background work of one tab: its comparison runs and its sweep, on the shared runner.

Results arrive on the workers' coordinating threads. Every callback here takes the session
lock first, then checks that its generation is still current (a lesson change, a newer
request or a closed tab makes older results stale), then hands over: trails become the
tab's ``comparison`` and ``on_result`` asks for a redraw; sweep progress goes to the sweep
panel that started it. Failures are reported through ``on_error`` and never stop the live
run. Auto-recomputing a finished run after an edit would be one more job kind here (debounced
and generation-tagged like the comparison).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

from lessons.core.lesson import Lesson

from .comparison_runs import ComparisonWorker, Trails
from .sweep_runs import SweepResult, SweepRunner, plan_sweep

if TYPE_CHECKING:  # the jobs only call the panel back; they import no GUI
    from ..widgets.sweep_panel import SweepPanel

OnError = Callable[[BaseException, str], None]  # (exception, what failed)


class TabJobs:
    """Comparison trails and one sweep at a time, for one tab."""

    def __init__(self, lock: threading.RLock, on_result: Callable[[], None],
                 on_error: OnError, processes: bool = True) -> None:
        self.lock = lock
        self.on_result = on_result
        self.on_error = on_error
        self.compare_on = True  # the user's choice; it carries over to the next lesson
        self.comparison: Trails | None = None
        self.worker = ComparisonWorker(self._deliver, self._comparison_failed, processes)
        self.sweeper = SweepRunner(processes)
        self._sweep_panel: SweepPanel | None = None

    @property
    def shown(self) -> Trails | None:
        """The trails to draw: the latest comparison while comparing is on."""
        return self.comparison if self.compare_on else None

    def cancel(self) -> None:
        """Drop everything running or pending (another lesson opens)."""
        self.worker.cancel()
        self.sweeper.cancel()
        self.comparison = None
        self._sweep_panel = None

    def close(self, timeout: float = 2.0) -> None:
        self.sweeper.cancel()
        self.worker.stop(timeout)

    # -- comparison runs ------------------------------------------------------------------------
    def request_comparison(self, lesson: Lesson) -> None:
        """Recompute the trails for the lesson's current parameters (debounced)."""
        if self.compare_on and lesson.compare_param is not None and lesson.compare_values:
            self.worker.request(type(lesson), dict(lesson.p))

    def set_compare(self, on: bool, lesson: Lesson) -> None:
        self.compare_on = on
        if on:
            self.request_comparison(lesson)
        else:
            self.worker.cancel()
            self.comparison = None

    def _deliver(self, generation: int, trails: Trails) -> None:
        with self.lock:
            if generation == self.worker.generation and self.compare_on:
                self.comparison = trails
                self.on_result()

    def _comparison_failed(self, exc: BaseException) -> None:
        with self.lock:
            self.on_error(exc, "The comparison runs failed")

    # -- the sweep ------------------------------------------------------------------------------
    def start_sweep(self, lesson: Lesson, panel: SweepPanel | None) -> bool:
        """Start "find where it breaks" for the lesson's current parameters; False if it
        cannot start now. Raises ParamError when a variant asks for an invalid value."""
        plan = plan_sweep(lesson)
        if panel is None or plan is None or panel.running:
            return False
        plan.validate()
        panel.started(len(plan.jobs()))
        self._sweep_panel = panel
        self.sweeper.start(plan, self._sweep_progress, self._sweep_failed)
        return True

    def _current_sweep(self, gen: int) -> SweepPanel | None:
        return self._sweep_panel if self.sweeper.current(gen) else None

    def _sweep_progress(self, gen: int, result: SweepResult) -> None:
        with self.lock:
            if (panel := self._current_sweep(gen)) is not None:
                panel.advanced(result)

    def _sweep_failed(self, gen: int, exc: BaseException) -> None:
        with self.lock:
            if (panel := self._current_sweep(gen)) is not None:
                panel.failed(f"{type(exc).__name__}: {exc}")
                self.on_error(exc, "The sweep failed")
