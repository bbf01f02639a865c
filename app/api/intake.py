"""Taking a request in: run slots, what the body and the answer may be, and noticing that
the client has left.

A request that waits for work holds a run slot; a client that hangs up meanwhile stops
waiting: the work not yet started is cancelled (``watch``), so a fire-and-forget client does
not keep the slots, and everyone else on 503. A body must be JSON (``application/json``) or
empty; a form or plain text is refused before it is read.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Awaitable, Iterable, Iterator
from concurrent.futures import Future
from contextlib import contextmanager
from typing import TypeVar

from fastapi import Request

from .errors import ApiError

RETRY_AFTER_S = 2  # a typical run takes well under a second; a sweep a few seconds
T = TypeVar("T")


class Slots:
    """A non-blocking counting semaphore that can say how many slots are taken."""

    def __init__(self, n: int, what: str = "run slots") -> None:
        self.n, self.active, self.what = n, 0, what
        self._lock = threading.Lock()

    @contextmanager
    def take(self) -> Iterator[None]:
        with self._lock:
            if self.active >= self.n:
                raise ApiError(503, f"all {self.n} {self.what} are busy; retry in "
                               f"{RETRY_AFTER_S} s", headers={"Retry-After": str(RETRY_AFTER_S)})
            self.active += 1
        try:
            yield
        finally:
            with self._lock:
                self.active -= 1


def wants_csv(accept: str) -> bool:
    """True when the Accept header prefers text/csv to JSON (JSON is the default)."""
    best = {"csv": 0.0, "json": 0.0}
    for item in accept.split(",")[:20]:
        media, *opts = (s.strip() for s in item.split(";"))
        q = 1.0
        for opt in opts:
            if opt.startswith("q="):
                try:
                    q = float(opt[2:])
                except ValueError:
                    q = 0.0
        if media in ("text/csv", "text/*"):
            best["csv"] = max(best["csv"], q)
        elif media in ("application/json", "application/*", "*/*"):
            best["json"] = max(best["json"], q)
    return best["csv"] > best["json"]


def require_json(request: Request) -> None:
    """Refuse a body that says it is not JSON (415); no Content-Type is taken as JSON."""
    media = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if media and media != "application/json" and not media.endswith("+json"):
        raise ApiError(415, f"the body must be application/json, not {media[:40]!r} "
                       "(curl: -H 'content-type: application/json')")


class ClientLeft(Exception):
    """The client disconnected before its answer was ready."""


async def watch(request: Request, work: Awaitable[T], futures: Iterable[Future] = ()) -> T:
    """``await work``, unless the client disconnects first: then ``futures`` (the jobs of this
    request) are cancelled, those not started never run, and ``ClientLeft`` is raised. (Once
    the body is read, the next thing the server can tell the app is that the client left.)"""
    task = asyncio.ensure_future(work)
    gone = asyncio.ensure_future(request.receive())
    try:
        done, _ = await asyncio.wait({task, gone}, return_when=asyncio.FIRST_COMPLETED)
        if task in done:
            return task.result()
        for f in futures:
            f.cancel()
        raise ClientLeft
    finally:
        for t in (task, gone):
            if not t.done():
                t.cancel()
