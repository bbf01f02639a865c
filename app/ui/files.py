"""Files between the browser and the lesson: recordings in, run exports out (CSV and JSON,
the same text as ``cbf-lab run``).

An uploaded recording is checked for size and encoding here, then validated line by line and
stored by content (``lessons.recordings.register``), and the lesson gets its reference: the
browser never names a file on the server, and a refusal quotes only the user's own file. The
store is shared with the API and the worker processes, and expires unused uploads itself.
An upload is shown by the name the user gave it (``display_name``: the last path component,
no control characters, at most ``MAX_SHOWN`` characters), never by its storage id: the
dropdown of the recording parameter lists that name and maps it back to the reference
(``shown_as`` / ``upload_named``). ``TabFiles`` is a tab's files collaborator. "Export
replay" sends the whole run as one self-contained HTML file (``app.export``), built in a
worker process: a few seconds of work that must not stall the tab.
"""

from __future__ import annotations

import logging
import re
import threading
import unicodedata
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import viser

from lessons import recordings
from lessons.core.lesson import Lesson
from lessons.recording import RecordingError

from .. import jobs
from . import downloads
from .notifier import Notifier

log = logging.getLogger(__name__)

MAX_UPLOAD_BYTES = recordings.MAX_UPLOAD_BYTES
EXPORTS = ("CSV", "JSON")
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
MAX_SHOWN = 40  # characters of an uploaded file's name on screen
UPLOADED = "uploaded recording"  # an upload whose name this process never saw (a link)
MAX_NAMES = 512  # uploads whose names are remembered (the oldest are forgotten first)
UPLOAD_PREFIX = "upload-"  # how lessons.recordings names a stored upload (never shown)
Refused = Callable[[str], None]
Apply = Callable[[dict[str, Any], Refused], bool]  # the session's apply(changes, on_refused)


class UploadError(ValueError):
    """An upload refused before the lesson saw it (too large, empty, not text)."""


def safe_name(name: str) -> str:
    """The last path component of a browser-given name, reduced to harmless characters."""
    base = _UNSAFE.sub("_", Path(name.replace("\\", "/")).name).strip("._")
    return base[:80] or "upload"


def display_name(name: str) -> str:
    """How an uploaded file is named on screen: the last component of what the browser sent
    (either slash), without control or format characters (no line breaks, no bidi
    overrides), spaces collapsed, cut to ``MAX_SHOWN`` characters with an ellipsis."""
    base = name.replace("\\", "/").rsplit("/", 1)[-1]
    kept = "".join(" " if ch.isspace() else ch for ch in base
                   if unicodedata.category(ch)[0] != "C" or ch.isspace())
    shown = " ".join(kept.split())
    if len(shown) > MAX_SHOWN:
        shown = shown[:MAX_SHOWN - 1].rstrip() + "…"
    return shown or UPLOADED


class _UploadNames:
    """Reference -> the name shown for it, and back, for the uploads this process took.
    Bounded: an old upload's name is forgotten and it is then shown as ``UPLOADED``."""

    def __init__(self) -> None:
        self._names: OrderedDict[str, str] = OrderedDict()
        self._lock = threading.Lock()

    def remember(self, ref: str, filename: str) -> None:
        with self._lock:
            self._names[ref] = display_name(filename)
            self._names.move_to_end(ref)
            while len(self._names) > MAX_NAMES:
                self._names.popitem(last=False)

    def get(self, ref: str) -> str | None:
        with self._lock:
            return self._names.get(ref)


_NAMES = _UploadNames()


def shown_as(ref: str, taken: tuple[str, ...] = ()) -> str:
    """The dropdown text of a recording value: a shipped recording as it is, an upload by its
    file name (`` (uploaded)`` added when that is a shipped name in ``taken``)."""
    if not ref.startswith(UPLOAD_PREFIX):
        return ref
    name = _NAMES.get(ref) or UPLOADED
    return f"{name} (uploaded)" if name in taken else name


def upload_named(text: str, ref: str, taken: tuple[str, ...] = ()) -> str:
    """The value behind dropdown text ``text`` when ``ref`` is the upload on offer."""
    return ref if ref and text == shown_as(ref, taken) else text


