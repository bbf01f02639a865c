"""The API as an attacker would try it: hostile bodies, server files by name, other sites'
pages, and a busy server that must keep answering.

A recording is a reference (a shipped name or an upload id), so no request can make the server
open a file; every refusal is a short 4xx that quotes only a bounded piece of the request.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.api import create_app, start_api
from app.web.origins import OriginPolicy
from lessons import recordings

SECRET = "hunter2-do-not-leak"
RUN = "/api/lessons/human-replay/runs"


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app()) as c:
        yield c


def small_csv(n: int = 300, x: float = 2.0) -> str:
    return "t,x,y,z\n" + "\n".join(f"{i / 100:.2f},{x},0.1,0.4" for i in range(n)) + "\n"


# -- hostile bodies ------------------------------------------------------------------------------
@pytest.mark.parametrize("raw", [
    b"[" * 1000 + b"]" * 1000,
    b'{"params": ' + b"[" * 100_000 + b"]" * 100_000 + b"}",
    b'{"params": {"gamma": ' + b"[" * 30 + b"1" + b"]" * 30 + b"}}",
    b'{"params": {"gamma": 1' + b"0" * 5000 + b"}}",
    b'{"params": {"' + b"k" * 5000 + b'": 1}}',
    b'{"params": {"recording": "' + b"x" * 5000 + b'"}}',
    b'{"params": {"recording": "\\u0000/etc/passwd"}}',
    b'{"params": {"gamma": 1, "gamma": "x"}}',
    b'{"params": {"duration": 1e400}}',
    b'{"recording_csv": 5}',
    b'{"recording_csv": "t,x,y,z\\n"}',
])
def test_hostile_bodies_answer_short_4xx(client, raw):
    r = client.post(RUN, content=raw)
    assert 400 <= r.status_code < 500, r.text[:300]
    assert len(r.text) < 800  # the longest: an unknown name, and the known ones
    assert set(r.json()) == {"detail", "parameter", "allowed"}


@settings(max_examples=60, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))
@given(value=st.recursive(st.none() | st.booleans() | st.integers() | st.text(max_size=60)
                          | st.floats(allow_nan=False, allow_infinity=False),
                          lambda inner: st.lists(inner, max_size=4)
                          | st.dictionaries(st.text(max_size=10), inner, max_size=4),
                          max_leaves=20),
       name=st.sampled_from(["recording", "gamma", "delay", "duration", "speed", "x"]))
def test_any_json_value_for_any_field_is_a_4xx_or_a_run(client, value, name):
    r = client.post(RUN, json={"params": {name: value, "duration": 0.05}})
    assert r.status_code in (200, 413, 422), r.text[:300]
    if r.status_code != 200:
        assert len(r.text) < 800


# -- no server file leaves ---------------------------------------------------------------------
class ServerProcess:
    """``cbf-lab``'s API in a process of its own, started in folder ``cwd``."""

    def __init__(self, cwd: Path) -> None:
        code = ("import time; from app.api import start_api; a = start_api(port=0); "
                "print(a.port, flush=True); time.sleep(600)")
        spool = cwd.parent / f"{cwd.name}-tmp"  # its temporary files, beside the folder
        spool.mkdir(exist_ok=True)  # (``stop`` kills it: nothing of it cleans up)
        env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1]),
               "TMPDIR": str(spool)}
        self.proc = subprocess.Popen([sys.executable, "-c", code], cwd=cwd, env=env,
                                     stdout=subprocess.PIPE, text=True)
        self.url = f"http://127.0.0.1:{int(self.proc.stdout.readline())}"

    def rss_mib(self) -> float:
        status = Path(f"/proc/{self.proc.pid}/status").read_text()
        return int(next(ln.split()[1] for ln in status.splitlines()
                        if ln.startswith("VmRSS"))) / 1024

    def stop(self) -> None:
        self.proc.kill()
        self.proc.wait(10)


def test_a_server_started_beside_secrets_reads_none_of_them(tmp_path):
    """The server runs in a folder holding `.env`, a CSV and a symlink to the password file;
    no recording name reaches any of them, and no answer carries their content."""
    (tmp_path / ".env").write_text(f"SECRET={SECRET}\n")
    (tmp_path / "data.csv").write_text(small_csv().replace("t,x,y,z", f"t,x,y,z,{SECRET}"))
    (tmp_path / "link.csv").symlink_to("/etc/passwd")
    server = ServerProcess(tmp_path)
    try:
        for name in (".env", "data.csv", "./data.csv", "link.csv", str(tmp_path / ".env"),
                     "~", "~/.env", "~root", "~nosuchuser", "/etc/passwd", "x" * 5000):
            r = httpx.post(server.url + RUN, json={"params": {"recording": name}}, timeout=10)
            assert r.status_code == 422, r.text[:300]
            assert SECRET not in r.text and "root:" not in r.text and str(tmp_path) not in r.text
    finally:
        server.stop()


# -- recordings by content ----------------------------------------------------------------------
def test_shipped_recordings_are_listed(client):
    listed = client.get("/api/recordings").json()
    assert [d["id"] for d in listed] == list(recordings.SHIPPED)
    assert listed[0]["duration_s"] == pytest.approx(30.0, abs=0.05)


