"""``cbf-lab serve --workers N``: workers behind nginx on one port, on loopback only.

Headless protocol tabs (``bench.classroom.Pupil``, each its own websocket and session) land on
both workers; a worker killed with SIGKILL comes back and its tabs run again on a live one
while the others run on; only pages of the public address may drive the workers; the API is
on the same port; stopping (Ctrl-C, SIGTERM, or the supervisor killed outright) leaves no
process and no port. Needs Debian's nginx: skipped with a reason when it is missing, except
under ``CI=true``, where that is a failure.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
import websockets

from app.hosting import nginx_conf, procs, proxy
from app.hosting.supervisor import Child, ClassConfig, Supervisor
from app.ui.widgets.shell import PAUSE, PLAY
from bench.classroom import Pupil, labels_for, ui_workers
from bench.viser_client import SUBPROTOCOL
from lessons.phase_plane import PhasePlane
from tests.needs import missing
from tests.waiting import wait_until

ROOT = Path(__file__).resolve().parents[1]
RUN_S = 60.0  # long enough that no tab's run ends during a test


def need_nginx() -> str:
    return proxy.find_nginx() or missing("nginx not installed (as root: apt-get install -y "
                                         "nginx)")


@dataclass
class Running:
    """A class being served: the supervisor, its public port and its log."""

    proc: subprocess.Popen
    port: int
    log: Path

    def __post_init__(self) -> None:
        self.url = f"ws://127.0.0.1:{self.port}"
        self.origin = f"http://127.0.0.1:{self.port}"

    def workers(self) -> dict[int, int]:
        return ui_workers(self.proc.pid)

    def placement(self) -> dict[int, int]:
        """Open tabs per worker port."""
        return {port: procs.established(pid, port) for pid, port in self.workers().items()}


def _env(**extra: str) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), **extra}


@contextlib.contextmanager
def running_class(tmp: Path, *args: str, env: dict[str, str] | None = None
                  ) -> Iterator[Running]:
    need_nginx()
    port = procs.free_port()
    log = tmp / f"class-{port}.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--workers", "2",
                                 "--port", str(port), *args], env=env or _env(),
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not procs.answers("127.0.0.1", port, timeout=1.0):
            assert proc.poll() is None, log.read_text()[-3000:]
            assert time.monotonic() < deadline, "the class did not start"
            time.sleep(0.2)
        yield Running(proc, port, log)
    finally:
        tree = procs.descendants(proc.pid)
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(30)
        procs.kill_all([proc.pid, *tree])
        proc.wait(10)


@pytest.fixture(scope="module")
def a_class(tmp_path_factory):
    with running_class(tmp_path_factory.mktemp("class")) as c:
        yield c


def pupil(c: Running, values: dict | None = None) -> Pupil:
    values = {"duration": RUN_S} if values is None else values
    return Pupil(c.url, c.origin, PhasePlane.id, PhasePlane.title, values,
                 float(values.get("duration", PhasePlane().p["duration"])),
                 labels_for(PhasePlane, list(values)))


async def until(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        await asyncio.sleep(0.05)


def running_since(p: Pupil, t: float) -> bool:
    """The tab's clock advanced while running after wall time ``t``."""
    after = [s for s in p.samples if s.wall > t and s.state == "running"]
    return len(after) >= 2 and after[-1].t > after[0].t


