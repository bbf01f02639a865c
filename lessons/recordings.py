"""Where a lesson's recording comes from: one that ships with CBF Lab, or one a user handed over.

A lesson parameter never names a file: its value is a *reference* (see ``Param`` kind
``recording``): ``""`` for the default, the name of a shipped recording (``box_carry.csv``), or
the id of content a user gave (``upload-`` and 32 hex digits) through the web UI, the REST API,
or the command line, which reads the user's own file on the user's behalf. So no browser or API
client can make a server open a path, and an error message can only ever quote what the user
sent.

Uploaded content is validated, then stored once under its hash in a folder that every CBF Lab
process of this user shares (``$CBF_LAB_CACHE/recordings``, by default ``~/.cache/cbf-lab``):
the worker processes of a server, and the job processes of a sweep, find it again by id. An
upload not used for ``UPLOAD_TTL_S`` is deleted at the next upload. Parsed recordings are cached
per process, read-only, since the same few are replayed again and again.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.resources
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from .core.params import UPLOAD_REF
from .recording import Recording, RecordingError, parse_recording

DEFAULT = "box_carry.csv"
#: Shipped recordings and what each shows (the lesson's dropdown and ``GET /api/recordings``).
SHIPPED: dict[str, str] = {
    DEFAULT: "Synthetic: a person walks up with a box, sweeps it across the arm's working line "
             "twice (passing within centimetres), pauses in its path and leaves; 30 s at 100 Hz "
             "with dropouts and 1 mm noise.",
}
UPLOAD_TTL_S = 24 * 3600.0
MAX_UPLOAD_BYTES = 8 * 2**20  # a 100 Hz x,y,z track of over 20 minutes


@dataclass(frozen=True)
class RecordingInfo:
    """What a client may know about a recording: never where it lies."""

    ref: str
    description: str
    duration_s: float
    samples: int
    rate_hz: float


def cache_root() -> Path:
    """The folder CBF Lab processes of this user share (created on demand)."""
    env = os.environ.get("CBF_LAB_CACHE")
    root = Path(env) if env else Path.home() / ".cache" / "cbf-lab"
    try:
        root.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError:  # no writable home (a locked-down service account): use the temp folder
        root = Path(tempfile.gettempdir()) / f"cbf-lab-{os.getuid()}"
        root.mkdir(parents=True, exist_ok=True, mode=0o700)
    return root


def _store() -> Path:
    folder = cache_root() / "recordings"
    folder.mkdir(exist_ok=True, mode=0o700)
    return folder


def shipped_path(name: str) -> Path:
    """The file of a shipped recording (package data, found wherever CBF Lab is installed)."""
    if name not in SHIPPED:
        raise RecordingError(f"{name!r} is not a shipped recording")
    return Path(str(importlib.resources.files("lessons.assets") / "recordings" / name))


def register(text: str, source: str = "upload") -> str:
    """Validate recording text a user gave and store it; returns its reference.

    ``source`` (the user's file name) labels error messages: they quote the user's own file,
    line and column, nothing of the server's."""
    return _register(text, source)[0]


def register_info(text: str, source: str = "upload") -> RecordingInfo:
    """``register``, and what was stored, from the one parse (a server runs this in a worker:
    describing the upload afterwards would parse it again where it answers requests)."""
    ref, rec = _register(text, source)
    return RecordingInfo(ref, "uploaded by a user", rec.duration, len(rec), rec.rate_hz)


def _register(text: str, source: str) -> tuple[str, Recording]:
    if len(text.encode()) > MAX_UPLOAD_BYTES:
        raise RecordingError(f"{source}: larger than {MAX_UPLOAD_BYTES / 2**20:g} MiB")
    rec = parse_recording(text, source=source)  # raises RecordingError with file, line, fix
    ref = "upload-" + hashlib.sha256(text.encode()).hexdigest()[:32]
    path = _store() / f"{ref}.csv"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)  # atomic: a concurrent reader sees all of it or nothing
    path.touch()
    _expire()
    return ref, rec


def _expire(now: float | None = None) -> None:
    """Delete uploads nobody used for ``UPLOAD_TTL_S``."""
    limit = (now or time.time()) - UPLOAD_TTL_S
    for f in _store().glob("upload-*.csv"):
        try:
            if f.stat().st_mtime < limit:
                f.unlink()
        except OSError:
            pass  # another process removed it first


def resolve(ref: str) -> Recording:
    """The recording a reference stands for; ``RecordingError`` names only the reference."""
    ref = ref or DEFAULT
    if ref in SHIPPED:
        return _load_shipped(ref)
    if not UPLOAD_REF.fullmatch(ref):
        raise RecordingError(f"{ref[:40]!r} is neither a shipped recording nor an upload id")
    try:
        os.utime(_store() / f"{ref}.csv")  # in use: keep it another UPLOAD_TTL_S
    except FileNotFoundError:
        raise RecordingError(f"{ref}: unknown or expired upload; upload the file again") \
            from None
    return _load_upload(ref)


@functools.lru_cache(maxsize=8)
def _load_shipped(name: str) -> Recording:
    return _frozen(parse_recording(shipped_path(name).read_text(encoding="utf-8"), source=name))


@functools.lru_cache(maxsize=16)
def _load_upload(ref: str) -> Recording:
    """Content is addressed by its hash, so a cached parse never goes stale."""
    return _frozen(parse_recording((_store() / f"{ref}.csv").read_text(encoding="utf-8"),
                                   source=ref))


def _frozen(rec: Recording) -> Recording:
    rec.t.flags.writeable = False
    rec.p.flags.writeable = False
    return rec


def info(ref: str) -> RecordingInfo:
    rec = resolve(ref)
    return RecordingInfo(ref or DEFAULT, SHIPPED.get(ref or DEFAULT, "uploaded by a user"),
                         rec.duration, len(rec), rec.rate_hz)


def shipped() -> list[RecordingInfo]:
    return [info(name) for name in SHIPPED]
