"""Grid plus axis lines, axis names and tick labels behind a lesson's scene.

A flat view gets a plot-like backdrop (grid lines on the tick step, ticks kept clear of the
floating live-QP window); a 3-D view a floor grid under the lowest robot pedestal. Rebuilt
only when the framing or the scene's extent changes.
"""

from __future__ import annotations

import numpy as np
import viser

from lessons.core.scene import Scene

from ..numeric import fmt_tick, nice_step, ticks
from .camera import Canvas, Frame, flat_frame

AXIS_COLOR = (90, 98, 110)


class Backdrop:
    """Grid plus axis lines, axis names and tick labels for one client scene."""

    def __init__(self, api: viser.SceneApi) -> None:
        self.api = api
        self.handles: list[viser.SceneNodeHandle] = []
        self._key: tuple | None = None

    def update(self, scene: Scene, canvas: Canvas, floor_z: float | None = None) -> None:
        """``floor_z``: height of the floor in a 3-D view (under a robot's pedestal)."""
        floor = 0.0 if floor_z is None else round(float(floor_z), 6)
        key = (scene.view, tuple(np.round(scene.center, 9)), round(scene.extent, 9),
               scene.axis_labels, canvas.key(), floor)
        if key == self._key:
            return
        self.clear()
        self._key = key
        if scene.view == "2d":
            self._flat(scene, flat_frame(scene, canvas))
        else:
            self._floor(scene, floor)

    def clear(self) -> None:
        for h in self.handles:
            h.remove()
        self.handles = []
        self._key = None

    def _floor(self, scene: Scene, z: float = 0.0) -> None:
        ext = float(scene.extent)
        cell = nice_step(ext, 10)
        c = np.asarray(scene.center, float)
        self.handles.append(self.api.add_grid(
            "/backdrop/grid", width=3 * ext, height=3 * ext, cell_size=cell,
            section_size=5 * cell, position=(c[0], c[1], z), shadow_opacity=0.15))

    def _flat(self, scene: Scene, frame: Frame) -> None:
        ext = float(scene.extent)
        c = frame.center
        step = nice_step(2 * frame.half_h, 8)
        size = 4 * max(frame.half_w, frame.half_h)
        # Grid lines on multiples of the tick step: offset the grid so they pass through 0.
        origin = (np.round(c[:2] / step) * step)
        self.handles.append(self.api.add_grid(
            "/backdrop/grid", width=size, height=size, cell_size=step / 2,
            section_size=step, cell_color=(238, 240, 244), section_color=(214, 218, 226),
            position=(origin[0], origin[1], -0.012 * ext), shadow_opacity=0.0,
            fade_distance=1e4))
        self._axes(frame, ext, step, scene.axis_labels)

    def _axes(self, f: Frame, ext: float, step: float, labels: tuple[str, str]) -> None:
        x0, x1 = f.center[0] - f.half_w, f.center[0] + f.half_w
        y0, y1 = f.bottom, f.center[1] + f.half_h  # ticks stay clear of the floating window
        lines = []
        if x0 < 0 < x1:
            lines.append([[0, f.center[1] - f.half_h, 0], [0, y1, 0]])
        if y0 < 0 < y1:
            lines.append([[x0, 0, 0], [x1, 0, 0]])
        if lines:
            self.handles.append(self.api.add_line_segments(
                "/backdrop/axes", np.array(lines, np.float32) + [0, 0, -0.01 * ext],
                AXIS_COLOR, thickness=1.0, thickness_units="screen"))
        pad = 0.012 * 2 * f.half_h
        for i, x in enumerate(ticks(x0 + 3 * pad, x1 - 3 * pad, 8)):
            self._label(f"/backdrop/xt{i}", fmt_tick(x), (x, y0 + pad), "bottom-center")
        for i, y in enumerate(ticks(y0 + 3 * pad, y1 - 3 * pad, 8)):
            self._label(f"/backdrop/yt{i}", fmt_tick(y), (x0 + pad, y), "center-left")
        self._label("/backdrop/xname", labels[0], (x1 - pad, y0 + 3.2 * pad), "bottom-right",
                    1.05)
        self._label("/backdrop/yname", labels[1], (x0 + pad, y1 - pad), "top-left", 1.05)

    def _label(self, name: str, text: str, xy: tuple[float, float], anchor: str,
               scale: float = 0.85) -> None:
        self.handles.append(self.api.add_label(
            name, text, position=(float(xy[0]), float(xy[1]), 0.0), anchor=anchor,
            font_size_mode="screen", font_screen_scale=scale))
