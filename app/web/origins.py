"""Which web pages may drive CBF Lab.

A browser attaches an ``Origin`` header to every websocket handshake and every cross-site POST:
the scheme, host and port of the page that made the request. While ``cbf-lab serve`` runs, any
site the user visits could otherwise open ``ws://127.0.0.1:8080`` and drive the app, or post
runs to the API (cross-site request forgery). So the UI's websocket and the API's state-changing
routes accept a request only when its ``Origin`` is one of the server's own addresses or a name
given with ``--allowed-origin`` (a proxy's or a hosted name). A request without ``Origin`` does
not come from a web page (curl, scripts, the tests' protocol clients) and is let through: the
policy guards the user's browser, not the port.

Served on all interfaces (``--host 0.0.0.0``), a page loaded by IP address (``http://10.0.0.5:
8080``) is accepted when its origin is exactly the address it talks to (the ``Host`` header):
an IP address cannot be re-pointed by DNS, so this cannot let in another site. A page loaded
under a host *name* must be listed with ``--allowed-origin``; matching names against ``Host``
would let a DNS-rebinding attack through.

The same attack reads pages instead of posting: a site whose name the attacker points at
127.0.0.1 is, to the browser, the same origin as the page it loaded. So every request's
``Host`` must name the server itself: a loopback name, the bound address, an IP address when
served on all interfaces, or the host of an ``--allowed-origin`` (as Jupyter does).

A refusal is logged once per refused value, with the option that lifts it, so a teacher whose
students sit at "Connecting…" finds the reason in the server log.
"""

from __future__ import annotations

import ipaddress
import logging
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from urllib.parse import urlsplit

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
WILDCARDS = ("", "0.0.0.0", "::", "[::]")
log = logging.getLogger("cbf_lab.origins")
_told: set[tuple[str, str]] = set()
_told_lock = threading.Lock()
MAX_TOLD = 100  # distinct refused values logged; later ones are not (no log flood)


def tell_refused(header: str, value: str) -> None:
    """Log a refused ``Origin`` or ``Host`` once per value, briefly, with the remedy."""
    value = value[:80]
    with _told_lock:
        if (header, value) in _told or len(_told) >= MAX_TOLD:
            return
        _told.add((header, value))
    shown = value or "(none)"
    log.warning("refused a request whose %s is %r; if that is this server's public address, "
                "start it with --allowed-origin %s", header, shown,
                shown if header == "Origin" else f"http://{shown}")


class OriginError(ValueError):
    """An ``--allowed-origin`` value that is not scheme://host[:port]."""


def normalize(origin: str) -> str:
    """``Scheme://host[:port]`` in lower case, default ports dropped; raises OriginError."""
    parts = urlsplit(origin.strip())
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise OriginError(f"{origin!r}: an origin is http(s)://host[:port]")
    if parts.path not in ("", "/") or parts.query or parts.fragment or parts.username:
        raise OriginError(f"{origin!r}: an origin has no path, query or user")
    host = parts.hostname.lower()
    host = f"[{host}]" if ":" in host else host
    try:
        port = parts.port
    except ValueError:
        raise OriginError(f"{origin!r}: bad port") from None
    default = {"http": 80, "https": 443}[parts.scheme]
    return f"{parts.scheme}://{host}" + (f":{port}" if port and port != default else "")


@dataclass(frozen=True)
class OriginPolicy:
    allowed: frozenset[str]
    network: bool = False  # served on all interfaces: same-address pages by IP are accepted

    @classmethod
    def for_ports(cls, host: str, ports: Iterable[int], extra: Iterable[str] = ()
                  ) -> OriginPolicy:
        """The server's own origins on ``ports`` (loopback names always; the bind address
        too when it is a specific one), plus ``extra`` origins (validated)."""
        names = set(LOOPBACK_NAMES)
        if host not in WILDCARDS:
            names.add(f"[{host}]" if ":" in host and not host.startswith("[") else host)
        own = {normalize(f"http://{n}:{p}") for n in names for p in ports if p}
        return cls(frozenset(own | {normalize(o) for o in extra}), network=host in WILDCARDS)

    def allows(self, origin: str | None, host: str | None = None) -> bool:
        """``origin``: the request's Origin header; ``host``: its Host header."""
        if origin is None:
            return True
        try:
            origin = normalize(origin)
        except OriginError:
            return False  # "null" (sandboxed frames, file://) and anything malformed
        if origin in self.allowed:
            return True
        return self.network and host is not None and _same_ip_address(origin, host)

    def allows_host(self, host: str | None) -> bool:
        """Whether a request's ``Host`` header names this server (see the module docstring);
        a request without one is not a browser's and passes."""
        if host is None:
            return True
        try:
            name = (urlsplit(f"http://{host.strip()}").hostname or "").lower()
        except ValueError:
            return False
        if not name:
            return False
        if name in ("127.0.0.1", "localhost", "::1"):
            return True
        if any(urlsplit(o).hostname == name for o in self.allowed):
            return True
        if self.network:
            try:
                ipaddress.ip_address(name)
                return True
            except ValueError:
                return False
        return False

    def with_ports(self, host: str, ports: Iterable[int]) -> OriginPolicy:
        more = OriginPolicy.for_ports(host, ports)
        return OriginPolicy(self.allowed | more.allowed, self.network or more.network)


def _same_ip_address(origin: str, host: str) -> bool:
    try:
        page = urlsplit(origin)
        target = urlsplit(normalize(f"{page.scheme}://{host.strip()}"))
        ipaddress.ip_address((page.hostname or "").strip("[]"))
    except (OriginError, ValueError):
        return False
    return page.netloc == target.netloc
