"""A tab's files, Study checks, sweep and comparison switches: the session's thin hand-overs
to its collaborators (``files``, ``study``, ``jobs``), as a part of ``Session``. Each takes the
session lock, so a click never races the frame loop."""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

from lessons.core.lesson import Lesson
from lessons.core.params import ParamError

if TYPE_CHECKING:
    from .files import TabFiles
    from .jobs.study_checks import TabStudy
    from .jobs.tab_jobs import TabJobs
    from .notifier import Notifier
    from .scene.view import SceneView
    from .widgets.panels import LessonPanels
    from .widgets.study_panel import StudyPanel


class TabWork:
    """Session methods for files and background work (mixed into ``Session``, which also
    provides ``apply`` and ``_invalidate``)."""

    lock: threading.RLock
    lesson: Lesson
    files: TabFiles
    study: TabStudy
    jobs: TabJobs
    notifier: Notifier
    view: SceneView
    panels: LessonPanels | None
    apply: Any
    _invalidate: Any

    # -- files --------------------------------------------------------------
    def upload(self, name: str, filename: str, content: bytes) -> bool:
        """A file for path parameter ``name``; a refusal keeps the current run and file."""
        with self.lock:
            return self.files.upload(self.lesson, name, filename, content, self.apply)

    def download(self, kind: str) -> bool:
        """Send the run so far to the browser as a CSV or JSON file, written by a worker
        (``downloads.py``); False while one is being written."""
        with self.lock:
            return self.files.download(self.lesson, kind)

    def export_replay(self) -> bool:
        """Build the whole run's offline HTML replay and send it; False if one is underway."""
        with self.lock:
            return self.files.export_replay(self.lesson)

    # -- study ----------------------------------------------------------------------------------
    def check_exercise(self, exercise_id: str, prediction: str) -> bool:
        """Check a prediction for an exercise of the open lesson in the background (Study
        tab); False, and the reason shown, if it cannot be checked now."""
        with self.lock:
            return self.study.check(self.lesson.id, exercise_id, prediction)

    def reset_study(self) -> None:
        with self.lock:
            self.study.reset(self.lesson.id)

    def _study_panel(self, lesson_id: str) -> StudyPanel | None:
        panel = self.panels.study if self.panels is not None else None
        return panel if panel is not None and panel.lesson_id == lesson_id else None

    def start_sweep(self) -> bool:
        """Start "find where it breaks" in the background; False if it cannot start now."""
        with self.lock:
            try:
                panel = self.panels.sweep if self.panels is not None else None
                return self.jobs.start_sweep(self.lesson, panel)
            except ParamError as err:
                self.notifier.notify(f"{err.name}: cannot sweep", err.message, color="red")
                return False

    def _on_trails(self, on: bool) -> None:
        with self.lock:
            self.view.renderer.show_trails = on
            self._invalidate()

    def _on_compare(self, on: bool) -> None:
        with self.lock:
            self.jobs.set_compare(on, self.lesson)
            self._invalidate()
