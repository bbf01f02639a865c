"""What a lesson wants drawn, as plain data.

The UI turns these into viser handles and updates them by ``name``; the figure command can draw
the same data with matplotlib. A lesson never imports a renderer. Coordinates are 3-D world
coordinates in the lesson's own units; 2-D lessons put z = 0 and set ``Scene.view = "2d"``.
An element with ``drag`` set is draggable in the UI and writes the named lesson parameter; one
with ``alarm`` set is in violation (its barrier is below zero) and is drawn in ``ALARM`` red.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

Color = tuple[int, int, int]

RED: Color = (220, 50, 47)
GREEN: Color = (60, 170, 90)
BLUE: Color = (38, 110, 220)
ORANGE: Color = (240, 140, 30)
GREY: Color = (130, 130, 130)
BLACK: Color = (20, 20, 20)
PURPLE: Color = (150, 80, 200)
TEAL: Color = (20, 160, 160)
ALARM: Color = (255, 0, 60)
PALETTE: tuple[Color, ...] = ((38, 110, 220), (240, 140, 30), (60, 170, 90), (150, 80, 200),
                              (220, 50, 47), (20, 160, 160))


@dataclass
class Element:
    name: str
    color: Color = GREY
    opacity: float = 1.0
    # Lesson parameter(s) written when the user drags this element: one vector parameter, or
    # one scalar parameter per axis.
    drag: str | tuple[str, ...] | None = None
    drag_axes: tuple[bool, bool, bool] = (True, True, False)
    label: str = ""
    # The safety condition this element stands for is violated now (h < 0): a collision.
    alarm: bool = False


@dataclass
class Point(Element):
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    size: float = 0.03


@dataclass
class Sphere(Element):
    """A sphere in 3-D, or a disk seen from above in a 2-D view."""

    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 0.1


@dataclass
class Polyline(Element):
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    width: float = 2.0
    dashed: bool = False
    # A path the run leaves behind: the UI offers a toggle that hides every trail at once.
    trail: bool = False


@dataclass
class Box(Element):
    """A box with edge lengths ``size`` centred at ``center``, turned by ``wxyz``."""

    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    size: tuple[float, float, float] = (0.1, 0.1, 0.1)
    wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


@dataclass
class Rod(Element):
    """A cylinder of ``radius`` from ``start`` to ``end`` (a limb of a figure, a strut)."""

    start: np.ndarray = field(default_factory=lambda: np.zeros(3))
    end: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.1]))
    radius: float = 0.02


@dataclass
class Group(Element):
    """Parts (spheres, boxes, rods, points) in the group's own coordinates, placed together
    by one pose: a figure made of primitives. Moving the group moves every part at once."""

    parts: list[Element] = field(default_factory=list)
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


@dataclass
class Points(Element):
    """A cloud of markers (e.g. the states where the QP was infeasible)."""

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    size: float = 0.02
    colors: np.ndarray | None = None  # (N, 3) uint8, per-point color


@dataclass
class Region(Element):
    """A filled planar polygon at height z, star-shaped about its centroid."""

    polygon: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    z: float = 0.0


@dataclass
class Arrow(Element):
    start: np.ndarray = field(default_factory=lambda: np.zeros(3))
    end: np.ndarray = field(default_factory=lambda: np.zeros(3))
    width: float = 3.0


@dataclass
class Label(Element):
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    text: str = ""


@dataclass
class Robot(Element):
    """A URDF robot at joint configuration q; ``package_root`` resolves package:// meshes."""

    urdf: Path = Path()
    q: np.ndarray = field(default_factory=lambda: np.zeros(0))
    package_root: Path | None = None
    base: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class Scene:
    """Everything to draw this frame, plus how to look at it."""

    elements: list[Element]
    view: str = "3d"  # "2d": top-down, x right, y up
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    extent: float = 2.0  # rough size of the region of interest, for the camera and the grid
    axis_labels: tuple[str, str] = ("x", "y")

    def by_name(self) -> dict[str, Element]:
        return {e.name: e for e in self.elements}


def as3(p, z: float = 0.0) -> np.ndarray:
    """Lift a 2-D point (or pass a 3-D one through)."""
    p = np.asarray(p, float)
    return p.copy() if p.shape[-1] == 3 else np.append(p, z)


def lift(points: np.ndarray, z: float = 0.0) -> np.ndarray:
    """Lift an (N, 2) array of points into the plane z."""
    points = np.asarray(points, float).reshape(-1, points.shape[-1] if points.size else 2)
    if points.shape[1] == 3:
        return points
    return np.column_stack([points, np.full(len(points), z)])


# Comparison trails never take the obstacles' red: a red path would read as a collision.
TRAIL_PALETTE: tuple[Color, ...] = tuple(c for c in PALETTE if c != RED)


