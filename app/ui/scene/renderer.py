"""Scene (plain data from a lesson) -> viser scene nodes, updated in place by element name.

Every element's specs (``elements.py``) are applied under ``ROOT``: a node whose fixed
arguments changed is recreated, live properties are assigned, nodes whose names disappear
are removed. Robots are ``RobotView``s (``robot.py``), polylines ``Trail``s that send only
what they gained (``trails.py``); draggable elements get transform controls and grabbable
nodes (``drag.py``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import viser

from lessons.core.scene import Element, Group, Polyline, Robot, Scene

from .drag import DragControls, DragHandler, LimitsFor
from .elements import Context, Spec, element_specs, legend_entries
from .poses import set_pose
from .robot import RobotView
from .trails import Trail, trail_style

ROOT = "/lesson"
# While a run plays, lines already drawn (the trails) are updated this often, not every frame:
# their tails are the biggest per-frame updates, and a trail a few frames behind its marker
# is not noticed while the marker itself moves every frame.
TRAIL_PERIOD = 0.2
POSES = frozenset({"position", "wxyz"})


@dataclass
class _Node:
    fingerprint: tuple
    handle: viser.SceneNodeHandle
    live: dict[str, Any] = field(default_factory=dict)  # the live values last assigned


def element_key(el: Any) -> Any:
    """A hashable copy of an element's data (arrays by their bytes): an element whose key is
    the one drawn last frame needs no specs built and no properties compared. Most of a
    lesson's scene (regions, bounds, labels, markers at rest) is the same every frame."""
    kind = type(el)
    if kind in _PLAIN:
        return el
    if kind is np.ndarray:
        return (el.shape, el.dtype.str, el.tobytes())
    if kind is tuple or kind is list:
        return tuple(map(element_key, el))
    if isinstance(el, Element):  # the scene's elements are plain dataclasses
        return (kind, *map(element_key, vars(el).values()))
    return el


_PLAIN = frozenset({int, float, str, bool, type(None)})


