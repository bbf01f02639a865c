"""The job pool outlives its workers' retirement. Workers are retired after
``MAX_TASKS_PER_WORKER`` jobs each so their memory cannot grow without bound; with Python
3.11's ``max_tasks_per_child`` a retired worker was never replaced, and a server that had run
400 jobs answered no comparison, sweep or claims check again (the full suite hung on its 400th
job). The runner now replaces the whole pool instead."""

from __future__ import annotations

import os
from concurrent.futures import wait

from app import jobs


def test_jobs_keep_running_after_every_worker_has_retired(monkeypatch):
    monkeypatch.setattr(jobs, "MAX_TASKS_PER_WORKER", 2)
    runner = jobs.JobRunner(workers=2)
    try:
        futures = [runner.submit(os.getpid) for _ in range(13)]
        done, waiting = wait(futures, timeout=120)
        assert not waiting, f"{len(waiting)} of 13 jobs never ran"
        pids = {f.result() for f in done}
        assert len(pids) > 2  # the pool was replaced, not its workers kept past their share
        assert os.getpid() not in pids
    finally:
        runner.shutdown()
