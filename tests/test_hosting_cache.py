"""The shared result cache (``app/cache.py``) and how the job runner uses it: one question, one
computation, however many tabs, workers and processes ask it."""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest

from app import cache, jobs
from app.inflight import InFlight
from app.ui.jobs.tab_jobs import TabJobs
from lessons.core.lesson import Comparison
from lessons.disk_2d import Disk2D
from lessons.phase_plane import PhasePlane
from tests.waiting import wait_until


def test_equal_questions_share_a_key_and_different_ones_do_not():
    base = cache.result_key("comparison", PhasePlane, {})
    assert base is not None and PhasePlane().p["gamma"] == 5.0
    # defaults filled in, numbers canonical: the same question however it is written
    assert cache.result_key("comparison", PhasePlane, {"gamma": 5.0}) == base
    assert cache.result_key("comparison", PhasePlane, {"gamma": 5}) == base
    assert cache.result_key("comparison", PhasePlane, {"gamma": 0.5}) != base
    assert cache.result_key("metrics", PhasePlane, {}) != base
    assert cache.result_key("comparison", Disk2D, {}) != base
    # refused values and classes outside the lessons package are never keyed
    assert cache.result_key("comparison", PhasePlane, {"gamma": -1}) is None
    local = type("Local", (PhasePlane,), {"__module__": "tests.elsewhere"})
    assert cache.result_key("comparison", local, {}) is None


def test_the_code_version_follows_every_source_and_data_file(tmp_path: Path):
    (tmp_path / "pkg" / "data").mkdir(parents=True)
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "pkg" / "data" / "r.csv").write_text("t,x\n0,1\n")
    (tmp_path / "pkg" / "__pycache__").mkdir()
    (tmp_path / "pkg" / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"\0")
    first = cache.tree_hash(tmp_path / "pkg").hexdigest()
    (tmp_path / "pkg" / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"\1")
    assert cache.tree_hash(tmp_path / "pkg").hexdigest() == first  # bytecode does not count
    (tmp_path / "pkg" / "data" / "r.csv").write_text("t,x\n0,2\n")
    assert cache.tree_hash(tmp_path / "pkg").hexdigest() != first
    assert len(cache.code_version()) == 32


def _comparisons() -> list[Comparison]:
    rng = np.random.default_rng(1)
    return [Comparison(v, rng.normal(size=(50, 3)), np.linspace(0, 1, 50), rng.normal(size=50))
            for v in (1.0, 5.0)]


def test_entries_round_trip_without_pickle_and_a_torn_file_is_a_miss(tmp_path: Path):
    c = cache.ResultCache(tmp_path, 2**20)
    runs = _comparisons()
    c.put("a" * 64, "comparison", runs)
    back = c.get("a" * 64, "comparison")
    assert [r.value for r in back] == [1.0, 5.0]
    for r, b in zip(runs, back, strict=True):
        assert np.array_equal(r.trail, b.trail) and np.array_equal(r.signal, b.signal)
    c.put("b" * 64, "metrics", {"h_min": 0.25, "steps": 10.0})
    assert c.get("b" * 64, "metrics") == {"h_min": 0.25, "steps": 10.0}
    (tmp_path / ("c" * 64 + ".comparison")).write_bytes(b"PK\3\4 torn")
    assert c.get("c" * 64, "comparison") is None
    assert not (tmp_path / ("c" * 64 + ".comparison")).exists()
    assert c.get("d" * 64, "metrics") is None
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


def test_the_folder_stays_under_its_cap_least_recently_used_first(tmp_path: Path):
    c = cache.ResultCache(tmp_path, 10_000)
    blob = {f"m{i}": float(i) for i in range(150)}  # ~2.5 kB of JSON each
    for i in range(3):
        c.put(f"{i:064x}", "metrics", blob)
        os.utime(tmp_path / f"{i:064x}.metrics", (1000 + i, 1000 + i))
    assert c.get(f"{0:064x}", "metrics") is not None  # used: now the most recent
    for i in range(3, 6):
        c.put(f"{i:064x}", "metrics", blob)
    assert c.size() <= 10_000
    kept = {p.name.split(".")[0] for p in tmp_path.glob("*.metrics")}
    assert f"{0:064x}" in kept and f"{1:064x}" not in kept and f"{5:064x}" in kept