def test_tabs_spread_over_both_workers_and_outlive_a_killed_one(a_class):
    c = a_class

    async def scenario() -> None:
        pupils = [pupil(c) for _ in range(6)]
        stop = asyncio.Event()
        tasks = []
        for p in pupils:
            tasks.append(asyncio.create_task(p.run(stop)))
            await asyncio.sleep(0.1)
        try:
            await until(lambda: all(0 in p.started for p in pupils), 90, "every tab to run")
            await asyncio.sleep(0.5)
            link = pupils[0].tab.html("REST API") or ""
            assert f"http://127.0.0.1:{c.port}/docs" in link  # the API on the public port
            placement = c.placement()
            assert len(placement) == 2 and sum(placement.values()) >= 6, placement
            assert min(placement.values()) >= 2, placement  # least_conn spreads them

            # each tab is its own session: one paused, the others run on
            mine = pupils[0].tab
            button = mine.find(PAUSE) or mine.find(PLAY)
            await mine.send({"type": "GuiUpdateMessage", "uuid": button.uuid,
                             "updates": {"value": True}})
            await until(lambda: pupils[0].samples[-1].state == "paused", 10, "the pause")
            t_pause = time.monotonic()
            await asyncio.sleep(1.0)
            assert all(running_since(p, t_pause) for p in pupils[1:])
            assert pupils[0].samples[-1].state == "paused"

            # SIGKILL the busier worker: it answers again soon, its tabs reconnect and run
            # on, the other worker's tabs never notice
            victim_port = max(placement, key=placement.get)
            victim_tabs = placement[victim_port]
            victim = next(pid for pid, port in c.workers().items() if port == victim_port)
            t_kill = time.monotonic()
            os.kill(victim, signal.SIGKILL)
            await until(lambda: procs.answers("127.0.0.1", victim_port, timeout=0.5), 5.0,
                        "the worker to answer again (target: within 5 s)")
            await until(lambda: sum(len(p.connected) > 1 for p in pupils) >= victim_tabs, 30,
                        "the dropped tabs to reconnect")
            moved = [p for p in pupils if len(p.connected) > 1]
            assert len(moved) == victim_tabs
            await until(lambda: all(len(p.connected) - 1 in p.started for p in moved), 60,
                        "the reconnected tabs to run again")
            stayed = [p for p in pupils if p not in moved and p is not pupils[0]]
            assert stayed and all(running_since(p, t_kill) for p in stayed)
            assert sum(c.placement().values()) >= 6  # every tab is served again
        finally:
            stop.set()
            await asyncio.gather(*tasks, return_exceptions=True)

    asyncio.run(scenario())


def _zombies_under(pid: int) -> list[int]:
    return [p for p in procs.descendants(pid)
            if procs.parent_of(p) == pid and not procs.alive(p) and procs._stat(p)]


def test_a_killed_worker_leaves_no_zombies(a_class):
    """Its job processes, orphaned, were adopted by the supervisor and never collected: two
    zombies per killed worker, for as long as the class ran."""
    c = a_class
    port, victim = next((port, pid) for pid, port in c.workers().items())
    os.kill(victim, signal.SIGKILL)
    wait_until(lambda: procs.answers("127.0.0.1", port, timeout=0.5), 30,
               "the worker to answer again")
    # the orphans exit within a second of their parent; the supervisor collects them at its
    # next probe round (every 5 s)
    wait_until(lambda: not _zombies_under(c.proc.pid), 20, "no zombies under the supervisor")


@pytest.mark.browser
def test_a_page_whose_worker_dies_comes_back_on_a_live_one(a_class):
    """The real viser client in Chromium: its worker killed, it reconnects to the same URL,
    nginx hands it to a live worker, and the page shows the lesson it showed and runs."""
    from tests.test_browser import CHROMIUM_ARGS, _chromium

    exe = _chromium()
    sync_api = pytest.importorskip("playwright.sync_api")
    c = a_class
    clock = "() => document.querySelector('.cbf-t')?.textContent ?? ''"
    title = "() => document.querySelector('h3.cbf-title')?.textContent ?? ''"

    def sim_time(page) -> float:
        text = page.evaluate(clock)
        return float(text.split()[2]) if text.startswith("t = ") else -1.0

    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(f"{c.origin}/?lesson=disk-2d")
            wait_until(lambda: sim_time(page) > 0.2, 60, "the page to run")
            shown = page.evaluate(title)
            busy = [(pid, port) for pid, port in c.workers().items()
                    if procs.established(pid, port) > 0]
            assert len(busy) == 1, busy  # the page's one websocket
            os.kill(busy[0][0], signal.SIGKILL)
            wait_until(lambda: sim_time(page) < 0.2, 30, "the page to reconnect")
            wait_until(lambda: sim_time(page) > 0.5, 60, "the page to run again")
            assert shown and page.evaluate(title) == shown
        finally:
            browser.close()


async def _handshake(url: str, origin: str | None) -> int:
    headers = {"Origin": origin} if origin else None
    try:
        async with websockets.connect(url, subprotocols=[SUBPROTOCOL],
                                      additional_headers=headers):
            return 101
    except websockets.exceptions.InvalidStatus as err:
        return err.response.status_code


def test_only_pages_of_the_public_address_drive_the_workers(a_class):
    c = a_class
    for origin in (c.origin, f"http://localhost:{c.port}", None):
        assert asyncio.run(_handshake(c.url, origin)) == 101, origin
    private = next(iter(c.workers().values()))
    for origin in ("http://evil.example", f"http://127.0.0.1:{c.port + 1}", "null"):
        assert asyncio.run(_handshake(c.url, origin)) == 403, origin
    # a worker's own port is not a way around it: a page there is not the public one
    assert asyncio.run(_handshake(f"ws://127.0.0.1:{private}", "http://evil.example")) == 403


