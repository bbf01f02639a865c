"""The CBF Lab web server: one viser server, one ``Session`` per browser tab.

``build_server`` returns the running ``viser.ViserServer``; ``sessions_of(server)`` gives the
registry of its live sessions, which is how tests (and tools) reach a tab's lesson:
``sessions_of(server).wait_for_one().lesson``.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import logging
import signal
import threading
import time
import warnings
import weakref
from collections.abc import Callable, Mapping
from typing import Any

import viser

from lessons.core.lesson import Lesson

from .. import jobs
from ..web import gate
from ..web.class_password import LOGIN_PATH, ClassPassword
from ..web.origins import OriginPolicy
from . import client_edits
from .files import MAX_UPLOAD_BYTES
from .session import START_AFTER_S, Session
from .widgets.style import apply_theme

log = logging.getLogger(__name__)



def _quiet_closed_tabs() -> None:
    """A tab that closes leaves its session drawing until its disconnect callback has run;
    viser warns once per message queued in that moment ("Queued a FrameMessage on a closed
    connection"), which filled the server log on every tab close. The message is lost either
    way, and the session is closed right after."""
    warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection",
                            category=UserWarning)


class SessionRegistry:
    """Live sessions by client id. Connect and disconnect callbacks both run on viser's
    thread pool and may race; a client that leaves while its session is still being built is
    remembered so the session is closed as soon as it exists."""

    def __init__(self, registry: Mapping[str, type[Lesson]] | None = None,
                 lesson_id: str | None = None, api_url: str | None = None,
                 start_after: float = START_AFTER_S) -> None:
        self.registry = registry
        self.lesson_id = lesson_id
        self.api_url = api_url
        self.start_after = start_after
        # the page address's query from a client's websocket handshake (``gate.link_of``)
        self.link_of: Callable[[viser.ClientHandle], str | None] = lambda client: None
        self.sessions: dict[int, Session] = {}
        self._gone: set[int] = set()
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)

    def connect(self, client: viser.ClientHandle) -> Session | None:
        try:
            session = Session(client, self.lesson_id, registry=self.registry,
                              api_url=self.api_url, start_after=self.start_after,
                              link=self.link_of(client))
        except Exception:  # one broken tab must not affect the server
            log.exception("could not start a session for client %s", client.client_id)
            return None
        with self._lock:
            if client.client_id in self._gone:
                self._gone.discard(client.client_id)
                gone = True
            else:
                self.sessions[client.client_id] = session
                gone = False
            self._changed.notify_all()
        if gone:
            session.close()
            return None
        return session

    def disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
            if session is None:
                self._gone.add(client.client_id)
            self._changed.notify_all()
        if session is not None:
            session.close()

    def close_all(self) -> None:
        with self._lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for s in sessions:
            s.close()

    def wait_for(self, count: int = 1, timeout: float = 10.0) -> list[Session]:
        """Block until at least ``count`` sessions exist (tests: a browser just connected)."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while len(self.sessions) < count:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"{len(self.sessions)} of {count} sessions after "
                                       f"{timeout} s")
                self._changed.wait(left)
            return list(self.sessions.values())

    def wait_for_one(self, timeout: float = 10.0) -> Session:
        return self.wait_for(1, timeout)[-1]


_REGISTRIES: weakref.WeakKeyDictionary[viser.ViserServer, SessionRegistry] = (
    weakref.WeakKeyDictionary())
_GATES: weakref.WeakKeyDictionary[viser.ViserServer, gate.Gate] = weakref.WeakKeyDictionary()


def gate_of(server: viser.ViserServer) -> gate.Gate:
    """The gate (origin policy, refusals) of a server made by ``build_server``."""
    return _GATES[server]


def sessions_of(server: viser.ViserServer) -> SessionRegistry:
    """The session registry of a server made by ``build_server``."""
    return _REGISTRIES[server]


