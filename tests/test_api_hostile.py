"""The API against hostile and careless clients: each finding of the hostile probe, bounded
in count and time. A sweep cannot starve a small run, a client that leaves frees its slot,
slow clients are cut off, and bad input gets a short 4xx."""

from __future__ import annotations

import random
import socket
import threading
import time

import httpx
import pytest
from fastapi.testclient import TestClient

from app.api import create_app, start_api
from app.api.connections import GuardedH11
from tests.waiting import wait_until

SWEEP = "/api/lessons/phase-plane/sweeps"
RUN = "/api/lessons/phase-plane/runs"


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app()) as c:
        yield c


@pytest.fixture
def api():
    handle = start_api(port=0)
    yield handle
    handle.stop()


def subnormal_csv() -> str:
    rows = [f"{k * 1e-310!r},1.0,0.1,0.5" for k in range(15)]
    rows += [f"{0.5 * k},1.0,0.1,0.5" for k in range(1, 6)]
    return "t,x,y,z\n" + "\n".join(rows) + "\n"


def test_a_recording_with_subnormal_time_steps_is_a_clear_422(client):
    r = client.post("/api/recordings?name=tiny.csv", content=subnormal_csv().encode())
    assert r.status_code == 422, r.text[:300]
    assert "at least 1e-06 s apart" in r.json()["detail"]
    r = client.post("/api/lessons/human-replay/runs", json={"recording_csv": subnormal_csv()})
    assert r.status_code == 422 and "1e-06 s apart" in r.json()["detail"]


def test_sweep_metrics_are_deduplicated_capped_and_quoted_briefly(client):
    body = {"vary": "gamma", "values": [1.0, 2.0], "params": {"duration": 0.05}}
    r = client.post(SWEEP, json={**body, "metrics": ["h_min"] * 60_000})
    assert r.status_code == 413 and len(r.text) < 300
    r = client.post(SWEEP, json={**body, "metrics": ["h_min", "h_min", "h_min"]})
    assert r.status_code == 200, r.text[:300]
    assert r.json()["metrics"] == ["h_min"] and all(len(row) == 2 for row in r.json()["rows"])
    r = client.post(SWEEP, json={**body, "metrics": ["x" * 900_000]})
    assert r.status_code == 422 and len(r.text) < 300
    r = client.post(SWEEP, json={**body, "metrics": ["y" * 60]})
    assert r.status_code == 422 and "y" * 41 not in r.text


@pytest.mark.parametrize("media", ["text/plain", "application/x-www-form-urlencoded",
                                   "multipart/form-data; boundary=x"])
def test_only_json_bodies_are_read(client, media):
    r = client.post(RUN, content=b'{"params": {"duration": 0.05}}',
                    headers={"content-type": media})
    assert r.status_code == 415 and "application/json" in r.json()["detail"]
    assert client.post(RUN, content=b'{"params": {"duration": 0.05}}', headers={
        "content-type": "application/json; charset=utf-8"}).status_code == 200


def test_another_host_name_reads_nothing(api):
    """DNS rebinding: a site's name pointed at 127.0.0.1 is the browser's same origin."""
    r = httpx.get(f"{api.url}/api/health", headers={"Host": "rebind.evil.example"})
    assert r.status_code == 403 and "--allowed-origin" in r.json()["detail"]
    assert httpx.get(f"{api.url}/api/health").status_code == 200
    assert httpx.get(f"{api.url}/api/health", headers={"Host": "localhost"}).status_code == 200


def test_slow_and_surplus_connections_are_closed_and_health_keeps_answering(monkeypatch):
    """300 requests that never finish were held forever. Here (scaled down): 40 clients send
    half a request; over the cap they get 503 at once, the others are closed at the deadline,
    and health answers again right after."""
    monkeypatch.setattr(GuardedH11, "read_s", 1.0)
    monkeypatch.setattr(GuardedH11, "max_connections", 20)
    api = start_api(port=0)
    socks: list[socket.socket] = []
    try:
        for _ in range(40):
            s = socket.create_connection(("127.0.0.1", api.port), timeout=10)
            s.sendall(b"POST /api/lessons/phase-plane/runs HTTP/1.1\r\nHost: 127.0.0.1\r\n")
            socks.append(s)
        t0 = time.monotonic()
        answers = [s.recv(100) for s in socks]  # 503 or closed (b"") within the deadline
        closed_after = time.monotonic() - t0
        assert sum(a.startswith(b"HTTP/1.1 503") for a in answers) >= 19
        assert all(a == b"" or a.startswith(b"HTTP/1.1 503") for a in answers)
        assert closed_after < 5.0
        wait_until(lambda: httpx.get(f"{api.url}/api/health", timeout=5).status_code == 200,
                   10, "health to answer")
        times = []
        with httpx.Client(timeout=5) as c:
            for _ in range(20):
                t = time.monotonic()
                c.get(f"{api.url}/api/health").raise_for_status()
                times.append(time.monotonic() - t)
        assert sorted(times)[10] < 0.25 and max(times) < 2.0  # a loaded machine's slow moment
    finally:
        for s in socks:
            s.close()
        api.stop()


