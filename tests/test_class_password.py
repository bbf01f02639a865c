"""The class password: without one nothing changes; with one no page, websocket or API call
passes without it, it is compared in constant time, a wrong try waits, and it never shows up
in a log, an address or an answer."""

from __future__ import annotations

import logging
import time

import pytest
from fastapi.testclient import TestClient

from app.api import create_app
from app.web import class_password as cp
from app.web.origins import OriginPolicy

SECRET = "correct horse battery staple"
UI = "http://127.0.0.1:8080"


@pytest.fixture(scope="module")
def api() -> TestClient:
    policy = OriginPolicy.for_ports("127.0.0.1", [8080, 8000])
    return TestClient(create_app(origins=policy, password=cp.ClassPassword.of(SECRET)),
                      base_url="http://127.0.0.1:8000", follow_redirects=False)


def test_without_a_password_nothing_changes():
    client = TestClient(create_app())
    assert client.get("/api/lessons").status_code == 200
    assert client.post(cp.LOGIN_PATH, data={"password": "x"}).status_code in (404, 405)


def test_every_route_but_health_asks_for_it(api):
    for path in ("/api/lessons", "/docs", "/openapi.json", "/api/recordings"):
        r = api.get(path)
        assert r.status_code == 401 and r.headers["www-authenticate"].startswith("Bearer"), path
    assert api.get("/api/health").status_code == 200
    assert api.get("/api/lessons", headers={"Authorization": f"Bearer {SECRET}"}).is_success
    assert api.get("/api/lessons", headers={"Authorization": "Bearer guess"}).status_code == 401


def test_the_login_form_sets_an_http_only_cookie_and_returns_to_the_page(api):
    r = api.post(cp.LOGIN_PATH, data={"password": SECRET, "next": f"{UI}/?lesson=disk-2d"},
                 headers={"Origin": UI})
    assert r.status_code == 303 and r.headers["location"] == f"{UI}/?lesson=disk-2d"
    cookie = r.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie and "Secure" not in cookie
    assert SECRET not in cookie
    token = cookie.split(";")[0].split("=", 1)[1]
    fresh = TestClient(api.app, base_url="http://127.0.0.1:8000")
    fresh.cookies.set(cp.COOKIE, token)
    assert fresh.get("/api/lessons").is_success
    fresh.cookies.set(cp.COOKIE, token[:-1] + ("1" if token[-1] == "0" else "0"))
    assert fresh.get("/api/lessons").status_code == 401


def test_behind_https_the_cookie_is_secure(api):
    r = api.post(cp.LOGIN_PATH, data={"password": SECRET, "next": "/"},
                 headers={"X-Forwarded-Proto": "https"})
    assert r.status_code == 303 and "Secure" in r.headers["set-cookie"]


def test_a_wrong_try_waits_and_shows_the_form_again(api, caplog):
    caplog.set_level(logging.DEBUG)
    t0 = time.monotonic()
    r = api.post(cp.LOGIN_PATH, data={"password": "hunter2", "next": f"{UI}/"})
    assert time.monotonic() - t0 >= cp.WRONG_TRY_DELAY_S
    assert r.status_code == 401 and "not the class password" in r.text
    assert "set-cookie" not in r.headers and "hunter2" not in r.text
    api.post(cp.LOGIN_PATH, data={"password": SECRET, "next": "/"})
    assert "hunter2" not in caplog.text and SECRET not in caplog.text


@pytest.mark.parametrize("target", ["https://evil.example/steal", "//evil.example/x",
                                    "javascript:alert(1)", "http://127.0.0.1:9999/"])
def test_the_login_sends_nobody_to_another_site(api, target):
    r = api.post(cp.LOGIN_PATH, data={"password": SECRET, "next": target})
    assert r.status_code == 303 and r.headers["location"] == "/"


def test_a_login_body_larger_than_a_form_is_refused(api):
    r = api.post(cp.LOGIN_PATH, content=b"password=" + b"x" * 10_000,
                 headers={"content-type": "application/x-www-form-urlencoded"})
    assert r.status_code == 413


def test_the_password_comes_from_a_file_or_the_environment(tmp_path):
    f = tmp_path / "pw"
    f.write_text(SECRET + "\n")
    assert cp.from_sources(f, {}).accepts(SECRET)
    assert cp.from_sources(None, {cp.ENV: SECRET}).accepts(SECRET)
    assert cp.from_sources(None, {}) is None
    f.write_text("\n")
    with pytest.raises(cp.PasswordError, match="empty"):
        cp.from_sources(f, {})
    with pytest.raises(cp.PasswordError, match="cannot be read") as err:
        cp.from_sources(tmp_path / "missing", {})
    assert SECRET not in str(err.value)


