"""The QP of a planar lesson drawn in control space: the input box, the inputs the barrier rows
accept (box ∩ half-planes, clipped exactly), u_des and the filter's answer u*.

Lessons 2 and 7 both show it beside the scene; the geometry is plain data (``Region``,
``Polyline``, ``Point``), so any face draws it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scene import (
    BLACK,
    BLUE,
    GREEN,
    GREY,
    ORANGE,
    RED,
    Element,
    Label,
    Point,
    Polyline,
    Region,
    as3,
    lift,
)


def clip_half_plane(poly: np.ndarray, a: np.ndarray, b: float) -> np.ndarray:
    """Sutherland-Hodgman against one half-plane a·u >= b (poly convex, counter-clockwise)."""
    out = []
    n = len(poly)
    for i in range(n):
        cur, nxt = poly[i], poly[(i + 1) % n]
        fc, fn = a @ cur - b, a @ nxt - b
        if fc >= 0:
            out.append(cur)
        if (fc >= 0) != (fn >= 0):
            s = fc / (fc - fn)
            out.append(cur + s * (nxt - cur))
    return np.array(out).reshape(-1, 2)


def square(half: float) -> np.ndarray:
    """The square |u_i| <= half, counter-clockwise."""
    return half * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def feasible_polygon(A: np.ndarray, b: np.ndarray, half: float) -> np.ndarray:
    """{u : |u_i| <= half, A u >= b}: the square clipped by every row in turn, (n, 2); empty
    (0, 2) when the rows and the square have no point in common."""
    poly = square(half)
    for a, bi in zip(np.asarray(A, float).reshape(-1, 2), np.asarray(b, float).ravel(),
                     strict=True):
        if len(poly) == 0:
            break
        poly = clip_half_plane(poly, a, float(bi))
    return poly


def polygon_area(poly: np.ndarray) -> float:
    """Shoelace area of a polygon given counter-clockwise (0 for fewer than 3 points)."""
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def clip_norm(u: np.ndarray, limit: float) -> np.ndarray:
    """u scaled down to length ``limit`` when longer (for drawing arrows)."""
    n = float(np.linalg.norm(u))
    return u if n <= limit else u * (limit / n)


def clip_box(u: np.ndarray, limit: float) -> np.ndarray:
    """Scale u toward the origin until it lies in the square view; keeps its direction."""
    m = float(np.max(np.abs(u)))
    return u if m <= limit else u * (limit / m)


@dataclass(frozen=True)
class Inset:
    """A square of half-width ``half`` (world units) at ``origin`` showing control space; the
    input box |u_i| <= u_max fills 70 % of it."""

    origin: np.ndarray
    half: float
    u_max: float

    @property
    def scale(self) -> float:
        return 0.7 * self.half / self.u_max

    @property
    def view(self) -> float:
        """Half-width of the square of inputs the inset shows."""
        return self.half / self.scale

    def world(self, u: np.ndarray) -> np.ndarray:
        return as3(np.asarray(self.origin, float) + self.scale * np.asarray(u, float))

    def accepted(self, A: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The inputs within the view that every row accepts (control coordinates)."""
        return feasible_polygon(A, b, self.view)

    def elements(self, accepted: np.ndarray, u_des: np.ndarray, u: np.ndarray,
                 title: str = "control space: u_des → u*",
                 admissible: np.ndarray | None = None) -> list[Element]:
        """Frame, accepted region, box, u_des (on the view's edge when beyond it), u* and the
        dashed line between them. ``admissible`` (box ∩ rows), when given and empty, turns
        the title into the warning that no input meets every row."""
        um, origin = self.u_max, np.asarray(self.origin, float)
        box = np.vstack([square(um), [[-um, -um]]])
        frame = np.vstack([square(self.half), [[-self.half, -self.half]]]) + origin
        u_des_view = clip_box(u_des, self.view)
        poly = np.array([self.world(p)[:2] for p in accepted]).reshape(-1, 2)
        empty = admissible is not None and len(admissible) < 3
        return [
            Polyline("inset_frame", GREY, points=lift(frame), width=1.0),
            Region("inset_half_plane", GREEN, opacity=0.3, polygon=poly, z=-0.002),
            Polyline("inset_box", BLACK, points=np.array([self.world(p) for p in box]),
                     width=2.0),
            Polyline("inset_projection", GREY,
                     points=np.array([self.world(u_des_view), self.world(u)]), width=1.5,
                     dashed=True),
            Point("inset_u_des", ORANGE, position=self.world(u_des_view), size=0.05),
            Point("inset_u", RED if empty else BLUE, position=self.world(u), size=0.05),
            Label("inset_title", RED if empty else BLACK,
                  position=as3(origin + np.array([-self.half, self.half + 0.12])),
                  text="no input meets every row: fallback u*" if empty else title),
        ]
