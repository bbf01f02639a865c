"""How each scene element looks: plain ``Element`` data -> *specs* of viser scene nodes.

A spec is a viser ``add_*`` method with ``fixed`` arguments (a change recreates the node) and
``live`` properties (assigned on the existing node; viser itself skips values that did not
change). One builder per element type; a flat view stacks kinds of elements in painter's
order. Pure functions of the element and the view, so they are tested without a scene; the
renderer (``renderer.py``) turns specs into nodes. Robots are drawn by ``robot.py``,
polylines by ``trails.py`` (they grow, and are sent in chunks).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lessons.core.scene import (
    ALARM,
    Arrow,
    Box,
    Element,
    Group,
    Label,
    Point,
    Points,
    Polyline,
    Region,
    Rod,
    Scene,
    Sphere,
)

from . import geometry as geo

ALARM_OPACITY = 0.85


@dataclass
class Spec:
    """One viser node to draw: ``getattr(scene_api, method)(path, **fixed, **live)``."""

    method: str
    fixed: dict[str, Any]
    live: dict[str, Any] = field(default_factory=dict)

    def fingerprint(self) -> tuple:
        return (self.method, *sorted((k, _freeze(v)) for k, v in self.fixed.items()))


@dataclass
class Context:
    """What sizing depends on: the view kind and the scene's extent."""

    view: str
    extent: float

    @property
    def flat(self) -> bool:
        return self.view == "2d"

    def lift(self, layer: float) -> np.ndarray:
        """Painter's order for a flat view: everything lies in z = 0, so each kind of element
        gets its own small height above the plane (fills < thin lines < thick lines < markers),
        which also keeps coincident lines from z-fighting. Nothing in a 3-D view."""
        return np.array([0.0, 0.0, 0.002 * self.extent * layer if self.flat else 0.0])


