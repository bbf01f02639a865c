"""The nginx configuration in front of CBF Lab's workers, and a command that writes it.

One public port; every path but the API's goes to the UI workers, each tab one websocket:

* ``least_conn``: a new tab goes to the worker with the fewest open tabs (a tab is one
  long-lived connection, so round robin would pile up on the workers that restarted last);
* no sticky sessions: every worker serves the same page and builds a tab's session from its
  own websocket, so a tab whose worker died reconnects to any live one;
* ``max_fails=1 fail_timeout=...``: a worker that refused a connection is skipped for a moment
  and the handshake retried on the next (``proxy_next_upstream``), so new tabs land on live
  workers while a dead one restarts;
* websocket upgrade headers and read timeouts of a day (a tab left open over a lesson is
  silent for long stretches, and nginx would otherwise cut it after 60 s);
* ``Host`` passed on with its port (``$http_host``, not ``$host``) and ``Origin`` untouched:
  the workers' origin check (``app.web.origins``) compares a page's origin with the public
  address it loaded, so the workers must see what the browser sent;
* ``/api/``, ``/docs``, ``/docs-static/`` and ``/openapi.json`` to the REST API, unbuffered
  both ways (runs stream their answers, uploads are checked by the API itself).

``site_conf`` is the part that goes into an ``http`` block (``/etc/nginx/conf.d/`` of a front
machine); ``standalone_conf`` wraps it into a whole file for an nginx run unprivileged from a
folder of ours (pid, logs and temporary files inside it), as ``cbf-lab serve --workers N``
does. ``python -m app.hosting.nginx_conf`` prints either, for workers on several machines.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

# the REST API's paths; everything else is the UI's
API_LOCATION = r"~ ^/(api/|docs$|docs-static/|openapi\.json$)"
DAY = "1d"


@dataclass(frozen=True)
class Site:
    """What nginx serves: the public ``listen`` address, the UI workers and the API."""

    listen: str  # "127.0.0.1:8080", "0.0.0.0:80", "[::1]:8080"
    ui: tuple[str, ...]  # host:port of each UI worker
    api: tuple[str, ...] = ()  # host:port of the REST API (the first answers, others back up)
    fail_timeout_s: int = 2
    max_body_mb: int = 16  # above the API's own limits, so the API's clear 413 is the answer
    server_name: str = ""  # the class's host name: without it a distribution's default site
    # (Debian's "listen 80 default_server") answers instead
    tls: Tls | None = None

    def __post_init__(self) -> None:
        if not self.ui:
            raise ValueError("a site needs at least one UI worker")
        for addr in (self.listen, *self.ui, *self.api):
            _check_address(addr)
        if self.server_name and not _NAME.fullmatch(self.server_name):
            raise ValueError(f"{self.server_name!r}: not a host name")
        if self.tls and self.tls.redirect_from:
            _check_address(self.tls.redirect_from)


@dataclass(frozen=True)
class Tls:
    """HTTPS on the public address: certificate and key files (as nginx reads them, e.g.
    Let's Encrypt's fullchain.pem and privkey.pem), and the plain-HTTP address that
    redirects to it ("" for none)."""

    cert: Path
    key: Path
    redirect_from: str = "0.0.0.0:80"

    def __post_init__(self) -> None:
        for path in (self.cert, self.key):
            if not path.is_absolute() or any(c in str(path) for c in " \t\n;{}#'\"\\$"):
                raise ValueError(f"{str(path)!r}: give the absolute path of a file, plainly")


_NAME = re.compile(r"[A-Za-z0-9]([A-Za-z0-9.-]{0,251}[A-Za-z0-9])?")


def _check_address(addr: str) -> None:
    """host:port, nothing that could end an nginx directive early."""
    host, sep, port = addr.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"{addr!r}: expected HOST:PORT")
    if any(c in addr for c in " \t\n;{}#'\"\\$"):
        raise ValueError(f"{addr!r}: not a plain address")


PROXY = ("proxy_http_version 1.1;",
         "proxy_set_header Upgrade $http_upgrade;",
         "proxy_set_header Connection $connection_upgrade;",
         "proxy_set_header Host $http_host;",
         "proxy_set_header X-Forwarded-For $proxy_add_x_forwarded_for;",
         "proxy_set_header X-Forwarded-Proto $scheme;",
         "proxy_connect_timeout 2s;",
         "proxy_next_upstream error timeout;",
         f"proxy_read_timeout {DAY};",
         f"proxy_send_timeout {DAY};",
         "proxy_buffering off;",
         "proxy_request_buffering off;")


def _upstream(name: str, servers: Sequence[str], fail_timeout_s: int, balance: bool
              ) -> list[str]:
    """``balance``: spread over all; otherwise the first serves and the others stand by (the
    API keeps uploads on its own machine: an upload and the run naming it must meet)."""
    out = [f"upstream {name} {{"]
    if balance:
        out.append("    least_conn;")
    for i, s in enumerate(servers):
        spare = " backup" if i and not balance else ""
        out.append(f"    server {s} max_fails=1 fail_timeout={fail_timeout_s}s{spare};")
    return [*out, "}"]


def site_conf(site: Site) -> str:
    """The ``http``-level blocks: upgrade map, upstreams, the server."""
    lines = ["# CBF Lab behind one port; written by `python -m app.hosting.nginx_conf`.",
             "map $http_upgrade $connection_upgrade {",
             "    default upgrade;",
             "    ''      close;",
             "}",
             *_upstream("cbf_lab_ui", site.ui, site.fail_timeout_s, balance=True)]
    if site.api:
        lines += _upstream("cbf_lab_api", site.api, site.fail_timeout_s, balance=False)
    lines += ["server {", *_listen(site),
              f"    client_max_body_size {site.max_body_mb}m;",
              *("    " + d for d in PROXY),
              "    location / { proxy_pass http://cbf_lab_ui; }"]
    if site.api:
        lines.append(f"    location {API_LOCATION} {{ proxy_pass http://cbf_lab_api; }}")
    lines.append("}")
    if site.tls and site.tls.redirect_from:
        name = [f"    server_name {site.server_name};"] if site.server_name else []
        port = site.listen.rpartition(":")[2]
        target = "https://$host" + ("" if port == "443" else f":{port}") + "$request_uri"
        lines += ["server {", f"    listen {site.tls.redirect_from};", *name,
                  f"    return 301 {target};", "}"]
    return "\n".join(lines) + "\n"


def _listen(site: Site) -> list[str]:
    """The server block's address, name and (with TLS) certificate."""
    out = [f"    listen {site.listen}{' ssl' if site.tls else ''};"]
    if site.server_name:
        out.append(f"    server_name {site.server_name};")
    if site.tls:
        out += [f"    ssl_certificate {site.tls.cert};",
                f"    ssl_certificate_key {site.tls.key};",
                "    ssl_protocols TLSv1.2 TLSv1.3;",
                "    ssl_session_cache shared:cbf_lab_tls:1m;"]
    return out


