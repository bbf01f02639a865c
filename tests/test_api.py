"""The REST API: round trips for every registered lesson, the same CSV as the CLI, refusals
with useful messages, the run-slot cap, the sweep table, a schema-driven fuzz, serving."""

from __future__ import annotations

import csv
import io
import json
import os
import re
import subprocess
import sys
import threading
import time
import types
from typing import Any, ClassVar

import httpx
import pytest
from fastapi.testclient import TestClient

import lessons.core.filter_result as filter_result
import lessons.core.safety_filter as safety_filter
from app.api import Limits, create_app, start_api
from app.cli import main
from app.jobs import JobRunner
from app.runs import planned_steps, run_lesson
from lessons import REGISTRY
from lessons.phase_plane import PhasePlane

LESSONS = list(REGISTRY)


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app()) as c:
        yield c


@pytest.fixture
def local_client():
    """Runs on threads of this process: for tests that patch a lesson here."""
    with TestClient(create_app(runner=JobRunner(processes=False))) as c:
        yield c


def resolve(spec: dict[str, Any], node: dict[str, Any]) -> dict[str, Any]:
    """Follow ``$ref`` (and a nullable ``anyOf``) to the schema it names."""
    while True:
        if "$ref" in node:
            node = spec["components"]["schemas"][node["$ref"].rsplit("/", 1)[1]]
        elif "anyOf" in node:
            node = next(n for n in node["anyOf"] if n.get("type") != "null")
        else:
            return node


def short(lesson_id: str, **extra: Any) -> dict[str, Any]:
    """The shortest duration a lesson allows (at least 50 ms): round trips stay cheap."""
    dur = next(p for p in REGISTRY[lesson_id].PARAMS if p.name == "duration")
    return {"duration": max(dur.min or 0.0, 0.05), **extra}


def table(text: str) -> tuple[list[str], list[dict[str, str]]]:
    lines = text.splitlines()
    head = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    return head, list(csv.DictReader(io.StringIO("\n".join(body))))


@pytest.fixture
def fixed_clock(monkeypatch):
    """QP times are wall-clock measurements; freeze them so two runs give identical bytes."""
    frozen = types.SimpleNamespace(perf_counter=lambda: 0.0)
    monkeypatch.setattr(safety_filter, "time", frozen)
    monkeypatch.setattr(filter_result, "time", frozen)  # elapsed_us lives here since the split


# -- info ------------------------------------------------------------------------------------------
def test_health_and_lesson_list(client):
    health = client.get("/api/health").json()
    assert health["status"] == "ok" and health["lessons"] == LESSONS
    listed = client.get("/api/lessons").json()
    assert [d["id"] for d in listed] == LESSONS
    assert all(d["title"] and d["summary"] for d in listed)


@pytest.mark.parametrize("lesson_id", LESSONS)
def test_lesson_detail_is_the_param_schema(client, lesson_id):
    doc = client.get(f"/api/lessons/{lesson_id}").json()
    cls = REGISTRY[lesson_id]
    assert doc["text"] == cls.text and doc["title"] == cls.title
    assert len(doc["parameters"]) == len(cls.PARAMS)
    for got, p in zip(doc["parameters"], cls.PARAMS, strict=True):
        assert {k: got[k] for k in p.schema()} == p.schema()
        assert got["range"] == p.range_text()


def test_openapi_documents_each_lesson_with_ranges(client):
    spec = client.get("/openapi.json").json()
    for lesson_id, cls in REGISTRY.items():
        op = spec["paths"][f"/api/lessons/{lesson_id}/runs"]["post"]
        body = resolve(spec, op["requestBody"]["content"]["application/json"]["schema"])
        params = resolve(spec, body["properties"]["params"])["properties"]
        assert list(params) == [p.name for p in cls.PARAMS]
        for p in cls.PARAMS:
            if p.kind == "float":
                assert params[p.name].get("minimum") == p.min
                assert params[p.name].get("maximum") == p.max
            assert p.range_text() in params[p.name]["description"]
        assert f"/api/lessons/{lesson_id}/sweeps" in spec["paths"]
    assert client.get("/docs").status_code == 200


