"""Results of whole headless runs, computed once and shared by every tab, worker and face.

Why: a tab that opens a lesson asks for its comparison runs (three whole runs, up to seconds of
CPU each, one entry per compared value), and a sweep asks for a dozen runs. A class of 30
opening the same lesson with the same parameters asks for the same answer 30 times, spread
over several server processes. Every simulation is deterministic, so the answer is a
function of

* the lesson class and its canonical parameter values (validated, defaults filled in, so
  ``{}`` and ``{"gamma": <default>}`` are the same question; an uploaded recording is named by
  the hash of its content, see ``lessons.recordings``, so a reference is a sound key);
* the code that computes it: a hash of the installed ``lessons`` package (sources and shipped
  data) and of the versions of the libraries it computes with (``code_version``);
* what the job does with the run (``kind`` and ``FORMAT``).

Entries live on disk under ``lessons.recordings.cache_root()/results`` (``$CBF_LAB_CACHE`` or
``~/.cache/cbf-lab``), one file each, written to a temporary name and renamed into place so a
reader in another process sees all of it or nothing. While one process computes an entry, the
others asking for it wait on a file lock (one of ``LOCK_STRIPES``) and then read it, so the
answer is computed once however many processes ask at once. The folder is capped at
``$CBF_LAB_CACHE_MB`` (default ``DEFAULT_MAX_MB``; ``0`` turns the cache off); the least
recently used entries go first. Files are plain JSON or ``.npz`` arrays read without pickle: a
file in the folder can at worst give a wrong picture, never run code.

Timing metrics of a cached sweep point (``filter_us_*``) are those of the run that computed it.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import importlib.metadata
import io
import json
import logging
import math
import os
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import lessons
from lessons.core.lesson import Comparison
from lessons.core.params import ParamError, ParamSet
from lessons.recordings import cache_root

log = logging.getLogger(__name__)

FORMAT = 2  # bump when an entry's meaning or encoding changes (2: a comparison is one run)
DEFAULT_MAX_MB = 256
ENV_MAX_MB = "CBF_LAB_CACHE_MB"
LOCK_STRIPES = 64  # lock files, never deleted (deleting a lock file others wait on races)
STALE_TMP_S = 3600.0
LIBRARIES = ("numpy", "scipy", "clarabel", "pin")


# -- what a result depends on -------------------------------------------------------------------
def _package_files(root: Path) -> list[Path]:
    """Every file of the package (its data through the ``assets`` link too), bytecode aside."""
    out = []
    for folder, dirs, files in os.walk(root, followlinks=True):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        out.extend(Path(folder) / f for f in sorted(files) if not f.endswith((".pyc", ".pyo")))
    return out


def tree_hash(root: Path, h: Any = None) -> Any:
    """Feed every file below ``root`` (names and contents, in a fixed order) into ``h``."""
    h = h or hashlib.sha256()
    for path in _package_files(root):
        rel = path.relative_to(root) if path.is_relative_to(root) else Path(path.name)
        h.update(rel.as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """A hash of the installed ``lessons`` package and the libraries' versions, computed once
    per process (a process runs the code it imported; an edit needs a new process anyway)."""
    h = hashlib.sha256(f"format {FORMAT}\n".encode())
    for lib in LIBRARIES:
        try:
            h.update(f"{lib} {importlib.metadata.version(lib)}\n".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{lib} -\n".encode())
    return tree_hash(Path(lessons.__file__).resolve().parent, h).hexdigest()[:32]


def _plain(value: Any) -> Any:
    """A validated parameter value as JSON: vectors as lists, everything else as it is."""
    return list(value) if isinstance(value, tuple) else value


def result_key(kind: str, lesson_cls: type, values: Mapping[str, Any]) -> str | None:
    """The cache key of job ``kind`` for a lesson class at these values; None when the
    result cannot be keyed (a class outside the ``lessons`` package, whose code the version
    does not cover, or values the lesson refuses: the job itself will say why)."""
    if not lesson_cls.__module__.startswith("lessons."):
        return None
    try:
        canonical = ParamSet(lesson_cls.PARAMS, dict(values)).values
    except ParamError:
        return None
    doc = {"kind": kind, "class": f"{lesson_cls.__module__}:{lesson_cls.__qualname__}",
           "values": {k: _plain(v) for k, v in sorted(canonical.items())},
           "code": code_version()}
    try:
        text = json.dumps(doc, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError):
        return None
    return hashlib.sha256(text.encode()).hexdigest()


# -- how results are stored ---------------------------------------------------------------------
def _encode_metrics(metrics: dict[str, float]) -> bytes:
    return json.dumps({k: float(v) for k, v in metrics.items()}).encode()


def _decode_metrics(data: bytes) -> dict[str, float]:
    doc = json.loads(data)
    if not isinstance(doc, dict):
        raise ValueError("not a metrics table")
    return {str(k): float(v) for k, v in doc.items()}


def _encode_comparisons(runs: list[Comparison]) -> bytes:
    arrays: dict[str, np.ndarray] = {"value": np.array([float(c.value) for c in runs])}
    for i, c in enumerate(runs):
        arrays |= {f"trail{i}": np.asarray(c.trail), f"t{i}": np.asarray(c.t),
                   f"signal{i}": np.asarray(c.signal)}
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _decode_comparisons(data: bytes) -> list[Comparison]:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        values = z["value"]
        return [Comparison(float(v), z[f"trail{i}"], z[f"t{i}"], z[f"signal{i}"])
                for i, v in enumerate(values)]


@dataclass(frozen=True)
class Codec:
    encode: Callable[[Any], bytes]
    decode: Callable[[bytes], Any]


CODECS: dict[str, Codec] = {"metrics": Codec(_encode_metrics, _decode_metrics),
                            "comparison": Codec(_encode_comparisons, _decode_comparisons)}


# -- the folder ---------------------------------------------------------------------------------
class ResultCache:
    """One folder of entries, shared by every process that opens it."""

    def __init__(self, folder: Path, max_bytes: int) -> None:
        self.folder = folder
        self.max_bytes = max_bytes
        (folder / "locks").mkdir(parents=True, exist_ok=True, mode=0o700)

    def _path(self, key: str, kind: str) -> Path:
        return self.folder / f"{key}.{kind}"

    def get(self, key: str, kind: str) -> Any | None:
        """The stored result, or None. An unreadable entry counts as missing and is removed."""
        path = self._path(key, kind)
        try:
            data = path.read_bytes()
        except OSError:
            return None
        try:
            value = CODECS[kind].decode(data)
        except Exception:  # a torn or foreign file: forget it, compute again
            log.warning("dropping unreadable cache entry %s", path.name)
            with contextlib.suppress(OSError):
                path.unlink()
            return None
        with contextlib.suppress(OSError):
            os.utime(path)  # recently used: evicted last
        return value

    def put(self, key: str, kind: str, value: Any) -> None:
        data = CODECS[kind].encode(value)
        fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=".tmp-")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, self._path(key, kind))
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        self.evict()

    @contextlib.contextmanager
    def computing(self, key: str) -> Iterator[None]:
        """Held while one process computes ``key``: others asking for it wait here."""
        stripe = int(key[:8], 16) % LOCK_STRIPES
        with open(self.folder / "locks" / f"{stripe:02d}", "a+b") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    def evict(self) -> None:
        """Delete least recently used entries until the folder fits in ``max_bytes`` (with
        a tenth to spare, so not every write scans), and temporary files left by a killed
        process."""
        entries = []
        total = 0
        now = time.time()
        with os.scandir(self.folder) as it:
            for e in it:
                if not e.is_file():
                    continue
                try:
                    st = e.stat()
                except OSError:
                    continue
                if e.name.startswith(".tmp-"):
                    if now - st.st_mtime > STALE_TMP_S:
                        with contextlib.suppress(OSError):
                            os.unlink(e.path)
                    continue
                entries.append((st.st_mtime, st.st_size, e.path))
                total += st.st_size
        if total <= self.max_bytes:
            return
        for _, size, path in sorted(entries):
            with contextlib.suppress(OSError):
                os.unlink(path)
                total -= size
            if total <= 0.9 * self.max_bytes:
                break

    def size(self) -> int:
        return sum(p.stat().st_size for p in self.folder.iterdir() if p.is_file())


def max_bytes_from_env() -> int:
    """``$CBF_LAB_CACHE_MB``: the cap in MiB; 0 (or anything negative) turns caching off."""
    text = os.environ.get(ENV_MAX_MB, "").strip()
    try:
        mb = float(text) if text else DEFAULT_MAX_MB
    except ValueError:
        log.warning("%s=%r is not a number; using %d", ENV_MAX_MB, text, DEFAULT_MAX_MB)
        mb = DEFAULT_MAX_MB
    return int(mb * 2**20) if math.isfinite(mb) and mb > 0 else 0


def shared() -> ResultCache | None:
    """The cache of this user's CBF Lab processes, or None when turned off or unusable."""
    cap = max_bytes_from_env()
    if cap <= 0:
        return None
    try:
        return ResultCache(cache_root() / "results", cap)
    except OSError as err:
        log.warning("no result cache (%s)", err)
        return None


def compute_once(kind: str, lesson_cls: type, values: Mapping[str, Any],
                 compute: Callable[[], Any]) -> Any:
    """``compute()``'s result for this question, from the cache when some process already
    answered it; otherwise computed here, once, while others asking wait, and stored."""
    cache = shared()
    key = result_key(kind, lesson_cls, values) if cache is not None else None
    if cache is None or key is None:
        return compute()
    if (hit := cache.get(key, kind)) is not None:
        return hit
    with cache.computing(key):
        if (hit := cache.get(key, kind)) is not None:
            return hit  # another process finished it while this one waited
        value = compute()
        try:
            cache.put(key, kind, value)
        except Exception as err:  # a full disk or an odd result must not fail the run
            log.warning("could not store a result (%s: %s)", type(err).__name__, err)
        return value


def lookup(kind: str, lesson_cls: type, values: Mapping[str, Any]) -> tuple[str | None, Any]:
    """(key, stored result or None) without computing anything; key None: not cacheable."""
    cache = shared()
    key = result_key(kind, lesson_cls, values) if cache is not None else None
    if cache is None or key is None:
        return None, None
    return key, cache.get(key, kind)
