"""The sweep runs of one tab, "find where it breaks": whole runs over ``sweep_values`` of
``compare_param``, one curve of ``sweep_metric`` per entry of ``sweep_variants`` (lesson 4:
kinematic vs energy CBF). (Its button, progress and chart are ``widgets/sweep_panel.py``.)

Everything the sweep needs comes from the lesson class: the parameter, the values, the
variants (parameter overrides) and the metric, so every lesson gets the feature. The runs go
to the shared job runner (``app/jobs.py``), a bounded number at a time, so they neither stall
the live simulation (it keeps a core) nor starve other tabs. Each sweep carries a generation;
a newer sweep, a lesson change or a closed tab makes the old one stop submitting and its late
results are dropped.
"""

from __future__ import annotations

import logging
import math
import os
import threading
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lessons.core.lesson import Lesson
from lessons.core.params import ParamSet

from ... import fair, jobs

log = logging.getLogger(__name__)

# Runs in flight at once: leave one core to the live simulations.
IN_FLIGHT = max(1, min(2, (os.cpu_count() or 1) - 1))


@dataclass(frozen=True)
class SweepPlan:
    """What to run: the base parameters, the varied one and its values, the variants."""

    cls: type[Lesson]
    param: str
    values: tuple[float, ...]
    variants: tuple[tuple[str, dict[str, Any]], ...]
    metric: str
    base: dict[str, Any]

    @property
    def names(self) -> list[str]:
        return [name for name, _ in self.variants]

    def jobs(self) -> list[tuple[int, int, dict[str, Any]]]:
        """(variant index, value index, parameters) of every run, variant by variant."""
        return [(vi, xi, {**self.base, **over, self.param: x})
                for vi, (_, over) in enumerate(self.variants)
                for xi, x in enumerate(self.values)]

    def validate(self) -> None:
        """Raise ParamError before anything runs if a variant asks for an invalid value."""
        for _, _, values in self.jobs():
            ParamSet(self.cls.PARAMS, values)


def plan_sweep(lesson: Lesson) -> SweepPlan | None:
    """The sweep of a lesson at its current parameters; None if it has nothing to vary."""
    cls = type(lesson)
    if cls.compare_param is None or not cls.sweep_values or not cls.sweep_variants:
        return None
    return SweepPlan(cls, cls.compare_param, tuple(float(v) for v in cls.sweep_values),
                     tuple((k, dict(v)) for k, v in cls.sweep_variants.items()),
                     cls.sweep_metric, dict(lesson.p))


@dataclass
class SweepResult:
    """The metric per variant, NaN where a run has not finished (or did not report it), and
    each run's verdict from the lesson's ``Tolerance`` ("" until it finished): the panel
    shows these verdicts, it never compares a number with zero itself."""

    plan: SweepPlan
    curves: dict[str, np.ndarray] = field(default_factory=dict)
    done: int = 0
    verdicts: dict[str, list[str]] = field(default_factory=dict)

    @classmethod
    def empty(cls, plan: SweepPlan) -> SweepResult:
        return cls(plan, {n: np.full(len(plan.values), np.nan) for n in plan.names}, 0,
                   {n: [""] * len(plan.values) for n in plan.names})

    @property
    def total(self) -> int:
        return len(self.plan.values) * len(self.plan.variants)

    def record(self, vi: int, xi: int, metrics: dict[str, float]) -> None:
        name = self.plan.names[vi]
        self.curves[name][xi] = float(metrics.get(self.plan.metric, math.nan))
        tol = self.plan.cls.tolerance
        self.verdicts[name][xi] = tol.verdict_of(metrics) if tol is not None else "no verdict"
        self.done += 1


Progress = Callable[[int, SweepResult], None]
Failed = Callable[[int, BaseException], None]


class SweepRunner:
    """Runs one sweep at a time for one session, each on its own short-lived thread."""

    def __init__(self, processes: bool = True) -> None:
        self.processes = processes
        self.generation = 0
        self._lock = threading.Lock()

    def start(self, plan: SweepPlan, progress: Progress, failed: Failed) -> int:
        """Begin a sweep (cancelling any running one); ``progress(gen, result)`` is called
        after every finished run, the last call having ``result.done == result.total``."""
        with self._lock:
            self.generation += 1
            gen = self.generation
        threading.Thread(target=self._run, args=(gen, plan, progress, failed), daemon=True,
                         name=f"cbf-sweep-{gen}").start()
        return gen

    def cancel(self) -> None:
        with self._lock:
            self.generation += 1

    def current(self, gen: int) -> bool:
        return gen == self.generation

    def _run(self, gen: int, plan: SweepPlan, progress: Progress, failed: Failed) -> None:
        try:
            if self.processes:
                try:
                    self._in_pool(gen, plan, SweepResult.empty(plan), progress)
                    return
                except BrokenProcessPool as exc:  # no processes here: use this thread
                    log.warning("process pool unavailable (%s); the sweep runs on a thread",
                                exc)
                    self.processes = False
            self._inline(gen, plan, SweepResult.empty(plan), progress)
        except Exception as exc:  # a lesson bug: report, never crash
            log.error("sweep failed", exc_info=exc)
            if self.current(gen):
                failed(gen, exc)

    def _inline(self, gen: int, plan: SweepPlan, result: SweepResult,
                progress: Progress) -> None:
        for vi, xi, values in plan.jobs():
            if not self.current(gen):
                return
            lesson = plan.cls(**values)
            lesson.run()
            result.record(vi, xi, lesson.metrics())
            progress(gen, result)

    def _in_pool(self, gen: int, plan: SweepPlan, result: SweepResult,
                 progress: Progress) -> None:
        runner = jobs.runner()
        todo = list(plan.jobs())
        pending: dict[Future, tuple[int, int]] = {}
        while todo or pending:
            if not self.current(gen):
                for f in pending:
                    f.cancel()  # only stops runs that have not started
                return
            while todo and len(pending) < IN_FLIGHT:
                vi, xi, values = todo.pop(0)
                # in the pool's fair queue: sweeps take turns and leave a worker free for
                # comparison runs, Study checks and single runs (``app.fair``)
                future = fair.queue_of(runner).submit(
                    (self, gen), jobs.lesson_metrics, jobs.LessonRef.of(plan.cls),
                    dict(values), in_process=not jobs.importable(plan.cls))
                pending[future] = (vi, xi)
            finished, _ = wait(list(pending), timeout=0.1, return_when=FIRST_COMPLETED)
            for f in finished:
                vi, xi = pending.pop(f)
                result.record(vi, xi, f.result())
                if self.current(gen):
                    progress(gen, result)