def _freeze(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return (v.shape, v.tobytes())
    if isinstance(v, (list, tuple)):
        return tuple(_freeze(x) for x in v)
    return v


def _rgb(color: tuple[int, int, int]) -> tuple[int, int, int]:
    return tuple(int(c) for c in color)  # type: ignore[return-value]


def _opacity(el: Element) -> float | None:
    """None for opaque; an element in alarm is drawn at least ALARM_OPACITY opaque, so its
    red reads as red and not as the pink of a translucent obstacle behind it."""
    opacity = max(float(el.opacity), ALARM_OPACITY) if el.alarm else float(el.opacity)
    return None if opacity >= 1.0 else opacity


# -- one builder per element type ----------------------------------------------------------------
def _point(el: Point, ctx: Context) -> Spec:
    if ctx.flat:  # a flat marker reads better than a shaded ball in a plot
        return _disk(shown_color(el), el.opacity, float(el.size),
                     np.asarray(el.position, float) + ctx.lift(7.0), 0.002 * ctx.extent)
    return Spec("add_icosphere", {"radius": float(el.size), "color": shown_color(el),
                                  "opacity": _opacity(el), "subdivisions": 3,
                                  "cast_shadow": False, "receive_shadow": False},
                {"position": np.asarray(el.position, float)})


def _disk(color: tuple[int, int, int], opacity: float, radius: float, center: np.ndarray,
          height: float) -> Spec:
    """A flat disk facing the camera of a top-down view, centred at ``center``."""
    return Spec("add_cylinder", {"radius": 1.0, "height": height, "color": _rgb(color),
                                 "opacity": None if opacity >= 1 else float(opacity),
                                 "radial_segments": 64, "cast_shadow": False,
                                 "receive_shadow": False, "material": "toon3"},
                {"position": center, "scale": (radius, radius, 1.0)})


def _outline(el: Point, ctx: Context) -> Spec | None:
    """A darker ring under a flat marker, so a white or pale marker shows on any fill."""
    if not ctx.flat:
        return None
    dark = tuple(int(0.45 * c) for c in el.color)
    return _disk(dark, el.opacity, 1.28 * float(el.size), np.asarray(el.position, float)
                 + ctx.lift(6.5), 0.002 * ctx.extent)


def shown_color(el: Element) -> tuple[int, int, int]:
    """The element's colour, or the alarm red while it is in violation."""
    return ALARM if el.alarm else _rgb(el.color)


def _sphere(el: Sphere, ctx: Context) -> Spec:
    """A sphere, or a disk in a flat view. Its colour is live; an alarm (the lesson's verdict:
    beyond its tolerance) turns it red and more opaque (which recreates the node: alarms come
    and go rarely)."""
    center = np.asarray(el.center, float)
    if ctx.flat:  # a flat disk just under the drawing plane, so lines stay visible over it
        height = 0.004 * ctx.extent
        return Spec("add_cylinder", {"radius": 1.0, "height": height,
                                     "opacity": _opacity(el), "radial_segments": 96,
                                     "cast_shadow": False, "receive_shadow": False,
                                     "material": "toon3"},
                    {"position": center - np.array([0, 0, 0.6 * height]),
                     "scale": (float(el.radius), float(el.radius), 1.0),
                     "color": shown_color(el)})
    return Spec("add_icosphere", {"radius": 1.0, "opacity": _opacity(el), "subdivisions": 4},
                {"position": center, "scale": float(el.radius), "color": shown_color(el)})


def _alarm_caption(el: Element, ctx: Context) -> Spec | None:
    """While a sphere is in violation, a label says so beside it (colour alone is not
    enough for everyone)."""
    if not (el.alarm and isinstance(el, Sphere)):
        return None
    pos = np.asarray(el.center, float) + np.array([0.7, -0.7, 0.7]) * float(el.radius)
    return Spec("add_label", {"font_size_mode": "screen", "anchor": "top-left",
                              "font_screen_scale": 0.85},
                {"text": "collision (beyond tolerance)", "position": pos + ctx.lift(8.0)})


def _points(el: Points, ctx: Context) -> Spec:
    pts = np.asarray(el.points, float).reshape(-1, 3)
    visible = len(pts) > 0
    colors: Any = _rgb(el.color)
    if el.colors is not None and len(el.colors) == len(pts) and visible:
        colors = np.asarray(el.colors, np.uint8).reshape(-1, 3)
    if not visible:
        pts = np.zeros((1, 3))
    # Per-point colors change with the cloud, so they are live; a single color is fixed.
    fixed = {"point_size": float(el.size), "point_shape": "circle", "precision": "float32"}
    live: dict[str, Any] = {"points": (pts + ctx.lift(5.0)).astype(np.float32),
                            "visible": visible}
    if isinstance(colors, np.ndarray):
        live["colors"] = colors
    else:
        fixed["colors"] = colors
    return Spec("add_point_cloud", fixed, live)


def _box(el: Box, ctx: Context) -> Spec:
    return Spec("add_box", {"opacity": _opacity(el), "cast_shadow": False,
                            "receive_shadow": False},
                {"dimensions": tuple(float(v) for v in el.size), "color": shown_color(el),
                 "position": np.asarray(el.center, float), "wxyz": tuple(el.wxyz)})


def _rod(el: Rod, ctx: Context) -> Spec:
    """A unit cylinder (viser's axis is z) scaled to the rod and turned onto it: moving a
    limb changes its pose, never its geometry."""
    start, end = np.asarray(el.start, float), np.asarray(el.end, float)
    length = max(float(np.linalg.norm(end - start)), 1e-6)
    r = float(el.radius)
    return Spec("add_cylinder", {"radius": 1.0, "height": 1.0, "opacity": _opacity(el),
                                 "radial_segments": 20, "cast_shadow": False,
                                 "receive_shadow": False},
                {"position": 0.5 * (start + end), "wxyz": geo.z_to(end - start),
                 "scale": (r, r, length), "color": shown_color(el)})


def _group(el: Group, ctx: Context) -> Spec:
    """The frame that carries a group's parts (drawn as its children)."""
    return Spec("add_frame", {"show_axes": False},
                {"position": np.asarray(el.position, float), "wxyz": tuple(el.wxyz)})


def _region(el: Region, ctx: Context) -> Spec:
    poly = np.asarray(el.polygon, float).reshape(-1, 2)
    visible = len(poly) >= 3
    verts, faces = geo.fan(poly if visible else np.zeros((3, 2)), el.z)
    return Spec("add_mesh_simple", {"color": _rgb(el.color), "opacity": _opacity(el),
                                    "side": "double", "flat_shading": True,
                                    "cast_shadow": False, "receive_shadow": False,
                                    "faces": faces},
                {"vertices": verts, "visible": visible})


def _arrow(el: Arrow, ctx: Context) -> Spec:
    if ctx.flat:
        return _flat_arrow_shaft(el, ctx)
    start = np.asarray(el.start, float) + ctx.lift(6.0)
    end = np.asarray(el.end, float) + ctx.lift(6.0)
    length = float(np.linalg.norm(end - start))
    visible = length > 1e-6 * ctx.extent
    shaft = 0.0012 * ctx.extent * float(el.width)
    head = min(0.35 * length, 8.0 * shaft) if visible else shaft
    return Spec("add_arrows", {"colors": _rgb(el.color), "shaft_radius": shaft},
                {"points": np.stack([start, end])[None].astype(np.float32),
                 "head_radius": 2.6 * shaft, "head_length": max(head, 1e-6), "visible": visible})


def _arrow_head_size(el: Arrow, ctx: Context) -> float:
    return 0.02 * ctx.extent * max(float(el.width), 1.0) / 3.0


def _flat_arrow_shaft(el: Arrow, ctx: Context) -> Spec:
    """In a flat view: a screen-width line up to the base of the head (the head is a flat
    triangle, see ``_flat_arrow_head``); shaded 3-D arrows seen from above look washed out."""
    start, end = np.asarray(el.start, float), np.asarray(el.end, float)
    d = end - start
    length = float(np.linalg.norm(d))
    visible = length > 1e-6 * ctx.extent
    head = min(_arrow_head_size(el, ctx), 0.5 * length)
    base = end - d / length * head if visible else end
    seg = np.stack([start, base])[None] + ctx.lift(6.0)
    return Spec("add_line_segments", {"colors": _rgb(el.color), "thickness": float(el.width),
                                      "thickness_units": "screen"},
                {"points": seg.astype(np.float32), "visible": visible})


def _flat_arrow_head(el: Arrow, ctx: Context) -> Spec:
    start, end = np.asarray(el.start, float), np.asarray(el.end, float)
    d = (end - start)[:2]
    length = float(np.linalg.norm(d))
    visible = length > 1e-6 * ctx.extent
    u = d / length if visible else np.array([1.0, 0.0])
    n = np.array([-u[1], u[0]])
    head = min(_arrow_head_size(el, ctx), 0.5 * length) if visible else 1e-6
    tip, base = end[:2], end[:2] - u * head
    tri = np.array([tip, base + 0.45 * head * n, base - 0.45 * head * n])
    z = float(end[2]) + ctx.lift(6.0)[2]
    verts = np.column_stack([tri, np.full(3, z)]).astype(np.float32)
    return Spec("add_mesh_simple", {"color": _rgb(el.color), "opacity": _opacity(el),
                                    "side": "double", "flat_shading": True, "material": "toon3",
                                    "cast_shadow": False, "receive_shadow": False,
                                    "faces": np.array([[0, 1, 2]], np.uint32)},
                {"vertices": verts, "visible": visible})


def _label(el: Label, ctx: Context) -> Spec:
    # Left-anchored: lessons place a label where its text should begin.
    return Spec("add_label", {"font_size_mode": "screen", "anchor": "center-left",
                              "font_screen_scale": 0.9},
                {"text": el.text, "position": np.asarray(el.position, float)})


def _caption(el: Element, ctx: Context) -> Spec | None:
    """The element's own ``label`` text, drawn just beside points, disks and arrows."""
    if not el.label:
        return None
    if isinstance(el, Point):
        pos, off = np.asarray(el.position, float), float(el.size)
    elif isinstance(el, Sphere):
        pos, off = np.asarray(el.center, float), float(el.radius)
    elif isinstance(el, Arrow):
        pos, off = np.asarray(el.end, float), 0.0
    else:
        return None
    # Up and to the left: a drag gizmo's arrows point right and up.
    return Spec("add_label", {"font_size_mode": "screen", "anchor": "bottom-right",
                              "font_screen_scale": 0.8},
                {"text": el.label, "position": pos + np.array([-0.7, 0.7, 0.0]) * off
                 + np.array([-0.008, 0.008, 0.0]) * ctx.extent + ctx.lift(8.0)})


BUILDERS: dict[type, Callable[[Any, Context], Spec]] = {
    Point: _point, Sphere: _sphere, Points: _points, Region: _region, Box: _box, Rod: _rod,
    Group: _group,
    Arrow: _arrow, Label: _label,
}


def element_specs(el: Element, ctx: Context) -> list[tuple[str, Spec]]:
    """The (suffix, spec) pairs that draw one element (itself, then its caption)."""
    builder = BUILDERS.get(type(el))
    if builder is None:
        raise TypeError(f"no renderer for {type(el).__name__}")
    out = [("", builder(el, ctx))]
    if isinstance(el, Arrow) and ctx.flat:
        out.append(("__head", _flat_arrow_head(el, ctx)))
    outline = _outline(el, ctx) if isinstance(el, Point) else None
    if outline is not None:
        out.append(("__outline", outline))
    caption = _caption(el, ctx)
    if caption is not None:
        out.append(("__caption", caption))
    alarm = _alarm_caption(el, ctx)
    if alarm is not None:
        out.append(("__alarm", alarm))
    return out


def legend_entries(scene: Scene, show_trails: bool = True
                   ) -> list[tuple[str, tuple[int, int, int]]]:
    """Labels of lines and regions, which have no single spot to write them on: a legend.
    A trail the toggle hides is not listed (a legend names only what is drawn)."""
    return [(e.label, e.color) for e in scene.elements
            if e.label and isinstance(e, (Polyline, Region, Points, Group))
            and (show_trails or not (isinstance(e, Polyline) and e.trail))]
