"""The gate in front of viser's HTTP and websocket server: origin checks, CBF Lab's own page
additions, a health probe.

viser 1.1.1 serves its page and its websocket on one port through
``websockets.asyncio.server.serve(..., process_request=...)`` and offers no public hook to see
a request before it is served. CBF Lab needs one:

* a websocket handshake whose ``Origin`` the policy refuses is answered 403 before viser sees
  it, so no session is ever built for another site's page (cross-site websocket hijacking);
* the page (``/`` and ``/index.html``) is viser's own, with CBF Lab's stylesheet and script
  (``app/web/static``) linked in its head; those files are served under ``/cbf-lab/`` from a
  fixed table, never from a path the URL names;
* the page's first script puts its address's query in the ``cbf-link`` cookie before viser
  opens its websocket, so the handshake carries it (``link_of``) and a tab opened by a deep
  link (``/?lesson=energy-cbf``) builds that lesson first (viser cuts the query off the
  websocket's address, and the page script's own ``boot`` message comes only once the first
  GUI is there);
* ``/cbf-lab/health`` answers 200, for a supervisor or a proxy to probe a worker;
* a request whose ``Host`` names none of the server's own names nor an ``--allowed-origin``
  host is refused 403 (DNS rebinding: another site's name pointed at this machine);
* a request that repeats a header the gate reads (``Origin``, ``Host``, ``Upgrade``,
  ``Accept-Encoding``) is answered 400, a path segment over 255 characters 404, before viser
  reads either;
* every frame a tab sends passes ``app.web.wire``'s whitelist before viser decodes it.

The workaround: while a ``ViserServer`` is constructed (its server thread calls ``serve`` before
the constructor returns), ``websockets.asyncio.server.serve`` is replaced by a wrapper that puts
the gate in front of viser's ``process_request``. viser is pinned to one version in
``pyproject.toml``; ``tests/test_gate.py`` fails if the wrapper stops taking effect.
"""

from __future__ import annotations

import gzip
import http
import importlib.resources
import logging
import threading
import urllib.parse
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import viser
import websockets.asyncio.server as ws_server
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from . import wire
from .class_password import LOGIN_PATH, ClassPassword, login_page
from .origins import OriginPolicy, tell_refused

PREFIX = "/cbf-lab/"
STATIC = {"app.js": "application/javascript; charset=utf-8",
          "app.css": "text/css; charset=utf-8"}
HEAD_LINKS = (f'<link rel="stylesheet" href="{PREFIX}app.css">'
              f'<script src="{PREFIX}app.js" defer></script>')
# The page may be framed only by itself (clickjacking); nothing else is restricted, since
# viser's own page relies on inline scripts.
PAGE_HEADERS = {"Content-Security-Policy": "frame-ancestors 'self'",
                "X-Content-Type-Options": "nosniff", "Referrer-Policy": "no-referrer"}
# Runs first in the page, before viser's script opens the websocket: the handshake then
# carries the address's query (at most 2000 characters, percent-encoded).
LINK_COOKIE = "cbf-link"
LINK_SCRIPT = ('<script>document.cookie="' + LINK_COOKIE + '="+encodeURIComponent('
               'location.search.slice(1,2001))+";path=/;SameSite=Strict";</script>')
MAX_LINK = 2000
ProcessRequest = Callable[[Any, Request], Response | None]
READ_HEADERS = ("Origin", "Host", "Upgrade", "Accept-Encoding", "Connection")
MAX_SEGMENT = 255  # characters of one path segment (a file name's limit)

_install_lock = threading.Lock()


def _viser_index() -> bytes:
    return (Path(viser.__file__).parent / "client" / "build" / "index.html").read_bytes()


def _static(name: str) -> bytes:
    return (importlib.resources.files("app.web") / "static" / name).read_bytes()


