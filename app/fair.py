"""Fair shares of the job pool: long batches (sweeps) take turns and leave room for
interactive work.

The pool (``app.jobs``) is first come, first served. A 64-value sweep submitted at once would
hold every worker until its last point, so a 0.1 s run asked meanwhile waited minutes and the
UI's comparison runs queued behind it. So batch work goes through a ``FairQueue``: each batch
(an ``owner``: one API sweep, one tab's sweep, one upload) queues its jobs here, the queue
hands the pool at most ``share`` of them at a time (one worker fewer than the pool has, so
interactive jobs, submitted straight to the pool, always find one free), and it takes them from
the owners in turn (the owner with the fewest started first), so two sweeps progress alike.
A job cancelled before it was handed on (its client left) never runs.
"""

from __future__ import annotations

import contextlib
import threading
import weakref
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, InvalidStateError
from dataclasses import dataclass, field
from typing import Any

Submit = Callable[..., Future]
_Job = tuple[Future, Callable[..., Any], tuple[Any, ...], dict[str, Any]]


@dataclass
class _Owner:
    jobs: deque[_Job] = field(default_factory=deque)
    started: int = 0  # jobs handed to the pool so far
    running: int = 0


class FairQueue:
    """Batch jobs of several owners onto ``submit``, ``share`` at a time, owners in turn: the
    next job is the oldest of the owner that has had the fewest started."""

    def __init__(self, submit: Submit, share: int) -> None:
        self.submit_now = submit
        self.share = max(1, share)
        self.running = 0
        self._owners: dict[object, _Owner] = {}
        self._lock = threading.Lock()

    def submit(self, owner: object, fn: Callable[..., Any], *args: Any, **kwargs: Any
               ) -> Future:
        """A future of ``fn(*args)``, run when the owner's turn comes; cancel it to drop it."""
        mine: Future = Future()
        with self._lock:
            self._owners.setdefault(owner, _Owner()).jobs.append((mine, fn, args, kwargs))
        self._pump()
        return mine

    @property
    def waiting(self) -> int:
        with self._lock:
            return sum(len(o.jobs) for o in self._owners.values())

    def _take(self) -> tuple[object, _Job] | None:
        """The next job in turn, or None (nothing waits, or no room)."""
        with self._lock:
            while self.running < self.share:
                ready = [(o.started, i, key) for i, (key, o) in enumerate(self._owners.items())
                         if o.jobs]
                if not ready:
                    return None
                key = min(ready)[2]
                owner = self._owners[key]
                job = owner.jobs.popleft()
                if job[0].set_running_or_notify_cancel():
                    owner.started += 1
                    owner.running += 1
                    self.running += 1
                    return key, job
                self._forget_if_done(key)
            return None

    def _forget_if_done(self, key: object) -> None:
        owner = self._owners.get(key)
        if owner is not None and not owner.jobs and owner.running == 0:
            del self._owners[key]

    def _pump(self) -> None:
        while (taken := self._take()) is not None:
            key, (mine, fn, args, kwargs) = taken
            try:
                inner = self.submit_now(fn, *args, **kwargs)
            except BaseException as exc:  # the pool is shutting down
                self._finished(key, mine, None, exc)
                continue
            inner.add_done_callback(
                lambda f, key=key, mine=mine: self._finished(key, mine, f, None))

    def _finished(self, key: object, mine: Future, inner: Future | None,
                  error: BaseException | None) -> None:
        with self._lock:
            self.running -= 1
            self._owners[key].running -= 1
            self._forget_if_done(key)
        with contextlib.suppress(InvalidStateError):
            if error is not None:
                mine.set_exception(error)
            elif inner is not None and inner.cancelled():
                mine.set_exception(RuntimeError("the job was cancelled"))
            elif inner is not None and inner.exception() is not None:
                mine.set_exception(inner.exception())
            elif inner is not None:
                mine.set_result(inner.result())
        self._pump()


_QUEUES: weakref.WeakKeyDictionary[Any, FairQueue] = weakref.WeakKeyDictionary()
_QUEUES_LOCK = threading.Lock()


def queue_of(runner: Any) -> FairQueue:
    """The batch queue in front of a job runner (``app.jobs.JobRunner``): one worker fewer
    than the runner has, at least one."""
    with _QUEUES_LOCK:
        queue = _QUEUES.get(runner)
        if queue is None:
            queue = _QUEUES[runner] = FairQueue(runner.submit, runner.workers - 1)
        return queue