def test_zero_or_nonsense_in_the_environment(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv(cache.ENV_MAX_MB, "0")
    assert cache.shared() is None
    assert cache.compute_once("metrics", PhasePlane, {}, lambda: {"x": 1.0}) == {"x": 1.0}
    monkeypatch.setenv(cache.ENV_MAX_MB, "lots")
    assert cache.max_bytes_from_env() == cache.DEFAULT_MAX_MB * 2**20


def _ask(folder: str, marks: str) -> None:
    """A process asking the question: says it is ready, then computes (slowly) or waits."""
    os.environ["CBF_LAB_CACHE"] = folder
    marks_dir = Path(marks)
    (marks_dir / f"ready-{os.getpid()}").touch()

    def compute() -> dict[str, float]:
        with open(marks_dir / "computed", "a") as f:
            f.write(f"{os.getpid()}\n")
        while not (marks_dir / "go").exists():
            time.sleep(0.02)
        return {"answer": 42.0}

    got = cache.compute_once("metrics", PhasePlane, {"gamma": 0.123}, compute)
    (marks_dir / f"got-{os.getpid()}").write_text(repr(got))


def test_several_processes_asking_at_once_compute_it_once(tmp_path: Path):
    folder, marks = tmp_path / "cache", tmp_path / "marks"
    marks.mkdir()
    ctx = multiprocessing.get_context("spawn")
    askers = [ctx.Process(target=_ask, args=(str(folder), str(marks))) for _ in range(2)]
    for p in askers:
        p.start()
    try:
        deadline = time.monotonic() + 60
        while len(list(marks.glob("ready-*"))) < 2 or not (marks / "computed").exists():
            assert time.monotonic() < deadline, "the askers did not start"
            time.sleep(0.05)
        time.sleep(0.3)  # the second one is now waiting for the first
        (marks / "go").touch()
        for p in askers:
            p.join(60)
            assert p.exitcode == 0
    finally:
        for p in askers:
            p.kill()
    assert len((marks / "computed").read_text().split()) == 1
    assert [g.read_text() for g in marks.glob("got-*")] == ["{'answer': 42.0}"] * 2


def _counting(runner, monkeypatch) -> list[tuple]:
    """Every job the runner hands its pool, as (function, values, pool future)."""
    submitted: list[tuple] = []
    real = runner._submit

    def counting(fn, args, in_process):
        future = real(fn, args, in_process)
        submitted.append((fn, dict(args[1]) if len(args) > 1 else {}, future))
        return future

    monkeypatch.setattr(runner, "_submit", counting)
    return submitted


def test_a_lesson_opened_in_many_tabs_runs_each_compared_value_once(monkeypatch):
    """Tabs of one server share the process-wide runner: the first tab's request starts one
    job per compared value, the others wait for those, and a tab opening the lesson later is
    answered from the cache without any job."""
    runner = jobs.runner()
    if not runner.processes:
        pytest.skip("no worker processes here: nothing is cached")
    submitted = _counting(runner, monkeypatch)
    lesson = Disk2D(duration=0.8765)  # a question no earlier test asked
    lock = threading.RLock()
    tabs = [TabJobs(lock, on_result=lambda: None, on_error=lambda *_: None) for _ in range(4)]
    try:
        for t in tabs:
            t.request_comparison(lesson)
        wait_until(lambda: all(t.comparison is not None for t in tabs), 120,
                   "every tab's comparison")
        assert [fn for fn, _, _ in submitted] == \
            [jobs.lesson_compare_run] * len(Disk2D.compare_values)
        assert [v["gamma"] for _, v, _ in submitted] == list(Disk2D.compare_values)
        late = TabJobs(lock, on_result=lambda: None, on_error=lambda *_: None)
        tabs.append(late)
        late.request_comparison(Disk2D(duration=0.8765, gamma=7.0))  # another γ of its own
        wait_until(lambda: late.comparison is not None, 30, "the late tab's comparison")
        assert len(submitted) == len(Disk2D.compare_values)  # from the cache: no new job
        first, last = tabs[0].comparison, late.comparison
        assert [c.value for c in first] == [c.value for c in last] == list(Disk2D.compare_values)
        assert all(np.array_equal(a.trail, b.trail) for a, b in zip(first, last, strict=True))
        # each value's run is the one Lesson.comparison gives in this process
        here = Disk2D(duration=0.8765).comparison([Disk2D.compare_values[1]])[0]
        assert np.allclose(first[1].trail, here.trail) and np.allclose(first[1].t, here.t)
    finally:
        for t in tabs:
            t.close()


def test_a_closed_tab_on_lesson_5_leaves_only_its_running_value(monkeypatch):
    """Lesson 5 compares three γ (~3 s of CPU each). A tab that closes while the first runs
    lets that one run finish and never asks for the others: the pool holds nothing of that
    tab once that one value is done, and no other value was computed."""
    from lessons.human_replay import HumanReplay

    runner = jobs.runner()
    if not runner.processes:
        pytest.skip("no worker processes here")
    submitted = _counting(runner, monkeypatch)
    values = {"margin": 0.0123}  # a question no earlier test asked
    tab = TabJobs(threading.RLock(), on_result=lambda: None, on_error=lambda *_: None)
    try:
        tab.request_comparison(HumanReplay(**values))
        wait_until(lambda: submitted and submitted[0][2].running(), 120,
                   "the first compared value to run")
    finally:
        tab.close()
    assert not tab.worker.thread.is_alive()  # the tab's coordinator is gone
    (fn, asked, running), = submitted
    assert fn is jobs.lesson_compare_run and asked["gamma"] == HumanReplay.compare_values[0]
    wait_until(running.done, 300, "the running value to finish")
    assert len(running.result()) == 1  # one value's run, not the whole comparison
    assert len(submitted) == 1  # nothing asked after the close
    wait_until(lambda: not runner._flying, 10, "no job in flight")
    for v in HumanReplay.compare_values[1:]:  # never computed, by anyone
        assert cache.lookup("comparison", HumanReplay, {**values, "gamma": v})[1] is None
    assert cache.lookup("comparison", HumanReplay,
                        {**values, "gamma": HumanReplay.compare_values[0]})[1] is not None
    # the pool is free: a new job runs at once
    quick = runner.submit_lesson(jobs.lesson_metrics, PhasePlane, {"duration": 0.0567})
    assert "h_min" in quick.result(timeout=120)


def test_one_tab_giving_up_does_not_cancel_the_others():
    job: Future = Future()
    flight = InFlight(job)
    mine, theirs = flight.follow(), flight.follow()
    assert mine.cancel()
    assert not job.cancelled()  # someone still waits
    job.set_running_or_notify_cancel()
    job.set_result(7)
    assert theirs.result(timeout=1) == 7 and mine.cancelled()
    lonely: Future = Future()
    only = InFlight(lonely).follow()
    only.cancel()
    assert lonely.cancelled()  # nobody waits: the job that never started is dropped


def test_a_result_the_cache_cannot_store_is_still_the_answer():
    odd = {"label": "not a number"}  # metrics are numbers; this one cannot be stored
    assert cache.compute_once("metrics", PhasePlane, {"gamma": 0.321}, lambda: odd) is odd
    assert cache.lookup("metrics", PhasePlane, {"gamma": 0.321})[1] is None
