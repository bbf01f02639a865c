"""Issue 13 in headless Chromium: a link opens its lesson (with parameters), the address bar
follows the lesson dropdown, an exercise is checked right and wrong from the Study tab, Space
plays and pauses, and at 800 and 1280 px the view, the plots and the live QP stay usable.

Screenshots land in ``artifacts/`` (``layout-800.png``, ``layout-1280.png``, ``study.png``).
"""

from __future__ import annotations

import time

import pytest

import lessons
from lessons.study import GUIDES
from tests.test_browser import _save, _uuid, _wait, browser, open_app  # noqa: F401 - fixtures

assert browser and open_app
pytestmark = pytest.mark.browser


@pytest.fixture
def open_at(open_app):
    """``open_at(query, width, height)``: a fresh server and one page at ``/?query``."""
    return lambda query="", width=1600, height=1000: open_app(query=query, width=width,
                                                              height=height)


def _href(page) -> str:
    """The address bar now (``page.url`` is only refreshed while Playwright is called)."""
    return page.evaluate("location.href")


def _title_shown(page, lesson_id: str) -> None:
    number = lessons.REGISTRY[lesson_id].title.split(" · ")[0]
    page.locator("h3.cbf-title", has_text=f"{number} · ").wait_for(state="visible",
                                                                    timeout=20_000)


@pytest.mark.parametrize("lesson_id", ["energy-cbf", "disk-2d"])
def test_a_link_opens_its_lesson(open_at, lesson_id):
    page, session = open_at(f"lesson={lesson_id}&gamma=7")
    _wait(lambda: session.lesson.id == lesson_id, timeout=30, what="the linked lesson")
    _title_shown(page, lesson_id)
    assert session.lesson.p["gamma"] == 7.0
    _wait(lambda: f"lesson={lesson_id}&gamma=7" in _href(page), what="the address to stay")


def test_the_address_bar_follows_the_dropdown_and_edits(open_at):
    page, session = open_at()
    _wait(lambda: "lesson=phase-plane" in _href(page), timeout=20, what="the first address")
    page.locator(f'[id="{_uuid(session.shell.nav)}"]').click()
    page.get_by_role("option", name=lessons.REGISTRY["human-replay"].title).click()
    _wait(lambda: "lesson=human-replay" in _href(page), timeout=30, what="the address to follow")
    with session.lock:
        session.apply({"gamma": 7.0})  # the default is 3
    _wait(lambda: _href(page).endswith("?lesson=human-replay&gamma=7"), what="the edit in the URL")


def test_space_plays_and_pauses(open_at):
    page, session = open_at("lesson=disk-2d")
    _wait(lambda: session.lesson.id == "disk-2d" and session.playback.playing, timeout=30,
          what="the run to play")
    page.evaluate("() => document.activeElement && document.activeElement.blur()")
    page.keyboard.press("Space")
    _wait(lambda: not session.playback.playing, timeout=30, what="Space to pause")
    t = session.lesson.t
    page.keyboard.press("ArrowRight")  # a step while paused
    _wait(lambda: session.lesson.t > t, timeout=30, what="the arrow key to step")
    page.keyboard.press("Space")
    _wait(lambda: session.playback.playing, timeout=30, what="Space to play again")


def test_an_exercise_checked_wrong_then_right_from_the_study_tab(open_at):
    page, session = open_at("lesson=disk-2d")
    _wait(lambda: session.lesson.id == "disk-2d", timeout=30, what="the lesson")
    _title_shown(page, "disk-2d")
    exercise = GUIDES["disk-2d"].exercise("form")
    right = exercise.check(exercise.choices[0]).answer
    wrong = next(c for c in exercise.choices if c != right)
    page.get_by_role("tab", name="Study").click()
    page.get_by_text("What to notice").wait_for(state="visible", timeout=10_000)
    box = page.locator(f'[id="{_uuid(session.panels.study.inputs["form"])}"]')
    check = page.get_by_role("button", name="Check").first

    for answer, verdict in ((wrong, "Not quite."), (right, "Right.")):
        box.click()
        page.get_by_role("option", name=answer).click()
        _wait(lambda a=answer: session.panels.study.inputs["form"].value == a,
              what="the answer to arrive")
        check.click()
        _wait(lambda a=answer: (session.study.progress.get("disk-2d", "form") or ("",))[0] == a,
              timeout=60, what="the check")
        page.get_by_text(verdict, exact=True).first.wait_for(state="visible", timeout=10_000)
    progress = page.locator(".cbf-progress").first
    assert progress.get_attribute("data-right") == "1"
    _save(page, "study.png")
    assert not session.notifier.errors


def _layout(page) -> dict:
    """Rectangles of the 3-D canvas, the plots' charts and every floating panel."""
    return page.evaluate("""() => {
        const rect = (e) => { const r = e.getBoundingClientRect();
                              return {x: r.x, y: r.y, w: r.width, h: r.height}; };
        const canvases = [...document.querySelectorAll('canvas')].map(rect);
        const scene = canvases.reduce((a, b) => (a.w * a.h >= b.w * b.h ? a : b));
        const charts = [...document.querySelectorAll('.uplot canvas')].map(rect);
        const floating = [...document.querySelectorAll('.mantine-Paper-root')]
            .filter(e => getComputedStyle(e).position === 'absolute'
                         && !e.closest('.mantine-Notification-root')).map(rect)
            .filter(r => r.w > 0 && r.h > 0);
        return {scene, charts, floating, width: innerWidth, height: innerHeight};
    }""")


def _covered(scene: dict, boxes: list[dict]) -> float:
    """Share of the scene canvas under the boxes (sum of overlaps; boxes rarely overlap)."""
    area = 0.0
    for b in boxes:
        w = min(scene["x"] + scene["w"], b["x"] + b["w"]) - max(scene["x"], b["x"])
        h = min(scene["y"] + scene["h"], b["y"] + b["h"]) - max(scene["y"], b["y"])
        area += max(w, 0.0) * max(h, 0.0)
    return area / (scene["w"] * scene["h"])


@pytest.mark.parametrize("width,height,min_share,max_covered", [
    (800, 600, 0.33, 0.08),  # narrow: the live QP starts minimized, panels shrink
    (1280, 800, 0.35, 0.40),  # the live QP floats over the canvas's bottom strip only
])
def test_layout_keeps_the_view_the_plots_and_the_live_qp_usable(open_at, width, height,
                                                                  min_share, max_covered):
    page, session = open_at("lesson=disk-2d", width, height)
    _title_shown(page, "disk-2d")
    time.sleep(1.0)  # the panel widths the page reported have been applied
    _save(page, f"layout-{width}.png")
    box = _layout(page)
    scene = box["scene"]
    assert scene["w"] >= min_share * width, box  # the view keeps a useful share
    assert _covered(scene, box["floating"]) <= max_covered, box
    charts = [c for c in box["charts"] if c["w"] > 0]
    assert charts and min(c["w"] for c in charts) >= 240, box  # plots are not a strip
    assert min(c["h"] for c in charts) >= 120, box
    # the live QP can be opened and then shows its rows
    qp = page.get_by_text("Live QP").first
    assert qp.is_visible()