def test_the_api_and_its_docs_share_the_public_port(a_class):
    c = a_class
    base = f"http://127.0.0.1:{c.port}"
    assert httpx.get(f"{base}/api/health", timeout=10).json()["status"] == "ok"
    assert httpx.get(f"{base}/docs", timeout=10).status_code == 200
    assert "/api/lessons" in httpx.get(f"{base}/openapi.json", timeout=10).text
    body = {"params": {"duration": 0.05}}
    ok = httpx.post(f"{base}/api/lessons/phase-plane/runs", json=body, timeout=60,
                    headers={"Origin": base})
    assert ok.status_code == 200 and ok.json()["columns"][0] == "t"
    foreign = httpx.post(f"{base}/api/lessons/phase-plane/runs", json=body, timeout=60,
                         headers={"Origin": "http://evil.example"})
    assert foreign.status_code == 403
    page = httpx.get(f"{base}/", timeout=10)
    assert page.status_code == 200 and "/cbf-lab/app.js" in page.text


def _processes_and_ports(c: Running) -> tuple[list[int], set[int]]:
    tree = [c.proc.pid, *procs.descendants(c.proc.pid)]
    return tree, procs.listening_ports(tree)


def _assert_nothing_left(tree: list[int], ports: set[int], public: int) -> None:
    left = procs.wait_gone(tree, 15)
    assert left == [], [_described(p) for p in left]
    assert not [p for p in ports if _listening(p)], ports
    procs.check_bindable("127.0.0.1", public)  # raises if anything still holds it


def _described(pid: int) -> str:
    """A process as a failure message names it: pid, state, command line."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return f"{pid} (gone)"
    return f"{pid} {state} {cmd.strip()[:200]}"


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.mark.parametrize("how", ["SIGINT", "SIGKILL"])
def test_stopping_leaves_no_process_and_no_port(tmp_path, how):
    """Ctrl-C stops everything in order; a supervisor killed outright takes its children
    (nginx, which holds the public port, included) with it."""
    with running_class(tmp_path) as c:
        tree, ports = _processes_and_ports(c)
        assert c.port in ports and len(c.workers()) == 2
        nginx_dir = _nginx_prefix(tree)
        assert (nginx_dir / "nginx.pid").exists()
        wait_until(lambda: _spare_with_a_pool(c), 60, "a spare worker with its job pool")
        tree, ports = _processes_and_ports(c)
        c.proc.send_signal(getattr(signal, how))
        c.proc.wait(30)
        _assert_nothing_left(tree, ports, c.port)
        if how == "SIGINT":
            log = c.log.read_text()
            assert "stopping CBF Lab" in log
            assert "leaked semaphore" not in log  # a stopped spare used to leak its pool's
        else:  # killed outright, it could not delete its folder: the next start does
            assert nginx_dir in proxy.remove_stale()
        assert not nginx_dir.exists()


def _spare_with_a_pool(c: Running) -> bool:
    """A spare UI worker (``--port -``, waiting for its port) whose job pool has started."""
    for pid in procs.descendants(c.proc.pid):
        with contextlib.suppress(OSError):
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            if b"ui" in cmd and cmd[cmd.index(b"--port") + 1] == b"-":
                return len(procs.descendants(pid)) >= 2  # its tracker and a pool worker
    return False


def _nginx_prefix(tree: list[int]) -> Path:
    for pid in tree:
        # nginx rewrites its command line into one string: "nginx: master process ... -p DIR"
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().decode().replace("\0", " ").split()
        if cmd[:1] == ["nginx:"] and "-p" in cmd:
            return Path(cmd[cmd.index("-p") + 1])
    raise AssertionError("no nginx below the supervisor")


def test_a_class_without_nginx_says_how_to_install_it(tmp_path):
    port = procs.free_port()
    r = subprocess.run([sys.executable, "-m", "app", "serve", "--workers", "2", "--port",
                        str(port)], env=_env(**{proxy.ENV_NGINX: str(tmp_path / "none")}),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "apt-get install -y nginx" in r.stderr and "--workers 1" in r.stderr
    procs.check_bindable("127.0.0.1", port)


def test_bad_worker_counts_and_ports_are_refused(capsys):
    from app.cli import main

    assert main(["serve", "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err
    assert main(["serve", "--workers", "2", "--port", "0"]) == 2
    assert "--port" in capsys.readouterr().err
    assert main(["serve", "--workers", "2", "--allowed-origin", "ftp://x"]) == 2


def test_a_worker_accepts_pages_of_the_public_address_not_its_own_only():
    """Behind nginx the browser's Origin and Host name the public port; on all interfaces a
    page loaded by the machine's IP address is accepted (its Host matches), names are not."""
    from app.hosting.worker import _origins, _parser

    args = _parser().parse_args(["ui", "--port", "41000", "--public-host", "0.0.0.0",
                                 "--public-port", "8080", "--allowed-origin",
                                 "https://lab.example.org"])
    policy = _origins(args)
    assert policy.allows("http://127.0.0.1:8080") and policy.allows("http://localhost:8080")
    assert policy.allows("https://lab.example.org")
    assert policy.allows("http://10.1.2.3:8080", "10.1.2.3:8080")
    assert not policy.allows("http://10.1.2.3:8080", "10.9.9.9:8080")
    assert not policy.allows("http://lab.evil.example:8080", "lab.evil.example:8080")
    assert not policy.allows("http://127.0.0.1:8081")


