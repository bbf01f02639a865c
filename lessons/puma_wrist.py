"""Lesson 3: the PUMA 560 wrist center kept out of a spherical obstacle (eqs. 9-12, Figs. 6-7)."""

from __future__ import annotations

import math

import numpy as np

from .claims import text as claims_text
from .claims.arms import PUMA_WRIST as CLAIMS
from .core.barriers import Row, SquaredDistance
from .core.conditions import ALPHAS, Condition
from .core.lesson import Comparison, Plot
from .core.params import Param
from .core.safety_filter import SafetyFilter
from .core.scene import (
    BLUE,
    GREEN,
    ORANGE,
    RED,
    Point,
    Polyline,
    Robot,
    Scene,
    Sphere,
    comparison_trails,
)
from .core.verdict import Tolerance
from .robots import catalog
from .robots.choice import (
    JOINT_SIZES,
    RobotLesson,
    box,
    check_joints,
    joint_count,
    make_arm,
    render,
    robot_param,
)

TEXT = r"""
Now the point to protect is the wrist center $p(q)$ of a six-joint PUMA 560, and the input is
the joint velocity vector, which we assume the robot tracks perfectly: $\dot q = u$ (eq. 1 with
$f = 0$, $g = I$). A sphere of radius $R_w$ around the wrist must stay clear of an obstacle
sphere of radius $R$ at $p_{obs}$, which gives eq. (9):

$$h(q) = \lVert p(q) - p_{obs} \rVert^2 - (R + R_w)^2$$

Since $\dot p = J(q)\dot q$ with the translational Jacobian $J(q)$ (the upper 3×6 block, from
Pinocchio), the rate is eq. (10), $\dot h = 2(p - p_{obs})^\top J(q)\, u$, and the barrier's
gradient in joint space is eq. (11). The filter is QP (12), here with the companion code's
bound of $\dot q_{max}$ on every joint:

$$J_h(q) = 2 (p - p_{obs})^\top J(q)$$

$$\dot q^\ast = \underset{|\dot q_i| \le \dot q_{max}}{\mathrm{arg\,min}}\;
\lVert \dot q - \dot q_{des} \rVert^2 \quad \text{s.t.} \quad J_h(q)\, \dot q \ge -\alpha(h(q))$$

The wrist center does not move when joints 4 to 6 turn, so those columns of $J_h$ are zero and
the filter never touches their commands. The surface gap between the two spheres is
$d = \sqrt{h + (R + R_w)^2} - (R + R_w)$. The article's scene drives the base joint at
1 rad/s. {{claim:pw-fig7}} {{claim:pw-gamma}}

**What the guarantee promises, and sampling.** For $\dot q = u$ in continuous time, $h$ stays
positive for every $\gamma$. The filter here holds $\dot q$ for each 1 ms step, along which the
wrist moves on a slightly curved arc, not on the straight line the condition's slope assumes,
so the sampled loop could lose a little. {{claim:pw-sampling}} (The lesson's verdict would
forgive an overlap of 0.001 mm.) What breaks this lesson's promise is its
assumption that the arm tracks the command exactly; lesson 4 drops it.

**Try it.** Drag the red obstacle anywhere in 3D, change $\gamma$, or switch the nominal motion
to *target*: the wrist then follows a resolved-rate law toward the orange target (drag it too),
and the filter bends that motion around the obstacle. Turn the filter off to see the collision
it prevents. {{claim:pw-fig6}}

**Your robot.** The `robot` parameter puts another arm in the PUMA's place (a Universal Robots
arm, the Franka Panda, a Kinova Jaco, a Unitree Z1, an xArm 7, or from the command line a URDF
of your own). The protected point is then its tool flange, which every joint moves; the scene
comes placed for that arm, and its joints stay inside the model's position and velocity limits.
"""

# The article's wrist scene, shared by lessons 3 and 4 (the companion code's defaults).
WRIST_SCENE = (
    Param("obstacle", (0.0, 0.55, 0.55), "obstacle center p_obs", "m", kind="vector",
          size=3, min=-1.5, max=1.5, label="p_obs"),
    Param("obstacle_radius", 0.1, "obstacle radius R", "m", min=0.01, max=0.5, label="R"),
    Param("wrist_radius", 0.1, "safety radius R_w around the wrist center", "m",
          min=0.0, max=0.5, label="R_w"),
    Param("q0", (0.0,) * 6, "initial joint angles, one per joint", "rad", kind="vector",
          size=6, sizes=JOINT_SIZES, min=-2 * math.pi, max=2 * math.pi, resets=True,
          label="q₀"),
)