def _same(a: Any, b: Any) -> bool:
    """Exactly the value assigned last time (viser would compare it with ``allclose``, which
    costs tens of µs per property, on every node, every frame)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and a.dtype == b.dtype and bool(np.array_equal(a, b))
    try:
        return bool(a == b) and type(a) is type(b)
    except (TypeError, ValueError):
        return False


class SceneRenderer:
    """Keeps one client's viser scene equal to the latest ``Scene`` of its lesson."""

    def __init__(self, client: viser.ClientHandle, on_drag: DragHandler | None = None,
                 limits_for: LimitsFor | None = None) -> None:
        self.api = client.scene
        self._nodes: dict[str, _Node] = {}
        self._robots: dict[str, RobotView] = {}
        self._trails: dict[str, Trail] = {}
        self._drawn: dict[str, tuple[Any, set[str]]] = {}  # element path -> (key, node paths)
        self.drags = DragControls(self.api, on_drag, limits_for)
        self.ctx = Context("3d", 2.0)
        self.show_trails = True  # the trails toggle: polylines marked ``trail`` are left out
        self._next_trails = 0.0  # monotonic time the drawn lines are next due while throttled
        self.legend: list[tuple[str, tuple[int, int, int]]] = []

    @property
    def names(self) -> set[str]:
        return set(self._nodes) | set(self._robots) | set(self._trails)

    @property
    def floor_z(self) -> float | None:
        """Where the floor belongs: under the lowest robot pedestal (None without robots)."""
        return min((r.floor_z for r in self._robots.values()), default=None)

    def update(self, scene: Scene, throttle: bool = False) -> None:
        """Make the viser scene match ``scene``; ``throttle`` (a playing run, where the next
        frames catch up) lets ghost robots skip frames and drawn lines wait ``TRAIL_PERIOD``."""
        ctx = Context(scene.view, max(float(scene.extent), 1e-6))
        if ctx != self.ctx:
            self._drawn.clear()
        self.ctx = ctx
        seen: set[str] = set()
        ghosts = 0
        lines = self._lines_due(throttle)
        for el in scene.elements:
            if isinstance(el, Robot):
                ghosts += el.opacity < 1.0
                seen.add(self._robot(el, throttle, ghosts if el.opacity < 1.0 else 0))
                continue
            if isinstance(el, Polyline):
                if not (self.show_trails or not el.trail):
                    continue
                path = f"{ROOT}/{el.name}"
                seen.add(path if not lines and path in self._trails else self._trail(el))
                continue
            key = element_key(el)
            seen |= self._unchanged(el.name, key) or self._group(el, key)
        # children before their parents (viser removes a parent's children with it)
        for path in sorted((p for p in self._nodes if p not in seen), key=len, reverse=True):
            self._nodes.pop(path).handle.remove()
        for name in [n for n, (_, paths) in self._drawn.items() if not paths <= seen]:
            del self._drawn[name]
        for path in [p for p in self._robots if p not in seen]:
            self._robots.pop(path).remove()
        for path in [p for p in self._trails if p not in seen]:
            self._trails.pop(path).remove()
        self.drags.sync(scene.elements, self.ctx.extent)
        self.legend = legend_entries(scene, self.show_trails)

    def _lines_due(self, throttle: bool) -> bool:
        """Whether the drawn lines are updated this frame (always, unless ``throttle``)."""
        now = time.monotonic()
        if not throttle or now >= self._next_trails:
            self._next_trails = now + TRAIL_PERIOD
            return True
        return False

    def clear(self) -> None:
        for path in sorted(self._nodes, key=len, reverse=True):  # children first
            self._nodes[path].handle.remove()
        for robot in self._robots.values():
            robot.remove()
        for trail in self._trails.values():
            trail.remove()
        self._nodes.clear()
        self._robots.clear()
        self._trails.clear()
        self._drawn.clear()
        self.drags.clear()
        self.legend = []

    def _unchanged(self, name: str, key: Any) -> set[str]:
        """The node paths of element ``name`` if ``key`` is what was drawn last (else empty)."""
        drawn = self._drawn.get(name)
        if drawn is None or drawn[0] != key:
            return set()
        return drawn[1]

    def _group(self, el: Element, key: Any) -> set[str]:
        """Draw an element (and a group's parts under it); remember what it was."""
        paths = self._element(el, ROOT)
        if isinstance(el, Group):
            for part in el.parts:
                paths |= self._element(part, f"{ROOT}/{el.name}")
        self._drawn[el.name] = (key, paths)
        return paths

    def _element(self, el: Element, parent: str) -> set[str]:
        """Draw one element under ``parent``; the node paths it uses."""
        paths = set()
        for suffix, spec in element_specs(el, self.ctx):
            path = f"{parent}/{el.name}{suffix}"
            handle = self._apply(path, spec)
            if el.drag is not None and suffix in ("", "__outline"):
                self.drags.bind_node(el, handle)
            paths.add(path)
        return paths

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
            self._nodes[path] = _Node(fp, handle, dict(spec.live))
            return handle
        for key, value in spec.live.items():
            if key in node.live and _same(node.live[key], value):
                continue
            if key in POSES:
                set_pose(node.handle, key, value)  # changed: no second comparison in viser
            else:
                setattr(node.handle, key, value)
            node.live[key] = value
        return node.handle

    def _robot(self, el: Robot, throttle: bool = False, ghost: int = 0) -> str:
        path = f"{ROOT}/{el.name}"
        view = self._robots.get(path)
        if view is not None and not view.matches(el, ghost):
            view.remove()
            view = None
        if view is None:
            view = RobotView(self.api, path, el, ghost)
            self._robots[path] = view
        view.update(el, throttle)
        return path

    def _trail(self, el: Polyline) -> str:
        path = f"{ROOT}/{el.name}"
        trail = self._trails.get(path)
        if trail is None:
            trail = self._trails[path] = Trail(self.api, path)
        z = float(self.ctx.lift(1.0 + min(float(el.width), 6.0) / 2.0)[2])  # thick on top
        trail.update(el, trail_style(el, self.ctx.flat, self.ctx.extent, z))
        return path
