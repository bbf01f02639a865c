"""Lesson 4's camera in the real page: at an 800x600 window (a canvas ~280 px wide between the
panels) and at 1400x900, the camera the browser reports frames the whole arm and obstacle in
the canvas, the arm at least 30% of the canvas's height (it was ~80 px at 800 px)."""

from __future__ import annotations

import numpy as np
import pytest

from app.ui.scene.camera import Canvas
from app.ui.widgets.shell import QP_RESERVE_PX
from tests.test_browser import _project, _scene_box, browser, open_app  # noqa: F401
from tests.test_ui_camera import arm_points
from tests.waiting import wait_until

pytestmark = pytest.mark.browser


@pytest.mark.parametrize("size", [(800, 600), (1400, 900)])
def test_lesson_4_frames_the_arm_large_and_whole(open_app, size):  # noqa: F811
    page, session = open_app("energy-cbf", width=size[0], height=size[1])
    page.wait_for_selector(".cbf-text", state="attached", timeout=60_000)

    def framed() -> bool:  # the camera was framed for the canvas the browser reports
        cam = session.client.camera
        canvas = Canvas(int(cam.image_width), int(cam.image_height), QP_RESERVE_PX)
        view = session.view
        return view.renderer.floor_z is not None and view._floor == view.renderer.floor_z \
            and view.canvas.key() == canvas.key()

    wait_until(framed, 60, "the camera framed for the page's canvas")
    box = _scene_box(page)
    cam = session.client.camera
    assert abs(box["width"] - cam.image_width) <= 2  # the canvas the camera was framed for
    with session.lock:
        pts = arm_points(session.lesson)
    px = np.array([_project(cam, p, box) for p in pts])
    assert np.all(px[:, 0] >= box["x"]) and np.all(px[:, 0] <= box["x"] + box["width"]), px
    assert np.all(px[:, 1] >= box["y"]) and np.all(px[:, 1] <= box["y"] + box["height"]), px
    arm = px[:4, 1]  # pedestal foot to the wrist sphere
    assert arm.max() - arm.min() >= 0.3 * box["height"], (arm, box)
