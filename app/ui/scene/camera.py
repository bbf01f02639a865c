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

from lessons.core.scene import (
    Arrow,
    Box,
    Group,
    Label,
    Point,
    Points,
    Polyline,
    Robot,
    Rod,
    Scene,
    Sphere,
)

log = logging.getLogger(__name__)

FOV_2D = math.radians(14.0)
FOV_3D = math.radians(45.0)
MARGIN_2D = 1.25  # the extent plus room for tick labels at the edges
REGION = 0.75  # content beyond center ± this × extent does not widen a 3-D view
FIT_3D = 0.92  # share of the usable canvas (each way) a 3-D view's content may fill
BACK = np.array([1.0, -1.35, 0.9]) / np.linalg.norm([1.0, -1.35, 0.9])  # camera side, 3-D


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


def camera_pose(scene: Scene, canvas: Canvas | None = None,
                floor_z: float | None = None) -> dict[str, Any]:
    """Position, look-at, up, fov and near plane that frame the scene. A 3-D view fits what
    the scene holds (``content_box``; ``floor_z``: where its robots stand) into the part of
    the canvas the floating window leaves free, at the canvas's own aspect ratio."""
    canvas = canvas or Canvas()
    if scene.view == "2d":
        frame = flat_frame(scene, canvas)
        dist = frame.half_h / math.tan(0.5 * FOV_2D)
        c = frame.center
        return {"position": c + np.array([0.0, 0.0, dist]), "look_at": c,
                "up_direction": np.array([0.0, 1.0, 0.0]), "fov": FOV_2D, "near": 0.05 * dist}
    lo, hi = content_box(scene, floor_z)
    c = 0.5 * (lo + hi)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])]) - c
    z = np.array([0.0, 0.0, 1.0])
    screen_up = z - (z @ BACK) * BACK
    screen_up /= np.linalg.norm(screen_up)
    right = np.cross(screen_up, BACK)
    tan_v = math.tan(0.5 * FOV_3D)
    offset = tan_v * (1.0 - canvas.usable)  # the usable part's middle, above the canvas's
    dist = fit_distance(corners @ right, corners @ screen_up, corners @ BACK,
                        FIT_3D * tan_v * max(canvas.aspect, 0.2), FIT_3D * tan_v * canvas.usable,
                        offset)
    # Aim below the content so that it sits in the middle of the usable part.
    shift = screen_up * dist * offset
    return {"position": c + BACK * dist - shift, "look_at": c - shift, "up_direction": z,
            "fov": FOV_3D, "near": 0.01 * float(scene.extent)}


def content_box(scene: Scene, floor_z: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Corners (low, high) of what a 3-D scene draws: spheres, boxes, rods, points, lines,
    labels and robot bases, down to the floor its robots stand on, cut to ``REGION`` extents
    around the scene's center; the scene's region (``center`` ± ``extent``/2) when it holds
    none of these. At least a tenth of the extent each way, so a single point does not fill
    the view."""
    pts: list[np.ndarray] = []
    for el in scene.elements:
        pts.extend(_element_points(el, np.zeros(3)))
    c, ext = np.asarray(scene.center, float), float(scene.extent)
    if not pts:
        return c - 0.5 * ext, c + 0.5 * ext
    allp = np.vstack(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    if not len(allp):
        return c - 0.5 * ext, c + 0.5 * ext
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    if any(isinstance(e, Robot) for e in scene.elements):  # robots stand on their floor
        known = floor_z is not None and math.isfinite(floor_z)
        lo[2] = min(lo[2], floor_z if known else c[2] - 0.5 * ext)  # (else: the region's)
    # Only what lies near the lesson's region counts (a person far off, a long recorded path)
    lo = np.clip(lo, c - REGION * ext, c + REGION * ext)
    hi = np.clip(hi, c - REGION * ext, c + REGION * ext)
    grow = np.maximum(0.0, 0.1 * ext - (hi - lo)) / 2
    return lo - grow, hi + grow


def _element_points(el: Any, at: np.ndarray) -> list[np.ndarray]:
    """Points that bound one element (spheres and boxes by their corners)."""
    if isinstance(el, Group):
        out: list[np.ndarray] = []
        for part in el.parts:
            out.extend(_element_points(part, at + np.asarray(el.position, float)))
        return out
    if isinstance(el, Sphere):
        r = float(el.radius)
        return [at + np.asarray(el.center, float) + np.array([[-r] * 3, [r] * 3])]
    if isinstance(el, Box):
        half = 0.5 * float(np.linalg.norm(el.size))  # any rotation stays inside
        return [at + np.asarray(el.center, float) + np.array([[-half] * 3, [half] * 3])]
    if isinstance(el, Rod | Arrow):
        return [at + np.vstack([el.start, el.end]).astype(float)]
    if isinstance(el, Polyline | Points):
        pts = np.asarray(el.points, float).reshape(-1, 3)
        return [at + pts] if len(pts) else []
    if isinstance(el, Point | Label):
        return [at + np.asarray(el.position, float).reshape(1, 3)]
    if isinstance(el, Robot):
        return [at + np.asarray(el.base, float).reshape(1, 3)]
    return []


def fit_distance(x: np.ndarray, y: np.ndarray, z: np.ndarray, half_w: float, half_h: float,
                 offset: float) -> float:
    """The smallest camera distance along the view axis at which every point (``x`` right,
    ``y`` up, ``z`` towards the camera, from the look-at point) projects within ``half_w``
    and ``half_h`` (tangents) of the picture's middle, the picture's middle drawn ``offset``
    above the canvas's (the camera aims that far below). Bisection: the points' projections
    only shrink towards the middle as the camera backs away."""

    def fits(d: float) -> bool:
        depth = d - z
        if np.any(depth <= 1e-6):
            return False
        return bool(np.all(np.abs(x) <= half_w * depth) and
                    np.all(np.abs(y + offset * d - offset * depth) <= half_h * depth))

    lo, hi = 1e-3, 1.0
    while not fits(hi):
        lo, hi = hi, hi * 2.0
        if hi > 1e6:
            return hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi


def client_canvas(client: viser.ClientHandle, reserve_bottom: int,
                  default: Canvas | None = None) -> Canvas:
    """The client's canvas size from its last camera message (``default`` before one)."""
    try:
        cam = client.camera
        return Canvas(int(cam.image_width), int(cam.image_height), reserve_bottom)
    except Exception:  # no camera message yet (or not a real client)
        return default or Canvas(reserve_bottom=reserve_bottom)


def set_camera(client: viser.ClientHandle, scene: Scene, canvas: Canvas,
               floor_z: float | None = None) -> bool:
    """Point this client's camera at the scene; False if the client has no camera yet."""
    cam = getattr(client, "camera", None)
    if cam is None:
        return False
    pose = camera_pose(scene, canvas, floor_z)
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
