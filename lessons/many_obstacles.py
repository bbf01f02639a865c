"""Lesson 7: several disk obstacles, constraints that conflict, and the equilibria a CBF-QP adds
(the article's remark on multiple constraints; Reis et al. 2021)."""

from __future__ import annotations

import math

import numpy as np

from .claims import text as claims_text
from .claims.obstacles import MANY_OBSTACLES as CLAIMS
from .core.barriers import Row, SquaredDistance
from .core.conditions import Condition
from .core.diagnosis import infeasible_reason
from .core.inset import Inset, clip_norm, feasible_polygon
from .core.lesson import Comparison, Lesson, Plot
from .core.params import Param
from .core.safety_filter import BAD, SafetyFilter
from .core.scene import (
    BLUE,
    GREEN,
    ORANGE,
    PURPLE,
    RED,
    Arrow,
    Label,
    Point,
    Points,
    Polyline,
    Scene,
    Sphere,
    as3,
    comparison_trails,
)
from .core.second_order import SecondOrder
from .core.systems import LinearSystem, SingleIntegrator
from .core.verdict import Tolerance
from .many_obstacles_text import TEXT
from .stuck_map import StuckMap, final_state, stuck_map

MAX_OBSTACLES = 5
DEFAULT_CENTERS = ((2.0, 0.25), (2.0, -0.25), (2.0, 1.55), (3.3, -1.9), (0.8, -1.6))
INSET = Inset(origin=np.array([6.2, 1.3]), half=1.0, u_max=1.0)


def _obstacle_param(i: int) -> Param:
    return Param(f"obstacle_{i}", DEFAULT_CENTERS[i - 1], f"centre of obstacle {i} (used when "
                 f"count >= {i})", "m", kind="vector", size=2, min=-6.0, max=8.0,
                 label=f"x_obs,{i}")


def double_integrator_2d() -> LinearSystem:
    """p̈ = u in the plane, x = (p, v): exact zero-order hold through ``LinearSystem``."""
    z, eye = np.zeros((2, 2)), np.eye(2)
    return LinearSystem(np.block([[z, eye], [z, z]]), np.vstack([z, eye]))


def first_disk_hit(a: np.ndarray, b: np.ndarray, centers: np.ndarray,
                   radii: np.ndarray) -> int | None:
    """The index of the first disk the segment a→b enters (None if it meets none)."""
    d = b - a
    dd = float(d @ d)
    best, hit = math.inf, None
    for i, (c, R) in enumerate(zip(centers, radii, strict=True)):
        f = a - c
        bq, cq = float(f @ d), float(f @ f) - R * R
        disc = bq * bq - dd * cq
        if dd == 0.0 or disc < 0.0:
            continue
        s = (-bq - math.sqrt(disc)) / dd
        if 0.0 <= s <= 1.0 and s < best:
            best, hit = s, i
    return hit


def rows_beyond_box(A: np.ndarray, b: np.ndarray, u_max: float) -> int:
    """How many rows a·u >= b no input of the box |u_i| <= u_max meets even alone (the most
    any box input gives a row is u_max ‖a‖₁). An infeasible step with none of them is a
    conflict between rows that each could hold: the empty intersection of the inset."""
    return int(np.count_nonzero(u_max * np.abs(A).sum(axis=1) < b))


def rotation(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s], [s, c]])


