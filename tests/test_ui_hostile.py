"""A tab's session against a hostile or careless page: its page messages are bounded and
coalesced, a typo in a link is named, a download is built off the tab's lock."""

from __future__ import annotations

import asyncio
import json
import threading
import time
from types import SimpleNamespace

import lessons
from tests.test_ui import make_session, run_frames  # noqa: F401 - the fixture
from tests.waiting import wait_until

assert make_session and run_frames  # fixtures, used by name


def _boot(query: str) -> str:
    return json.dumps({"kind": "boot", "query": query, "width": 1200, "height": 800})


def _send(session, text: str) -> None:
    """As viser delivers a page's edit of the bridge input: the value, then the callback."""
    session.bridge.input.value = text
    asyncio.run(session.bridge._edited(SimpleNamespace(client=object())))


def test_a_flood_of_page_messages_costs_a_few_actions(make_session):
    """200 boots used to run one by one (20 s of work after the tab had long closed)."""
    s = make_session("phase-plane")
    opened: list[str] = []
    gate = threading.Event()

    def slow_open(lesson_id: str) -> None:
        gate.wait(10)  # the first boot holds the queue while the others arrive
        opened.append(lesson_id)

    s.bridge.actions.open_lesson = slow_open
    for i in range(200):
        _send(s, _boot(f"lesson={'disk-2d' if i % 2 else 'phase-plane'}"))
    for _ in range(50):
        _send(s, json.dumps({"kind": "key", "key": "step"}))
    assert s.bridge._queue.pending <= 1 + s.bridge._queue.MAX_KEYS
    gate.set()
    wait_until(lambda: s.bridge._queue.pending == 0 and not s.bridge._queue._draining, 15,
               "the queue to drain")
    assert 1 <= len(opened) <= 2 and opened[-1] == "disk-2d"  # the newest boot won


def test_messages_waiting_when_the_tab_closes_never_run(make_session):
    s = make_session("phase-plane")
    opened: list[str] = []
    gate = threading.Event()
    s.bridge.actions.open_lesson = lambda lid: (gate.wait(10), opened.append(lid))
    for _ in range(3):
        _send(s, _boot("lesson=disk-2d"))
    s.bridge.close()
    _send(s, _boot("lesson=disk-2d"))
    gate.set()
    wait_until(lambda: not s.bridge._queue._draining, 15, "the queue to stop")
    assert len(opened) <= 1 and s.bridge._queue.pending == 0


def test_a_link_to_an_unknown_lesson_says_so(make_session):
    s = make_session("phase-plane")
    assert s.bridge.receive(_boot("lesson=energy-cfb"))
    title, body = s.notifier.notifications[-1]
    assert "'energy-cfb'" in title
    assert all(lid in body for lid in lessons.REGISTRY) and s.lesson.title in body
    assert s.lesson.id == "phase-plane"
    s.bridge.receive(_boot("lesson=" + "x" * 5000))
    assert len(s.notifier.notifications[-1][0]) < 80  # quoted briefly


def test_download_clicks_write_one_file_in_a_worker(make_session):
    """Five clicks on "Download run" of a long run built five CSVs in the UI process (other
    tabs at 0–0.6× for ~45 s): now the tab copies its rows and a worker writes one file."""
    s = make_session("phase-plane")
    s.apply({"duration": 20.0})
    with s.lock:
        s.lesson.run()  # 20,000 rows
    rows = len(s.lesson.history)
    t0 = time.monotonic()
    started = [s.download("CSV") for _ in range(5)]
    clicks = time.monotonic() - t0
    assert started == [True, False, False, False, False]
    assert sum("being prepared" in t for t, _ in s.notifier.notifications) == 4
    wait_until(lambda: s.client.downloads, 60, "the file written by a worker")
    name, data = s.client.downloads[0]
    assert name.endswith(".csv")
    assert len([x for x in data.decode().splitlines() if not x.startswith("#")]) == rows + 1
    assert clicks < 1.0  # five clicks cost a copy of the rows, not five files
    wait_until(lambda: not s.files.preparing, 10, "the download to finish")
    assert s.download("JSON")  # and the next click works again
    wait_until(lambda: len(s.client.downloads) == 2, 60, "the JSON file")


def test_a_tab_runs_no_more_steps_than_the_api_allows(make_session):
    """The UI took 1M-step runs (195 MB a link): one budget for every served face."""
    from app.api.limits import SERVED_RUN_STEPS

    s = make_session("phase-plane")
    assert not s.apply({"duration": 100.0, "dt": 0.0001})
    title, body = s.notifier.notifications[-1]
    assert "duration" in title and str(SERVED_RUN_STEPS) in body
    assert s.lesson.p["duration"] != 100.0 and s.lesson.n_steps <= SERVED_RUN_STEPS
    s.bridge.receive(_boot("lesson=phase-plane&duration=100&dt=0.0001"))
    assert s.lesson.p["dt"] != 0.0001
    assert any(str(SERVED_RUN_STEPS) in b for _, b in s.notifier.notifications[-2:])
    assert s.apply({"duration": 100.0, "dt": 0.001})  # 100,000 steps: fine

    h = make_session("human-replay")
    h.panels.compare.value = False
    rows = "\n".join(f"{i * 0.4:.1f},1.5,0.1,0.5" for i in range(10_000))  # 4000 s
    assert not h.upload("recording", "hour.csv", f"t,x,y,z\n{rows}\n".encode())
    assert str(SERVED_RUN_STEPS) in h.notifier.notifications[-1][1]
    assert h.lesson.p["recording"] == "box_carry.csv"
