"""The API's connections: a cap on how many are open and a deadline for sending a request.

uvicorn 0.56 keeps a connection open for as long as its client takes to send the headers and
the body: 300 clients that never finish held 300 sockets forever, and at the process's file
limit the API and the UI (same process) stopped accepting anyone, while the accept loop
logged a traceback per attempt. So (``GuardedH11``, uvicorn's own h11 protocol otherwise):

* a request must have arrived whole ``READ_S`` seconds after the connection opened (or after
  the previous answer on a kept-alive connection); otherwise the connection is closed;
* at most a quarter of the open-file limit (raised to its hard maximum at start; at most
  ``MAX_CONNECTIONS``) are open at once; the next ones are answered 503 and closed at once,
  so the limit is never reached and the UI's tabs in the same process keep their sockets.

A refusal is logged once a minute at most.
"""

from __future__ import annotations

import asyncio
import logging
import resource
import time
from typing import Any

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

log = logging.getLogger("cbf_lab.api")

READ_S = 20.0  # headers and body; an 8 MiB upload at 1 MB/s takes 8 s
MAX_CONNECTIONS = 4096
_BUSY = (b"HTTP/1.1 503 Service Unavailable\r\ncontent-type: text/plain\r\n"
         b"content-length: 24\r\nconnection: close\r\nretry-after: 2\r\n\r\n"
         b"too many connections now")
_last_told = [0.0]


def _tell(message: str) -> None:
    now = time.monotonic()
    if now - _last_told[0] > 60.0:
        _last_told[0] = now
        log.warning("%s (logged once a minute at most)", message)


def raise_file_limit() -> None:
    """The soft limit of open files up to the hard one: sockets are files."""
    try:
        soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
        if soft != resource.RLIM_INFINITY and (hard == resource.RLIM_INFINITY or soft < hard):
            resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    except (ValueError, OSError):
        pass


def connection_cap() -> int:
    """A quarter of the open-file limit (sockets are files), 64 to ``MAX_CONNECTIONS``."""
    try:
        soft = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
    except (ValueError, OSError):
        return 256
    if soft == resource.RLIM_INFINITY:
        return MAX_CONNECTIONS
    return max(64, min(MAX_CONNECTIONS, soft // 4))


class GuardedH11(H11Protocol):
    """uvicorn's h11 protocol with a request deadline and a connection cap."""

    max_connections: int | None = None  # None: ``connection_cap()``, read once
    read_s = READ_S
    _cap: int | None = None

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._deadline: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        cap = self.max_connections or GuardedH11._cap or connection_cap()
        GuardedH11._cap = GuardedH11._cap or cap
        if len(self.connections) > cap:
            _tell(f"over {cap} connections open: new ones get 503")
            transport.write(_BUSY)
            transport.close()
            return
        self._arm()

    def _arm(self) -> None:
        if self._deadline is not None:
            self._deadline.cancel()
        self._deadline = self.loop.call_later(self.read_s, self._too_slow)

    def _too_slow(self) -> None:
        """Close a connection whose request has not arrived whole in time."""
        self._deadline = None
        if self.transport.is_closing():
            return
        if self.conn.their_state in (h11.IDLE, h11.SEND_BODY):
            _tell(f"closed a connection whose request took over {self.read_s:g} s to arrive")
            self.transport.close()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing():
            self._arm()

    def connection_lost(self, exc: Exception | None) -> None:
        if self._deadline is not None:
            self._deadline.cancel()
            self._deadline = None
        super().connection_lost(exc)