class PumaWrist(RobotLesson):
    id = "puma-wrist"
    title = "3 · PUMA 560 wrist: kinematic CBF"
    summary = ("The PUMA 560 wrist-center sphere avoids a spherical obstacle with the kinematic "
               "CBF of eq. (9), solved as QP (12) on joint velocities (Figures 6-7).")
    text = claims_text(TEXT, CLAIMS)
    claims = CLAIMS
    robot_presets = ("q0", "qdot_des", "obstacle", "target")
    PARAMS = (
        robot_param(catalog.PUMA),
        Param("gamma", 5.0, "CBF gain", "1/s", min=0.01, max=200.0, label="γ"),
        *WRIST_SCENE,
        Param("nominal", "joint", "nominal motion: constant joint velocity, or a wrist target",
              kind="choice", choices=("joint", "target")),
        Param("qdot_des", (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), "desired joint velocity (joint mode)",
              "rad/s", kind="vector", size=6, sizes=JOINT_SIZES, min=-3.0, max=3.0,
              label="q̇_des"),
        Param("target", (0.3, 0.45, 0.3), "wrist target (target mode)", "m", kind="vector",
              size=3, min=-1.5, max=1.5),
        Param("k_target", 2.0, "resolved-rate gain toward the target", "1/s", min=0.0,
              max=20.0),
        Param("qdot_max", 1.0, "joint velocity bound, every joint (and, for every arm but the "
              "PUMA, each joint's own limit)", "rad/s", min=0.05, max=5.0, label="q̇_max"),
        Param("filter_on", True, "apply the safety filter", kind="bool", label="filter on"),
        Param("alpha", "linear", "class-K function α(h)", kind="choice", choices=ALPHAS,
              label="α"),
        Param("dt", 0.001, "integration step (forward Euler)", "s", min=1e-4, max=0.02,
              resets=True),
        Param("duration", 3.0, "simulated time", "s", min=0.01, max=60.0, resets=True),
    )
    plots = (
        Plot("joint velocities (Fig. 7)", ("qdot_des1", "u1", "u2", "u3"), "rad/s"),
        Plot("barrier h", ("h",), "m²", symlog=1e-3),
        Plot("surface gap", ("gap_mm",), "mm", symlog=1.0),
    )
    compare_values = (1.0, 5.0, 20.0)
    compare_signal = "h"
    sweep_metric = "gap_min_mm"
    tolerance = Tolerance(
        "gap_min_mm", 1e-3, "mm", "the wrist moves along a curve during a step (p(q) is not "
        "affine), so the sampled condition could dip by O(dt²); none seen below +0.0006 mm "
        "up to γ = 200", gap_mm=1e-3, columns=("gap_mm",))

    def columns(self) -> tuple[str, ...]:
        joints = range(1, joint_count(self.p["robot"]) + 1)
        return ("t", *(f"q{i}" for i in joints), *(f"u{i}" for i in joints),
                *(f"qdot_des{i}" for i in joints), "h", "gap", "gap_mm", "px", "py", "pz",
                "filter_us")

    def _setup(self) -> None:
        p = self.p
        self.puma = p["robot"] == catalog.PUMA
        self.nv = nv = joint_count(p["robot"])
        check_joints(p, ("q0", "qdot_des"), nv)
        self.robot = make_arm(p["robot"], with_armature=False)  # models parsed once a process
        # The PUMA's wrist centre moves with joints 1-3 only; another arm's tool with all.
        self.arm_joints = 3 if self.puma else nv
        self.q = np.array(p["q0"], dtype=float)
        self.filter = SafetyFilter(nv, 1, -p["qdot_max"], p["qdot_max"])
        self.p_wrist, self.J = self.robot.wrist_kinematics(self.q)
        self.u = np.zeros(nv)

    def _configure(self) -> None:
        p = self.p
        check_joints(p, ("qdot_des",), self.nv)  # a live edit of another length is refused
        self.condition = Condition.make("continuous", p["alpha"], p["gamma"], p["dt"])
        self.p_obs = np.array(p["obstacle"], dtype=float)
        self.r_sum = p["obstacle_radius"] + p["wrist_radius"]
        self.clearance = SquaredDistance(self.p_obs, self.r_sum)
        self.box = ((-p["qdot_max"], p["qdot_max"]) if self.puma  # the article's box
                    else box(self.robot, p["qdot_max"]))
        self.filter.set_box(*self.box)
        self._tight = False
        if not self.puma:  # q beyond these is within one step of a joint limit
            self._near_lo = self.robot.q_min - self.box[0] * p["dt"]
            self._near_hi = self.robot.q_max - self.box[1] * p["dt"]
        self.target = np.array(p["target"], dtype=float)

    def u_desired(self) -> np.ndarray:
        """Constant joint velocity, or damped least-squares resolved rate toward the target
        (the PUMA with joints 1-3 only: its wrist center does not depend on 4-6)."""
        if self.p["nominal"] == "joint":
            return np.array(self.p["qdot_des"], dtype=float)
        n = self.arm_joints
        J3 = self.J[:, :n]
        v = self.p["k_target"] * (self.target - self.p_wrist)
        u = np.zeros(self.nv)
        u[:n] = J3.T @ np.linalg.solve(J3 @ J3.T + 1e-4 * np.eye(3), v)
        return u

    def _limits(self) -> None:
        """Another arm than the PUMA also keeps its joints inside the model's range: the box
        shrinks so that one step cannot cross a limit (only within one step of a limit does
        it differ from the velocity box, so only there is it computed)."""
        q = self.q
        if (q < self._near_lo).any() or (q > self._near_hi).any():
            dt, (lo, hi) = self.p["dt"], self.box
            self.filter.set_box(np.minimum(np.maximum(lo, (self.robot.q_min - q) / dt), 0.0),
                                np.maximum(np.minimum(hi, (self.robot.q_max - q) / dt), 0.0))
            self._tight = True
        elif self._tight:
            self.filter.set_box(*self.box)
            self._tight = False

    def row(self) -> Row:
        """Eq. (9)-(11): the clearance barrier on the wrist, J_h = 2(p - p_obs)ᵀJ(q)."""
        return self.clearance.through(self.p_wrist, self.J, self.condition)

    def _step(self) -> None:
        u_des = self.u_desired()
        row = self.row()
        if not self.puma:
            self._limits()
        if self.p["filter_on"]:
            res = self.filter.enforce(u_des, [row])
            u = res.u
            self.live.rows, self.live.result = [row], res
            status, cost = res.status, res.time_us
        else:
            u = (np.clip(u_des, -self.p["qdot_max"], self.p["qdot_max"]) if self.puma
                 else np.clip(u_des, self.filter.lo, self.filter.hi))
            self.live.rows, self.live.result = [row], None
            status, cost = "off", 0.0
        self.u = u
        gap = self.clearance.gap(row.h)
        self.history.append((self.t, *self.q, *u, *u_des, row.h, gap, gap * 1e3,
                             *self.p_wrist, cost), status)
        self.q = self.q + self.p["dt"] * u
        self.p_wrist, self.J = self.robot.wrist_kinematics(self.q)

    def trail(self) -> np.ndarray:
        return self.history.points("px", "py", "pz")

    def _collides(self) -> bool:
        """The wrist sphere's red alarm: the lesson's verdict on the gap now (its Tolerance),
        so the scene never calls a collision what every other face calls clear."""
        reach = self.p["obstacle_radius"] + self.p["wrist_radius"]
        gap_mm = 1e3 * (float(np.linalg.norm(self.p_wrist - self.p_obs)) - reach)
        return self.tolerance.violated(gap_mm)

    def scene(self, comparison: list[Comparison] | None = None) -> Scene:
        p = self.p
        urdf, root = render(p["robot"])
        els = [
            Robot("puma" if self.puma else "robot", (200, 200, 210), urdf=urdf, q=self.q.copy(),
                  package_root=root),
            Sphere("wrist_sphere", GREEN, opacity=0.45, center=self.p_wrist.copy(),
                   radius=max(p["wrist_radius"], 0.005), alarm=self._collides()),
            Sphere("obstacle", RED, opacity=0.85, center=self.p_obs.copy(),
                   radius=p["obstacle_radius"], drag="obstacle", drag_axes=(True, True, True),
                   label="obstacle (drag)"),
            Polyline("wrist_path", BLUE, points=self.trail(), width=3.0),
        ]
        if p["nominal"] == "target":
            els.append(Point("target", ORANGE, position=self.target.copy(), size=0.03,
                             drag="target", drag_axes=(True, True, True), label="target (drag)"))
        els += comparison_trails(comparison, live=self.live_compare())
        return Scene(els, view="3d", center=(0.2, 0.3, 0.35), extent=1.6)

    def metrics(self) -> dict[str, float]:
        return self.judged({**super().metrics(),
                            **self.minima(h_min="h", gap_min="gap", gap_min_mm="gap_mm")})