def test_an_upload_returns_an_id_that_runs(client):
    r = client.post("/api/recordings?name=mine.csv", content=small_csv(400).encode(),
                    headers={"content-type": "text/csv"})
    assert r.status_code == 201, r.text
    doc = r.json()
    assert doc["id"].startswith("upload-") and doc["expires_in_s"] > 3600
    assert doc["duration_s"] == pytest.approx(3.99)
    run = client.post(RUN, json={"params": {"recording": doc["id"]}})
    assert run.status_code == 200, run.text[:300]
    assert run.json()["params"]["recording"] == doc["id"]
    assert len(run.json()["rows"]) == 998  # the whole recording at 4 ms steps


def test_a_bad_upload_is_explained_with_the_users_own_file_and_line(client):
    bad = small_csv(400).replace("\n1.00,", "\n1.00,nan,", 1)
    r = client.post("/api/recordings?name=mine.csv", content=bad.encode())
    assert r.status_code == 422 and r.json()["parameter"] == "recording"
    assert r.json()["detail"].startswith("mine.csv, line 102")
    r = client.post("/api/recordings?name=../../etc/passwd", content=b"\xff\xfe")
    assert r.status_code == 422 and "UTF-8" in r.json()["detail"]
    assert client.post("/api/recordings", content=b"x" * (9 * 2**20)).status_code == 413


def test_a_recording_can_travel_inside_the_run_request(client):
    body = {"params": {"duration": 1.0}, "recording_csv": small_csv(300, x=3.0)}
    r = client.post(RUN, json=body)
    assert r.status_code == 200, r.text[:300]
    assert r.json()["summary"]["d_min"] > 2.0
    r = client.post(RUN, json={"recording_csv": "t,x,y\n0,1,2\n"})
    assert r.status_code == 422 and "recording_csv, line" in r.json()["detail"]


# -- other sites' pages ---------------------------------------------------------------------------
def test_pages_of_other_sites_cannot_post(client):
    app = create_app(origins=OriginPolicy.for_ports("127.0.0.1", [8080]))
    with TestClient(app) as c:
        body = {"params": {"duration": 0.05}}
        url = "/api/lessons/phase-plane/runs"
        for origin in ("http://evil.example", "null", "http://127.0.0.1:9999",
                       "http://127.0.0.1:8080.evil.example"):
            r = c.post(url, json=body, headers={"Origin": origin})
            assert r.status_code == 403 and "origin" in r.json()["detail"]
        assert c.post("/api/recordings", content=small_csv().encode(),
                      headers={"Origin": "http://evil.example"}).status_code == 403
        for origin in ("http://127.0.0.1:8080", "http://localhost:8080", None):
            headers = {"Origin": origin} if origin else {}
            assert c.post(url, json=body, headers=headers).status_code == 200
        assert c.get("/api/health", headers={"Origin": "http://evil.example"}).status_code == 200


def test_the_docs_page_of_the_api_itself_may_post():
    api = start_api(port=0)
    try:
        r = httpx.post(f"{api.url}/api/lessons/phase-plane/runs", headers={"Origin": api.url},
                       json={"params": {"duration": 0.05}}, timeout=20)
        assert r.status_code == 200
    finally:
        api.stop()


# -- a busy server keeps answering ----------------------------------------------------------------
def test_health_answers_while_runs_execute_and_memory_stays_flat(tmp_path):
    """Two multi-second runs execute in worker processes: the event loop keeps answering;
    large answers are streamed from the workers' files, so the server's memory stays flat.
    Bounded: a handful of runs, generous bounds (``bench/api_load.py`` measures the targets)."""
    server = ServerProcess(tmp_path)
    try:
        url = server.url
        httpx.post(f"{url}/api/lessons/phase-plane/runs", json={"params": {"duration": 0.05}},
                   timeout=60)  # start the workers
        done: list[int] = []

        def long_run() -> None:
            r = httpx.post(f"{url}{RUN}", json={"params": {"duration": 12.0}}, timeout=120)
            done.append(r.status_code)

        threads = [threading.Thread(target=long_run) for _ in range(2)]
        for t in threads:
            t.start()
        time.sleep(0.5)
        worst = 0.0
        while any(t.is_alive() for t in threads):
            t0 = time.perf_counter()
            assert httpx.get(f"{url}/api/health", timeout=10).status_code == 200
            worst = max(worst, time.perf_counter() - t0)
            time.sleep(0.05)
        assert done == [200, 200]
        assert worst < 0.3, worst
        before = server.rss_mib()
        for _ in range(8):
            size = 0
            with httpx.stream("POST", f"{url}/api/lessons/phase-plane/runs", timeout=120,
                              json={"params": {"duration": 60}}) as r:
                assert r.status_code == 200
                for chunk in r.iter_bytes():
                    size += len(chunk)
            assert size > 4_000_000
        assert server.rss_mib() - before < 50
    finally:
        server.stop()


def test_json_answers_are_valid_when_streamed_from_a_file(client):
    r = client.post("/api/lessons/energy-cbf/runs",
                    json={"params": {"duration": 0.05, "ghosts": False}})
    doc = json.loads(r.text, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert len(doc["rows"]) == 50 and doc["columns"][-1] == "status"
