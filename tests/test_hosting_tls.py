"""HTTPS in front of a class with a password: the configuration ``python -m
app.hosting.nginx_conf --tls-cert --tls-key --server-name`` writes, served by a real nginx on
loopback with a self-signed certificate, two UI workers and the API behind it, all asking for
the class password. A page, the API and a tab's websocket (wss) go through it once logged in;
plain HTTP redirects."""

from __future__ import annotations

import shutil
import ssl
import subprocess
from pathlib import Path

import httpx
import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from app.api import start_api
from app.hosting import nginx_conf, procs, proxy
from app.ui.server import build_server, stop_server
from app.web.class_password import LOGIN_PATH, ClassPassword
from app.web.origins import OriginPolicy
from tests.needs import missing
from tests.waiting import wait_until

NAME = "localhost"
SECRET = "a class password"


def _self_signed(tmp: Path) -> tuple[Path, Path]:
    if shutil.which("openssl") is None:
        missing("openssl is not installed")
    cert, key = tmp / "cert.pem", tmp / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2",
                    "-subj", f"/CN={NAME}", "-addext", f"subjectAltName=DNS:{NAME}",
                    "-keyout", str(key), "-out", str(cert)], check=True,
                   capture_output=True, timeout=60)
    return cert, key


@pytest.fixture(scope="module")
def https_class(tmp_path_factory):
    """nginx with TLS on a free loopback port, one UI server and the API behind it."""
    if proxy.find_nginx() is None:
        missing("nginx is not installed (apt-get install nginx)")
    tmp = tmp_path_factory.mktemp("tls")
    cert, key = _self_signed(tmp)
    public, plain = procs.free_port(), procs.free_port()
    origin = f"https://{NAME}:{public}"
    policy = OriginPolicy.for_ports("127.0.0.1", [], [origin])
    password = ClassPassword.of(SECRET)
    api = start_api("127.0.0.1", 0, origins=policy, password=password)
    uis = [build_server("127.0.0.1", 0, origins=policy, api_url=origin, password=password,
                        login_url=LOGIN_PATH) for _ in range(2)]  # two workers
    site = nginx_conf.Site(f"127.0.0.1:{public}",
                           tuple(f"127.0.0.1:{ui.get_port()}" for ui in uis),
                           (f"127.0.0.1:{api.port}",), server_name=NAME,
                           tls=nginx_conf.Tls(cert, key, f"127.0.0.1:{plain}"))
    nginx = proxy.Nginx(site)
    nginx.start()
    tls = ssl.create_default_context(cafile=str(cert))
    try:
        wait_until(lambda: _answers(public, tls), 30, "nginx to answer over TLS")
        yield public, plain, tls, origin
    finally:
        nginx.stop()
        nginx.remove()
        for ui in uis:
            stop_server(ui)
        api.stop()


def _answers(port: int, tls: ssl.SSLContext) -> bool:
    try:
        return httpx.get(f"https://{NAME}:{port}/api/health", verify=tls, timeout=2).is_success
    except httpx.HTTPError:
        return False


def _login(public: int, tls: ssl.SSLContext, origin: str) -> str:
    """The class form's post, as a browser sends it: the cookie it sets."""
    r = httpx.post(f"https://{NAME}:{public}{LOGIN_PATH}", verify=tls, timeout=10,
                   data={"password": SECRET, "next": f"{origin}/?lesson=disk-2d"},
                   headers={"Origin": origin})
    assert r.status_code == 303 and r.headers["location"] == f"{origin}/?lesson=disk-2d"
    cookie = r.headers["set-cookie"]
    assert "Secure" in cookie and "HttpOnly" in cookie  # nginx said the browser used HTTPS
    return cookie.split(";")[0]


