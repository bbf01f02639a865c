"""Lesson 2: a single integrator steered around a disk obstacle (eqs. 6-8, Figures 4-5)."""

from __future__ import annotations

import math

import numpy as np

from .claims import text as claims_text
from .claims.obstacles import DISK_2D_APF
from .claims.planar import DISK_2D as CLAIMS
from .core.barriers import Distance, Row, SquaredDistance
from .core.chatter import variation_per_s
from .core.conditions import ALPHAS, Condition
from .core.inset import Inset, clip_half_plane, clip_norm
from .core.lesson import Comparison, Lesson, Plot
from .core.params import Param
from .core.potential import RepulsiveDisk
from .core.safety_filter import SafetyFilter
from .core.scene import (
    BLUE,
    GREEN,
    GREY,
    ORANGE,
    RED,
    Arrow,
    Point,
    Polyline,
    Scene,
    Sphere,
    as3,
    comparison_trails,
)
from .core.systems import SingleIntegrator
from .core.verdict import Tolerance
from .disk_2d_apf import APF_PARAMS, APF_TEXT, PathTrack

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
(Figure 4). {{claim:d2-fig4}} In Figure 5's terms, {{claim:d2-fig5}} Switch the barrier to the plain
distance and compare how close the point comes at the same $\gamma$.
"""

INSET_ORIGIN = np.array([4.2, 1.25])
INSET_HALF = 1.0  # half-width of the inset in world units


def _clip(v: list[float], bound: float) -> list[float]:
    """v clipped to [-bound, bound] componentwise (as np.clip), in plain floats."""
    return [min(max(x, -bound), bound) for x in v]


class Disk2D(Lesson):
    id = "disk-2d"
    title = "2 · 2D disk: obstacle avoidance"
    summary = ("A 2-D single integrator driven to a target by a P controller, filtered by the CBF "
               "of eq. (6) around a disk (eqs. 7-8, Figures 4-5); the QP drawn in control space.")
    text = claims_text(TEXT + APF_TEXT, CLAIMS + DISK_2D_APF)
    claims = CLAIMS + DISK_2D_APF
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
        *APF_PARAMS,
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
        self.box_only = SafetyFilter(2, 0, -self.p["u_max"], self.p["u_max"])  # filter = apf
        self.track = PathTrack(self.x)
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
        self.box_only.set_box(-p["u_max"], p["u_max"])
        self.potential = RepulsiveDisk(center, p["radius"], p["eta"], p["rho0"])
        self.target = np.array(p["target"], dtype=float)

    def row(self) -> Row:
        return self.barrier.row(self.system, self.x, self.condition)

    def _step(self) -> None:
        p = self.p
        u_max, k = p["u_max"], p["k"]
        self.u_des = k * (self.target - self.x)
        row = self.row()
        if p["filter"] == "apf":  # the push added, the box alone clips: no constraint
            res = self.box_only.enforce(self.u_des + self.potential.force(self.x), [])
        else:
            res = self.filter.enforce(self.u_des, [row])
            self._count_shape(row, res.u)
        self.live.rows, self.live.result = [row], res
        self.u = res.u
        # the step's bookkeeping in plain floats: numpy's per-call cost exceeded the sums
        x, u, u_des = self.x.tolist(), res.u.tolist(), self.u_des.tolist()
        dist = math.dist(x, self.barrier.center.tolist()) - p["radius"]
        track = self.track
        nominal_u = [k * (t - n) for t, n in zip(self.target.tolist(), track.nominal,
                                                 strict=True)]
        track.step(x, u, _clip(u_des, u_max), dist, _clip(nominal_u, u_max), p["dt"], u_max)
        self.history.append((self.t, *x, *u_des, *u, row.h, dist, 1e3 * dist, res.time_us),
                            res.status)
        self.x = self.system.step(self.x, res.u, p["dt"])

    def _count_shape(self, row: Row, u: np.ndarray) -> None:
        """Whether the row acted and whether u* is the half-plane projection of u_des alone:
        with the box active it is the projection onto box ∩ half-plane instead."""
        a, b = row.lg, float(row.b)
        u_des = self.u_des.tolist()
        short = b - sum([ai * di for ai, di in zip(a, u_des, strict=True)])
        if short <= 0.0:
            return
        self.n_row_active += 1
        s = short / sum([ai * ai for ai in a])
        off = max([abs(di + s * ai - ui) for ai, di, ui in zip(a, u_des, u.tolist(),
                                                              strict=True)])
        if off > 1e-6 * max(1.0, self.p["u_max"]):
            self.n_box_shaped += 1

    def trail(self) -> np.ndarray:
        return self.history.points("x", "y")

    # -- drawing --------------------------------------------------------------------------------
    @property
    def inset(self) -> Inset:
        return Inset(INSET_ORIGIN, INSET_HALF, self.p["u_max"])

    def half_plane_polygon(self) -> np.ndarray:
        """{u : a·u >= b} clipped to the inset's view square, in control coordinates."""
        row = self.row()
        return self.inset.accepted(np.atleast_2d(row.lg_h), np.array([row.b]))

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
                  end=as3(self.x + arrow_scale * clip_norm(self.u_des, 2 * p["u_max"]))),
            Arrow("u_arrow", BLUE, start=as3(self.x), end=as3(self.x + arrow_scale * self.u)),
        ]
        els += comparison_trails(comparison, live=self.live_compare())
        if p["filter"] == "apf":  # where the potential field starts to push
            ring = p["radius"] + p["rho0"]
            a = np.linspace(0.0, 2 * np.pi, 73)
            els.append(Polyline("apf_influence", GREY, points=as3_ring(c, ring, a), width=1.0,
                                dashed=True, label="ρ₀: the field's reach"))
        els += self.inset.elements(self.half_plane_polygon(), self.u_des, self.u)
        return Scene(els, view="2d", center=(2.0, 1.25, 0.0), extent=5.5,
                     axis_labels=("x [m]", "y [m]"))

    def metrics(self) -> dict[str, float]:
        out = {**super().metrics(), **self.minima(h_min="h", dist_min="dist",
                                                  dist_min_mm="gap_mm")}
        if len(self.history):
            out["final_error"] = float(np.linalg.norm(self.x - self.target))
            out["row_active_steps"] = float(self.n_row_active)
            out["box_shaped_steps"] = float(self.n_box_shaped)
            h = self.history
            out.update(self.track.metrics())
            out["u_variation_per_s"] = variation_per_s(h["t"], np.column_stack([h["u_x"],
                                                                                 h["u_y"]]))
            out = {k: v for k, v in out.items() if not math.isnan(v)}  # none in a file
        return self.judged(out)


def as3_ring(center: np.ndarray, radius: float, angles: np.ndarray) -> np.ndarray:
    """Points of a circle in the plane z = 0."""
    return np.column_stack([center[0] + radius * np.cos(angles),
                            center[1] + radius * np.sin(angles), np.zeros(len(angles))])


__all__ = ["Disk2D", "clip_half_plane"]