def standalone_conf(site: Site, prefix: Path) -> str:
    """A whole configuration for ``nginx -p PREFIX -c PREFIX/nginx.conf``: every file it
    writes lies inside ``prefix``, so it runs as any user and leaves nothing elsewhere."""
    p = prefix.resolve()
    head = ["worker_processes 1;",
            f"pid {p}/nginx.pid;",
            f"error_log {p}/error.log warn;",
            "events { worker_connections 1024; }",  # two per tab: ~500 tabs
            "http {",
            "    access_log off;",
            f"    client_body_temp_path {p}/client_body;",
            f"    proxy_temp_path {p}/proxy;",
            f"    fastcgi_temp_path {p}/fastcgi;",
            f"    uwsgi_temp_path {p}/uwsgi;",
            f"    scgi_temp_path {p}/scgi;"]
    body = ["    " + line if line else line for line in site_conf(site).splitlines()]
    return "\n".join([*head, *body, "}"]) + "\n"


def address(host: str, port: int) -> str:
    """host:port as nginx writes it (an IPv6 address in brackets)."""
    return f"[{host}]:{port}" if ":" in host and not host.startswith("[") else f"{host}:{port}"


# -- the example in deploy/ ---------------------------------------------------------------------
EXAMPLE = Site(listen="0.0.0.0:80",
               ui=("10.0.0.11:8081", "10.0.0.11:8082", "10.0.0.12:8081", "10.0.0.12:8082"),
               api=("10.0.0.11:8000",))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m app.hosting.nginx_conf",
        description="Print the nginx configuration for CBF Lab workers on several machines "
                    "(see the README, 'Hosting a class').")
    ap.add_argument("--listen", default="", metavar="HOST:PORT",
                    help="public address (default 0.0.0.0:80, with TLS 0.0.0.0:443)")
    ap.add_argument("--ui", action="append", default=[], metavar="HOST:PORT",
                    help="a UI worker; repeat for each (cbf-lab serve --no-nginx on each machine)")
    ap.add_argument("--api", action="append", default=[], metavar="HOST:PORT",
                    help="the REST API of one machine (later ones are backups)")
    ap.add_argument("--standalone", type=Path, metavar="DIR",
                    help="a whole file for `nginx -p DIR -c DIR/nginx.conf` instead of the "
                         "blocks for /etc/nginx/conf.d/")
    ap.add_argument("--server-name", default="", metavar="NAME",
                    help="the class's host name, e.g. lab.example.org (needed beside a "
                         "distribution's default site)")
    ap.add_argument("--tls-cert", type=Path, metavar="FILE",
                    help="HTTPS: the certificate chain (with --tls-key); --listen then "
                         "defaults to 0.0.0.0:443 and plain HTTP on port 80 redirects to it")
    ap.add_argument("--tls-key", type=Path, metavar="FILE", help="HTTPS: the private key")
    ap.add_argument("--redirect-from", default="0.0.0.0:80", metavar="HOST:PORT",
                    help="with TLS: the plain-HTTP address that redirects ('' for none)")
    ap.add_argument("--example", action="store_true",
                    help="the example of deploy/cbf-lab.conf (two machines, two workers each)")
    args = ap.parse_args(argv)
    try:
        site = EXAMPLE if args.example else _site(args)
    except ValueError as err:
        print(f"nginx_conf: {err}", file=sys.stderr)
        return 2
    sys.stdout.write(standalone_conf(site, args.standalone) if args.standalone
                     else site_conf(site))
    return 0


def _site(args: argparse.Namespace) -> Site:
    if (args.tls_cert is None) != (args.tls_key is None):
        raise ValueError("--tls-cert and --tls-key go together")
    tls = None
    if args.tls_cert is not None:
        tls = Tls(args.tls_cert.expanduser().absolute(), args.tls_key.expanduser().absolute(),
                  args.redirect_from)
    listen = args.listen or ("0.0.0.0:443" if tls else "0.0.0.0:80")
    return Site(listen, tuple(args.ui), tuple(args.api), server_name=args.server_name,
                tls=tls)


if __name__ == "__main__":
    raise SystemExit(main())