def comparison_trails(comparison: list | None, param: str = "γ", first_color: int = 1,
                      width: float = 2.0, live: float | None = None) -> list[Polyline]:
    """One labelled polyline per comparison run (Figures 3, 4, 13), in palette order (red
    left out); each run is a ``Comparison`` (value, trail, ...) from ``Lesson.comparison``.
    The run at the ``live`` value follows the live trail and ends hidden under it, so its
    legend entry says so rather than name a colour nobody sees."""
    return [Polyline(f"compare_{i}", TRAIL_PALETTE[(i + first_color) % len(TRAIL_PALETTE)],
                     points=run[1], width=width,
                     label=f"{param} = {run[0]:g}" + (" (this run's, under its trail)"
                                                      if _same(run[0], live) else ""))
            for i, run in enumerate(comparison or [])]


def _same(value: float, live: float | None) -> bool:
    return live is not None and abs(float(value) - float(live)) <= 1e-12 * max(1.0, abs(live))


BOX_COLOR: Color = (196, 150, 90)
SKIN: Color = (224, 186, 160)
SHIRT: Color = (80, 100, 140)
TROUSERS: Color = (60, 64, 80)


def _bend(a: np.ndarray, b: np.ndarray, l1: float, l2: float, hint: np.ndarray) -> np.ndarray:
    """The middle joint (elbow, knee) of a two-link limb from ``a`` to ``b``, bent toward
    ``hint``; straight toward ``b`` when out of reach."""
    d = b - a
    n = float(np.linalg.norm(d))
    if n >= l1 + l2 - 1e-9 or n < 1e-9:
        return a + d * (l1 / (l1 + l2))
    u = d / n
    along = (l1 * l1 - l2 * l2 + n * n) / (2 * n)
    side = hint - (hint @ u) * u
    side /= max(float(np.linalg.norm(side)), 1e-9)
    return a + u * along + side * np.sqrt(max(l1 * l1 - along * along, 0.0))


def carried_box(name: str, corner: np.ndarray, size: tuple[float, float, float] = (0.3, 0.2, 0.2),
                floor_z: float = 0.0, label: str = "", opacity: float = 0.4) -> Group:
    """A person (primitives: rods and spheres) carrying a box whose top front right corner is
    ``corner`` (what a motion-capture marker tracks), facing the robot base at the origin.
    ``size`` is the box's width (side to side), depth and height in metres. The person stands
    on ``floor_z`` and crouches when the box is low. Parts are in the group's frame (origin at
    the corner, x toward the robot, z up) and rounded to 1 cm, so a renderer resends them only
    when the posture really changes; the group's pose follows the corner every frame. The
    person is translucent (``opacity``): a grown-up beside a small cobot would hide it."""
    corner = np.asarray(corner, float)
    w, d, h = (float(v) for v in size)
    yaw = float(np.arctan2(-corner[1], -corner[0]))
    z = round(float(corner[2]) - floor_z, 2)  # the corner's height above the floor
    box_mid = np.array([-d / 2, w / 2, -h / 2])
    chest_x = -d - 0.13
    shoulder_z = min(1.45, max(0.75, z - h / 2 + 0.55)) - z  # local: crouch for a low box
    hip_z = shoulder_z - 0.5
    feet_z = -z
    parts: list[Element] = [Box("box", BOX_COLOR, center=box_mid, size=(d, w, h))]
    neck = np.array([chest_x, w / 2, shoulder_z + 0.04])
    hips = np.array([chest_x, w / 2, hip_z])
    parts += [Rod("torso", SHIRT, start=hips, end=neck, radius=0.14),
              Sphere("head", SKIN, center=neck + [0.0, 0.0, 0.17], radius=0.11)]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        shoulder = np.array([chest_x, w / 2 + sign * 0.2, shoulder_z])
        hand = np.array([-d / 2, w / 2 + sign * (w / 2 + 0.03), -h / 2])
        elbow = _bend(shoulder, hand, 0.31, 0.31, np.array([-0.3, sign * 0.6, -1.0]))
        hip = hips + [0.0, sign * 0.1, 0.0]
        foot = np.array([chest_x - 0.05, w / 2 + sign * 0.12, feet_z])
        knee = _bend(hip, foot, 0.46, 0.46, np.array([1.0, 0.0, 0.0]))
        parts += [Rod(f"upper_arm_{side}", SHIRT, start=shoulder, end=elbow, radius=0.045),
                  Rod(f"forearm_{side}", SKIN, start=elbow, end=hand, radius=0.038),
                  Rod(f"thigh_{side}", TROUSERS, start=hip, end=knee, radius=0.07),
                  Rod(f"shin_{side}", TROUSERS, start=knee, end=foot, radius=0.055)]
    for part in parts[1:]:
        part.opacity = opacity
    for part in parts:  # 1 cm steps: a swaying box does not resend the whole figure
        for attr in ("center", "start", "end"):
            if hasattr(part, attr):
                setattr(part, attr, np.round(np.asarray(getattr(part, attr), float), 2))
    c, s = np.cos(yaw / 2), np.sin(yaw / 2)
    return Group(name, BOX_COLOR, parts=parts, position=corner.copy(),
                 wxyz=(float(c), 0.0, 0.0, float(s)), label=label)
