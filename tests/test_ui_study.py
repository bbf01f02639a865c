"""Issue 13 in the UI, driven from Python: the Study tab checks predictions in the background
and keeps the tab's progress, a page address opens a lesson with its parameters (validated),
the address follows edits, and "Export replay" sends an offline HTML file."""

from __future__ import annotations

import json
import re

from app.ui.bridge import link_query, read_query
from lessons.core.params import Param, ParamSet
from lessons.study import GUIDES
from tests.test_ui import make_session  # noqa: F401 - the fixture
from tests.waiting import wait_until

assert make_session


def _boot(query: str) -> str:
    return json.dumps({"kind": "boot", "query": query, "width": 1280, "height": 800})


def _query_of(session) -> str:
    return session.bridge.state.content.split('data-query="')[1].split('"')[0].replace(
        "&amp;", "&")


def test_every_lesson_has_a_study_tab_with_its_guide(make_session):
    s = make_session("phase-plane")
    for lesson_id in s.registry:
        s.open_lesson(lesson_id)
        panel = s.panels.study
        assert panel is not None and panel.guide is GUIDES[lesson_id]
        assert set(panel.results) == {e.id for e in GUIDES[lesson_id].exercises}
        assert 'data-right="0"' in panel.summary.content


def test_an_exercise_checked_right_then_wrong_and_the_progress_kept_and_reset(make_session):
    s = make_session("disk-2d")
    panel = s.panels.study
    ex = GUIDES["disk-2d"].exercise("form")
    right = ex.check(ex.choices[0]).answer  # the lesson's own answer
    wrong = next(c for c in ex.choices if c != right)

    assert s.check_exercise("form", right)
    assert "Checking" in panel.results["form"].content
    assert not s.check_exercise("form", right)  # one check per exercise at a time
    wait_until(lambda: s.study.progress.get("disk-2d", "form") is not None, 90, "the answer")
    assert "Right" in panel.results["form"].content and "closest distance" in \
        panel.results["form"].content
    total = len(GUIDES["disk-2d"].exercises)
    assert f'data-right="1" data-total="{total}"' in panel.summary.content

    assert s.check_exercise("form", wrong)
    wait_until(lambda: s.study.progress.get("disk-2d", "form")[0] == wrong, 90, "the new answer")
    assert "Not quite" in panel.results["form"].content and right in \
        panel.results["form"].content
    assert 'data-right="0"' in panel.summary.content

    gamma = GUIDES["disk-2d"].exercise("gamma")
    assert s.check_exercise("gamma", gamma.check(gamma.choices[0]).answer)
    wait_until(lambda: s.study.progress.get("disk-2d", "gamma") is not None, 90, "the γ check")
    s.open_lesson("phase-plane")
    s.open_lesson("disk-2d")  # the verdicts belong to the tab, not to the panel
    assert "Right" in s.panels.study.results["gamma"].content
    s.reset_study()
    assert s.study.progress.done == {} and s.panels.study.results["gamma"].content == ""


def test_a_malformed_prediction_is_refused_with_the_reason(make_session):
    s = make_session("energy-cbf")
    panel = s.panels.study
    assert not s.check_exercise("breaks", "a lot")
    assert "enter a number" in panel.results["breaks"].content
    assert not s.check_exercise("breaks", "nan")
    assert not s.check_exercise("no-such-exercise", "1")
    assert s.study.progress.done == {}


def test_a_page_address_opens_the_lesson_with_its_parameters(make_session):
    s = make_session("phase-plane", start_after=60.0)
    assert s.bridge.receive(_boot("lesson=disk-2d&gamma=20&obstacle=1,1.2&barrier=distance"))
    assert s.lesson.id == "disk-2d" and s.lesson.p["gamma"] == 20.0
    assert s.lesson.p["obstacle"] == (1.0, 1.2) and s.lesson.p["barrier"] == "distance"
    assert read_query(_query_of(s), s.registry) == (
        "disk-2d", {"gamma": "20", "obstacle": "1,1.2", "barrier": "distance"})


def test_link_parameters_are_validated_and_the_bad_ones_named(make_session):
    s = make_session("phase-plane", start_after=60.0)
    s.bridge.receive(_boot("lesson=disk-2d&gamma=1e9&u_max=0.5&recording=/etc/passwd"
                           "&duration=nan"))
    assert s.lesson.p["u_max"] == 0.5 and s.lesson.p["gamma"] != 1e9
    title, body = s.notifier.notifications[-1]
    assert "not used" in title and "gamma" in body and "duration" in body
    assert "root" not in body  # a link never reads a server file


def test_the_address_follows_edits(make_session):
    s = make_session("disk-2d")
    assert _query_of(s) == "lesson=disk-2d"
    s.apply({"gamma": 3.0})
    assert _query_of(s) == "lesson=disk-2d&gamma=3"
    s.apply({"gamma": s.lesson.params.by_name["gamma"].default})
    assert _query_of(s) == "lesson=disk-2d"


def test_param_text_reads_back_as_the_same_value():
    kinds = (Param("a", 1.0, "", min=-1e30, max=1e30),
             Param("v", (0.0, 1.0), "", kind="vector", size=2, min=-9, max=9),
             Param("b", False, "", kind="bool"),
             Param("c", "x", "", kind="choice", choices=("x", "y z")))
    for values in ({"a": 0.1 + 0.2}, {"a": -3.0}, {"a": 1e-17}, {"v": (0.5, -1e-3)},
                   {"b": True}, {"c": "y z"}):
        params = ParamSet(kinds, values)
        text = params.changed_text()
        assert params.parse_assignments(f"{k}={v}" for k, v in text.items()) == values
        assert read_query(link_query("x", text), ["x"]) == ("x", text)


def test_export_replay_sends_one_offline_html_file(make_session):
    s = make_session("disk-2d")
    s.apply({"duration": 0.5})
    assert s.export_replay()
    assert not s.export_replay()  # one at a time
    wait_until(lambda: s.client.downloads, 90, "the download")
    name, data = s.client.downloads[-1]
    assert name == "disk-2d-replay.html"
    page = data.decode()
    assert page.startswith("<!") and "CBF Lab · " in page
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)  # nothing fetched