class ManyObstacles(Lesson):
    id = "many-obstacles"
    title = "7 · Many obstacles: conflicts and deadlock"
    summary = ("A point robot among up to five draggable disks: each disk adds one CBF row, "
               "the rows' intersection is drawn in input space (empty under input limits "
               "when the robot carries momentum), and the QP stops the robot on an obstacle's "
               "boundary when start, disk and target line up (a boundary equilibrium); a map "
               "of stuck starts and one remedy, a rotated nominal controller, are measured.")
    text = claims_text(TEXT, CLAIMS)
    claims = CLAIMS
    PARAMS = (
        Param("gamma", 1.0, "CBF gain: smaller keeps a wider berth", "1/s", min=0.01,
              max=50.0, label="γ"),
        Param("count", 3, "number of disk obstacles", kind="int", min=1, max=MAX_OBSTACLES),
        *(_obstacle_param(i) for i in range(1, MAX_OBSTACLES + 1)),
        Param("radii", (0.5, 0.5, 0.5, 0.4, 0.4), "radius of each obstacle, in order", "m",
              kind="vector", size=MAX_OBSTACLES, min=0.05, max=2.0, label="R"),
        Param("target", (4.0, 0.0), "target x_tgt of the P controller", "m", kind="vector",
              size=2, min=-6.0, max=8.0, label="x_tgt"),
        Param("x0", (0.0, 0.0), "initial position", "m", kind="vector", size=2, min=-6.0,
              max=8.0, resets=True, label="x₀"),
        Param("system", "single", "single integrator (ẋ = u, velocity input) or double "
              "integrator (ẍ = u, acceleration input, second-order barrier)", kind="choice",
              choices=("single", "double"), resets=True),
        Param("k", 1.0, "P gain K of u_des = K R(θ)(x_tgt − x) (− K_d v for the double "
              "integrator)", "1/s or 1/s²", min=0.0, max=50.0, label="K"),
        Param("kd", 2.0, "damping K_d of the double integrator's nominal law", "1/s", min=0.0,
              max=50.0, label="K_d"),
        Param("u_max", 1.0, "input bound per axis (velocity or acceleration)", "m/s or m/s²",
              min=0.01, max=20.0),
        Param("swirl", 0.0, "remedy: rotate u_des by this angle θ, which breaks the symmetry "
              "that holds the robot on a boundary (0: no remedy)", "deg", min=-80.0,
              max=80.0, label="θ"),
        Param("map_grid", 0, "starts per side of the map of stuck starts (0: no map); each "
              "start is one headless run of these settings, made when the run ends (a few "
              "seconds for 6 per side) and kept for these settings", kind="int", min=0,
              max=12),
        Param("dt", 0.01, "control period; the input is held over it and the plant moves "
              "exactly (zero-order hold)", "s", min=1e-3, max=0.05, resets=True),
        Param("duration", 15.0, "simulated time", "s", min=0.01, max=120.0, resets=True),
    )
    plots = (
        Plot("closest surface distance", ("gap_mm",), "mm", symlog=10.0),
        Plot("distance to target", ("error",), "m"),
        Plot("input", ("u_des_x", "u_des_y", "u_x", "u_y"), "m/s or m/s²",
             colors=(ORANGE, (170, 90, 10), BLUE, (20, 60, 140))),
    )
    compare_values = (0.3, 1.0, 5.0)
    sweep_metric = "gap_min_mm"
    sweep_variants = {"current settings": {}, "θ = 20°": {"swirl": 20.0}}
    tolerance = Tolerance(
        "gap_min_mm", 1e-3, "mm", "each disk's h is convex and the single integrator moves "
        "in a straight line per step, so a held input that meets a row keeps that disk "
        "clear over the whole step; the double integrator's rows are met only at the "
        "samples, and an infeasible step breaks them: 1 µm allows round-off, nothing more",
        gap_mm=1e-3, columns=("gap_mm",))

    def columns(self) -> tuple[str, ...]:
        return ("t", "x", "y", "vx", "vy", "u_des_x", "u_des_y", "u_x", "u_y", "h", "gap_mm",
                "error", "active", "reason", "alone", "filter_us")

    # -- the run --------------------------------------------------------------------------------
    def _setup(self) -> None:
        p = self.p
        self.double = p["system"] == "double"
        self.system = double_integrator_2d() if self.double else SingleIntegrator(2)
        x0 = np.array(p["x0"], float)
        self.x = np.concatenate([x0, np.zeros(2)]) if self.double else x0
        self.filter: SafetyFilter | None = None
        self.u_des = np.zeros(2)
        self.u = np.zeros(2)
        self._map: StuckMap | None = None

    def _configure(self) -> None:
        p = self.p
        n = int(p["count"])
        if self.filter is None or self.filter.k != n:
            self.filter = SafetyFilter(2, n, -p["u_max"], p["u_max"])
        self.filter.set_box(-p["u_max"], p["u_max"])
        self.disks = [SquaredDistance(np.array(p[f"obstacle_{i + 1}"], float),
                                      float(p["radii"][i]), name=f"h{i + 1}") for i in range(n)]
        self.centers = np.array([d.center for d in self.disks])
        self.radii = np.array([d.radius for d in self.disks])
        self._disk_list = [(tuple(d.center.tolist()), d.radius) for d in self.disks]
        self.barriers = ([SecondOrder(d, p["gamma"], name=f"ψ{i}")
                          for i, d in enumerate(self.disks, start=1)] if self.double
                         else self.disks)
        self.condition = Condition.make("continuous", "linear", p["gamma"], p["dt"])
        self.target = np.array(p["target"], float)
        self.turn = rotation(p["swirl"])

    @property
    def position(self) -> np.ndarray:
        return self.x[:2]

    def nominal(self) -> np.ndarray:
        """u_des = K R(θ)(x_tgt − x), minus K_d v for the double integrator."""
        u = self.p["k"] * (self.turn @ (self.target - self.position))
        return u - self.p["kd"] * self.x[2:] if self.double else u

    def rows(self) -> list[Row]:
        if self.double:
            return [b.row(self.system, self.x, self.condition) for b in self.barriers]
        x, cond = self.x, self.condition  # ẋ = u: L_f h = 0, L_g h = ∇h
        return [d.row_at(d.value(x), d.gradient(x), cond) for d in self.disks]

    def _step(self) -> None:
        self.u_des = self.nominal()
        rows = self.rows()
        res = self.filter.enforce(self.u_des, rows)
        self.live.rows, self.live.result = rows, res
        self.u = res.u
        pos = self.position
        px, py = float(pos[0]), float(pos[1])
        gaps = [math.hypot(px - c[0], py - c[1]) - R for c, R in self._disk_list]
        i = min(range(len(gaps)), key=gaps.__getitem__)
        gap, R = gaps[i], self._disk_list[i][1]
        h = gap * (gap + 2.0 * R)  # r² − R² of the closest disk: the smallest h
        reason, alone = 0, 0
        if res.status in BAD:
            A = np.array([row.lg_h for row in rows])
            reason = infeasible_reason(A, res)
            alone = rows_beyond_box(A, res.b, self.p["u_max"])
        v = self.x[2:] if self.double else res.u
        self.history.append((self.t, *pos, *v, *self.u_des, *res.u, h, 1e3 * gap,
                             math.hypot(px - self.target[0], py - self.target[1]),
                             float(np.count_nonzero(res.active)), reason, alone,
                             res.time_us), res.status)
        self.x = self.system.step(self.x, res.u, self.p["dt"])
        if self.k == self.n_steps - 1 and self.p["map_grid"]:
            self.stuck_map()

    def trail(self) -> np.ndarray:
        return self.history.points("x", "y")

    # -- what the run shows -------------------------------------------------------------------
    def boundary_equilibrium(self) -> np.ndarray | None:
        """Where the CBF-QP holds a robot whose start, the centre c of the first disk on its
        straight way and the target lie on one line: c + R (x₀ − c)/‖x₀ − c‖, the point of
        that disk's boundary facing the start. There u_des and the row's normal are opposite,
        so u* = 0 exactly where h = 0 (Reis et al.). None when the straight way is clear or
        that centre lies more than 1 mm off the line (the closed form is for the line)."""
        x0, tgt = np.array(self.p["x0"], float), self.target
        hit = first_disk_hit(x0, tgt, self.centers, self.radii)
        if hit is None:
            return None
        c, R = self.centers[hit], self.radii[hit]
        d, way = x0 - c, tgt - x0
        if abs(d[0] * way[1] - d[1] * way[0]) > 1e-3 * float(np.linalg.norm(way)):
            return None
        return c + R * d / max(float(np.linalg.norm(d)), 1e-12)

    def stuck_map(self) -> StuckMap:
        """Which starts on a grid end stuck (one headless run each, cached by settings)."""
        if self._map is None or self._map.key != StuckMap.key_of(self.p):
            self._map = stuck_map(type(self), self.p)
        return self._map

    def metrics(self) -> dict[str, float]:
        out = {**super().metrics(), **self.minima(h_min="h", gap_min_mm="gap_mm")}
        if len(self.history):
            out.update(final_state(self.history, self.target))
            point = self.boundary_equilibrium()
            if point is not None:  # only where the closed form applies (no NaN in files)
                out["equilibrium_offset_mm"] = 1e3 * math.dist(self.position, point)
            h = self.history
            out["active_max"] = float(h["active"].max())
            out["active_final"] = float(h["active"][-1])
            out["final_speed"] = math.hypot(h["vx"][-1], h["vy"][-1])
            bad = np.array([s in BAD for s in h.status], bool)
            out["infeasible_conflict_steps"] = float((bad & (h["alone"] == 0)).sum())
            out["infeasible_box_steps"] = float((bad & (h["alone"] > 0)).sum())
        if self.p["map_grid"]:
            out.update(self.stuck_map().metrics())
        return self.judged(out)

    # -- drawing --------------------------------------------------------------------------------
    def scene(self, comparison: list[Comparison] | None = None) -> Scene:
        p = self.p
        arrow = 0.5 / max(p["u_max"], 1e-9)
        pos = self.position
        els: list = []
        for i, d in enumerate(self.disks, start=1):
            els.append(Sphere(f"obstacle_{i}", RED, center=as3(d.center), radius=d.radius,
                              drag=f"obstacle_{i}", label=f"obstacle {i} (drag)",
                              alarm=math.dist(pos, d.center) < d.radius))
        els += [
            Point("target", GREEN, position=as3(p["target"]), size=0.08, drag="target",
                  label="target (drag)"),
            Point("start", (250, 250, 250), position=as3(p["x0"]), size=0.06, drag="x0",
                  label="start (drag)"),
            Polyline("trail", BLUE, points=self.trail(), width=3.0, trail=True),
            Point("state", BLUE, position=as3(pos), size=0.06),
            Arrow("u_des_arrow", ORANGE, start=as3(pos),
                  end=as3(pos + arrow * clip_norm(self.u_des, 2 * p["u_max"]))),
            Arrow("u_arrow", BLUE, start=as3(pos), end=as3(pos + arrow * self.u)),
        ]
        els += self._marks()
        els += comparison_trails(comparison, live=self.live_compare())
        rows = self.live.rows
        A = np.array([r.lg_h for r in rows]).reshape(-1, 2)
        b = np.array([r.b for r in rows])
        inset = Inset(INSET.origin, INSET.half, p["u_max"])
        els += inset.elements(inset.accepted(A, b), self.u_des, self.u,
                              admissible=feasible_polygon(A, b, p["u_max"]) if rows else None)
        return Scene(els, view="2d", center=(2.6, 0.0, 0.0), extent=8.0,
                     axis_labels=("x [m]", "y [m]"))

    def _marks(self) -> list:
        """Infeasible steps, the stuck point and its closed form, and the map of starts."""
        out: list = []
        h = self.history
        if len(h):
            bad = np.array([s in BAD for s in h.status], bool)
            pts = self.trail()[bad] if bad.any() else np.zeros((0, 3))
            out.append(Points("infeasible", PURPLE, points=pts, size=0.05,
                              label="infeasible step" if len(pts) else ""))
            m = final_state(h, self.target)
            point = self.boundary_equilibrium()
            if point is not None:
                out.append(Point("equilibrium", PURPLE, position=as3(point), size=0.045,
                                 label="c + R(x₀−c)/‖x₀−c‖ (collinear stop)"))
            if m["stuck"]:
                # Below and left of the robot: above it, the text ran over the obstacle and
                # target captions of the default notch (unreadable at 1400 x 900).
                out.append(Label("stuck_label", PURPLE,
                                 position=as3(self.position + [-1.0, -1.0]),
                                 text="stuck: u* = 0 short of the target"))
        if self._map is not None and self._map.key == StuckMap.key_of(self.p):
            out.append(self._map.points())
        return out

