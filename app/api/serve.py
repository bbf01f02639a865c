"""Serving the API beside the UI: uvicorn in a background thread of the same process."""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass

import uvicorn
from fastapi import FastAPI

from ..web.class_password import ClassPassword
from ..web.origins import OriginPolicy
from .app import create_app
from .connections import GuardedH11, raise_file_limit


@dataclass
class ApiHandle:
    """A running API server in a background thread."""

    server: uvicorn.Server
    thread: threading.Thread
    sock: socket.socket
    host: str
    port: int

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def stop(self, timeout: float = 5.0) -> None:
        self.server.should_exit = True
        self.thread.join(timeout)
        self.sock.close()


def _bind(host: str, port: int) -> socket.socket:
    """Bind here, in the caller's thread, so a taken port is an OSError the CLI can report
    (uvicorn would log it and exit its own thread)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    # Answers go out at once: without this, a small body written after its headers waits
    # for the client's delayed ACK (40 ms on Linux), and every short request takes ~45 ms.
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    try:
        sock.bind((host, port))
    except OSError as err:
        sock.close()
        raise OSError(err.errno, f"cannot serve the API on {host}:{port}: {err.strerror}") from None
    return sock


def start_api(host: str = "127.0.0.1", port: int = 8000, app: FastAPI | None = None,
              timeout: float = 10.0, origins: OriginPolicy | None = None,
              password: ClassPassword | None = None) -> ApiHandle:
    """Serve the API from a daemon thread and return once it accepts connections.

    uvicorn 0.56 installs signal handlers only in the main thread, so Ctrl+C still reaches
    the UI's loop; ``stop()`` ends the server.
    """
    sock = _bind(host, port)
    bound = sock.getsockname()[1]
    if app is None:  # pages of the API's own address may post (its docs' "Try it out")
        policy = origins or OriginPolicy(frozenset())
        app = create_app(origins=policy.with_ports(host, [bound]), password=password)
    app.state.check_host = True  # served on a port: its Host must name this server
    raise_file_limit()
    config = uvicorn.Config(app, host=host, port=bound, http=GuardedH11,
                            log_level="warning", access_log=False)
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]},
                              name="cbf-lab-api", daemon=True)
    thread.start()
    deadline = time.monotonic() + timeout
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            server.should_exit = True
            sock.close()
            raise RuntimeError(f"the API server did not start on {host}:{port}")
        time.sleep(0.01)
    return ApiHandle(server, thread, sock, host, sock.getsockname()[1])
