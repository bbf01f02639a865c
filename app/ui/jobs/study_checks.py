"""A tab's exercises: predictions read and checked on the shared job runner, verdicts kept.

A check runs a lesson's exercise scenario headless (0.05-6 s), so it goes to a worker process
like the comparison runs. One check per exercise is in flight at a time: pressing Check again
while it runs does nothing. The verdict is recorded in the tab's progress whatever the tab
shows by then (a student who switched lessons still gets the credit), and shown if that
lesson's Study panel is still open. Everything here runs under the session lock.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import Future

from lessons import study
from lessons.study import Outcome

from ... import jobs
from ..widgets.study_panel import StudyPanel, StudyProgress

PanelFor = Callable[[str], StudyPanel | None]  # the open Study panel of a lesson, if any
Failed = Callable[[BaseException, str], None]  # (error, what failed): the tab's notifier


class TabStudy:
    def __init__(self, lock: threading.RLock, panel_for: PanelFor, on_error: Failed) -> None:
        self.lock = lock
        self.panel_for = panel_for
        self.on_error = on_error
        self.progress = StudyProgress()
        self.flying: set[tuple[str, str]] = set()
        self.closed = False

    def check(self, lesson_id: str, exercise_id: str, prediction: str) -> bool:
        """Check a prediction in the background; False (and the reason shown) if it is
        malformed, the exercise unknown, or that exercise is being checked already."""
        with self.lock:
            panel = self.panel_for(lesson_id)
            guide = study.GUIDES.get(lesson_id)
            try:
                exercise = guide.exercise(exercise_id) if guide is not None else None
            except KeyError:
                exercise = None
            key = (lesson_id, exercise_id)
            if exercise is None or panel is None or key in self.flying or self.closed:
                return False
            try:
                value = exercise.parse(prediction)
            except study.PredictionError as err:
                panel.refused(exercise_id, str(err))
                return False
            self.flying.add(key)
            panel.checking(exercise_id)
        job = jobs.runner().submit(study.check, lesson_id, exercise_id, value)
        job.add_done_callback(lambda f: self._landed(key, prediction[:80], f))
        return True

    def _landed(self, key: tuple[str, str], shown: str, job: Future[Outcome]) -> None:
        with self.lock:
            self.flying.discard(key)
            if self.closed:
                return
            panel = self.panel_for(key[0])
            try:
                outcome = job.result()
            except Exception as exc:  # a crashed worker: say so, the tab goes on
                self.on_error(exc, "The exercise could not be checked")
                if panel is not None:
                    panel.refused(key[1], "The check failed; try again.")
                return
            self.progress.record(*key, shown, outcome)
            if panel is not None:
                panel.refresh()

    def reset(self, lesson_id: str) -> None:
        """Forget the tab's verdicts in every lesson."""
        with self.lock:
            self.progress.reset()
            panel = self.panel_for(lesson_id)
            if panel is not None:
                panel.refresh(clear_inputs=True)

    def close(self) -> None:
        with self.lock:
            self.closed = True
