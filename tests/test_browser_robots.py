"""Lesson 3 on another arm in headless Chromium: the robot dropdown offers the shipped arms,
picking the Panda from the page loads its posture and scene, draws its meshes, and the run
plays to its end within the lesson's tolerance."""

from __future__ import annotations

import pytest

from app.ui.scene.renderer import ROOT
from tests.test_browser import _save, _scene_box, browser, open_app  # noqa: F401  (fixtures)
from tests.waiting import wait_until as _wait

pytestmark = pytest.mark.browser


def test_lesson_3_switches_to_the_panda_and_runs_to_its_end(open_app):  # noqa: F811
    page, session = open_app("puma-wrist")
    session.panels.compare.value = False
    box = _scene_box(page)
    before = page.screenshot(clip=box)
    robot = session.panels.controls["robot"].handle
    page.locator(f'[id="{robot._impl.uuid}"]').click()
    page.get_by_role("option", name="panda", exact=True).click()
    _wait(lambda: session.lesson.p["robot"] == "panda", what="the robot switch")
    assert len(session.lesson.p["q0"]) == 7
    for name in ("q0", "qdot_des"):
        _wait(lambda name=name: session.panels.controls[name].handle.value.count(",") == 6,
              what=f"the {name} box to show the Panda's seven joints")
    boxes = "() => [...document.querySelectorAll('input')].map(i => i.value)"
    _wait(lambda: "1, 0, 0, 0, 0, 0, 0" in page.evaluate(boxes), what="q̇_des in the page")
    view = session.view.renderer._robots
    _wait(lambda: f"{ROOT}/robot" in view and len(view[f"{ROOT}/robot"].meshes) >= 8,
          what="the Panda's meshes")
    assert f"{ROOT}/puma" not in view
    with session.lock:
        session.playback.start()
        session.set_speed(4.0)
    _wait(lambda: session.lesson.done, timeout=60, what="the Panda's run to finish")
    m = session.lesson.metrics()
    assert m["within_tolerance"] == 1.0 and m["steps"] == 3000
    _wait(lambda: page.screenshot(clip=box) != before, what="the Panda drawn")
    _save(page, "ui-puma-wrist-panda.png")
    assert not session.notifier.errors