def _warm_both_workers(api) -> None:
    """Two runs at once: both job processes started and their imports done."""
    warm = [threading.Thread(target=httpx.post, args=(f"{api.url}{RUN}",),
                             kwargs={"json": {"params": {"duration": 0.05}}, "timeout": 120})
            for _ in range(2)]
    for t in warm:
        t.start()
    for t in warm:
        t.join(120)


def _sweep_body(n: int) -> dict:
    """A sweep no cache has answered before (fresh gamma values), ~0.4 s per point."""
    base = random.uniform(1.0, 2.0)
    return {"vary": "gamma", "values": [base + i * 1e-3 for i in range(n)],
            "params": {"duration": 5.0}, "metrics": ["h_min"]}


def test_a_sweep_leaves_room_for_a_small_run(api):
    """One legal sweep held the whole pool: a 0.1 s run waited minutes behind it."""
    httpx.post(f"{api.url}{RUN}", json={"params": {"duration": 0.05}}, timeout=60)  # warm up
    sweep: dict = {}

    def run_sweep() -> None:
        t = time.monotonic()
        r = httpx.post(f"{api.url}{SWEEP}", json=_sweep_body(24), timeout=300)
        sweep.update(status=r.status_code, took=time.monotonic() - t)

    thread = threading.Thread(target=run_sweep)
    thread.start()
    wait_until(lambda: httpx.get(f"{api.url}/api/health").json()["active_runs"] == 1, 10,
               "the sweep to start")
    time.sleep(0.5)  # the sweep's points are queued by now
    t = time.monotonic()
    r = httpx.post(f"{api.url}{RUN}", json={"params": {"duration": 0.1,
                                                       "gamma": random.uniform(3, 4)}},
                   timeout=300)
    small = time.monotonic() - t
    thread.join(300)
    assert r.status_code == 200 and sweep["status"] == 200
    assert small < 0.25 * sweep["took"], (small, sweep)


def test_a_client_that_leaves_frees_its_slot_and_its_points(api):
    """Disconnected sweeps kept their slot (and everyone else on 503) until they finished."""
    import json

    body = json.dumps(_sweep_body(32)).encode()
    s = socket.create_connection(("127.0.0.1", api.port), timeout=10)
    s.sendall(b"POST " + SWEEP.encode() + b" HTTP/1.1\r\nHost: 127.0.0.1\r\n"
              b"content-type: application/json\r\ncontent-length: "
              + str(len(body)).encode() + b"\r\n\r\n" + body)
    wait_until(lambda: httpx.get(f"{api.url}/api/health").json()["active_runs"] == 1, 10,
               "the sweep to start")
    t = time.monotonic()
    s.close()
    wait_until(lambda: httpx.get(f"{api.url}/api/health").json()["active_runs"] == 0, 10,
               "the slot to be freed")
    freed = time.monotonic() - t
    from app import fair, jobs

    wait_until(lambda: fair.queue_of(jobs.runner()).waiting == 0, 5, "the points to go")
    assert freed < 3.0  # the whole sweep: ~32 × 0.4 s on one worker


def test_a_client_that_drops_mid_body_leaves_no_traceback(api, caplog):
    """It left a 60-line traceback per request in the server log."""
    import logging

    uvicorn_log = logging.getLogger("uvicorn")  # uvicorn's loggers do not reach the root
    uvicorn_log.addHandler(caplog.handler)
    with caplog.at_level("WARNING"):
        for _ in range(3):
            s = socket.create_connection(("127.0.0.1", api.port), timeout=10)
            s.sendall(b"POST " + RUN.encode() + b" HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                      b"content-type: application/json\r\ncontent-length: 100000\r\n\r\n"
                      b'{"params": ')
            time.sleep(0.2)  # the server is reading the body
            s.close()
        wait_until(lambda: httpx.get(f"{api.url}/api/health").status_code == 200, 10,
                   "the server to answer")
        time.sleep(0.5)  # what the dropped requests log is written by now
    uvicorn_log.removeHandler(caplog.handler)
    assert "Traceback" not in caplog.text and not [r for r in caplog.records
                                                   if r.levelname == "ERROR"]


def test_parallel_uploads_neither_take_the_run_slots_nor_every_worker(api):
    """8 parallel 7.7 MB uploads delayed a tiny run 31.6 s (they parsed on every worker)."""
    rows = "\n".join(f"{i / 100:.2f},{1.5 + (i % 7) * 1e-4:.4f},0.1,0.5"
                     for i in range(200_000))  # ~5 MB, 2000 s at 100 Hz
    body = f"t,x,y,z\n# {random.random()}\n{rows}\n".encode()
    statuses: list[int] = []
    _warm_both_workers(api)

    def upload(k: int) -> None:
        r = httpx.post(f"{api.url}/api/recordings?name=u{k}.csv", content=body + b"#%d\n" % k,
                       timeout=120)
        statuses.append(r.status_code)

    threads = [threading.Thread(target=upload, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    time.sleep(0.5)
    t0 = time.monotonic()
    r = httpx.post(f"{api.url}{RUN}", json={"params": {"duration": 0.05,
                                                       "gamma": random.uniform(3, 4)}},
                   timeout=120)
    small = time.monotonic() - t0
    for t in threads:
        t.join(120)
    assert r.status_code == 200, r.text[:200]
    assert sorted(set(statuses)) <= [201, 503] and statuses.count(201) >= 2
    assert small < 5.0, small
