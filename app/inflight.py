"""A job that several callers wait for (``app.jobs.JobRunner``: the same comparison run or
sweep point asked by several tabs while it is computed): each caller gets a future of its own,
so giving up cancels nobody else's wait."""

from __future__ import annotations

import contextlib
import threading
from concurrent.futures import Future, InvalidStateError


class InFlight:
    """One job and the futures of everyone waiting for it. Each caller gets a future of its
    own, so one tab cancelling its wait (a newer slider value) cancels nobody else's; the job
    itself is cancelled only when every caller has given up before it started."""

    def __init__(self, job: Future) -> None:
        self.job = job
        self.followers: list[Future] = []
        self._lock = threading.Lock()
        job.add_done_callback(self._deliver)

    def follow(self) -> Future:
        mine: Future = Future()
        with self._lock:
            self.followers.append(mine)
        mine.add_done_callback(self._gave_up)
        if self.job.done():
            self._deliver(self.job)
        return mine

    def _gave_up(self, mine: Future) -> None:
        if not mine.cancelled():
            return
        with self._lock:
            everyone = all(f.cancelled() for f in self.followers)
        if everyone:
            self.job.cancel()  # only stops a job that has not started

    def _deliver(self, job: Future) -> None:
        with self._lock:
            waiting = [f for f in self.followers if not f.done()]
        for f in waiting:
            with contextlib.suppress(InvalidStateError):
                if job.cancelled():
                    f.cancel()
                elif job.exception() is not None:
                    f.set_exception(job.exception())
                else:
                    f.set_result(job.result())