@dataclass
class Gate:
    """The policy and page of one server; ``policy`` may be widened once the port is known."""

    policy: OriginPolicy
    refused: int = 0  # handshakes turned away (tests, diagnostics)
    max_upload: int = 8 * 1024 * 1024
    on_upload_refused: wire.UploadRefused | None = None  # (connection, file name, message)
    check_edit: wire.EditCheck | None = None  # (uuid, updates): may viser apply this edit?
    wire: wire.WireStats = field(default_factory=wire.WireStats)
    password: ClassPassword | None = None  # with one, nothing but health passes without it
    login_url: str = LOGIN_PATH  # where the login form posts (the API's /api/login)
    _files: dict[str, tuple[bytes, bytes]] = field(default_factory=dict)

    def guard(self, connection: Any) -> None:
        """Put the whitelist of ``app.web.wire`` in front of a new connection's frames."""
        wire.guard(connection, wire.ConnectionFilter(
            self.wire, self.max_upload, self._upload_refused, connection, self._check_edit))

    def _check_edit(self, uuid: str, updates: object) -> bool:
        return self.check_edit is None or self.check_edit(uuid, updates)

    def _upload_refused(self, connection: Any, name: str, message: str) -> None:
        if self.on_upload_refused is not None:
            self.on_upload_refused(connection, name, message)

    def _file(self, name: str) -> tuple[bytes, bytes]:
        """(plain, gzipped) content of a page file, built once."""
        if name not in self._files:
            if name == "index.html":
                page = _viser_index()
                page = page.replace(b"<head>", b"<head>" + LINK_SCRIPT.encode(), 1)
                page = page.replace(b"</head>", HEAD_LINKS.encode() + b"</head>", 1)
            else:
                page = _static(name)
            self._files[name] = (page, gzip.compress(page, 6))
        return self._files[name]

    def _respond(self, request: Request, name: str, media: str) -> Response:
        plain, zipped = self._file(name)
        use_gzip = "gzip" in request.headers.get("Accept-Encoding", "")
        body = zipped if use_gzip else plain
        headers = Headers({"Content-Type": media, "Content-Length": str(len(body)),
                           "Content-Encoding": "gzip" if use_gzip else "identity",
                           "Cache-Control": "no-cache", **PAGE_HEADERS})
        return Response(http.HTTPStatus.OK, "OK", headers, body)

    def process(self, viser_process: ProcessRequest | None, connection: Any,
                request: Request) -> Response | None:
        """Ours first; everything else as viser would serve it."""
        repeated = [h for h in READ_HEADERS if len(request.headers.get_all(h)) > 1]
        if repeated:
            return _plain(http.HTTPStatus.BAD_REQUEST, f"repeated {repeated[0]} header\n")
        host = request.headers.get("Host")
        if not self.policy.allows_host(host):
            self.refused += 1
            tell_refused("Host", host or "")
            return _plain(http.HTTPStatus.FORBIDDEN, "host not allowed\n")
        path = request.path.partition("?")[0]
        if any(len(segment) > MAX_SEGMENT for segment in path.split("/")):
            return _plain(http.HTTPStatus.NOT_FOUND, "not found\n")
        if self.password is not None and path != PREFIX + "health" and \
                not self.password.admits(request.headers):
            return self._login(request, path)
        if request.headers.get("Upgrade", "").lower() == "websocket":
            origin = request.headers.get("Origin")
            if not self.policy.allows(origin, host):
                self.refused += 1
                tell_refused("Origin", origin or "")
                return _plain(http.HTTPStatus.FORBIDDEN, "origin not allowed\n")
            return None  # the handshake goes on to viser
        if path in ("/", "/index.html"):
            return self._respond(request, "index.html", "text/html; charset=utf-8")
        if path == PREFIX + "health":
            return _plain(http.HTTPStatus.OK, "ok\n")
        if path.startswith(PREFIX):
            name = path[len(PREFIX):]
            if name not in STATIC:
                return _plain(http.HTTPStatus.NOT_FOUND, "not found\n")
            return self._respond(request, name, STATIC[name])
        return viser_process(connection, request) if viser_process is not None else None


    def _login(self, request: Request, path: str) -> Response:
        """No class cookie: the page becomes the login form; a websocket or a file, 401."""
        if path in ("/", "/index.html") and \
                request.headers.get("Upgrade", "").lower() != "websocket":
            body = login_page(self.login_url).encode()
            return Response(http.HTTPStatus.OK, "OK", Headers({
                "Content-Type": "text/html; charset=utf-8", "Content-Length": str(len(body)),
                "Cache-Control": "no-store", **PAGE_HEADERS}), body)
        return _plain(http.HTTPStatus.UNAUTHORIZED, "this class needs its password\n")


def link_of(headers: Any) -> str | None:
    """The page address's query a websocket handshake carries in the ``cbf-link`` cookie
    (untrusted: cut to ``MAX_LINK`` characters; the session reads it like the page's
    ``boot``); None without one (a client that is not CBF Lab's page)."""
    for header in headers.get_all("Cookie") if headers is not None else ():
        for part in str(header).split(";"):
            name, eq, value = part.strip().partition("=")
            if eq and name == LINK_COOKIE:
                return urllib.parse.unquote(value[:3 * MAX_LINK])[:MAX_LINK]
    return None


def _plain(status: http.HTTPStatus, text: str) -> Response:
    body = text.encode()
    return Response(status, status.phrase, Headers({"Content-Type": "text/plain",
                                                    "Content-Length": str(len(body))}), body)


class _Quiet(logging.Filter):
    """websockets logs one INFO line per plain HTTP answer ("connection rejected (200 OK)":
    every page load and health probe) and an error with a traceback per client that hangs up
    mid-handshake; viser filters these only once its own HTTP handler has run, which the
    gate's pages skip. A handshake that fails for any other reason is still logged."""

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if text.startswith("connection rejected") and record.levelno <= logging.INFO:
            return False
        if text == "opening handshake failed" and record.exc_info:
            return not isinstance(record.exc_info[1], EOFError | ConnectionError
                                  | TimeoutError)
        return True


_QUIET = _Quiet()


@contextmanager
def installed(gate: Gate) -> Iterator[None]:
    """Servers started inside this block serve through ``gate`` (see the module docstring)."""
    logger = logging.getLogger("websockets.server")
    if _QUIET not in logger.filters:
        logger.addFilter(_QUIET)
    with _install_lock:
        original = ws_server.serve

        def serve(handler: Any, *args: Any, process_request: ProcessRequest | None = None,
                  **kwargs: Any) -> Any:
            def process(connection: Any, request: Request) -> Response | None:
                return gate.process(process_request, connection, request)

            async def guarded(connection: Any) -> None:
                gate.guard(connection)
                await handler(connection)

            kwargs["max_size"] = wire.MAX_FRAME
            return original(guarded, *args, process_request=process, **kwargs)

        ws_server.serve = serve  # type: ignore[assignment]
        try:
            yield
        finally:
            ws_server.serve = original  # type: ignore[assignment]
