"""A deep link reaches the session in the websocket handshake (the page's ``cbf-link``
cookie): the tab is built on the linked lesson with the link's values, and the page's later
``boot`` changes nothing. A tab with the page script waits for the page's ready however long
that takes; a client without it starts after the short timeout."""

from __future__ import annotations

import json

from websockets.datastructures import Headers

from app.ui.session_page import PAGE_START_AFTER_S, linked_lesson
from app.web import gate
from lessons import REGISTRY
from tests.test_ui import make_session  # noqa: F401 - the fixture


def test_the_link_cookie_is_read_from_the_handshake_and_bounded():
    h = Headers([("Cookie", "cbf-class=abc; cbf-link=lesson%3Denergy-cbf%26gamma%3D20")])
    assert gate.link_of(h) == "lesson=energy-cbf&gamma=20"
    assert gate.link_of(Headers([("Cookie", "cbf-link=")])) == ""  # the page, no query
    assert gate.link_of(Headers([("Cookie", "other=1")])) is None  # not CBF Lab's page
    assert gate.link_of(Headers()) is None and gate.link_of(None) is None
    huge = gate.link_of(Headers([("Cookie", "cbf-link=" + "a" * 50_000)]))
    assert huge is not None and len(huge) == gate.MAX_LINK
    page = gate.Gate(gate.OriginPolicy(frozenset()))._file("index.html")[0]
    assert page.index(gate.LINK_SCRIPT.encode()) < page.index(b"<script data-p")  # first


def test_a_link_builds_its_lesson_with_its_values():
    first = next(iter(REGISTRY))
    lesson, texts, bad = linked_lesson(REGISTRY, first, "lesson=energy-cbf&duration=1.5")
    assert lesson.id == "energy-cbf" and lesson.p["duration"] == 1.5
    assert texts == {"duration": "1.5"} and not bad
    lesson, _, bad = linked_lesson(REGISTRY, first, "lesson=energy-cbf&gamma=-3&duration=2")
    assert lesson.p["duration"] == 2.0 and lesson.p["gamma"] == 20.0  # the good one only
    assert len(bad) == 1 and bad[0].startswith("gamma")
    assert linked_lesson(REGISTRY, first, "lesson=nope")[0].id == first
    assert linked_lesson(REGISTRY, first, None)[0].id == first
    lesson, _, bad = linked_lesson(REGISTRY, first, "lesson=energy-cbf&duration=100&dt=0.00001")
    assert lesson.p["duration"] == 3.0 and bad  # over the step budget: defaults, said why


def test_a_session_from_a_link_opens_once_and_boot_changes_nothing(make_session):  # noqa: F811
    s = make_session(None, link="lesson=energy-cbf&duration=1.5", start_after=4.0)
    assert s.lesson.id == "energy-cbf" and s.lesson.p["duration"] == 1.5 and s.opened == 1
    assert s.start_after == PAGE_START_AFTER_S and s.playback.waiting  # waits for the page
    assert s.panels is not None and s.panels.controls["duration"].handle.value == 1.5
    gen = s.jobs.worker.generation
    s.bridge.receive(json.dumps({"kind": "boot", "query": "lesson=energy-cbf&duration=1.5"}))
    assert s.opened == 1 and s.jobs.worker.generation == gen  # no reopening, no new request
    assert not s.client.notes
    s.bridge.receive(json.dumps({"kind": "ready", "open": "1"}))
    assert s.playback.playing
    # another lesson in the page's boot than in the handshake (two tabs raced on the cookie)
    s.bridge.receive(json.dumps({"kind": "boot", "query": "lesson=disk-2d&duration=1.5"}))
    assert s.lesson.id == "disk-2d" and s.lesson.p["duration"] == 1.5


def test_a_client_without_the_page_script_starts_after_the_timeout(make_session):  # noqa: F811
    s = make_session("disk-2d", start_after=4.0)
    assert s.start_after == 4.0 and s.lesson.id == "disk-2d"
