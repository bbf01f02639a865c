"""``cbf-lab serve``: its options (each also an environment variable, for service files and
containers) and how it starts one process or a class behind nginx."""

from __future__ import annotations

import argparse
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lessons.core.params import ParamError

from .cli_args import port_number
from .web.class_password import ENV as PASSWORD_ENV
from .web.class_password import ClassPassword, from_sources
from .web.origins import OriginPolicy

TRUE, FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off", "")
# option -> environment variable; a command-line option wins over its variable
ENVIRONMENT = {"--host": "CBF_LAB_HOST", "--port": "CBF_LAB_PORT",
               "--api-port": "CBF_LAB_API_PORT", "--allowed-origin": "CBF_LAB_ALLOWED_ORIGIN",
               "--workers": "CBF_LAB_WORKERS", "--no-nginx": "CBF_LAB_NO_NGINX",
               "--password-file": "CBF_LAB_PASSWORD_FILE"}
EPILOG = ("Every option can also be set in the environment: "
          + ", ".join(f"{v} ({k})" for k, v in ENVIRONMENT.items())
          + f"; {PASSWORD_ENV} holds the class password itself. "
          "CBF_LAB_ALLOWED_ORIGIN takes several origins separated by commas or spaces.")


def add_serve_parser(sub: Any, env: Mapping[str, str] | None = None) -> None:
    env = os.environ if env is None else env

    def default(option: str, fallback: Any) -> Any:
        return env.get(ENVIRONMENT[option], fallback)

    s = sub.add_parser("serve", help="start the web UI and the REST API (default command)",
                       epilog=EPILOG)
    s.add_argument("--host", default=default("--host", "127.0.0.1"),
                   help="bind address (default 127.0.0.1)")
    s.add_argument("--port", type=port_number, default=default("--port", "8080"),
                   help="UI port (default 8080; 0 picks a free one)")
    s.add_argument("--api-port", type=port_number, default=default("--api-port", "8000"),
                   help="REST API port, docs at /docs (default 8000; 0 picks a free one)")
    origins = default("--allowed-origin", "").replace(",", " ").split()
    s.add_argument("--allowed-origin", action="append", default=origins, metavar="URL",
                   help="also accept browser pages from this origin, e.g. the address of a "
                        "proxy in front (https://lab.example.org); repeatable")
    s.add_argument("--workers", type=int, default=default("--workers", "1"), metavar="N",
                   help="serve a class: N UI processes behind nginx on --port, the API at "
                        "/api/ of the same port (default 1: one process, no nginx)")
    s.add_argument("--no-nginx", action="store_true",
                   default=_flag(default("--no-nginx", ""), ENVIRONMENT["--no-nginx"]),
                   help="with --workers: the UI processes listen on --port, --port+1, ... "
                        "themselves, for an nginx on another machine (deploy/)")
    file = default("--password-file", None)
    s.add_argument("--password-file", type=Path, default=Path(file) if file else None,
                   metavar="FILE", help=f"a class password (the file's first line; or set "
                   f"{PASSWORD_ENV}): every page, websocket and API call asks for it")


def _flag(text: str, name: str) -> bool:
    if text.strip().lower() in TRUE:
        return True
    if text.strip().lower() in FALSE:
        return False
    raise SystemExit(f"cbf-lab: {name}={text[:20]!r}: give 1 or 0")


def serve(args: argparse.Namespace) -> int:
    """One process, or a class when ``--workers`` asks for more than one."""
    password = from_sources(args.password_file)
    if args.workers != 1 or args.no_nginx:
        return _serve_class(args, password)
    return _serve(args.host, args.port, args.api_port, args.allowed_origin, password)


def _serve(host: str, port: int, api_port: int, allowed: list[str],
           password: ClassPassword | None) -> int:
    """The API first, in a background thread, so it answers while the UI blocks this one.
    Pages of the UI's and the API's own addresses, and of ``allowed`` origins, may drive
    either (see ``app.web.origins``)."""
    from .api import start_api

    origins = OriginPolicy.for_ports(host, [port], allowed)
    api = start_api(host, api_port, origins=origins, password=password)
    api_url = f"http://{link_host(host)}:{api.port}"
    print(f"API: {api_url}/docs", flush=True)  # the UI's address once it is served
    try:
        from .ui.server import serve as serve_ui  # viser only when the UI is wanted

        serve_ui(host, port, api_url=api_url, origins=origins.with_ports(host, [api.port]),
                 password=password)
    finally:
        api.stop()
    return 0


def _serve_class(args: argparse.Namespace, password: ClassPassword | None) -> int:
    """Several processes behind one port (``app.hosting``); origins are checked up front."""
    from .hosting.supervisor import ClassConfig, serve_class

    if args.workers < 1:
        raise ParamError("--workers", "needs at least 1")
    if not 0 < args.port < 65536:
        raise ParamError("--port", "a class needs a fixed port (1-65535), not 0")
    OriginPolicy.for_ports(args.host, [args.port], args.allowed_origin)  # raises OriginError
    return serve_class(ClassConfig(host=args.host, port=args.port, workers=args.workers,
                                   api_port=args.api_port,
                                   allowed_origins=tuple(args.allowed_origin),
                                   nginx=not args.no_nginx,
                                   password_token=password.token if password else ""))


def link_host(host: str) -> str:
    """A host a browser can open: a wildcard bind address means this machine."""
    return "127.0.0.1" if host in ("", "0.0.0.0", "::") else host
