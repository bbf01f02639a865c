"""Past one machine: two worker hosts behind one nginx, each host its own network namespace.

Three namespaces of this test's own (``ip netns``), joined by veth pairs with addresses that
exist only inside them: a front, where nginx listens on the front's loopback with the
configuration ``app.hosting.nginx_conf`` writes for several hosts (as ``deploy/`` does), and
two hosts, each running ``cbf-lab serve --workers 1 --no-nginx`` on its own address. Headless
tabs opened in the front must land on both hosts and run. Needs root and ``ip`` (CI runs as
root) and nginx: skipped with a reason otherwise, except under ``CI=true``, where that fails.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from app.hosting import nginx_conf, procs
from bench.classroom import ui_workers
from tests.needs import missing
from tests.test_hosting import need_nginx

ROOT = Path(__file__).resolve().parents[1]
TABS = 4
PUBLIC = "127.0.0.1:8080"  # the front's own loopback, inside its namespace
UI_PORT, API_PORT = 8081, 8000


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


@contextlib.contextmanager
def namespaces(tag: str):
    """front + two hosts, front--host links 10.213.{1,2}.0/24; deleted afterwards."""
    front, hosts = f"{tag}f", [f"{tag}a", f"{tag}b"]
    made = []
    try:
        for ns in (front, *hosts):
            _ip("netns", "add", ns)
            made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        addrs = []
        for i, host in enumerate(hosts, start=1):
            near, far = f"{tag}f{i}", f"{tag}h{i}"
            _ip("link", "add", near, "type", "veth", "peer", "name", far)
            _ip("link", "set", near, "netns", front)
            _ip("link", "set", far, "netns", host)
            _ip("-n", front, "addr", "add", f"10.213.{i}.1/24", "dev", near)
            _ip("-n", host, "addr", "add", f"10.213.{i}.2/24", "dev", far)
            _ip("-n", front, "link", "set", near, "up")
            _ip("-n", host, "link", "set", far, "up")
            addrs.append(f"10.213.{i}.2")
        yield front, list(zip(hosts, addrs, strict=True))
    finally:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)


def _in(ns: str, argv: list[str], log: Path, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with open(log, "wb") as out:
        return subprocess.Popen(["ip", "netns", "exec", ns, *argv], env=env, stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True, **kw)


DRIVER = textwrap.dedent(f"""
    import asyncio, json, sys, time
    import httpx
    from bench.classroom import Pupil, labels_for
    from lessons.phase_plane import PhasePlane

    async def main():
        values = {{"duration": 60.0}}
        pupils = [Pupil("ws://{PUBLIC}", "http://{PUBLIC}", PhasePlane.id, PhasePlane.title,
                        values, 60.0, labels_for(PhasePlane, list(values)))
                  for _ in range({TABS})]
        stop = asyncio.Event()
        tasks = []
        for p in pupils:
            tasks.append(asyncio.create_task(p.run(stop, reconnect=False)))
            await asyncio.sleep(0.2)
        deadline = time.monotonic() + 90
        while not all(0 in p.started for p in pupils) and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        api = httpx.get("http://{PUBLIC}/api/health", timeout=10).json()["status"]
        print(json.dumps({{"started": sum(0 in p.started for p in pupils), "api": api,
                          "errors": [e for p in pupils for e in p.errors]}}), flush=True)
        await asyncio.to_thread(sys.stdin.readline)  # tabs stay open until told
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)

    asyncio.run(main())
""")


def _stop(proc: subprocess.Popen) -> None:
    tree = [proc.pid, *procs.descendants(proc.pid)]
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(20)
    procs.kill_all(tree)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(10)


def test_tabs_land_on_two_worker_hosts_behind_one_nginx(tmp_path):
    if os.geteuid() != 0:
        missing("needs root for network namespaces")
    if shutil.which("ip") is None:
        missing("needs iproute2's `ip`")
    nginx = need_nginx()
    started: list[subprocess.Popen] = []
    prefix: Path | None = None
    with namespaces(f"cbf{os.getpid() % 100000}") as (front, hosts):
        try:
            for ns, addr in hosts:
                started.append(_in(ns, [sys.executable, "-m", "app", "serve", "--workers", "1",
                                        "--no-nginx", "--host", addr, "--port", str(UI_PORT),
                                        "--api-port", str(API_PORT),
                                        "--allowed-origin", f"http://{PUBLIC}"],
                                   tmp_path / f"{ns}.log"))
            site = nginx_conf.Site(PUBLIC, tuple(f"{a}:{UI_PORT}" for _, a in hosts),
                                   (f"{hosts[0][1]}:{API_PORT}",))
            # as root nginx's workers run as nobody: their folder must be reachable
            prefix = Path(tempfile.mkdtemp(prefix="cbf-lab-netns-nginx-"))
            prefix.chmod(0o755)
            (prefix / "nginx.conf").write_text(nginx_conf.standalone_conf(site, prefix))
            started.append(_in(front, [nginx, "-p", str(prefix), "-c",
                                       str(prefix / "nginx.conf"), "-e",
                                       str(prefix / "error.log"), "-g", "daemon off;"],
                               tmp_path / "nginx.log"))
            _wait_hosts(started[:2], tmp_path)
            driver = _in(front, [sys.executable, "-c", DRIVER], tmp_path / "driver.log",
                         stdin=subprocess.PIPE)
            started.append(driver)
            report = _first_line(tmp_path / "driver.log", driver, 120)
            assert report["started"] == TABS, report
            assert report["api"] == "ok"
            on_host = {}
            for proc, (ns, _) in zip(started[:2], hosts, strict=True):
                (pid,) = ui_workers(proc.pid)
                on_host[ns] = procs.established(pid, UI_PORT)  # read in that host's namespace
            assert sum(on_host.values()) >= TABS and min(on_host.values()) >= 1, on_host
            driver.stdin.write(b"done\n")
            driver.stdin.close()
            driver.wait(30)
        finally:
            for proc in reversed(started):
                _stop(proc)
            if prefix is not None:
                shutil.rmtree(prefix, ignore_errors=True)


def _wait_hosts(hosts: list[subprocess.Popen], tmp: Path, timeout: float = 120) -> None:
    """Each host's UI worker answers in its namespace (seen from here through /proc)."""
    deadline = time.monotonic() + timeout
    while True:
        ready = [proc for proc in hosts if ui_workers(proc.pid) and
                 all(UI_PORT in procs.listening_ports([pid]) for pid in ui_workers(proc.pid))]
        if len(ready) == len(hosts):
            return
        for proc in hosts:
            assert proc.poll() is None, "\n".join(p.read_text()[-2000:]
                                                 for p in tmp.glob("*.log"))
        assert time.monotonic() < deadline, "the worker hosts did not start"
        time.sleep(0.2)


def _first_line(log: Path, proc: subprocess.Popen, timeout: float) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for line in log.read_text(errors="replace").splitlines():
            if line.startswith("{"):
                return json.loads(line)
        assert proc.poll() is None, log.read_text()[-3000:]
        time.sleep(0.2)
    raise AssertionError(f"no report from the tabs: {log.read_text()[-3000:]}")
