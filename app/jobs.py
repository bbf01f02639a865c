"""One process pool for every face: the CLI's sweeps, the API's runs and sweeps, the UI's
comparison runs (one job per compared value) and sweeps.

Why processes: a headless run is pure Python CPU. On a thread it would hold the interpreter
lock against viser's event loop and the API's, so a busy server would answer nothing else
(measured: ``/api/health`` took 1.7 s while two runs executed on threads). Why spawn: forking
a process that runs viser's and uvicorn's threads can copy a lock that another thread holds.

A job names its lesson by a ``LessonRef`` (module and class name), which a spawned worker can
import again. A class that cannot be found that way (defined in ``__main__`` or in a function,
as tests do) runs on a thread of this process instead, so every lesson works, only slower.

Workers run at a lower priority than the process that serves pages, exit when that process
dies, even by SIGKILL, and the pool is replaced after ``MAX_TASKS_PER_WORKER`` jobs per
worker so that no worker's memory grows without bound. A worker that
crashes breaks the pool; the next job starts a new one.

Comparison runs and sweep points are shared (``app.cache``): a question some process already
answered is answered from disk without a worker, questions asked again while in flight wait
for the one job, and a worker computing one makes the other processes' workers wait for it.
Only work done in a worker process is stored: it runs the installed code that the cache key
names, while a job on this process's thread may run a class a test has patched.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Mapping
from concurrent.futures import (
    Executor,
    Future,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
)
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, TypeVar

from lessons.core.lesson import Comparison, Lesson

from . import cache
from .inflight import InFlight

log = logging.getLogger(__name__)

MAX_TASKS_PER_WORKER = 200
T = TypeVar("T")


@dataclass(frozen=True)
class LessonRef:
    """A lesson class by import path, so a spawned worker can find it again."""

    module: str
    qualname: str

    @classmethod
    def of(cls, lesson_cls: type[Lesson]) -> LessonRef:
        return cls(lesson_cls.__module__, lesson_cls.__qualname__)

    def load(self) -> type[Lesson]:
        return getattr(importlib.import_module(self.module), self.qualname)


def importable(lesson_cls: type) -> bool:
    """Whether a worker process can find the class again by module and name."""
    if lesson_cls.__module__ == "__main__" or "<locals>" in lesson_cls.__qualname__:
        return False
    try:
        return LessonRef.of(lesson_cls).load() is lesson_cls
    except (ImportError, AttributeError):
        return False


# -- the jobs (module-level functions: they run in the workers) -----------------------------------
def _shared(kind: str, ref: LessonRef, values: Mapping[str, Any], compute: Callable[[], T]
            ) -> T:
    if multiprocessing.parent_process() is None:  # on a thread of the serving process
        return compute()
    return cache.compute_once(kind, ref.load(), values, compute)


def _metrics(ref: LessonRef, values: Mapping[str, Any]) -> dict[str, float]:
    lesson = ref.load()(**values)
    lesson.run()
    return lesson.metrics()


def lesson_metrics(ref: LessonRef, values: Mapping[str, Any]) -> dict[str, float]:
    """One whole headless run and its summary metrics (one point of a sweep)."""
    return _shared("metrics", ref, values, lambda: _metrics(ref, values))


def _compare_run(ref: LessonRef, values: Mapping[str, Any]) -> list[Comparison]:
    lesson = ref.load()(**values)
    assert lesson.compare_param is not None
    return lesson.comparison([lesson.p[lesson.compare_param]])


def lesson_compare_run(ref: LessonRef, values: Mapping[str, Any]) -> list[Comparison]:
    """One comparison run (a trail and a signal for the UI): the lesson at ``values``, whose
    ``compare_param`` is the compared value; a list of one. One job per compared value, so a
    tab that closes leaves at most the running value behind, and a value is shared by every
    tab whose other parameters agree, whatever its own γ."""
    return _shared("comparison", ref, values, lambda: _compare_run(ref, values))


#: Jobs whose answers ``app.cache`` keeps, by the kind of answer.
CACHED: dict[Callable[..., Any], str] = {lesson_metrics: "metrics",
                                         lesson_compare_run: "comparison"}


WORKER_NICENESS = 5  # background work yields the CPU to the event loops that serve pages


def _worker_init(parent_pid: int) -> None:
    """Worker initializer: lower priority than the serving process (on a 2-core machine two
    busy workers would otherwise delay every page and API answer), and exit as soon as the
    parent is gone instead of lingering."""
    with contextlib.suppress(OSError):
        os.nice(WORKER_NICENESS)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(0)

    threading.Thread(target=watch, daemon=True, name="cbf-parent-watch").start()


class JobRunner:
    """A lazily started process pool plus a thread for classes no worker can import."""

    def __init__(self, workers: int | None = None, processes: bool = True) -> None:
        """``processes=False``: every job on threads of this process (tests that patch a
        lesson in this process, sandboxes without processes)."""
        self.workers = max(1, workers or min(2, os.cpu_count() or 1))
        self._pool: ProcessPoolExecutor | None = None
        self._pool_jobs = 0  # jobs given to the current pool (it is replaced after enough)
        self._thread: ThreadPoolExecutor | None = None
        self._lock = threading.Lock()
        self.processes = processes
        self._flying: dict[str, InFlight] = {}
        self._flight_lock = threading.Lock()

    def _executor(self, in_process: bool) -> Executor:
        with self._lock:
            if in_process or not self.processes:
                if self._thread is None:
                    self._thread = ThreadPoolExecutor(self.workers,
                                                      thread_name_prefix="cbf-job")
                return self._thread
            if multiprocessing.parent_process() is not None:
                raise RuntimeError("no nested job pools inside a worker")
            if self._pool is not None and self._pool_jobs >= MAX_TASKS_PER_WORKER * self.workers:
                # a fresh pool after so many jobs, so no worker's memory grows without bound;
                # the old one finishes what it holds, then exits. Not ``max_tasks_per_child``:
                # on Python 3.11 a worker that retires is not replaced, and once all have, every
                # later job waits forever (reproduced: 2 workers, 3 tasks each, 24 of 30 hung)
                self._pool.shutdown(wait=False)
                self._pool = None
            if self._pool is None:
                self._pool = ProcessPoolExecutor(
                    self.workers, mp_context=multiprocessing.get_context("spawn"),
                    initializer=_worker_init, initargs=(os.getpid(),))
                self._pool_jobs = 0
            self._pool_jobs += 1
            return self._pool

    def submit(self, fn: Callable[..., T], *args: Any, in_process: bool = False) -> Future[T]:
        """Run ``fn(*args)`` in a worker (``in_process``: on this process's job thread).
        A pool broken by a crashed worker is replaced; processes that cannot start at all
        (a sandbox) make every later job run on the thread. A job in ``CACHED`` asked of a
        worker is answered from the shared cache when it can be (see the module docstring)."""
        kind = CACHED.get(fn)
        if kind is not None and self.processes and not in_process:
            ref, values = args
            key, hit = cache.lookup(kind, ref.load(), values)
            if hit is not None:
                done: Future[T] = Future()
                done.set_result(hit)
                return done
            if key is not None:
                return self._join(key, fn, args)
        return self._submit(fn, args, in_process)

    def _join(self, key: str, fn: Callable[..., T], args: tuple[Any, ...]) -> Future[T]:
        """A future of the one job computing ``key``, started unless one is in flight."""
        with self._flight_lock:
            flight = self._flying.get(key)
            started = flight is None or flight.job.cancelled()
            if started:
                flight = self._flying[key] = InFlight(self._submit(fn, args, False))
            assert flight is not None
            mine = flight.follow()
        if started:
            flight.job.add_done_callback(lambda _f: self._landed(key, flight))
        return mine

    def _landed(self, key: str, flight: InFlight) -> None:
        with self._flight_lock:
            if self._flying.get(key) is flight:
                del self._flying[key]

    def _submit(self, fn: Callable[..., T], args: tuple[Any, ...], in_process: bool
                ) -> Future[T]:
        try:
            return self._executor(in_process).submit(fn, *args)
        except BrokenProcessPool:
            self._drop_pool()
            return self._executor(in_process).submit(fn, *args)
        except (OSError, PermissionError) as err:
            log.warning("worker processes unavailable (%s); jobs run on a thread", err)
            self.processes = False
            return self._executor(True).submit(fn, *args)

    def submit_lesson(self, fn: Callable[[LessonRef, Mapping[str, Any]], T],
                      lesson_cls: type[Lesson], values: Mapping[str, Any]) -> Future[T]:
        """A lesson job: in a worker when the class can be imported there, else here."""
        return self.submit(fn, LessonRef.of(lesson_cls), dict(values),
                           in_process=not importable(lesson_cls))

    def _drop_pool(self) -> None:
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)

    def shutdown(self) -> None:
        """Stop at once: queued jobs are cancelled and running workers terminated (a server
        that exits must not wait for a long comparison to finish)."""
        self._drop_pool()
        with self._lock:
            thread, self._thread = self._thread, None
        if thread is not None:
            thread.shutdown(wait=False, cancel_futures=True)
        for child in multiprocessing.active_children():
            child.terminate()


_runner: JobRunner | None = None
_runner_lock = threading.Lock()


def runner() -> JobRunner:
    """The process-wide runner shared by every face."""
    global _runner
    with _runner_lock:
        if _runner is None:
            _runner = JobRunner()
        return _runner


def configure(workers: int | None) -> JobRunner:
    """Replace the process-wide runner with one of ``workers`` processes (CLI ``--workers``)."""
    global _runner
    with _runner_lock:
        old, _runner = _runner, JobRunner(workers)
    if old is not None:
        old.shutdown()
    return _runner


def shutdown() -> None:
    global _runner
    with _runner_lock:
        old, _runner = _runner, None
    if old is not None:
        old.shutdown()