def test_the_page_and_the_api_are_served_over_https_behind_the_password(https_class):
    public, _, tls, origin = https_class
    form = httpx.get(f"https://{NAME}:{public}/", verify=tls, timeout=10)
    assert form.status_code == 200 and f'action="{LOGIN_PATH}"' in form.text
    assert httpx.get(f"https://{NAME}:{public}/api/lessons", verify=tls,
                     timeout=10).status_code == 401
    cookie = _login(public, tls, origin)
    for _ in range(4):  # both workers (nginx spreads new connections) let the cookie in
        page = httpx.get(f"https://{NAME}:{public}/", verify=tls, timeout=10,
                         headers={"Cookie": cookie})
        assert page.status_code == 200 and "cbf-lab/app.js" in page.text
    lessons = httpx.get(f"https://{NAME}:{public}/api/lessons", verify=tls, timeout=10,
                        headers={"Authorization": f"Bearer {SECRET}"})
    assert lessons.status_code == 200 and lessons.json()


def test_a_tab_opens_its_websocket_over_wss_with_the_class_cookie(https_class):
    public, _, tls, origin = https_class
    proto = [f"viser-v{viser.__version__}"]
    with pytest.raises(InvalidStatus) as refused:
        connect(f"wss://{NAME}:{public}/", ssl=tls, origin=origin, open_timeout=10,
                subprotocols=proto)
    assert refused.value.response.status_code == 401
    cookie = _login(public, tls, origin)
    with connect(f"wss://{NAME}:{public}/", ssl=tls, origin=origin, open_timeout=10,
                 subprotocols=proto, additional_headers={"Cookie": cookie}) as ws:
        assert ws.subprotocol == proto[0]
        assert ws.recv(timeout=10)  # the server's first messages come through nginx


def test_plain_http_redirects_to_https(https_class):
    public, plain, _, _ = https_class
    r = httpx.get(f"http://{NAME}:{plain}/?lesson=disk-2d", timeout=10)
    assert r.status_code == 301
    assert r.headers["location"] == f"https://{NAME}:{public}/?lesson=disk-2d"


def test_the_configuration_refuses_what_would_break_nginx():
    with pytest.raises(ValueError, match="not a host name"):
        nginx_conf.Site("127.0.0.1:443", ("127.0.0.1:1",), server_name="lab; evil")
    with pytest.raises(ValueError, match="absolute path"):
        nginx_conf.Tls(Path("cert.pem"), Path("/k.pem"))
    with pytest.raises(ValueError, match="absolute path"):
        nginx_conf.Tls(Path("/etc/ssl/a b.pem"), Path("/k.pem"))
    assert nginx_conf.main(["--ui", "127.0.0.1:1", "--tls-cert", "/c.pem"]) == 2


def test_the_command_writes_https_with_a_redirect_and_a_name(capsys):
    assert nginx_conf.main(["--ui", "10.0.0.11:8081", "--server-name", "lab.example.org",
                            "--tls-cert", "/etc/letsencrypt/live/lab/fullchain.pem",
                            "--tls-key", "/etc/letsencrypt/live/lab/privkey.pem"]) == 0
    conf = capsys.readouterr().out
    assert "listen 0.0.0.0:443 ssl;" in conf and "server_name lab.example.org;" in conf
    assert "ssl_certificate /etc/letsencrypt/live/lab/fullchain.pem;" in conf
    assert "listen 0.0.0.0:80;" in conf and "return 301 https://$host$request_uri;" in conf


def test_the_shipped_service_unit_starts_a_valid_class():
    """deploy/cbf-lab.service runs the installed command with options the command accepts,
    on loopback only, for the nginx site the README's steps write."""
    import configparser
    import shlex

    from app.cli import _parser

    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.read(Path(__file__).resolve().parents[1] / "deploy" / "cbf-lab.service")
    argv = shlex.split(unit["Service"]["ExecStart"])
    assert argv[0] == "/opt/cbf-lab/.venv/bin/cbf-lab"
    args = _parser().parse_args(argv[1:])
    assert args.command == "serve" and args.workers == 2 and args.no_nginx
    assert args.host == "127.0.0.1" and args.allowed_origin == ["https://lab.example.org"]
    assert unit["Service"]["User"] != "root"
