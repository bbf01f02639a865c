"""Dragging scene elements whose ``drag`` names lesson parameters.

Each such element gets a transform-control gizmo, and the element itself can be grabbed too
(viser scene-node drags: the pointer is projected on a camera-aligned plane, which for the
top-down view is the drawing plane). Both report the new position to a handler (the session,
which validates and calls ``lesson.set``). When the lesson moves the element itself (a reset,
a typed value), the gizmo follows it — but never while the user is dragging, so the two never
fight.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np
import viser

from lessons.core.params import Param
from lessons.core.scene import Arrow, Element, Label, Point, Robot, Sphere

DragSpec = str | tuple[str, ...]
DragHandler = Callable[[str, DragSpec, np.ndarray], None]
Limits = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
LimitsFor = Callable[[DragSpec], Limits]

QUIET_AFTER_DRAG_S = 0.4  # how long after the last user event the gizmo is left alone
_FREE: Limits = ((-1000.0, 1000.0), (-1000.0, 1000.0), (-1000.0, 1000.0))


DRAG_DECIMALS = 4  # a dragged position is kept to 0.1 mm: a link then reads 1.2346, not
# 1.2345678901234567 (the mouse is not that precise, and the value goes into the page's URL)


def _clamp(x: float, p: Param) -> float:
    lo = -np.inf if p.min is None else p.min
    hi = np.inf if p.max is None else p.max
    return float(min(max(round(x, DRAG_DECIMALS), lo), hi))


def drag_changes(spec: DragSpec, position: np.ndarray,
                 params: Mapping[str, Param]) -> dict[str, Any]:
    """Parameter values for a dragged position: the first ``size`` coordinates of a vector
    parameter, or one scalar parameter per axis; each clamped to its range."""
    if isinstance(spec, str):
        p = params[spec]
        return {spec: tuple(_clamp(float(x), p) for x in position[: p.size])}
    return {name: _clamp(float(position[i]), params[name]) for i, name in enumerate(spec[:3])}


def drag_limits(spec: DragSpec, params: Mapping[str, Param]) -> Limits:
    """Per-axis gizmo limits from the ranges of the parameters the axes write."""
    names = [spec] * params[spec].size if isinstance(spec, str) else list(spec)
    out = []
    for axis in range(3):
        p = params.get(names[axis]) if axis < len(names) else None
        lo = -1000.0 if p is None or p.min is None else float(p.min)
        hi = 1000.0 if p is None or p.max is None else float(p.max)
        out.append((lo, hi))
    return (out[0], out[1], out[2])


def parameter_drags(params: Callable[[], Mapping[str, Param]],
                    values: Callable[[], Mapping[str, Any]],
                    apply: Callable[[dict[str, Any]], object]) -> tuple[DragHandler, LimitsFor]:
    """The drag handler and gizmo limits of a view whose draggable elements write lesson
    parameters: a drag becomes changes clamped to the parameters' ranges (an out-of-range
    drag stops at the edge instead of failing), applied when they change anything."""
    def on_drag(element: str, spec: DragSpec, position: np.ndarray) -> None:
        changes = drag_changes(spec, position, params())
        now = values()
        if any(now[k] != v for k, v in changes.items()):
            apply(changes)

    return on_drag, lambda spec: drag_limits(spec, params())


def element_position(el: Element) -> np.ndarray | None:
    """Where a draggable element sits; None for elements without one point."""
    if isinstance(el, Point | Label):
        return np.asarray(el.position, float)
    if isinstance(el, Sphere):
        return np.asarray(el.center, float)
    if isinstance(el, Arrow):
        return np.asarray(el.start, float)
    if isinstance(el, Robot):
        return np.asarray(el.base, float)
    return None


class DragControls:
    """The gizmos of one scene, keyed by element name."""

    def __init__(self, api: viser.SceneApi, on_drag: DragHandler | None,
                 limits_for: LimitsFor | None) -> None:
        self.api = api
        self.on_drag = on_drag
        self.limits_for = limits_for
        self.controls: dict[str, viser.TransformControlsHandle] = {}
        self._keys: dict[str, tuple] = {}
        self._last_event: dict[str, float] = {}
        self._grab: dict[str, np.ndarray] = {}  # pointer-to-element offset of a node drag
        self._bound: set[int] = set()
        self._positions: dict[str, np.ndarray] = {}
        self._followed: dict[str, np.ndarray] = {}  # where each gizmo was last put

    def sync(self, elements: Iterable[Element], extent: float) -> None:
        seen = set()
        for el in elements:
            pos = element_position(el)
            if el.drag is None or pos is None or self.on_drag is None:
                continue
            seen.add(el.name)
            self._positions[el.name] = pos
            self._ensure(el, pos, extent)
            self._follow(el.name, pos)
        for name in [n for n in self.controls if n not in seen]:
            self.controls.pop(name).remove()
            self._keys.pop(name, None)
            self._positions.pop(name, None)
            self._followed.pop(name, None)

    def clear(self) -> None:
        for handle in self.controls.values():
            handle.remove()
        self.controls.clear()
        self._keys.clear()
        self._followed.clear()

    def bind_node(self, el: Element, handle: viser.SceneNodeHandle) -> None:
        """Let the user grab the element's own scene node (once per handle)."""
        if el.drag is None or self.on_drag is None or id(handle) in self._bound:
            return
        if not hasattr(handle, "on_drag") or element_position(el) is None:
            return
        self._bound.add(id(handle))
        handle.on_drag(self._node_callback(el.name, el.drag, tuple(el.drag_axes)))

    def _node_callback(self, name: str, spec: DragSpec,
                       axes: tuple[bool, ...]) -> Callable[[viser.SceneNodeDragEvent], None]:
        def on_drag(event: viser.SceneNodeDragEvent) -> None:
            self._last_event[name] = time.monotonic()
            pointer = np.asarray(event.end_position, float)
            current = self._positions.get(name)
            if current is None:
                return
            if name not in self._grab:  # viser may deliver "update" before "start"
                self._grab[name] = np.asarray(event.start_position, float) - current
            target = pointer - self._grab[name]
            target = np.where(np.asarray(axes, bool), target, current)
            if event.phase == "end":
                self._grab.pop(name, None)
            assert self.on_drag is not None
            self.on_drag(name, spec, target)
        return on_drag

    def dragging(self, name: str) -> bool:
        return time.monotonic() - self._last_event.get(name, -1e9) < QUIET_AFTER_DRAG_S

    def _ensure(self, el: Element, pos: np.ndarray, extent: float) -> None:
        key = (el.drag, tuple(el.drag_axes), round(extent, 9))
        if self._keys.get(el.name) == key:
            return
        if el.name in self.controls:
            self.controls.pop(el.name).remove()
        self._followed.pop(el.name, None)
        limits = self.limits_for(el.drag) if self.limits_for else _FREE
        handle = self.api.add_transform_controls(
            f"/drag/{el.name}", scale=0.11 * extent, line_width=2.0,
            active_axes=tuple(bool(a) for a in el.drag_axes), disable_rotations=True,
            disable_sliders=False, depth_test=False, opacity=0.85,
            translation_limits=limits, position=pos)
        handle.on_update(self._callback(el.name, el.drag))
        self.controls[el.name] = handle
        self._keys[el.name] = key

    def _callback(self, name: str, spec: DragSpec
                  ) -> Callable[[viser.TransformControlsEvent], None]:
        def on_update(event: viser.TransformControlsEvent) -> None:
            self._last_event[name] = time.monotonic()
            self._followed.pop(name, None)  # the user moved it: put it back where it belongs
            assert self.on_drag is not None
            self.on_drag(name, spec, np.asarray(event.target.position, float))
        return on_update

    def _follow(self, name: str, pos: np.ndarray) -> None:
        handle = self.controls[name]
        if self.dragging(name):
            return
        last = self._followed.get(name)
        if last is not None and np.array_equal(last, pos):
            return  # where it was put last frame (allclose per gizmo per frame adds up)
        if not np.allclose(np.asarray(handle.position, float), pos, atol=1e-9):
            handle.position = pos
        self._followed[name] = pos.copy()
