"""Lesson 7 in headless Chromium: its text typesets, its plots draw, a short run plays to its
end (stuck in the notch, as the lesson says), and the map of stuck starts, asked for from the
controls, is computed and drawn without an error."""

from __future__ import annotations

import pytest

from tests.test_browser import _save, _scene_box, browser, open_app  # noqa: F401  (fixtures)
from tests.waiting import wait_until as _wait

pytestmark = pytest.mark.browser


def test_many_obstacles_renders_plays_and_draws_its_map(open_app):  # noqa: F811
    page, session = open_app("many-obstacles")
    assert session.lesson.id == "many-obstacles"
    page.wait_for_selector("math", timeout=30_000)
    assert page.locator('math[display="block"]').count() >= 3
    _wait(lambda: page.locator(".uplot").count() >= 3, timeout=30, what="the three plots")
    assert page.get_by_text("Many obstacles", exact=False).first.is_visible()
    controls = session.panels.controls
    with session.lock:  # play fast: the run is 6 s long, enough to reach the notch
        session.set_speed(4.0)
    controls["duration"].handle.value = 6.0
    _wait(lambda: session.lesson.done and session.lesson.duration == 6.0, timeout=90,
          what="the default run to finish")
    m = session.lesson.metrics()
    assert m["active_final"] == 2 and m["final_error"] > 2.0 and m["within_tolerance"] == 1.0
    box = _scene_box(page)
    before = page.screenshot(clip=box)
    controls["map_grid"].handle.value = 3  # nine starts of 6 s each
    _wait(lambda: session.lesson.done and session.lesson.p["map_grid"] == 3
          and session.lesson._map is not None, timeout=90, what="the map of stuck starts")
    names = session.lesson.scene().by_name()
    assert len(names["stuck_map"].points) >= 5
    _wait(lambda: page.screenshot(clip=box) != before, timeout=15, what="the map drawn")
    _save(page, "ui-many-obstacles.png")
    assert not session.notifier.errors