# -- the UI's gate --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def locked_ui():
    from app.ui.server import build_server, stop_server

    server = build_server("127.0.0.1", 0, password=cp.ClassPassword.of(SECRET),
                          login_url="/api/login")
    try:
        yield server.get_port()
    finally:
        stop_server(server)


def _token() -> str:
    return cp.ClassPassword.of(SECRET).token


def test_a_page_without_the_cookie_is_the_login_form(locked_ui):
    import httpx

    page = httpx.get(f"http://127.0.0.1:{locked_ui}/?lesson=disk-2d", timeout=10)
    assert page.status_code == 200 and 'action="/api/login"' in page.text
    assert 'type="password"' in page.text and "cbf-lab/app.js" not in page.text
    assert page.headers["cache-control"] == "no-store"
    unlocked = httpx.get(f"http://127.0.0.1:{locked_ui}/", cookies={cp.COOKIE: _token()},
                         timeout=10)
    assert "cbf-lab/app.js" in unlocked.text
    assert httpx.get(f"http://127.0.0.1:{locked_ui}/cbf-lab/app.js", timeout=10
                     ).status_code == 401
    assert httpx.get(f"http://127.0.0.1:{locked_ui}/cbf-lab/health", timeout=10).is_success


def test_a_websocket_without_the_cookie_is_refused(locked_ui):
    import viser
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    url, proto = f"ws://127.0.0.1:{locked_ui}/", [f"viser-v{viser.__version__}"]
    with pytest.raises(InvalidStatus) as refused:
        connect(url, subprotocols=proto, open_timeout=10)
    assert refused.value.response.status_code == 401
    with pytest.raises(InvalidStatus):
        connect(url, subprotocols=proto, open_timeout=10,
                additional_headers={"Cookie": f"{cp.COOKIE}={_token()[::-1]}"})
    with connect(url, subprotocols=proto, open_timeout=10,
                 additional_headers={"Cookie": f"{cp.COOKIE}={_token()}"}) as ws:
        assert ws.recv(timeout=10)


def test_serve_options_come_from_the_environment_too(monkeypatch, capsys):
    from app.cli import _parser

    monkeypatch.setenv("CBF_LAB_PORT", "9001")
    monkeypatch.setenv("CBF_LAB_ALLOWED_ORIGIN", "https://a.example, https://b.example")
    monkeypatch.setenv("CBF_LAB_NO_NGINX", "1")
    monkeypatch.setenv("CBF_LAB_PASSWORD_FILE", "/etc/cbf-lab/password")
    args = _parser().parse_args(["serve", "--allowed-origin", "https://c.example"])
    assert args.port == 9001 and args.no_nginx
    assert args.allowed_origin == ["https://a.example", "https://b.example", "https://c.example"]
    assert str(args.password_file) == "/etc/cbf-lab/password"
    assert _parser().parse_args(["serve", "--port", "9002"]).port == 9002  # the option wins
    monkeypatch.setenv("CBF_LAB_PORT", "eighty")
    with pytest.raises(SystemExit):
        _parser().parse_args(["serve"])
    assert "'eighty' is not a port number" in capsys.readouterr().err


def test_serve_help_lists_every_variable():
    import subprocess
    import sys

    from app.serve_cli import ENVIRONMENT

    out = subprocess.run([sys.executable, "-m", "app", "serve", "--help"], capture_output=True,
                         text=True, timeout=60).stdout
    for name in (*ENVIRONMENT.values(), cp.ENV):
        assert name in out, name


def test_a_class_worker_gets_the_token_never_the_password(monkeypatch):
    from app.hosting.children import ClassConfig, Launcher

    monkeypatch.setenv(cp.ENV, SECRET)
    token = cp.ClassPassword.of(SECRET).token
    launcher = Launcher(ClassConfig(password_token=token), dict(__import__("os").environ))
    seen = {}

    def fake_popen(argv, env, **_kw):
        seen.update(argv=argv, env=env)

    monkeypatch.setattr("subprocess.Popen", fake_popen)
    launcher.popen(["true"])
    assert seen["env"][cp.TOKEN_ENV] == token and cp.ENV not in seen["env"]
    assert SECRET not in " ".join(seen["argv"]) + " ".join(seen["env"].values())
    assert cp.from_supervisor(seen["env"]).accepts(SECRET)
