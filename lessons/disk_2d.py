"""Lesson 2: a single integrator steered around a disk obstacle (eqs. 6-8, Figures 4-5)."""

from __future__ import annotations

import math

import numpy as np

from .claims import text as claims_text
from .claims.planar import DISK_2D as CLAIMS
from .core.barriers import Distance, Row, SquaredDistance
from .core.conditions import ALPHAS, Condition
from .core.lesson import Comparison, Lesson, Plot
from .core.params import Param
from .core.safety_filter import SafetyFilter
from .core.scene import (
    BLACK,
    BLUE,
    GREEN,
    GREY,
    ORANGE,
    RED,
    Arrow,
    Label,
    Point,
    Polyline,
    Region,
    Scene,
    Sphere,
    as3,
    comparison_trails,
    lift,
)
from .core.systems import SingleIntegrator
from .core.verdict import Tolerance

TEXT = r"""
A point that we command by velocity, $\dot x = u$ with $x \in \mathbb{R}^2$, should reach a
target with a proportional law $u_{des} = K(x_{tgt} - x)$ while never entering a disk of radius
$R$ around $x_{obs}$. The squared clearance is the barrier of eq. (6), and eq. (7) its rate:

$$h(x) = \lVert x - x_{obs} \rVert^2 - R^2, \qquad \dot h = 2 (x - x_{obs})^\top u$$

Every step the filter solves eq. (8): the input nearest to $u_{des}$ in the velocity box
$|u_i| \le u_{max}$ that keeps $\dot h \ge -\alpha(h)$,

$$u^\ast = \underset{|u_i| \le u_{max}}{\mathrm{arg\,min}}\; \lVert u - u_{des} \rVert^2
\quad \text{s.t.} \quad 2 (x - x_{obs})^\top u \ge -\alpha(h(x))$$

The answer is the admissible input nearest to $u_{des}$: the point of the intersection of the
box and the barrier's half-plane closest to it. It is the plain projection of $u_{des}$ onto the
half-plane only while that projection lies inside the box. {{claim:d2-projection}} The inset
draws this in control space: the black square is the input box, the green region the inputs
the barrier accepts, the orange dot $u_{des}$ (drawn on the inset's edge, in its direction,
when it lies beyond the view) and the blue dot $u^\ast$, joined by a dashed grey line.

**Which form is more cautious.** The article prefers the squared form because its derivative
is simpler; the two are not equally cautious. Write $r = \lVert x - x_{obs} \rVert$. With
$\alpha = \gamma h$, the squared form allows the point to approach at most at

$$\dot r \ge -\gamma\, \frac{(r - R)(r + R)}{2r},$$

while the plain distance $h = r - R$ allows $\dot r \ge -\gamma (r - R)$. Since $(r + R)/(2r) < 1$
for every $r > R$, the squared form always allows the slower approach: at equal $\gamma$ it is
the more conservative one and keeps the point farther from the disk. {{claim:d2-squared}}

**What the guarantee promises, and sampling.** In continuous time $h$ stays positive. Here the
point moves in a straight line for each step $\mathrm{d}t$ with the input held, which for
$\dot x = u$ is exact. Both forms are convex in $x$, so along that line $h$ never falls below
its tangent at the start, and the tangent is what the condition bounds: with $\alpha = \gamma h$
and $\gamma\,\mathrm{d}t \le 1$ the held step keeps $h \ge (1 - \gamma\,\mathrm{d}t)\,h_k > 0$ at
every instant of it. For this lesson, sampling costs nothing.

**Try it.** Drag the red obstacle, the target or the start. A small $\gamma$ makes the filter
act far from the disk and keep a wide berth; a large one lets the point skim the boundary
(Figure 4): {{claim:d2-fig4}} {{claim:d2-fig5}} (Figure 5). Switch the barrier to the plain
distance and compare how close the point comes at the same $\gamma$.
"""

INSET_ORIGIN = np.array([4.2, 1.25])
INSET_HALF = 1.0  # half-width of the inset in world units