def build_server(host: str = "127.0.0.1", port: int = 8080, *,
                 registry: Mapping[str, type[Lesson]] | None = None,
                 lesson_id: str | None = None, verbose: bool = False,
                 api_url: str | None = None,
                 origins: OriginPolicy | None = None,
                 start_after: float = START_AFTER_S,
                 password: ClassPassword | None = None,
                 login_url: str | None = None) -> viser.ViserServer:
    """Start the viser server (port 0: any free port, read it with ``server.get_port()``).
    ``registry`` and ``lesson_id`` override the lessons offered and the first one opened;
    ``api_url`` (the REST API's base URL) adds a link to its docs to every tab; ``origins``
    are the pages allowed besides the server's own addresses (see ``app.web.gate``);
    ``start_after``: seconds a tab waits for its page to render before it plays anyway;
    ``password``: the class password every page and websocket asks for, its login form
    posting to ``login_url`` (default: the API's, from ``api_url``)."""
    _quiet_closed_tabs()
    client_edits.install_brief_errors()
    front = gate.Gate(origins or OriginPolicy(frozenset()), max_upload=MAX_UPLOAD_BYTES,
                      password=password,
                      login_url=login_url or f"{api_url or ''}{LOGIN_PATH}")
    with gate.installed(front):
        server = viser.ViserServer(host=host, port=port, label="CBF Lab", verbose=verbose)
    if port and server.get_port() != port:  # viser moved on to a free port by itself
        taken = server.get_port()
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
        raise PortBusy(f"port {port} on {host} is in use (by another CBF Lab?); stop it, or "
                       f"choose another with --port (--port 0 takes any free one; the next "
                       f"free one is {taken})")
    front.policy = front.policy.with_ports(host, [server.get_port()])
    _GATES[server] = front
    _no_share_tunnel(server)
    apply_theme(server.gui)
    sessions = SessionRegistry(registry, lesson_id, api_url, start_after)
    _REGISTRIES[server] = sessions
    sessions.link_of = lambda client: _link_of(server, client)
    server.on_client_connect(sessions.connect)
    server.on_client_disconnect(sessions.disconnect)
    front.on_upload_refused = lambda conn, name, text: _upload_refused(
        server, sessions, conn, name, text)
    front.check_edit = client_edits.edit_checker(server)
    return server


class PortBusy(OSError):
    """The UI's port is taken: refused, so every address printed and every origin allowed is
    the one really served (viser would silently take the next free port)."""


def _no_share_tunnel(server: viser.ViserServer) -> None:
    """viser opens a public tunnel to its share server for any client that asks
    (``ShareUrlRequest``): the lesson server would be reachable from the internet. The wire
    whitelist (``app.web.wire``) drops the request; here the handlers and the method go too,
    so no path of viser's can open it."""
    from viser import _messages

    ws = server._websock_server
    for kind in (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect):
        if kind in ws._incoming_handlers:
            ws.unregister_handler(kind)

    def refused(*_args: Any, **_kwargs: Any) -> None:
        log.warning("viser's share tunnel is disabled in CBF Lab")
        return None

    server.request_share_url = refused  # type: ignore[method-assign]


def _link_of(server: viser.ViserServer, client: viser.ClientHandle) -> str | None:
    """The query of the page that opened this client's websocket (its ``cbf-link`` cookie),
    or None (no such cookie: not CBF Lab's page, or the connection is gone)."""
    live = getattr(server._websock_server, "_live_connections", {})
    request = getattr(live.get(getattr(client, "client_id", None)), "request", None)
    return gate.link_of(request.headers) if request is not None else None


def _upload_refused(server: viser.ViserServer, sessions: SessionRegistry, connection: Any,
                    name: str, text: str) -> None:
    """The wire whitelist refused an upload (on its declared size): tell that tab. Called on
    viser's event loop; the notice is built on a thread."""
    live = getattr(server._websock_server, "_live_connections", {})
    client_id = next((cid for cid, conn in live.items() if conn is connection), None)
    session = sessions.sessions.get(client_id) if client_id is not None else None
    if session is not None:
        asyncio.get_running_loop().run_in_executor(
            None, session.files.refuse_upload, name, text)


def stop_server(server: viser.ViserServer) -> None:
    """Close every session, then the server."""
    registry = _REGISTRIES.get(server)
    if registry is not None:
        registry.close_all()
    server.stop()


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def serve(host: str = "127.0.0.1", port: int = 8080, api_url: str | None = None,
          origins: OriginPolicy | None = None, password: ClassPassword | None = None) -> None:
    """Run CBF Lab until Ctrl-C."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    server = build_server(host, port, api_url=api_url, origins=origins, password=password)
    signal.signal(signal.SIGTERM, _interrupt)  # `kill` stops it as cleanly as Ctrl-C
    print(f"CBF Lab running at http://{host}:{server.get_port()}  (Ctrl-C to stop)",
          flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        print("\nstopping CBF Lab", flush=True)
    finally:
        stop_server(server)
        jobs.shutdown()
