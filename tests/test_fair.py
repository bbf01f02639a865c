"""The fair queue in front of the job pool: batches take turns, at most ``share`` of their
jobs run at once, and a job cancelled before its turn never runs."""

from __future__ import annotations

import threading
from concurrent.futures import Future, ThreadPoolExecutor

from app.fair import FairQueue
from tests.waiting import wait_until


def test_owners_take_turns_within_their_share_and_cancelled_jobs_never_run():
    pool = ThreadPoolExecutor(4)
    gate = threading.Event()
    ran: list[str] = []
    running = [0]
    most = [0]
    lock = threading.Lock()

    def job(name: str) -> str:
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
        gate.wait(10)
        with lock:
            ran.append(name)
            running[0] -= 1
        return name

    q = FairQueue(pool.submit, share=1)
    a = [q.submit("A", job, f"a{i}") for i in range(4)]
    b = [q.submit("B", job, f"b{i}") for i in range(2)]
    b[1].cancel()  # its client left before its turn
    gate.set()
    wait_until(lambda: all(f.done() for f in a + b), 10, "every job")
    assert most[0] == 1  # one at a time: the other workers stay free
    assert ran[:4] == ["a0", "b0", "a1", "a2"]  # B's job did not wait behind all of A's
    assert "b1" not in ran and b[1].cancelled() and [f.result() for f in a][-1] == "a3"
    pool.shutdown()


def test_a_failing_job_fails_its_own_future_only():
    pool = ThreadPoolExecutor(2)
    q = FairQueue(pool.submit, share=2)

    def boom() -> None:
        raise ValueError("bad input")

    bad: Future = q.submit("x", boom)
    good: Future = q.submit("y", lambda: 42)
    assert good.result(10) == 42
    assert isinstance(bad.exception(10), ValueError)
    assert q.running == 0 and q.waiting == 0
    pool.shutdown()