def test_docs_page_is_served_locally(client):
    """Nothing reaches outside the machine: the Swagger page's assets come from this server."""
    page = client.get("/docs").text
    srcs = re.findall(r'(?:src|href)="([^"]+)"', page) + re.findall(r"url: '([^']+)'", page)
    assert srcs and all(s.startswith("/") for s in srcs), srcs
    assert "cdn" not in page.lower()
    for src in srcs:
        assert client.get(src).status_code == 200, src


# -- runs ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lesson_id", LESSONS)
def test_round_trip(client, lesson_id):
    values = short(lesson_id)
    r = client.post(f"/api/lessons/{lesson_id}/runs", json={"params": values})
    assert r.status_code == 200, r.text
    doc = r.json()
    lesson = run_lesson(lesson_id, values)
    assert doc["lesson"] == lesson_id
    assert doc["params"]["duration"] == values["duration"]
    assert doc["columns"] == [*lesson.history.columns, "status"]
    assert len(doc["rows"]) == planned_steps(lesson_id, values) == len(lesson.history)
    assert set(doc["summary"]) == set(lesson.metrics())
    for key in ("h_min", "infeasible_steps", "filter_us_median", "filter_us_p99"):
        assert key in doc["summary"]
    timing = {"filter_us", "filter_us_median"}
    for col, value in zip(doc["columns"], doc["rows"][-1], strict=True):
        if col == "status":
            assert value == lesson.history.status[-1]
        elif col not in timing and value is not None:
            assert value == pytest.approx(lesson.history[col][-1], rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("lesson_id", LESSONS)
def test_csv_equals_cli_byte_for_byte(local_client, lesson_id, fixed_clock, capsys):
    values = short(lesson_id, gamma=7)
    if lesson_id == "disk-2d":
        values["obstacle"] = [1, 1.2]
    r = local_client.post(f"/api/lessons/{lesson_id}/runs", json={"params": values},
                    headers={"Accept": "text/csv"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    sets = [f"{k}={','.join(map(str, v)) if isinstance(v, list) else v}"
            for k, v in values.items()]
    assert main(["run", lesson_id, *(a for s in sets for a in ("--set", s))]) == 0
    assert r.content == capsys.readouterr().out.encode()


def test_csv_matches_cli_subprocess(client):
    """Across processes the QP times differ; every other byte must not."""
    r = client.post("/api/lessons/disk-2d/runs", headers={"Accept": "text/csv"},
                    json={"params": {"gamma": 10, "obstacle": [1, 1.2], "duration": 0.3}})
    cli = subprocess.run([sys.executable, "-m", "app", "run", "disk-2d", "--set", "gamma=10",
                          "--set", "obstacle=1,1.2", "--set", "duration=0.3"],
                         capture_output=True, text=True, timeout=60, check=True)
    (head_a, rows_a), (head_b, rows_b) = table(r.text), table(cli.stdout)
    assert head_a == head_b and len(rows_a) == len(rows_b) == 300
    for a, b in zip(rows_a, rows_b, strict=True):
        a.pop("filter_us"), b.pop("filter_us")
        assert a == b


def test_accept_negotiation(client):
    url = "/api/lessons/phase-plane/runs"
    body = {"params": {"duration": 0.01}}
    assert client.post(url, json=body, headers={"Accept": "*/*"}).headers[
        "content-type"].startswith("application/json")
    assert client.post(url, json=body, headers={"Accept": "application/json;q=0.5, text/csv"}
                       ).headers["content-type"].startswith("text/csv")
    assert client.post(url, content=b"").status_code == 200  # empty body: all defaults


# -- refusals --------------------------------------------------------------------------------------
@pytest.mark.parametrize("params,name,needle", [
    ({"gamma": 1e9}, "gamma", "[0.01, 200]"),
    ({"gamma": -1}, "gamma", "[0.01, 200]"),
    ({"gamma": "fast"}, "gamma", "not a number"),
    ({"gamma": None}, "gamma", "not a number"),
    ({"gamma": True}, "gamma", "not a number"),
    ({"gamma": 10**400}, "gamma", "not finite"),
    ({"nosuch": 1}, "nosuch", "unknown parameter"),
    ({"obstacle": [1]}, "obstacle", "needs 2 numbers"),
    ({"obstacle": [1, 99]}, "obstacle", "[-5, 5]"),
    ({"alpha": "square"}, "alpha", "one of linear"),
    ({"duration": 0}, "duration", "[0.01, 120]"),
])
def test_bad_parameter_422_names_it_and_its_range(client, params, name, needle):
    r = client.post("/api/lessons/disk-2d/runs", json={"params": params})
    assert r.status_code == 422, r.text
    doc = r.json()
    assert doc["parameter"] == name and needle in doc["detail"]
    if name != "nosuch":
        p = next(p for p in REGISTRY["disk-2d"].PARAMS if p.name == name)
        assert doc["allowed"] == p.range_text()


@pytest.mark.parametrize("raw", [b'{"params": {"gamma": NaN}}',
                                 b'{"params": {"gamma": -Infinity}}'])
def test_nan_and_infinity_422(client, raw):
    r = client.post("/api/lessons/disk-2d/runs", content=raw)
    assert r.status_code == 422 and r.json()["parameter"] == "gamma"
    assert "not finite" in r.json()["detail"]


@pytest.mark.parametrize("raw,needle", [
    (b'{"params": {', "malformed JSON"), (b"\xff\xfe", "malformed JSON"),
    (b"[1, 2]", "JSON object"), (b'{"params": [1]}', "params must be"),
    (b'{"param": {}}', "unknown field"),
])
def test_malformed_body_422(client, raw, needle):
    r = client.post("/api/lessons/disk-2d/runs", content=raw)
    assert r.status_code == 422 and needle in r.json()["detail"]


def test_recordings_are_references_never_paths(client):
    names = ["/etc/passwd", "/proc/self/environ", "../../etc/passwd", "~", "~root",
             "~nosuchuser", ".env", "x" * 5000, "box_carry", "upload-" + "0" * 31]
    for lesson_id, cls in REGISTRY.items():
        for p in cls.PARAMS:
            if p.kind != "recording":
                continue
            for name in names:
                r = client.post(f"/api/lessons/{lesson_id}/runs",
                                json={"params": {p.name: name}})
                assert r.status_code == 422 and r.json()["parameter"] == p.name, r.text
                assert len(r.text) < 400 and "root:" not in r.text


def test_unknown_lesson_404(client):
    for r in (client.post("/api/lessons/no-such/runs", json={}),
              client.post("/api/lessons/no-such/sweeps", json={"vary": "gamma", "values": [1]}),
              client.get("/api/lessons/no-such")):
        assert r.status_code == 404 and "known: phase-plane" in r.json()["detail"]


def test_oversized_requests_are_refused_before_running(client):
    cases = [
        ("runs", {"params": {"duration": 120, "dt": 1e-4}}, "1200000 steps"),
        ("sweeps", {"vary": "gamma", "values": [1.0] * 65}, "at most 64"),
        ("sweeps", {"vary": "duration", "values": [100, 110, 120] * 7,
                    "params": {"dt": 0.001}}, "this sweep would take"),
        ("sweeps", {"vary": "dt", "values": [0.01, 1e-4], "params": {"duration": 30}},
         "one run of this sweep"),
    ]
    for kind, body, needle in cases:
        t0 = time.perf_counter()
        r = client.post(f"/api/lessons/phase-plane/{kind}", json=body)
        assert time.perf_counter() - t0 < 1.0
        assert r.status_code == 413 and needle in r.json()["detail"], r.text
    r = client.post("/api/lessons/phase-plane/runs", content=b" " * 1_100_000)
    assert r.status_code == 413 and "bytes" in r.json()["detail"]


def test_too_many_cells_refused():
    limits = Limits(run_cells=1000)
    with TestClient(create_app(limits=limits)) as c:
        r = c.post("/api/lessons/phase-plane/runs", json={"params": {"duration": 1}})
    assert r.status_code == 413 and "cells" in r.json()["detail"]


class SlowLesson(PhasePlane):
    """A phase plane whose first step waits for the test: holds a run slot deterministically."""

    id = "slow-test"
    started: ClassVar[threading.Event] = threading.Event()
    release: ClassVar[threading.Event] = threading.Event()

    def _step(self) -> None:
        if self.k == 0:
            self.started.set()
            self.release.wait(20)
        super()._step()


def test_full_server_503_with_retry_after_then_recovers(monkeypatch):
    monkeypatch.setitem(REGISTRY, SlowLesson.id, SlowLesson)
    SlowLesson.started.clear()
    SlowLesson.release.clear()
    with TestClient(create_app(max_concurrent_runs=1,
                               runner=JobRunner(processes=False))) as c:
        held: dict[str, httpx.Response] = {}
        body = {"params": {"duration": 0.01}}
        worker = threading.Thread(target=lambda: held.update(
            r=c.post("/api/lessons/slow-test/runs", json=body)))
        worker.start()
        try:
            assert SlowLesson.started.wait(10)
            busy = c.post("/api/lessons/phase-plane/runs", json=body)
            assert busy.status_code == 503 and int(busy.headers["Retry-After"]) > 0
            assert "busy" in busy.json()["detail"]
            health = c.get("/api/health").json()  # the event loop still answers
            assert health["active_runs"] == 1
            bad = c.post("/api/lessons/phase-plane/runs", json={"params": {"gamma": -1}})
            assert bad.status_code == 422  # validation comes before the slot
        finally:
            SlowLesson.release.set()
            worker.join(20)
        assert held["r"].status_code == 200
        assert c.post("/api/lessons/phase-plane/runs", json=body).status_code == 200
        assert c.get("/api/health").json()["active_runs"] == 0


def test_unexpected_failure_is_a_500_not_a_crash(monkeypatch, local_client):
    def broken(self):
        raise RuntimeError("boom")

    monkeypatch.setattr(PhasePlane, "_step", broken)
    r = local_client.post("/api/lessons/phase-plane/runs", json={"params": {"duration": 0.01}})
    assert r.status_code == 500 and "boom" in r.json()["detail"]
    monkeypatch.undo()
    assert local_client.get("/api/health").json()["active_runs"] == 0


# -- sweeps ----------------------------------------------------------------------------------------
def test_sweep_matches_individual_runs(client):
    body = {"vary": "gamma", "values": [0.5, 5], "params": {"duration": 2},
            "metrics": ["dist_min", "h_min"]}
    doc = client.post("/api/lessons/disk-2d/sweeps", json=body).json()
    assert doc["vary"] == "gamma" and doc["metrics"] == ["dist_min", "h_min"]
    for value, dist, h_min in doc["rows"]:
        single = client.post("/api/lessons/disk-2d/runs",
                             json={"params": {"duration": 2, "gamma": value}}).json()
        assert single["summary"]["dist_min"] == dist and single["summary"]["h_min"] == h_min
    assert doc["rows"][0][1] > doc["rows"][1][1]


def test_sweep_csv_equals_cli(client, tmp_path, capsys):
    body = {"vary": "obstacle", "values": [[1, 1], [1, 1.5]], "params": {"duration": 1},
            "metrics": ["dist_min", "final_error"]}
    r = client.post("/api/lessons/disk-2d/sweeps", json=body, headers={"Accept": "text/csv"})
    out = tmp_path / "sweep.csv"
    assert main(["sweep", "disk-2d", "--vary", "obstacle=1,1;1,1.5", "--set", "duration=1",
                 "--metric", "dist_min", "--metric", "final_error", "--out", str(out)]) == 0
    capsys.readouterr()
    assert r.text == out.read_text()


def test_sweep_with_all_metrics(client):
    doc = client.post("/api/lessons/phase-plane/sweeps",
                      json={"vary": "u_des", "values": [-1, 1], "params": {"duration": 0.5}}).json()
    assert "h_min" in doc["metrics"] and len(doc["rows"]) == 2
    assert all(len(row) == 1 + len(doc["metrics"]) for row in doc["rows"])


@pytest.mark.parametrize("body,name,needle", [
    ({"vary": "nosuch", "values": [1]}, "vary", "must name a parameter"),
    ({"vary": "gamma", "values": []}, "values", "non-empty"),
    ({"vary": "gamma", "values": [1, 1e9]}, "gamma", "out of range"),
    ({"vary": "gamma", "values": [1], "metrics": ["dist_mn"]}, "metrics", "known: steps"),
    ({"vary": "gamma", "values": [1], "metrics": "dist_min"}, "metrics", "list of metric"),
    ({"vary": "gamma", "values": [1], "extra": 1}, "extra", "unknown field"),
])
def test_sweep_refusals_422(client, body, name, needle):
    body = {**body, "params": {"duration": 0.1}}
    r = client.post("/api/lessons/disk-2d/sweeps", json=body)
    assert r.status_code == 422 and r.json()["parameter"] == name and needle in r.json()["detail"]


# -- the schema drives a fuzz ----------------------------------------------------------------------
def _cheap(case: Any) -> Any:
    """Cap a generated run at 100 steps: the fuzz is after parameter combinations that break
    the server, not long runs (the step limits have their own tests)."""
    body = case.body
    lesson_id = case.path.split("/")[3] if case.path.count("/") >= 4 else ""
    cls = REGISTRY.get(lesson_id)
    if cls is None or not isinstance(body, dict) or not isinstance(body.get("params"), dict):
        return case
    params, by_name = body["params"], {p.name: p for p in cls.PARAMS}
    dt = params.get("dt", by_name["dt"].default)
    if isinstance(dt, float | int) and not isinstance(dt, bool) and dt > 0:
        params["duration"] = max(by_name["duration"].min or 0.0, min(100 * dt, 1.0))
    return case


def test_schema_fuzz_finds_no_server_error():
    """Requests generated from the OpenAPI schema, valid and invalid: no 500, no hang,
    documented status codes and content types."""
    schemathesis = pytest.importorskip("schemathesis")
    from hypothesis import HealthCheck, given, settings
    from schemathesis import GenerationMode
    from schemathesis.checks import (
        content_type_conformance,
        not_a_server_error,
        status_code_conformance,
    )

    app = create_app(limits=Limits(run_steps=1000, sweep_steps=2000, sweep_values=3))
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    checks = [not_a_server_error, status_code_conformance, content_type_conformance]
    statuses: dict[int, int] = {}
    t0 = time.perf_counter()
    for op in schema.get_all_operations():
        operation = op.ok()
        strategy = (operation.as_strategy(generation_mode=GenerationMode.POSITIVE).map(_cheap)
                    | operation.as_strategy(generation_mode=GenerationMode.NEGATIVE))

        @given(case=strategy)
        @settings(max_examples=15, deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))
        def fuzz(case):
            t = time.perf_counter()
            r = case.call_and_validate(checks=checks)
            statuses[r.status_code] = statuses.get(r.status_code, 0) + 1
            assert time.perf_counter() - t < 10, case

        fuzz()
    assert time.perf_counter() - t0 < 60
    assert statuses.get(200, 0) >= 10 and statuses.get(422, 0) >= 10, statuses


# -- serving ---------------------------------------------------------------------------------------
def test_start_api_binds_localhost_by_default_and_stops():
    api = start_api(port=0)
    try:
        assert api.host == "127.0.0.1" and api.sock.getsockname()[0] == "127.0.0.1"
        r = httpx.get(f"{api.url}/api/health", timeout=5)
        assert r.status_code == 200 and r.json()["status"] == "ok"
    finally:
        api.stop()
    assert not api.thread.is_alive()
    with pytest.raises(httpx.TransportError):
        httpx.get(f"{api.url}/api/health", timeout=2)


def test_the_spool_folder_lives_only_while_the_app_serves(tmp_path, monkeypatch):
    """Run answers are spooled to a private folder: none for an app that never ran one, and
    gone after shutdown, or at exit for an app that never shut down cleanly."""
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    create_app()  # built, never served (an OpenAPI export, a schema test)
    assert list(tmp_path.iterdir()) == []
    with TestClient(create_app(runner=JobRunner(processes=False))) as c:
        assert c.post("/api/lessons/disk-2d/runs", json={"params": short("disk-2d")}
                      ).status_code == 200
        (spool,) = tmp_path.iterdir()
        assert spool.name.startswith("cbf-lab-api-") and list(spool.iterdir()) == []
    assert list(tmp_path.iterdir()) == []
    # a process that exits without the server's shutdown (no lifespan, as a bare ASGI app)
    code = ("import asyncio, httpx; from app.api import create_app; "
            "from app.jobs import JobRunner; "
            "app = create_app(runner=JobRunner(processes=False)); "
            "t = httpx.ASGITransport(app=app); "
            "c = httpx.AsyncClient(transport=t, base_url='http://127.0.0.1'); "
            "r = asyncio.run(c.post('/api/lessons/disk-2d/runs', "
            "json={'params': {'duration': 0.05}})); "
            "import os; print(r.status_code, len(os.listdir(os.environ['TMPDIR'])))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "TMPDIR": str(tmp_path)})
    assert out.stdout.split() == ["200", "1"], out.stderr[-2000:]
    assert list(tmp_path.iterdir()) == []


def test_start_api_on_a_taken_port_raises():
    api = start_api(port=0)
    try:
        with pytest.raises(OSError):
            start_api(port=api.port)
    finally:
        api.stop()


def test_serve_starts_the_api_beside_the_ui(monkeypatch, capsys):
    """``cbf-lab serve`` prints both URLs and the API answers while the UI call blocks."""
    seen: dict[str, Any] = {}

    def fake_serve(host: str, port: int, api_url: str | None = None, **_: Any) -> None:
        line = capsys.readouterr().out
        url = re.search(r"API: (http://\S+)/docs", line).group(1)
        seen.update(host=host, port=port, line=line,
                    health=httpx.get(f"{url}/api/health", timeout=5).status_code)

    monkeypatch.setitem(sys.modules, "app.ui.server", types.SimpleNamespace(serve=fake_serve))
    assert main(["serve", "--port", "8089", "--api-port", "0"]) == 0
    assert seen["health"] == 200 and (seen["host"], seen["port"]) == ("127.0.0.1", 8089)
    assert seen["line"].startswith("API: http://127.0.0.1:")


@pytest.mark.skipif("energy-cbf" not in REGISTRY, reason="needs the energy-cbf lesson")
def test_undefined_numbers_are_null_not_nan(client):
    """Without ghosts the other modes' h columns are NaN in the CSV; JSON says null."""
    r = client.post("/api/lessons/energy-cbf/runs",
                    json={"params": {"duration": 0.02, "ghosts": False}})
    doc = json.loads(r.text, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    col = doc["columns"].index("h_none")
    assert all(row[col] is None for row in doc["rows"])
