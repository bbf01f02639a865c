"""Camera framing for a lesson's Scene: a top-down "2-D" view or a 3-D one.

viser has no orthographic camera; a camera straight above with a narrow field of view has
little perspective and reads as a flat plot. Framing depends on the canvas aspect ratio (the
docked panels make the canvas narrow), so the scene view re-frames while the page layout
settles. The backdrop (``backdrop.py``) follows the same framing.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from lessons.core.scene import Scene

log = logging.getLogger(__name__)

FOV_2D = math.radians(14.0)
FOV_3D = math.radians(45.0)
MARGIN_2D = 1.25  # the extent plus room for tick labels at the edges
FILL_3D = 0.68  # half the visible height of a 3-D view, in units of the scene extent


@dataclass(frozen=True)
class Canvas:
    """The browser's 3-D canvas in pixels, and a strip at its bottom kept free for the
    floating live-QP window."""

    width: int = 800
    height: int = 600
    reserve_bottom: int = 0

    @property
    def aspect(self) -> float:
        return max(self.width, 1) / max(self.height, 1)

    @property
    def usable(self) -> float:
        """Share of the height left for the scene."""
        return max(0.4, 1.0 - self.reserve_bottom / max(self.height, 1))

    def key(self) -> tuple:
        return (round(self.aspect, 2), round(self.usable, 2))


@dataclass(frozen=True)
class Frame:
    """What a top-down view shows: the camera's center, half sizes in world units, and the
    world y below which the floating window may cover the view."""

    center: np.ndarray
    half_w: float
    half_h: float
    bottom: float


def flat_frame(scene: Scene, canvas: Canvas) -> Frame:
    """The smallest view holding ``extent`` both ways (plus margin) in the usable part of
    the canvas, with the content centred in that part."""
    r = 0.5 * MARGIN_2D * float(scene.extent)
    aspect = max(canvas.aspect, 0.2)
    half_h = max(r / canvas.usable, r / aspect)
    c = np.asarray(scene.center, float).copy()
    top = c[1] + canvas.usable * half_h  # the content is centred in the top usable part
    c[1] = top - half_h
    return Frame(c, half_h * aspect, half_h, top - 2 * canvas.usable * half_h)


def camera_pose(scene: Scene, canvas: Canvas | None = None) -> dict[str, Any]:
    """Position, look-at, up, fov and near plane that frame the scene."""
    canvas = canvas or Canvas()
    if scene.view == "2d":
        frame = flat_frame(scene, canvas)
        dist = frame.half_h / math.tan(0.5 * FOV_2D)
        c = frame.center
        return {"position": c + np.array([0.0, 0.0, dist]), "look_at": c,
                "up_direction": np.array([0.0, 1.0, 0.0]), "fov": FOV_2D, "near": 0.05 * dist}
    c = np.asarray(scene.center, float)
    ext = float(scene.extent)
    back = np.array([1.0, -1.35, 0.9]) / np.linalg.norm([1.0, -1.35, 0.9])
    dist = FILL_3D * ext / math.tan(0.5 * FOV_3D) / min(1.0, canvas.aspect)
    # Lift the picture into the part of the canvas the floating window leaves free.
    z = np.array([0.0, 0.0, 1.0])
    screen_up = z - (z @ back) * back
    screen_up /= np.linalg.norm(screen_up)
    shift = screen_up * dist * math.tan(0.5 * FOV_3D) * (1.0 - canvas.usable)
    return {"position": c + back * dist - shift, "look_at": c - shift, "up_direction": z,
            "fov": FOV_3D, "near": 0.01 * ext}


def client_canvas(client: viser.ClientHandle, reserve_bottom: int,
                  default: Canvas | None = None) -> Canvas:
    """The client's canvas size from its last camera message (``default`` before one)."""
    try:
        cam = client.camera
        return Canvas(int(cam.image_width), int(cam.image_height), reserve_bottom)
    except Exception:  # no camera message yet (or not a real client)
        return default or Canvas(reserve_bottom=reserve_bottom)


def set_camera(client: viser.ClientHandle, scene: Scene, canvas: Canvas) -> bool:
    """Point this client's camera at the scene; False if the client has no camera yet."""
    cam = getattr(client, "camera", None)
    if cam is None:
        return False
    pose = camera_pose(scene, canvas)
    try:
        cam.fov = pose["fov"]
        cam.near = pose["near"]
        cam.up_direction = pose["up_direction"]
        cam.position = pose["position"]  # viser moves look_at along with the position,
        cam.look_at = pose["look_at"]  # so the look-at point goes second
    except Exception:  # viser asserts before the first camera message
        log.debug("camera not ready; keeping the default view", exc_info=True)
        return False
    return True
