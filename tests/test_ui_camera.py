"""3-D camera framing (``app/ui/scene/camera.py``): what a scene holds is fitted into the part
of the canvas the floating live-QP window leaves free, at the canvas's own aspect ratio, so
lesson 4's arm and obstacle are whole and large in a narrow (800 px window) canvas and a wide
one. Checked by projecting points with the pinhole model viser's camera uses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.ui.scene.camera import Canvas, camera_pose, content_box, fit_distance
from app.ui.widgets.shell import QP_RESERVE_PX
from lessons.energy_cbf import EnergyCBF

FLOOR = -0.672  # the PUMA's pedestal, as the renderer reports it


def project(pose: dict, canvas: Canvas, point) -> tuple[float, float]:
    """Canvas pixel (x right, y down) of a world point under ``pose``."""
    pos, look, up = (np.asarray(pose[k], float) for k in ("position", "look_at", "up_direction"))
    fwd = (look - pos) / np.linalg.norm(look - pos)
    right = np.cross(fwd, up) / np.linalg.norm(np.cross(fwd, up))
    true_up = np.cross(right, fwd)
    d = np.asarray(point, float) - pos
    depth, tan = d @ fwd, math.tan(pose["fov"] / 2)
    nx = (d @ right) / (depth * tan * canvas.aspect)
    ny = (d @ true_up) / (depth * tan)
    return (nx + 1) / 2 * canvas.width, (1 - ny) / 2 * canvas.height


def arm_points(lesson: EnergyCBF) -> np.ndarray:
    """The arm from its pedestal's foot to the top of its wrist sphere, and the obstacle."""
    wrist = lesson.P[0]
    r_w, r_o = lesson.p["wrist_radius"], lesson.p["obstacle_radius"]
    obs = np.asarray(lesson.p["obstacle"], float)
    return np.array([[0, 0, FLOOR], [0, 0, 0], wrist + [0, 0, r_w], wrist - [0, 0, r_w],
                     obs + [0, 0, r_o], obs - [0, 0, r_o], obs + [r_o, 0, 0], obs - [r_o, 0, 0]])


@pytest.mark.parametrize("size", [(280, 600), (592, 900), (1200, 800)])
def test_lesson_4_is_whole_and_large_in_the_free_part_of_any_canvas(size):
    lesson = EnergyCBF()
    canvas = Canvas(*size, reserve_bottom=QP_RESERVE_PX)
    scene = lesson.scene()
    pose = camera_pose(scene, canvas, FLOOR)
    px = np.array([project(pose, canvas, p) for p in arm_points(lesson)])
    free_bottom = canvas.height * canvas.usable
    assert np.all(px[:, 0] >= 0) and np.all(px[:, 0] <= canvas.width), px
    assert np.all(px[:, 1] >= 0) and np.all(px[:, 1] <= free_bottom), (px, free_bottom)
    tall = px[:, 1].max() - px[:, 1].min()
    wide = px[:, 0].max() - px[:, 0].min()
    # the view is as large as the free part allows one way or the other
    assert tall >= 0.3 * canvas.height or wide >= 0.5 * canvas.width, (tall, wide)
    lo, hi = content_box(scene, FLOOR)
    corners = [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    box = np.array([project(pose, canvas, p) for p in corners])
    assert box[:, 0].min() >= -1 and box[:, 0].max() <= canvas.width + 1
    assert box[:, 1].min() >= -1 and box[:, 1].max() <= free_bottom + 1


def test_the_narrow_canvas_of_an_800_px_window_shows_the_arm_a_third_of_its_height():
    lesson = EnergyCBF()
    canvas = Canvas(280, 600, reserve_bottom=QP_RESERVE_PX)  # measured in Chromium, 800x600
    pose = camera_pose(lesson.scene(), canvas, FLOOR)
    px = np.array([project(pose, canvas, p) for p in arm_points(lesson)[:4]])
    assert px[:, 1].max() - px[:, 1].min() >= 0.3 * canvas.height


def test_fit_distance_is_the_closest_that_holds_every_point():
    # a point 1 right of the look-at point, in a view of half-width tangent 0.5: d = 2
    d = fit_distance(np.array([1.0]), np.array([0.0]), np.array([0.0]), 0.5, 0.5, 0.0)
    assert d == pytest.approx(2.0, rel=1e-6)
    # a point nearer the camera (z = 1) needs the camera one unit further
    d = fit_distance(np.array([1.0]), np.array([0.0]), np.array([1.0]), 0.5, 0.5, 0.0)
    assert d == pytest.approx(3.0, rel=1e-6)
    # an offset picture: y = 0 drawn 0.2 above the middle, half height 0.3; y = -1 needs
    # |-1 + 0.2·0| <= 0.3 d  ->  d = 10/3
    d = fit_distance(np.array([0.0]), np.array([-1.0]), np.array([0.0]), 1.0, 0.3, 0.2)
    assert d == pytest.approx(10 / 3, rel=1e-6)