class Disk2D(Lesson):
    id = "disk-2d"
    title = "2 · 2D disk: obstacle avoidance"
    summary = ("A 2-D single integrator driven to a target by a P controller, filtered by the CBF "
               "of eq. (6) around a disk (eqs. 7-8, Figures 4-5); the QP drawn in control space.")
    text = claims_text(TEXT, CLAIMS)
    claims = CLAIMS
    PARAMS = (
        Param("gamma", 1.0, "CBF gain: smaller keeps a wider berth", "1/s", min=0.01,
              max=200.0, label="γ"),
        Param("obstacle", (1.0, 1.0), "obstacle center x_obs", "m", kind="vector", size=2,
              min=-5.0, max=5.0, label="x_obs"),
        Param("radius", 0.3, "obstacle radius R", "m", min=0.01, max=3.0, label="R"),
        Param("target", (2.0, 2.5), "target x_tgt of the P controller", "m", kind="vector",
              size=2, min=-5.0, max=5.0, label="x_tgt"),
        Param("k", 2.5, "P gain K of u_des = K (x_tgt - x)", "1/s", min=0.0, max=50.0,
              label="K"),
        Param("x0", (0.0, 0.0), "initial position", "m", kind="vector", size=2, min=-5.0,
              max=5.0, resets=True, label="x₀"),
        Param("u_max", 1.0, "velocity bound per axis", "m/s", min=0.01, max=20.0),
        Param("barrier", "squared", "barrier form: squared (eq. 6) or plain distance",
              kind="choice", choices=("squared", "distance")),
        Param("alpha", "linear", "class-K function α(h)", kind="choice", choices=ALPHAS,
              label="α"),
        Param("dt", 0.001, "control period; the point moves exactly dt·u per step (holding "
              "a velocity is exact for a single integrator)", "s", min=1e-4, max=0.05,
              resets=True),
        Param("duration", 8.0, "simulated time", "s", min=0.01, max=120.0, resets=True),
    )
    plots = (
        Plot("barrier h", ("h",), "m² or m", symlog=0.01),
        Plot("surface distance", ("gap_mm",), "mm", symlog=10.0),
        Plot("input", ("u_des_x", "u_des_y", "u_x", "u_y"), "m/s",
             colors=(ORANGE, (170, 90, 10), BLUE, (20, 60, 140))),  # the arrows' colours
    )
    compare_values = (0.5, 1.0, 5.0, 20.0)
    compare_signal = "h"  # Figure 5 for several γ
    sweep_metric = "dist_min_mm"
    tolerance = Tolerance(
        "dist_min_mm", 1e-6, "mm", "h is convex and the motion over a step is a straight "
        "line, so the sampled condition cannot cross the disk: only round-off remains",
        gap_mm=1e-6, columns=("gap_mm",))

    def columns(self) -> tuple[str, ...]:
        return ("t", "x", "y", "u_des_x", "u_des_y", "u_x", "u_y", "h", "dist", "gap_mm",
                "filter_us")

    def _setup(self) -> None:
        self.system = SingleIntegrator(2)
        self.x = np.array(self.p["x0"], dtype=float)
        self.filter = SafetyFilter(2, 1, -self.p["u_max"], self.p["u_max"])
        self.u_des = np.zeros(2)
        self.u = np.zeros(2)
        # Steps where the barrier row is active, and where the answer is not the plain
        # projection of u_des onto the half-plane (the input box shaped it too).
        self.n_row_active = 0
        self.n_box_shaped = 0

    def _configure(self) -> None:
        p = self.p
        center = np.array(p["obstacle"], dtype=float)
        kind = SquaredDistance if p["barrier"] == "squared" else Distance
        self.barrier = kind(center, p["radius"])
        self.condition = Condition.make("continuous", p["alpha"], p["gamma"], p["dt"])
        self.filter.set_box(-p["u_max"], p["u_max"])
        self.target = np.array(p["target"], dtype=float)

    def row(self) -> Row:
        return self.barrier.row(self.system, self.x, self.condition)

    def _step(self) -> None:
        self.u_des = self.p["k"] * (self.target - self.x)
        row = self.row()
        res = self.filter.enforce(self.u_des, [row])
        self.live.rows, self.live.result = [row], res
        self.u = res.u
        self._count_shape(row, res.u)
        dist = math.dist(self.x, self.barrier.center) - self.p["radius"]
        self.history.append((self.t, *self.x, *self.u_des, *res.u, row.h, dist, 1e3 * dist,
                             res.time_us), res.status)
        self.x = self.system.step(self.x, res.u, self.p["dt"])

    def _count_shape(self, row: Row, u: np.ndarray) -> None:
        """Whether the row acted and whether u* is the half-plane projection of u_des alone:
        with the box active it is the projection onto box ∩ half-plane instead."""
        a, b = np.asarray(row.lg_h, float), float(row.b)
        short = b - float(a @ self.u_des)
        if short <= 0.0:
            return
        self.n_row_active += 1
        projection = self.u_des + short / float(a @ a) * a
        if float(np.max(np.abs(projection - u))) > 1e-6 * max(1.0, self.p["u_max"]):
            self.n_box_shaped += 1

    def trail(self) -> np.ndarray:
        return self.history.points("x", "y")

    # -- drawing --------------------------------------------------------------------------------
    def _inset(self, u: np.ndarray) -> np.ndarray:
        """Control space -> world coordinates of the inset (its box fills 70% of it)."""
        scale = 0.7 * INSET_HALF / self.p["u_max"]
        return as3(INSET_ORIGIN + scale * np.asarray(u, float))

    def half_plane_polygon(self) -> np.ndarray:
        """{u : a·u >= b} clipped to the inset's view square, in control coordinates."""
        row = self.row()
        L = INSET_HALF / (0.7 * INSET_HALF / self.p["u_max"])
        square = np.array([[-L, -L], [L, -L], [L, L], [-L, L]])
        return clip_half_plane(square, row.lg_h, row.b)

    def scene(self, comparison: list[Comparison] | None = None) -> Scene:
        p = self.p
        c = np.array(p["obstacle"], float)
        arrow_scale = 0.5 / max(p["u_max"], 1e-9)
        els = [
            Sphere("obstacle", RED, center=as3(c), radius=p["radius"], drag="obstacle",
                   label="obstacle (drag)"),
            Point("target", GREEN, position=as3(p["target"]), size=0.07, drag="target",
                  label="target (drag)"),
            Point("start", (250, 250, 250), position=as3(p["x0"]), size=0.06, drag="x0",
                  label="start (drag)"),
            Polyline("trail", BLUE, points=self.trail(), width=3.0),
            Point("state", BLUE, position=as3(self.x), size=0.05),
            Arrow("u_des_arrow", ORANGE, start=as3(self.x),
                  end=as3(self.x + arrow_scale * _clip_norm(self.u_des, 2 * p["u_max"]))),
            Arrow("u_arrow", BLUE, start=as3(self.x), end=as3(self.x + arrow_scale * self.u)),
        ]
        els += comparison_trails(comparison)
        els += self._inset_elements()
        return Scene(els, view="2d", center=(2.0, 1.25, 0.0), extent=5.5,
                     axis_labels=("x [m]", "y [m]"))

    def _inset_elements(self) -> list:
        um = self.p["u_max"]
        box = np.array([[-um, -um], [um, -um], [um, um], [-um, um], [-um, -um]])
        frame = INSET_HALF * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]])
        half = self.half_plane_polygon()
        inset = self._inset
        u_des_view = _clip_box(self.u_des, INSET_HALF / (0.7 * INSET_HALF / um))
        return [
            Polyline("inset_frame", GREY, points=lift(frame + INSET_ORIGIN), width=1.0),
            Region("inset_half_plane", GREEN, opacity=0.3,
                   polygon=np.array([inset(u)[:2] for u in half]).reshape(-1, 2), z=-0.002),
            Polyline("inset_box", BLACK, points=np.array([inset(u) for u in box]), width=2.0),
            Polyline("inset_projection", GREY,
                     points=np.array([inset(u_des_view), inset(self.u)]), width=1.5, dashed=True),
            Point("inset_u_des", ORANGE, position=inset(u_des_view), size=0.05),
            Point("inset_u", BLUE, position=inset(self.u), size=0.05),
            Label("inset_title", BLACK,
                  position=as3(INSET_ORIGIN + np.array([-INSET_HALF, INSET_HALF + 0.12])),
                  text="control space: u_des → u*"),
        ]

    def metrics(self) -> dict[str, float]:
        out = {**super().metrics(), **self.minima(h_min="h", dist_min="dist",
                                                  dist_min_mm="gap_mm")}
        if len(self.history):
            out["final_error"] = float(np.linalg.norm(self.x - self.target))
            out["row_active_steps"] = float(self.n_row_active)
            out["box_shaped_steps"] = float(self.n_box_shaped)
        return self.judged(out)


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


def _clip_norm(u: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(u))
    return u if n <= limit else u * (limit / n)


def _clip_box(u: np.ndarray, limit: float) -> np.ndarray:
    """Scale u toward the origin until it lies in the square view; keeps its direction."""
    m = float(np.max(np.abs(u)))
    return u if m <= limit else u * (limit / m)
