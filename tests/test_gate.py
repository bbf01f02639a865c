"""The gate in front of viser's server: foreign pages are refused before any session exists,
the page carries CBF Lab's script, and nothing but a fixed table of files is served.

These tests fail if viser changes how it starts its server (the gate then no longer runs):
viser is pinned in pyproject.toml for that reason.
"""

from __future__ import annotations

import asyncio

import httpx
import pytest
import viser
import websockets

from app.web import gate
from app.web.origins import OriginPolicy, normalize
from bench.viser_client import SUBPROTOCOL, ViserTab


@pytest.fixture
def served():
    """A bare viser server behind a gate that allows its own loopback origins."""
    g = gate.Gate(OriginPolicy(frozenset()))
    with gate.installed(g):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    port = server.get_port()
    g.policy = OriginPolicy.for_ports("127.0.0.1", [port])
    connected: list[int] = []
    server.on_client_connect(lambda c: connected.append(c.client_id))
    yield server, g, port, connected
    server.stop()


def test_viser_is_pinned_to_the_version_the_gate_was_written_for():
    assert viser.__version__ == "1.1.1"


def test_a_foreign_origin_is_refused_before_a_session_exists(served):
    server, g, port, connected = served

    async def attempt(origin: str | None) -> int:
        headers = {"Origin": origin} if origin else None
        try:
            async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],
                                          additional_headers=headers):
                return 101
        except websockets.exceptions.InvalidStatus as err:
            return err.response.status_code

    for origin in ("http://evil.example", "null", f"http://127.0.0.1:{port + 1}",
                   f"http://127.0.0.1:{port}.evil.example", "file://"):
        assert asyncio.run(attempt(origin)) == 403, origin
    assert g.refused == 5 and connected == []
    for origin in (f"http://127.0.0.1:{port}", f"http://localhost:{port}", None):
        assert asyncio.run(attempt(origin)) == 101


def test_an_allowed_tab_gets_a_session(served):
    server, g, port, connected = served

    async def visit() -> None:
        tab = ViserTab(f"ws://127.0.0.1:{port}", origin=f"http://localhost:{port}")
        await tab.open()
        for _ in range(100):
            if connected:
                break
            await asyncio.sleep(0.05)
        await tab.close()

    asyncio.run(visit())
    assert len(connected) == 1


def test_the_page_links_cbf_labs_script_and_only_known_files_are_served(served):
    _, _, port, _ = served
    base = f"http://127.0.0.1:{port}"
    page = httpx.get(base + "/", timeout=10)
    assert page.status_code == 200 and gate.HEAD_LINKS in page.text
    assert page.headers["content-security-policy"] == "frame-ancestors 'self'"
    assert httpx.get(base + "/index.html?lesson=disk-2d", timeout=10).text == page.text
    js = httpx.get(base + "/cbf-lab/app.js", timeout=10)
    assert js.status_code == 200 and "cbf-bridge" in js.text
    assert httpx.get(base + "/cbf-lab/app.css", timeout=10).status_code == 200
    assert httpx.get(base + "/cbf-lab/health", timeout=10).text == "ok\n"
    for bad in ("/cbf-lab/../../../etc/passwd", "/cbf-lab/%2e%2e/gate.py", "/cbf-lab/gate.py",
                "/cbf-lab/", "/../../etc/passwd"):
        r = httpx.get(base + bad, timeout=10)
        assert r.status_code == 404 and "root:" not in r.text, bad


def test_origins_normalize_and_reject_what_is_not_an_origin():
    assert normalize("HTTP://LocalHost:80/") == "http://localhost"
    assert normalize("https://lab.example.org:8443") == "https://lab.example.org:8443"
    for bad in ("ftp://x", "http://", "http://a/b", "http://u@a", "null", "lab.example.org"):
        with pytest.raises(ValueError):
            normalize(bad)
    policy = OriginPolicy.for_ports("0.0.0.0", [8080])
    assert policy.allows("http://10.1.2.3:8080", "10.1.2.3:8080")  # a page loaded by address
    assert not policy.allows("http://evil.example:8080", "evil.example:8080")  # DNS rebinding
    assert not OriginPolicy.for_ports("127.0.0.1", [8080]).allows("http://10.1.2.3:8080",
                                                                 "10.1.2.3:8080")


def _raw(port: int, lines: list[str]) -> int:
    """The status of a request written byte by byte (repeated headers as a client sent them)."""
    import socket

    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        head = sock.recv(200).decode("latin-1")
    return int(head.split()[1])


def test_repeated_headers_and_overlong_segments_are_client_errors(served):
    """They raised inside the gate or viser (a 500 and a traceback per request)."""
    _server, _g, port, _ = served
    host = f"Host: 127.0.0.1:{port}"
    ws = ["Upgrade: websocket", "Connection: Upgrade", "Sec-WebSocket-Version: 13",
          "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ=="]
    for repeated in (["Origin: http://a", "Origin: http://b"], ["Upgrade: websocket"],
                     ["Accept-Encoding: gzip", "Accept-Encoding: br"]):
        status = _raw(port, ["GET / HTTP/1.1", host, *ws, *repeated])
        assert status == 400, repeated
    assert _raw(port, ["GET / HTTP/1.1", host, "Accept-Encoding: gzip",
                       "Accept-Encoding: br"]) == 400
    assert _raw(port, [f"GET /{'a' * 300}/x.js HTTP/1.1", host]) == 404
    assert _raw(port, [f"GET /{'a' * 300} HTTP/1.1", host]) == 404
    assert _raw(port, ["GET / HTTP/1.1", host]) == 200


def test_a_host_that_is_not_this_server_is_refused(served):
    """DNS rebinding: another site's name resolving to 127.0.0.1 reads nothing."""
    _server, g, port, _ = served
    assert _raw(port, ["GET / HTTP/1.1", f"Host: rebind.evil.example:{port}"]) == 403
    assert _raw(port, ["GET /cbf-lab/health HTTP/1.1", "Host: rebind.evil.example"]) == 403
    for ok in (f"127.0.0.1:{port}", f"localhost:{port}", "[::1]"):
        assert _raw(port, ["GET /cbf-lab/health HTTP/1.1", f"Host: {ok}"]) == 200, ok
    g.policy = OriginPolicy.for_ports("0.0.0.0", [port], ["https://lab.example.org"])
    assert _raw(port, ["GET / HTTP/1.1", "Host: lab.example.org"]) == 200
    assert _raw(port, ["GET / HTTP/1.1", f"Host: 10.1.2.3:{port}"]) == 200  # an IP: no DNS
    assert _raw(port, ["GET / HTTP/1.1", "Host: lab.evil.example"]) == 403
