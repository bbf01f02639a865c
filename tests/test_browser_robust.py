"""Lesson 8 in headless Chromium: the page renders its text as MathML and its four plots, the
run goes on, and switching the margin off from the controls makes it leak (the red marks and
the lesson's own verdict)."""

from __future__ import annotations

import pytest

from tests.test_browser import _save, browser, open_app  # noqa: F401  (fixtures)
from tests.waiting import wait_until as _wait

pytestmark = pytest.mark.browser


def test_robust_margins_renders_and_the_margin_switch_acts(open_app):  # noqa: F811
    page, session = open_app("robust-margins")
    assert session.lesson.id == "robust-margins"
    page.wait_for_selector("math", timeout=30_000)
    assert page.locator('math[display="block"]').count() >= 2
    _wait(lambda: page.locator(".uplot").count() >= 4, timeout=30, what="the four plots")
    assert page.get_by_text("Robust margins", exact=False).first.is_visible()
    session.panels.controls["duration"].handle.value = 1.5  # a short run: it plays in real time
    _wait(lambda: session.lesson.done and session.lesson.duration == 1.5, timeout=60,
          what="the default run to finish")
    assert session.lesson.metrics()["within_tolerance"] == 1.0  # margin on: it holds
    session.panels.controls["margin"].handle.value = "none"  # as the dropdown would
    _wait(lambda: session.lesson.done and session.lesson.p["margin"] == "none"
          and session.lesson.metrics()["within_tolerance"] == 0.0, timeout=60,
          what="the nominal run to leak")
    _save(page, "ui-robust-margins.png")
    assert not session.notifier.errors
