"""Scene (plain data from a lesson) -> viser scene nodes, updated in place by element name.

Every element's specs (``elements.py``) are applied under ``ROOT``: a node whose fixed
arguments changed is recreated, live properties are assigned, nodes whose names disappear
are removed. Robots are ``RobotView``s (``robot.py``); draggable elements get transform
controls and grabbable nodes (``drag.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import viser

from lessons.core.scene import Robot, Scene

from .drag import DragControls, DragHandler, LimitsFor
from .elements import Context, Spec, element_specs, legend_entries
from .robot import RobotView

ROOT = "/lesson"


@dataclass
class _Node:
    fingerprint: tuple
    handle: viser.SceneNodeHandle


class SceneRenderer:
    """Keeps one client's viser scene equal to the latest ``Scene`` of its lesson."""

    def __init__(self, client: viser.ClientHandle, on_drag: DragHandler | None = None,
                 limits_for: LimitsFor | None = None) -> None:
        self.api = client.scene
        self._nodes: dict[str, _Node] = {}
        self._robots: dict[str, RobotView] = {}
        self.drags = DragControls(self.api, on_drag, limits_for)
        self.ctx = Context("3d", 2.0)
        self.legend: list[tuple[str, tuple[int, int, int]]] = []

    @property
    def names(self) -> set[str]:
        return set(self._nodes) | set(self._robots)

    @property
    def floor_z(self) -> float | None:
        """Where the floor belongs: under the lowest robot pedestal (None without robots)."""
        return min((r.floor_z for r in self._robots.values()), default=None)

    def update(self, scene: Scene, throttle: bool = False) -> None:
        """Make the viser scene match ``scene``; ``throttle`` (a playing run, where the next
        frames catch up) lets ghost robots skip frames."""
        self.ctx = Context(scene.view, max(float(scene.extent), 1e-6))
        seen: set[str] = set()
        for el in scene.elements:
            if isinstance(el, Robot):
                seen.add(self._robot(el, throttle))
                continue
            for suffix, spec in element_specs(el, self.ctx):
                path = f"{ROOT}/{el.name}{suffix}"
                handle = self._apply(path, spec)
                if el.drag is not None and suffix in ("", "__outline"):
                    self.drags.bind_node(el, handle)
                seen.add(path)
        for path in [p for p in self._nodes if p not in seen]:
            self._nodes.pop(path).handle.remove()
        for path in [p for p in self._robots if p not in seen]:
            self._robots.pop(path).remove()
        self.drags.sync(scene.elements, self.ctx.extent)
        self.legend = legend_entries(scene)

    def clear(self) -> None:
        for node in self._nodes.values():
            node.handle.remove()
        for robot in self._robots.values():
            robot.remove()
        self._nodes.clear()
        self._robots.clear()
        self.drags.clear()
        self.legend = []

    def _apply(self, path: str, spec: Spec) -> viser.SceneNodeHandle:
        fp = spec.fingerprint()
        node = self._nodes.get(path)
        if node is not None and node.fingerprint != fp:
            node.handle.remove()
            node = None
        if node is None:
            live = dict(spec.live)
            visible = live.pop("visible", True)
            handle = getattr(self.api, spec.method)(path, **spec.fixed, **live)
            handle.visible = visible
            self._nodes[path] = _Node(fp, handle)
            return handle
        for key, value in spec.live.items():
            setattr(node.handle, key, value)
        return node.handle

    def _robot(self, el: Robot, throttle: bool = False) -> str:
        path = f"{ROOT}/{el.name}"
        view = self._robots.get(path)
        if view is not None and not view.matches(el):
            view.remove()
            view = None
        if view is None:
            view = RobotView(self.api, path, el)
            self._robots[path] = view
        view.update(el, throttle)
        return path
