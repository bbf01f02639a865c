"""What a tab does besides simulating: take an uploaded file, send the run as a download,
run "find where it breaks". A mixin of ``Session``, kept apart so the session module stays
about the loop; every method takes the session lock like the rest of the session.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from lessons import recordings
from lessons.core.lesson import Lesson
from lessons.core.params import ParamError
from lessons.recording import RecordingError

from .files import UploadError, UploadStore, export_run, safe_name
from .panels import LessonPanels, error_modal
from .sweep import SweepResult, SweepRunner, plan_sweep


class SessionTools:
    """Uploads, downloads and sweeps for one tab (see ``Session`` for the attributes)."""

    lock: Any  # threading.RLock
    lesson: Lesson
    panels: LessonPanels | None
    client: Any
    uploads: UploadStore
    sweeper: SweepRunner
    notifications: list[tuple[str, str]]
    apply: Callable[..., bool]
    notify: Callable[..., None]
    _fail: Callable[..., None]

    def upload(self, name: str, filename: str, content: bytes) -> bool:
        """A file for recording parameter ``name``: validated and stored by content, and its
        reference handed to the lesson; a refusal leaves the current run and its recording
        untouched, and quotes only the user's own file."""
        with self.lock:
            try:
                if len(content) > self.uploads.limit:
                    raise UploadError(f"{filename} is {len(content) / 2**20:.1f} MiB; uploads "
                                      f"are limited to {self.uploads.limit / 2**20:g} MiB")
                ref = recordings.register(content.decode("utf-8"), source=safe_name(filename))
            except UnicodeDecodeError:
                self._refuse_upload(filename, f"{filename}: not a UTF-8 text file")
                return False
            except (UploadError, RecordingError) as err:
                self._refuse_upload(filename, str(err))
                return False
            ok = self.apply({name: ref}, on_refused=lambda msg: self._refuse_upload(filename,
                                                                                     msg))
            if ok:
                self.notify(f"{filename} loaded", "The run restarted with it.")
            return ok

    def _refuse_upload(self, filename: str, message: str) -> None:
        self.notifications.append((f"{filename} refused", message))
        error_modal(self.client.gui, f"Could not use {filename}", message)

    def download(self, kind: str) -> tuple[str, bytes]:
        """Send the run so far to the browser as a CSV or JSON file; returns what was sent."""
        with self.lock:
            name, data = export_run(self.lesson, kind)
        send = getattr(self.client, "send_file_download", None)
        if send is not None:
            send(name, data, save_immediately=True)
        return name, data

    def _download_clicked(self, kind: str) -> None:
        self.download(kind)

    def start_sweep(self) -> bool:
        """Start "find where it breaks" in the background; False if it cannot start now."""
        with self.lock:
            panel = self.panels.sweep if self.panels is not None else None
            plan = plan_sweep(self.lesson)
            if panel is None or plan is None or panel.running:
                return False
            try:
                plan.validate()
            except ParamError as err:
                self.notify(f"{err.name}: cannot sweep", err.message, color="red")
                return False
            panel.started(len(plan.jobs()))
            self.sweeper.start(plan, self._sweep_progress, self._sweep_failed)
            return True

    def _sweep_progress(self, gen: int, result: SweepResult) -> None:
        with self.lock:
            if self.sweeper.current(gen) and self.panels is not None and self.panels.sweep:
                self.panels.sweep.advanced(result)

    def _sweep_failed(self, gen: int, exc: BaseException) -> None:
        with self.lock:
            if self.sweeper.current(gen) and self.panels is not None and self.panels.sweep:
                self.panels.sweep.failed(f"{type(exc).__name__}: {exc}")
                self._fail(exc, "The sweep failed", stop=False)