# -- the configuration --------------------------------------------------------------------------
def _nginx_t(conf: str, tmp: Path) -> subprocess.CompletedProcess:
    (tmp / "nginx.conf").write_text(conf)
    return subprocess.run([need_nginx(), "-t", "-p", str(tmp), "-c", str(tmp / "nginx.conf"),
                           "-e", str(tmp / "error.log")], capture_output=True, text=True,
                          timeout=30)


def test_the_generated_configuration_is_valid_nginx(tmp_path):
    site = nginx_conf.Site("127.0.0.1:8080", ("127.0.0.1:9001", "127.0.0.1:9002"),
                           ("127.0.0.1:9100",))
    conf = nginx_conf.standalone_conf(site, tmp_path)
    r = _nginx_t(conf, tmp_path)
    assert r.returncode == 0, r.stderr
    for must in ("least_conn;", "proxy_set_header Upgrade $http_upgrade;",
                 "proxy_set_header Host $http_host;", "proxy_read_timeout 1d;",
                 "location ~ ^/(api/|docs$|docs-static/|openapi\\.json$)", "max_fails=1"):
        assert must in conf
    assert str(tmp_path.resolve()) in conf and "/var/" not in conf  # nothing outside DIR


def test_deploy_holds_the_generated_multi_host_example(tmp_path):
    shipped = (ROOT / "deploy" / "cbf-lab.conf").read_text()
    assert shipped == nginx_conf.site_conf(nginx_conf.EXAMPLE)
    wrapper = nginx_conf.standalone_conf(nginx_conf.EXAMPLE, tmp_path).replace(
        "listen 0.0.0.0:80;", f"listen 127.0.0.1:{procs.free_port()};")
    r = _nginx_t(wrapper, tmp_path)
    assert r.returncode == 0, r.stderr
    assert "10.0.0.12:8082 max_fails=1 fail_timeout=2s;" in shipped
    assert "server 10.0.0.11:8000 max_fails=1 fail_timeout=2s;" in shipped


@pytest.mark.parametrize("bad", ["8080", "host:port", "1.2.3.4:0", "a b:80", "x;y:80",
                                 "h:99999"])
def test_addresses_that_would_break_the_configuration_are_refused(bad):
    with pytest.raises(ValueError):
        nginx_conf.Site(bad, ("127.0.0.1:1",))
    with pytest.raises(ValueError):
        nginx_conf.Site("127.0.0.1:80", (bad,))


# -- the supervisor's bookkeeping -----------------------------------------------------------------
class _Exited:
    def __init__(self, code: int) -> None:
        self.returncode, self.pid = code, 1

    def poll(self) -> int:
        return self.returncode


def test_a_worker_that_keeps_dying_young_is_restarted_with_pauses():
    sup = Supervisor(ClassConfig(nginx=False))
    child = Child("ui-1", "ui", "127.0.0.1", 1)
    now = 100.0
    for deaths in range(1, 5):
        child.proc, child.started = _Exited(1), now - 1.0
        sup._died(child, now)
        assert child.young_deaths == deaths
        assert (child.not_before > now) == (deaths >= 3)
    child.proc, child.started = _Exited(1), now - 60.0  # it had served a minute: no pause
    sup._died(child, now)
    assert child.young_deaths == 0
