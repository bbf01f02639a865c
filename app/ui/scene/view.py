"""One tab's 3-D view: the renderer, the backdrop and the camera framing, kept together
because all three follow the same lesson scene and canvas.

The session marks the view stale (``invalidate``) whenever the lesson or what it shows
changed, and ``draw`` redraws only then. For a few seconds after a lesson opens, and again
after its page says it has rendered (``settle``: on a loaded machine the panels dock long
after the lesson opened), the view follows canvas-size changes and re-frames the camera; it
re-frames too once the floor its robots stand on is known (after their first draw).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import viser

from lessons.core.scene import Color, Scene

from .backdrop import Backdrop
from .camera import Canvas, client_canvas, set_camera
from .drag import DragHandler, LimitsFor
from .renderer import SceneRenderer

REFRAME_S = 4.0  # after a lesson opens, follow canvas-size changes while the layout settles
# Shadow maps are redrawn whenever anything moves: with software WebGL (no GPU, remote
# desktops, CI) a frame of the cobot lesson then takes ~600 ms instead of ~15 ms, and the
# whole page stalls. The floor grid and the lighting give enough depth without them.
CAST_SHADOWS = False


class SceneView:
    """Renderer + backdrop + camera of one client. Called under the session lock."""

    def __init__(self, client: viser.ClientHandle, on_drag: DragHandler,
                 limits_for: LimitsFor, reserve_bottom: int = 0) -> None:
        self.client = client
        client.scene.configure_default_lights(enabled=True, cast_shadow=CAST_SHADOWS)
        self.renderer = SceneRenderer(client, on_drag, limits_for)
        self.backdrop = Backdrop(client.scene)
        self.canvas = Canvas(reserve_bottom=reserve_bottom)  # what the camera was framed for
        self._floor: float | None = None  # the robots' floor the camera was framed for
        self._reframe_until = 0.0
        self._stale = True

    @property
    def legend(self) -> list[tuple[str, Color]]:
        return self.renderer.legend

    def open(self, scene: Scene) -> None:
        """A new lesson: clear the old one's nodes and frame the camera for ``scene``."""
        self.renderer.clear()
        self.backdrop.clear()
        self.canvas = client_canvas(self.client, self.canvas.reserve_bottom, self.canvas)
        self._floor = None
        set_camera(self.client, scene, self.canvas)
        self.settle()

    def settle(self) -> None:
        """Follow the canvas for a while from now (the page has laid the lesson out)."""
        self._reframe_until = time.monotonic() + REFRAME_S
        self._stale = True

    def invalidate(self) -> None:
        """The lesson's scene changed: redraw on the next ``draw``."""
        self._stale = True

    @property
    def stale(self) -> bool:
        """A redraw is pending (or the layout may still settle after a lesson opened)."""
        return self._stale or time.monotonic() < self._reframe_until

    def draw(self, scene_of: Callable[[], Scene], throttle: bool,
             force: bool = False) -> Scene | None:
        """Redraw if stale (or ``force``); returns the scene drawn, else None. ``throttle``
        (a playing run) lets ghost robots skip frames."""
        if time.monotonic() < self._reframe_until:
            self._follow_canvas(scene_of)
        if not (self._stale or force):
            return None
        scene = scene_of()
        self.renderer.update(scene, throttle=throttle)
        self.backdrop.update(scene, self.canvas, self.renderer.floor_z)
        self._stale = False
        return scene

    def _follow_canvas(self, scene_of: Callable[[], Scene]) -> None:
        """Re-frame when the canvas size changed, or the robots' floor became known."""
        canvas = client_canvas(self.client, self.canvas.reserve_bottom, self.canvas)
        floor = self.renderer.floor_z
        if canvas.key() != self.canvas.key() or floor != self._floor:
            self.canvas, self._floor = canvas, floor
            set_camera(self.client, scene_of(), canvas, floor)
            self._stale = True
