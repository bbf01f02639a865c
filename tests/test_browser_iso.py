"""Lesson 9 in headless Chromium: a deep link opens it with its parameters, the page renders
its text as MathML and its four plots and the 3-D scene of lesson 5, the SSM run stays within
its rule, and switching to power and force limiting from the controls reruns it with the
permitted speed of the hands."""

from __future__ import annotations

import pytest

from lessons.core.iso_pfl import permitted_speed
from tests.test_browser import _save, browser, open_app  # noqa: F401  (fixtures)
from tests.waiting import wait_until as _wait

pytestmark = pytest.mark.browser


def test_iso_15066_deep_link_renders_and_the_mode_switch_acts(open_app):  # noqa: F811
    page, session = open_app(query="lesson=iso-15066&mode=ssm&duration=2")
    _wait(lambda: session.lesson.id == "iso-15066", timeout=30, what="the linked lesson")
    assert session.lesson.p["mode"] == "ssm" and session.lesson.p["duration"] == 2.0
    page.locator("h3.cbf-title", has_text="9 · ").wait_for(state="visible", timeout=30_000)
    page.wait_for_selector("math", timeout=30_000)
    assert page.locator('math[display="block"]').count() >= 3  # S_p, eq. (17) match, Annex A
    assert page.get_by_text("protective separation distance", exact=False).first.is_visible()
    _wait(lambda: page.locator(".uplot").count() >= 4, timeout=30, what="the four plots")
    _wait(lambda: session.lesson.done, timeout=60, what="the SSM run to finish")
    assert session.lesson.metrics()["within_tolerance"] == 1.0
    session.panels.controls["mode"].handle.value = "pfl"  # as the dropdown would
    _wait(lambda: session.lesson.done and session.lesson.p["mode"] == "pfl", timeout=60,
          what="the PFL run to finish")
    m = session.lesson.metrics()
    assert m["v_permitted"] == pytest.approx(permitted_speed("hand", m["robot_mass"]))
    _save(page, "ui-iso-15066.png")
    assert not session.notifier.errors
