"""The child processes of a hosted class, each started by the supervisor as
``python -m app.hosting.worker ROLE ...``:

* ``ui``   one viser server (``app.ui.server.build_server``: the gate's origin check, page
           script and ``/cbf-lab/health``) on a private port. Its origin policy is built from
           the *public* address (nginx passes the browser's ``Origin`` and ``Host`` on), so a
           page loaded from the public port may drive it. ``--port -`` makes a spare: it
           imports everything, then waits for its port on stdin, so replacing a worker that
           died costs a fraction of a second instead of a fresh interpreter's start.
* ``api``  the REST API (uvicorn) on a private port, same origin policy.
* ``exec`` runs a program (nginx) in place of itself after arranging to die with the
           supervisor.

Every role dies with the supervisor, even when the supervisor is killed with SIGKILL
(``PR_SET_PDEATHSIG`` on Linux, a watching thread elsewhere), and stops cleanly on SIGTERM
or SIGINT. A UI worker that finds its port taken exits with ``EXIT_PORT_TAKEN`` (viser would
silently serve on the next free port, where nginx would never find it).
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

from ..web.class_password import LOGIN_PATH, from_supervisor

EXIT_PORT_TAKEN = 3
EXIT_BAD_INPUT = 2
ENV_SUPERVISOR = "CBF_LAB_SUPERVISOR"  # the supervisor's pid
PR_SET_PDEATHSIG = 1

log = logging.getLogger("app.hosting.worker")


def die_with_parent() -> None:
    """Get SIGTERM when the supervisor dies; exit now if it is already gone."""
    expected = os.environ.get(ENV_SUPERVISOR)
    parent = int(expected) if expected and expected.isdigit() else os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        armed = libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) == 0
    except (OSError, AttributeError):
        armed = False
    if os.getppid() != parent:  # it died before the signal was armed
        os._exit(0)
    if not armed:
        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(0.5)
            os.kill(os.getpid(), signal.SIGTERM)

        threading.Thread(target=watch, daemon=True, name="cbf-parent-watch").start()


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _until_stopped() -> None:
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    with contextlib.suppress(KeyboardInterrupt):
        while True:
            time.sleep(1.0)


def _port_from_supervisor() -> str:
    """A spare's port, read from stdin; "" when the supervisor stops it first (SIGTERM while
    it waits must still end through ``jobs.shutdown``, not kill it on the spot)."""
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        return sys.stdin.readline().strip()
    except KeyboardInterrupt:
        return ""
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _origins(args: argparse.Namespace) -> Any:
    from ..web.origins import OriginPolicy

    public_host = args.public_host or args.host
    ports = [args.public_port] if args.public_port else []
    return OriginPolicy.for_ports(public_host, ports, args.allowed_origin)


def _logging(name: str) -> None:
    logging.basicConfig(level=logging.INFO,
                        format=f"%(levelname)s [{name}] %(name)s: %(message)s")
    # every health probe would log a line ("connection rejected (200 OK)")
    logging.getLogger("websockets.server").setLevel(logging.WARNING)


def run_ui(args: argparse.Namespace) -> int:
    from .. import jobs
    from ..ui.server import PortBusy, build_server

    origins = _origins(args)
    if args.jobs:
        jobs.configure(args.jobs)
    jobs.runner().submit(os.getpid)  # start the job pool now, not when the first tab asks
    port_text = args.port
    if port_text == "-":  # a spare: all imported, its pool started; wait for the port
        line = _port_from_supervisor()
        if not line.isdigit():
            jobs.shutdown()  # its pool's queues released, none reported leaked at exit
            return 0  # the supervisor stopped before needing this spare
        port_text = line
    port = int(port_text)
    _logging(f"ui:{port}")
    try:
        server = build_server(args.host, port, api_url=args.api_url, origins=origins,
                              password=from_supervisor(), login_url=LOGIN_PATH)
    except PortBusy:
        log.error("port %d is taken; exiting", port)
        jobs.shutdown()
        return EXIT_PORT_TAKEN
    try:
        _until_stopped()
    finally:
        jobs.shutdown()  # first: its workers must not outlive this process
        server.stop()
    return 0


def run_api(args: argparse.Namespace) -> int:
    from .. import jobs
    from ..api import start_api

    _logging(f"api:{args.port}")
    api = start_api(args.host, int(args.port), origins=_origins(args),
                    password=from_supervisor())
    try:
        _until_stopped()
    finally:
        jobs.shutdown()
        api.stop()
    return 0


def run_exec(program: Sequence[str]) -> int:
    if not program:
        print("worker exec: no program given", file=sys.stderr)
        return EXIT_BAD_INPUT
    os.execvp(program[0], list(program))  # keeps the death signal armed above
    return 1  # not reached


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m app.hosting.worker",
                                 description="one process of `cbf-lab serve --workers N`")
    sub = ap.add_subparsers(dest="role", required=True)
    for role in ("ui", "api"):
        s = sub.add_parser(role)
        s.add_argument("--host", default="127.0.0.1", help="bind address")
        s.add_argument("--port", required=True, help="port to serve ('-' for a spare: stdin)")
        s.add_argument("--public-host", default=None, help="the address browsers load")
        s.add_argument("--public-port", type=int, default=None)
        s.add_argument("--allowed-origin", action="append", default=[])
        if role == "ui":
            s.add_argument("--api-url", default=None, help="the API link shown in every tab")
            s.add_argument("--jobs", type=int, default=None, help="job pool processes")
    s = sub.add_parser("exec")
    s.add_argument("program", nargs=argparse.REMAINDER)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    die_with_parent()
    if args.role == "exec":
        program = args.program[1:] if args.program[:1] == ["--"] else args.program
        return run_exec(program)
    if args.port != "-" and not str(args.port).isdigit():
        print(f"worker: --port {args.port!r} is not a port", file=sys.stderr)
        return EXIT_BAD_INPUT
    return run_ui(args) if args.role == "ui" else run_api(args)


if __name__ == "__main__":
    raise SystemExit(main())