def recording_ref(filename: str, content: bytes, limit: int = MAX_UPLOAD_BYTES) -> str:
    """Validate and store an uploaded recording; its reference, or UploadError/RecordingError
    with a message about the user's file."""
    name = safe_name(filename)
    if len(content) > limit:
        raise UploadError(f"{name} is {len(content) / 2**20:.1f} MiB; uploads are limited to "
                          f"{limit / 2**20:g} MiB")
    if not content:
        raise UploadError(f"{name} is empty")
    try:
        text = content.decode("utf-8")
    except UnicodeDecodeError:
        raise UploadError(f"{name}: not a UTF-8 text file") from None
    ref = recordings.register(text, source=name)
    _NAMES.remember(ref, filename)
    return ref


class TabFiles:
    """Uploads and downloads of one tab. The session calls these under its lock."""

    def __init__(self, client: viser.ClientHandle, notifier: Notifier,
                 limit: int = MAX_UPLOAD_BYTES) -> None:
        self.client = client
        self.notifier = notifier
        self.limit = limit
        self.replaying = False  # a replay is being built
        self.preparing = False  # a download is being written

    def upload(self, lesson: Lesson, name: str, filename: str, content: bytes,
               apply: Apply) -> bool:
        """A file for recording parameter ``name``, handed to the lesson by reference through
        ``apply``; a refusal leaves the current run and its recording untouched."""
        try:
            ref = recording_ref(filename, content, self.limit)
        except (UploadError, RecordingError) as err:
            self._refuse(filename, str(err))
            return False
        ok = apply({name: ref}, lambda msg: self._refuse(filename, msg))
        if ok:
            self.notifier.notify(f"{display_name(filename)} loaded",
                                 "The run restarted with it.")
        return ok

    def refuse_upload(self, filename: str, message: str) -> None:
        """An upload refused before it reached the server whole (``app.web.wire``)."""
        self._refuse(filename, message)

    def _refuse(self, filename: str, message: str) -> None:
        filename = display_name(filename)
        self.notifier.refuse(f"{filename} refused", f"Could not use {filename}", message)

    def download(self, lesson: Lesson, kind: str) -> bool:
        """Have a worker write the run so far as a file and send it when ready
        (``app.ui.downloads``); False, and the user told, while one is being written."""
        if self.preparing:
            self.notifier.notify("A download is being prepared",
                                 "It starts in a moment; click again once it has.")
            return False
        snap = downloads.snapshot(lesson, kind)
        self.preparing = True
        job = jobs.runner().submit(downloads.build, snap)
        job.add_done_callback(self._download_done)
        return True

    def _download_done(self, job: Future[tuple[str, bytes]]) -> None:
        self.preparing = False
        try:
            name, data = job.result()
        except Exception as exc:
            self.notifier.fail(exc, "Could not write the download", stop=False)
            return
        try:
            self.send(name, data)
        except Exception:  # the tab closed meanwhile
            log.debug("download not delivered", exc_info=True)

    def send(self, name: str, data: bytes) -> None:
        """Send a file (a download, a replay) to the browser."""
        send = getattr(self.client, "send_file_download", None)
        if send is not None:
            send(name, data, save_immediately=True)

    def export_replay(self, lesson: Lesson) -> bool:
        """Build the whole run's HTML replay (``app.export``) in a worker and send it as a
        download; False while one is being built already."""
        if self.replaying:
            return False
        from ..export import replay_file  # imports the UI's scene renderer: not at load time

        cls = type(lesson)
        self.replaying = True
        self.notifier.notify("Exporting the replay", "The run is replayed headless; the file "
                             "downloads when it is ready (a few seconds).")
        job = jobs.runner().submit(replay_file, jobs.LessonRef.of(cls), dict(lesson.p),
                                   in_process=not jobs.importable(cls))
        job.add_done_callback(self._replay_done)
        return True

    def _replay_done(self, job: Future[tuple[str, bytes]]) -> None:
        self.replaying = False
        try:
            name, data = job.result()
        except Exception as exc:
            self.notifier.fail(exc, "Could not export the replay", stop=False)
            return
        try:
            self.send(name, data)
        except Exception:  # the tab closed while the replay was built: nobody to send it to
            log.debug("replay not delivered", exc_info=True)

    def close(self) -> None:
        """Nothing to delete: uploads are shared by content and expire in the store."""
