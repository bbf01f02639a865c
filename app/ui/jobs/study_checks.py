"""Exercise checks of one tab, on the shared job runner.

A check runs a lesson's exercise scenario headless (0.05-6 s), so it goes to a worker process
like the comparison runs. One check per exercise is in flight at a time: pressing Check again
while it runs does nothing. The verdict is recorded in the tab's progress whatever the tab
shows by then (a student who switched lessons still gets the credit); ``on_done`` is told,
under the session lock, so the panel can show it if that lesson is still open.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import Future

from lessons import study
from lessons.study import Outcome

from ... import jobs
from ..widgets.study_panel import StudyProgress

Done = Callable[[str, str], None]  # (lesson id, exercise id), the verdict is in the progress
Failed = Callable[[str, str, BaseException], None]  # (lesson id, exercise id, error)


class StudyChecks:
    def __init__(self, lock: threading.RLock, progress: StudyProgress, on_done: Done,
                 on_error: Failed) -> None:
        self.lock = lock
        self.progress = progress
        self.on_done = on_done
        self.on_error = on_error
        self.flying: set[tuple[str, str]] = set()
        self.closed = False

    def start(self, lesson_id: str, exercise_id: str, prediction: object, shown: str) -> bool:
        """Run one check; False if that exercise is being checked already. ``prediction`` has
        been parsed by the exercise; ``shown`` is how the student entered it."""
        key = (lesson_id, exercise_id)
        with self.lock:
            if key in self.flying or self.closed:
                return False
            self.flying.add(key)
        job = jobs.runner().submit(study.check, lesson_id, exercise_id, prediction)
        job.add_done_callback(lambda f: self._landed(key, shown, f))
        return True

    def _landed(self, key: tuple[str, str], shown: str, job: Future[Outcome]) -> None:
        with self.lock:
            self.flying.discard(key)
            if self.closed:
                return
            try:
                outcome = job.result()
            except Exception as exc:  # a crashed worker: say so, the tab goes on
                self.on_error(*key, exc)
                return
            self.progress.record(*key, shown, outcome)
            self.on_done(*key)

    def close(self) -> None:
        with self.lock:
            self.closed = True
