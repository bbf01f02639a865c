"""Files between the browser and the lesson: uploads in (a recording for a ``path``
parameter), run exports out (CSV and JSON, the same text as ``cbf-lab run``).

Uploads land in one private temporary directory per tab, removed when the tab closes; files
no parameter refers to any more are deleted as soon as a newer upload replaces them. The size
is capped before anything is written, with a message that says so. ``TabFiles`` is a tab's
files collaborator; exporting a replay (``server.get_scene_serializer()``'s self-contained
HTML) would be one more kind in ``EXPORTS`` and ``export_run``.
"""

from __future__ import annotations

import re
import shutil
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import viser

from lessons.core.lesson import Lesson

from ..runs import run_csv, run_json_file
from .notifier import Notifier

MAX_UPLOAD_BYTES = 20 * 2**20
EXPORTS = ("CSV", "JSON")
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
Refused = Callable[[str], None]
Apply = Callable[[dict[str, Any], Refused], bool]  # the session's apply(changes, on_refused)


class UploadError(ValueError):
    """An upload refused before the lesson saw it (too large, empty)."""


def safe_name(name: str) -> str:
    """The last path component of a browser-given name, reduced to harmless characters."""
    base = _UNSAFE.sub("_", Path(name.replace("\\", "/")).name).strip("._")
    return base[:80] or "upload"


class UploadStore:
    """The tab's uploaded files."""

    def __init__(self, limit: int = MAX_UPLOAD_BYTES) -> None:
        self.limit = limit
        self._dir: Path | None = None
        self._count = 0

    @property
    def directory(self) -> Path | None:
        return self._dir

    def store(self, name: str, content: bytes) -> Path:
        """Write one upload; raises UploadError when it is empty or above the limit."""
        if len(content) > self.limit:
            raise UploadError(f"{name} is {len(content) / 2**20:.1f} MiB; uploads are limited "
                              f"to {self.limit / 2**20:g} MiB")
        if not content:
            raise UploadError(f"{name} is empty")
        if self._dir is None:
            self._dir = Path(tempfile.mkdtemp(prefix="cbf-lab-upload-"))
        self._count += 1
        path = self._dir / f"{self._count:03d}-{safe_name(name)}"
        path.write_bytes(content)
        return path

    def keep_only(self, referenced: Iterable[str]) -> None:
        """Delete the uploads that no parameter refers to any more."""
        if self._dir is None:
            return
        keep = {Path(p).resolve() for p in referenced if p}
        for f in self._dir.iterdir():
            if f.resolve() not in keep:
                f.unlink(missing_ok=True)

    def cleanup(self) -> None:
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None


def export_run(lesson: Lesson, kind: str) -> tuple[str, bytes]:
    """(file name, content) of the run so far as CSV or JSON, through the helpers the CLI
    uses, so a download equals ``cbf-lab run --out``'s file for the same run."""
    stem = f"{lesson.id}-t{lesson.t:.3f}"
    if kind.upper() == "JSON":
        return f"{stem}.json", run_json_file(lesson).encode()
    return f"{stem}.csv", run_csv(lesson).encode()


class TabFiles:
    """Uploads and downloads of one tab. The session calls these under its lock."""

    def __init__(self, client: viser.ClientHandle, notifier: Notifier,
                 limit: int = MAX_UPLOAD_BYTES) -> None:
        self.client = client
        self.notifier = notifier
        self.uploads = UploadStore(limit)

    def upload(self, lesson: Lesson, name: str, filename: str, content: bytes,
               apply: Apply) -> bool:
        """A file for path parameter ``name``: stored in the tab's upload directory and
        handed to the lesson through ``apply``; a refusal leaves the current run and its file
        untouched."""
        try:
            path = str(self.uploads.store(filename, content))
        except UploadError as err:
            self._refuse(filename, str(err))
            return False
        ok = apply({name: path}, lambda msg: self._refuse(filename, msg.replace(path, filename)))
        self.uploads.keep_only(str(v) for k, v in lesson.p.items()
                               if lesson.params.by_name[k].kind == "path")
        if ok:
            self.notifier.notify(f"{filename} loaded", "The run restarted with it.")
        return ok

    def _refuse(self, filename: str, message: str) -> None:
        self.notifier.refuse(f"{filename} refused", f"Could not use {filename}", message)

    def send(self, name: str, data: bytes) -> None:
        """Send an export (``export_run``) to the browser as a file download."""
        send = getattr(self.client, "send_file_download", None)
        if send is not None:
            send(name, data, save_immediately=True)

    def close(self) -> None:
        self.uploads.cleanup()
