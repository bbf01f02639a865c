"""Lesson 5: a cobot keeps clear of a person carrying a box; replayed 100 Hz motion capture,
second-order CBF h(d, ḋ), actuation delay with a predictor (eqs. 16-18, Figures 12-14).

Timing model. The filter picks a joint acceleration q̈ each control step; it is integrated into
the position command q_cmd (semi-implicit Euler), which the robot executes τ late:
q_cur(t) = q_cmd(t - τ). With the predictor on, the filter reasons about the instant its command
takes effect: the robot state then is q_cmd(t) (already sent, hence known) and the obstacle is
extrapolated to t + τ. With it off, the filter uses the delayed measurement q_cur(t) and the
obstacle's latest estimate as if they were current.

The barrier is eq. (17) per control point (``core/distance_barrier.py``: the rows for either
condition, and why a row with no authority is only asked not to get worse). One kinematics pass
per step (``Cobot.points``) serves the rows, QP (18)'s objective, the commanded end effector and,
n_delay steps later, the scoring of the robot that pass planned for.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dposv

from . import recordings
from .claims import text as claims_text
from .claims.replay import HUMAN_REPLAY as CLAIMS
from .core.barriers import Row
from .core.conditions import CONDITIONS, DISCRETE, Condition
from .core.diagnosis import CONFLICT, NO_AUTHORITY, infeasible_reason
from .core.distance_barrier import BrakingDistance, DistanceTerms
from .core.lesson import Comparison, Lesson, Plot, XYPlot
from .core.params import Param, ParamError
from .core.safety_filter import BAD, SafetyFilter
from .core.scene import (
    BLACK,
    BLUE,
    ORANGE,
    PALETTE,
    Point,
    Points,
    Polyline,
    Robot,
    Scene,
    Sphere,
    carried_box,
    comparison_trails,
)
from .core.verdict import Tolerance
from .perception import ObstacleEstimator
from .recording import Recording, RecordingError
from .robots import catalog
from .robots.arm import RobotError
from .robots.choice import render
from .robots.cobot_arms import make_cobot

LIGHT_BLUE = (90, 180, 240)
POSTURE_WEIGHT = 0.01  # ε of the joint-space regularisation: keeps the QP strictly convex

TEXT = r"""
This lesson rebuilds the article's experiment with the parts that make real robots hard. A
person walks up carrying a box, moves it through the workspace of a collaborative arm that is
tracing a straight line back and forth, pauses in its path, and leaves; one corner of the box is
tracked at 100 Hz.

**Where the data come from.** The article's experiment ran on a FANUC CR-15iA, with a Vicon
motion-capture system tracking the box's top right corner at 100 Hz, the filter generated as C++
by CVXGEN and run on an external PC at the robot's communication rate, and joint positions
streamed to the controller. Its recording is not public, so the shipped one is **synthetic**:
`assets/recordings/make_box_carry.py` writes it deterministically from waypoints joined by
quintic segments (walk up, cross the working line, pause, a quick swipe, set the box down in
the path, push it toward the forearm, walk away), plus a postural sway, a walking bob, 1 mm of
Gaussian marker noise and 1 % dropped samples in occlusion-like gaps. The arm is a UR5 from
example-robot-data, standing in for the CR-15iA, which has no public model. You can load your
own recording instead.

The arm is modelled by its second-order kinematics at each control point (eq. 16),
$\ddot p = J(q)\ddot q + \dot J(q, \dot q)\dot q$, and the filter decides the joint
acceleration. The barrier depends on the distance $d$ and its rate $\dot d$ (eq. 17):

$$h(d, \dot d) = \begin{cases} d, & \dot d > 0 \\ d - \dfrac{\dot d^2}{2 a_{max}},
& \dot d \le 0 \end{cases}$$

Moving apart, only the distance counts; closing in, the robot must also keep the room it needs
to brake at $a_{max}$ (Figure 12). One row per control point along the arm enters QP (18),
which tracks the desired end-effector acceleration $u_{des}$ of a PD law on the line. Its
objective alone does not fix $\ddot q$: $J$ is 3×6, so three joint directions leave the end
effector unmoved. This lesson adds a small posture term, so the QP has one answer:

$$\ddot q^\ast = \underset{\ddot q}{\mathrm{arg\,min}}\; \lVert u_{des} - J\ddot q - \dot J
\dot q \rVert^2 + \epsilon \lVert \ddot q - \ddot q_{post} \rVert^2$$

with $\epsilon = 0.01$ and $\ddot q_{post} = k_p (q_{home} - q) - k_d \dot q$ a PD pull toward
the home posture ($k_p = 10\ \text{s}^{-2}$, $k_d = 2\sqrt{10}\ \text{s}^{-1}$); the article's
eq. (18) has no such term. Subject to one row per control point $i$ and the joint limits
(per joint here, where the article bounds the norms):

$$\dot h_i \ge -\gamma h_i, \quad |\dot q_j| \le \dot q_{max}, \quad |\ddot q_j| \le
\ddot q_{max}$$

Two practical details decide whether this works. The obstacle's velocity and acceleration come
from noisy positions: a causal Savitzky-Golay fit differentiates them far better than finite
differences. And the robot executes commands late by $\tau$: the predictor evaluates the
barrier where robot and obstacle will be when the command lands. {{claim:hr-fig14}}
{{claim:hr-predictor-now}}
{{claim:hr-fig14-lag}} Only the tracked corner is an obstacle to the filter: the person and
the rest of the box are drawn for context, and the drawn box may pass through the arm while the
corner stays clear.

**Sampling, and the steps without an admissible input.** The filter runs every 4 ms. Written
as above (`condition = continuous`), a row is a statement about one instant, and near
$\dot d = 0$ it loses its grip: the input enters $\dot h$ only through $-(\dot d/a_{max})\,\ddot d$,
which vanishes as $\dot d \to 0$ (on the opening branch $\dot h = \dot d$ has no input at all).
When the box is held against the arm, the estimate puts the corner inside the filter's margin
while $\dot d \approx 0$. {{claim:hr-continuous}} On such a step the filter applies its
least-violation answer, and the true clearance stays positive because the margin covers the
estimator's error. A row on the opening branch that no input can change while $h$ rises by
itself is not imposed beyond not making things worse. By default the lesson imposes each row in its
discrete form (lesson 6): $h$ at the next step, with $\dot d' = \dot d + \mathrm{d}t\,\ddot d$
and $d' = d + \mathrm{d}t\,\dot d'$, must be at least $(1 - \gamma\,\mathrm{d}t)\,h$ now. In the
single number $\dot d'$ that is one exact bound, $\dot d' \ge r$, whose input coefficient
$\mathrm{d}t\, n^\top J$ does not vanish at $\dot d = 0$. {{claim:hr-discrete}}
{{claim:hr-gamma1}} The Live QP panel's *why infeasible* line names the cause of each
infeasible step in words.

**What Figure 13 compares.** {{claim:hr-fig13}}

**Try it.** Compare γ values in the h plot (Figure 13), turn the predictor off at a large delay
and watch the margin shrink, switch the differentiator to finite differences, switch the
condition, or load your own recording (CSV with columns t, x, y, z in metres, robot base frame).
"""


# "Near the box": closer than this beyond the safety radius (3 cm outside the margin the
# filter keeps by default), the band in which a larger γ lets the arm linger.
NEAR_M = 0.08


class HumanReplay(Lesson):
    id = "human-replay"
    title = "5 · Human replay: cobot, delay and a second-order CBF"
    summary = ("A cobot traces a line while a person carries a box past it (replayed 100 Hz "
               "motion capture); second-order CBF h(d, ḋ) of eq. (17) in QP (18), actuation "
               "delay with a predictor, Savitzky-Golay differentiation (Figures 12-14).")
    text = claims_text(TEXT, CLAIMS)
    claims = CLAIMS
    PARAMS = (
        Param("robot", "ur5", "the arm (the article's FANUC has no public model): a UR5 by "
              "default, or another arm of example-robot-data; its control spheres come from "
              "its collision geometry", kind="choice", choices=tuple(catalog.SHIPPED),
              local=catalog.LOCAL, resets=True),
        Param("gamma", 3.0, "CBF gain γ", "1/s", min=0.05, max=100.0, label="γ"),
        Param("a_max", 6.0, "braking acceleration a_max assumed in h(d, ḋ)", "m/s²",
              min=0.1, max=30.0, label="a_max"),
        Param("delay", 0.1, "actuation delay τ between command and motion", "s", min=0.0,
              max=0.3, resets=True, label="τ"),
        Param("predictor", True, "compensate the delay with a predictor", kind="bool"),
        Param("condition", DISCRETE, "barrier condition per control point: h at the next "
              "control step ≥ (1 − min(γ·dt, 1))·h now (discrete, the default here), or the "
              "article's ḣ ≥ −γh at each step (continuous)", kind="choice",
              choices=CONDITIONS),
        Param("savgol_window", 11, "Savitzky-Golay window (odd)", "samples", kind="int",
              min=3, max=51, resets=True, label="SG window"),
        Param("savgol_order", 2, "Savitzky-Golay polynomial order", kind="int", min=1, max=5,
              resets=True, label="SG order"),
        Param("differentiator", "savgol", "obstacle velocity/acceleration estimate",
              kind="choice", choices=("savgol", "finite-difference"), resets=True),
        Param("safety_radius", 0.1, "margin added to every control point's radius", "m",
              min=0.0, max=0.5, label="safety radius"),
        Param("margin", 0.05, "extra clearance the filter keeps for estimation and prediction "
              "error (scoring uses the safety radius only)", "m", min=0.0, max=0.2),
        Param("qdot_max", 3.0, "joint velocity bound", "rad/s", min=0.1, max=3.2, label="q̇_max"),
        Param("qddot_max", 30.0, "joint acceleration bound", "rad/s²", min=0.5, max=50.0,
              label="q̈_max"),
        Param("recording", recordings.DEFAULT, "the obstacle's recording: a shipped one, or "
              "one you upload (CSV with columns t,x,y,z in metres, robot base frame)",
              kind="recording",
              choices=tuple(recordings.SHIPPED), resets=True),
        Param("speed", 1.0, "replay speed of the recording", "×", min=0.25, max=2.0,
              resets=True),
        Param("line_half_length", 0.3, "half length of the nominal line along y", "m",
              min=0.0, max=0.4, label="line half-length"),
        Param("line_period", 6.0, "period of the back-and-forth motion", "s", min=1.0,
              max=30.0, label="line period"),
        Param("dt", 0.004, "control period", "s", min=0.001, max=0.01, resets=True),
        Param("duration", 0.0, "simulated time; 0 (the default) replays the whole recording",
              "s", min=0.0, max=1200.0, resets=True),
    )
    plots = (
        Plot("CBF h (Fig. 13)", ("h_min", "h_filter"), "m", symlog=0.01),
        Plot("minimum distance", ("d_min",), "m", symlog=0.01),
        Plot("end effector y: nominal, commanded, actual", ("ee_ref_y", "ee_cmd_y", "ee_y"), "m",
             colors=(BLACK, BLUE, PALETTE[1])),  # the scene's paths
    )
    compare_values = (1.0, 3.0, 10.0)
    compare_signal = "h_min"  # Figure 13: h over time for several γ
    sweep_metric = "gap_min_mm"
    tolerance = Tolerance(
        "gap_min_mm", 1.0, "mm", "the box's true path is itself reconstructed from markers "
        "with 1 mm noise, so a smaller overlap of the safety radius cannot be told from none",
        gap_mm=1.0, columns=("gap_mm",))

    KP, KD = 60.0, 2.0 * math.sqrt(60.0)  # end-effector PD gains of u_des
    KP_POST, KD_POST = 10.0, 2.0 * math.sqrt(10.0)  # posture PD of the regulariser

    def columns(self) -> tuple[str, ...]:
        return ("t", "d_min", "gap_mm", "h_min", "h_filter", "ddot", "closest",
                "obstacle_x", "obstacle_y", "obstacle_z", "ee_x", "ee_y", "ee_z",
                "ee_cmd_x", "ee_cmd_y", "ee_cmd_z", "ee_ref_x", "ee_ref_y", "ee_ref_z",
                *(f"q{i}" for i in range(1, self._joints() + 1)), "uncontrolled", "reason",
                "filter_us")

    def _robot_name(self) -> str:
        return self.p.get("robot", "ur5")  # a lesson built on this one may leave it out

    def _joints(self) -> int:
        name = self._robot_name()
        return 6 if name == "ur5" else catalog.loaded(name).nv

    # -- setup --------------------------------------------------------------------------------
    def _setup(self) -> None:
        p = self.p
        if p["savgol_window"] % 2 == 0 or p["savgol_order"] >= p["savgol_window"]:
            raise ParamError("savgol_window", "must be odd and larger than savgol_order")
        try:  # models are built once per process
            self.robot = make_cobot(self._robot_name())
            self.cmd_robot = make_cobot(self._robot_name())  # the commanded pose, when the
        except RobotError as err:  # filter sees another one
            raise ParamError("robot", str(err)) from None
        nv = self.nv = self.robot.nq
        # Another arm than the UR5 keeps to its own velocity limits too.
        self.qdot_limit = (math.inf if self._robot_name() == "ur5"
                           else self.robot.model.velocityLimit.copy())
        self.recording = _recording(p["recording"])
        self.rec_t = (self.recording.t - self.recording.t[0]) / p["speed"]
        self._rec_times = self.rec_t.tolist()  # plain floats: compared every control step
        self._truth_setup()
        method = "fd" if p["differentiator"] == "finite-difference" else "savgol"
        self.estimator = ObstacleEstimator(method, p["savgol_window"], p["savgol_order"],
                                           rate_hz=self.recording.rate_hz * p["speed"])
        self._next_sample = 0
        k = len(self.robot.control_points)
        self.filter = SafetyFilter(nv, k, -1.0, 1.0)
        n_delay = round(p["delay"] / p["dt"])
        self.n_delay = n_delay
        self._plain: tuple[tuple[float, float, float], float] | None = None  # see _set_box
        self.q_cmd = self.robot.q_home.copy()
        self.v_cmd = np.zeros(nv)
        self._q_hist = np.tile(self.q_cmd, (self.n_steps + 1, 1))
        self._v_hist = np.zeros((self.n_steps + 1, nv))
        self.h_points = np.zeros(k)
        P, _, _, vel = self.robot.points(self.q_cmd, self.v_cmd)
        self.line_center = P[-1].copy()
        self._center = self.line_center.tolist()
        self._eps_eye = POSTURE_WEIGHT * np.eye(nv)
        self._task_gains = np.array((self.KP, self.KD, 1.0))
        self._post_gains = POSTURE_WEIGHT * np.array((self.KP_POST, self.KD_POST))
        self._post_home = POSTURE_WEIGHT * self.KP_POST * self.robot.q_home
        # The filter's pass of each step: with the predictor on, the robot reaches the state
        # the filter planned from n_delay steps later, so scoring reads the pass from then.
        self._passes = [(P.copy(), vel.copy())] * (n_delay + 1)
        self._paths = {"cmd": [], "act": [], "ref": []}

    def _configure(self) -> None:
        p = self.p
        names = tuple(c.name for c in self.robot.control_points)
        self.barrier = BrakingDistance(names, self.robot.radii + p["safety_radius"], p["a_max"])
        self._truth_batch: tuple[int, list] | None = None  # see _scored
        self.condition = Condition.make(p["condition"], "linear", p["gamma"], p["dt"])

    @classmethod
    def planned_duration(cls, values) -> float:
        """The recording's length at the replay speed, or a shorter ``duration``; a longer
        one is refused by name."""
        length = _recording(values["recording"]).duration / values["speed"]
        if values["duration"] == 0:
            return length
        if values["duration"] > length + 1e-9:
            raise ParamError("duration", f"{values['duration']:g} s is longer than the "
                             f"recording ({length:.2f} s at speed {values['speed']:g}); choose "
                             "at most that, or 0 for all of it")
        return float(values["duration"])

    def _truth_setup(self) -> None:
        """The obstacle 'as it really moved', for scoring only: the samples resampled on a
        uniform grid and smoothed non-causally (the filter never sees this)."""
        grid = np.arange(0.0, self.rec_t[-1], 0.01 / self.p["speed"])
        pos = np.column_stack([np.interp(grid, self.rec_t, self.recording.p[:, i])
                               for i in range(3)])
        step = grid[1] - grid[0]
        self._truth_t = grid
        self._truth_step = float(grid[1] - grid[0])
        self._truth_p = pos
        from scipy.signal import savgol_filter  # here: importing scipy.signal costs ~0.7 s

        self._truth_v = savgol_filter(pos, 21, 3, deriv=1, delta=step, axis=0)

    def _truth(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        i = min(int(t / self._truth_step), len(self._truth_t) - 1)
        return self._truth_p[i], self._truth_v[i]

    # -- nominal task ---------------------------------------------------------------------------
    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Back and forth along y through the start point: position, velocity, acceleration."""
        p = self.p
        w = 2 * math.pi / p["line_period"]
        A = p["line_half_length"]
        s, c = math.sin(w * t), math.cos(w * t)
        x, y, z = self._center
        pos, vel, acc = np.array(((x, y + A * s, z), (0.0, A * w * c, 0.0),
                                  (0.0, -A * w * w * s, 0.0)))  # one array: called per step
        return pos, vel, acc

    # -- one control step -------------------------------------------------------------------------
    def _observe(self) -> None:
        """Feed the estimator every sample that has arrived by now."""
        times, i = self._rec_times, self._next_sample
        while i < len(times) and times[i] <= self.t:
            self.estimator.push(times[i], self.recording.p[i])
            i += 1
        self._next_sample = i

    def rows(self, terms: DistanceTerms) -> list[Row]:
        """The same rows as objects, for the live equation panel."""
        return terms.rows.rows() if terms.rows is not None else []

    def _objective(self, q, v, t_eff: float, kinematics=None) -> tuple[np.ndarray, np.ndarray]:
        """H and the unconstrained optimum of QP (18)'s objective at the filter's state
        (``kinematics``: this state's ``Cobot.points``, when the step already has them)."""
        P, Js, drifts, vels = kinematics or self.robot.points(q, v)
        J = Js[-1]  # the tool point is the end effector
        # u_des - J̇q̇ of the end effector (whose velocity J q̇ the pass has computed):
        # KP (p_ref - p) + KD (v_ref - ṗ) + (a_ref - J̇q̇) as one product
        gap = np.array(self.reference(t_eff)) - np.array((P[-1], vels[-1], drifts[-1]))
        task = self._task_gains @ gap
        # ε q̈_post = ε (KP_POST (q_home - q) - KD_POST q̇)
        post = self._post_home - self._post_gains @ np.array((q, v))
        M = J.T @ J + self._eps_eye
        rhs = J.T @ task + post
        _, x, info = dposv(M, rhs)  # M is SPD (JᵀJ + εI): Cholesky, LAPACK without numpy's wrap
        return 2.0 * M, x if info == 0 else np.linalg.solve(M, rhs)

    def _filter_state(self) -> tuple[np.ndarray, np.ndarray, float]:
        p = self.p
        if p["predictor"] or self.n_delay == 0:
            return self.q_cmd, self.v_cmd, self.t + p["delay"]
        j = max(self.k - self.n_delay, 0)
        return self._q_hist[j], self._v_hist[j], self.t

    def _step(self) -> None:
        p = self.p
        self._observe()
        q_f, v_f, t_eff = self._filter_state()
        if p["predictor"]:
            p_o, v_o, a_o = self.estimator.predict(self.t + p["delay"])
        else:
            p_o, v_o, a_o = self.estimator.estimate()
        kinematics = self.robot.points(q_f, v_f)  # the step's one kinematics pass
        P, J, drift, vel = kinematics  # fresh arrays every pass: safe to keep
        terms = self.barrier.rows(P, J, drift, vel, p_o, v_o, a_o, self.condition, p["margin"])
        ee_filter = P[-1]
        H, u_ref = self._objective(q_f, v_f, t_eff, kinematics)
        dt = p["dt"]
        self._set_box(p, dt)
        res = self.filter.enforce(u_ref, [terms.rows], H=H)
        self.h_points = terms.h
        self.live.result = res
        self.live.defer_rows(lambda: self.rows(terms))
        reason = (infeasible_reason(terms.rows.A, res)
                  if res.status in BAD else 0)
        # The reason of an infeasible step is shown in words from the ``reason`` column
        # (``Lesson.live_reason``), never as its code.
        self.live.extra = {"rows without authority, not imposed": float(terms.uncontrolled)}
        self._passes.pop(0)
        self._passes.append((P, vel))  # now [pass k - n_delay, ..., pass k]
        self._record(res, terms, reason, ee_filter)
        self.v_cmd = self.v_cmd + dt * res.u
        self.q_cmd = self.q_cmd + dt * self.v_cmd
        self._q_hist[self.k + 1], self._v_hist[self.k + 1] = self.q_cmd, self.v_cmd

    def _set_box(self, p: dict, dt: float) -> None:
        """The joint box: |q̈| <= q̈_max, and q̈ that keeps |q̇| <= q̇_max within the step.

        Mostly the box is plain ±q̈_max (every |q̇| at least q̈_max·dt below its bound): then
        the box in force stays, with no arithmetic (``_plain``: the settings it holds for and
        the speed up to which it does)."""
        qdd, key = p["qddot_max"], (p["qdot_max"], p["qddot_max"], dt)
        if self._plain is not None and self._plain[0] == key \
                and float(np.abs(self.v_cmd).max()) <= self._plain[1]:
            return
        vmax = np.minimum(p["qdot_max"], self.qdot_limit)
        lo = np.maximum(-qdd, (-vmax - self.v_cmd) / dt)
        hi = np.minimum(qdd, (vmax - self.v_cmd) / dt)
        self.filter.set_box(np.minimum(lo, hi), np.maximum(lo, hi))
        plain = bool(np.all(lo == -qdd) and np.all(hi == qdd))
        # 1e-9 relative to spare: within it, (±vmax - q̇)/dt rounds past ±q̈_max for certain
        self._plain = (key, float(np.min(vmax)) - qdd * dt * (1.0 + 1e-9)) if plain else None

    def _actual(self) -> tuple[np.ndarray, np.ndarray]:
        j = max(self.k - self.n_delay, 0)
        return self._q_hist[j], self._v_hist[j]

    def _actual_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Control points and their velocities of the robot as it really is now: the filter's
        own pass n_delay steps ago (predictor on), or this step's (predictor off: the filter
        reasons about the delayed measurement, which is the actual robot)."""
        return self._passes[0] if self.p["predictor"] else self._passes[-1]

    def _record(self, res, terms: DistanceTerms, reason: int, ee_filter: np.ndarray) -> None:
        """Score against the truth: the actual (delayed) robot and the obstacle's real path."""
        q_a, _ = self._actual()
        d_min, h_min, ddot, i, seen = self._scored()
        if self.p["predictor"] or self.n_delay == 0:
            ee_cmd = ee_filter
        else:
            ee_cmd = self.cmd_robot.ee(self.q_cmd, self.v_cmd)[0]
        ee_ref = self.reference(self.t)[0]
        vectors = np.concatenate((ee_cmd, ee_ref, q_a)).tolist()
        self.history.append([self.t, d_min, 1e3 * d_min, h_min, float(self.h_points.min()),
                             ddot, i, *seen, *vectors, terms.uncontrolled, reason,
                             res.time_us], res.status)

    def _scored(self) -> tuple[float, float, float, int, list[float]]:
        """This step's truth score: closest gap d, min h, the closest point's ḋ and index, and
        the obstacle's true and the actual end effector's positions.

        With the predictor on, the actual robot of the next n_delay steps is known already
        (``_passes``: the filter planned it), and so is the obstacle's true path: those steps
        are scored in one batch (``_truth_batch``, dropped when a live change may alter it)."""
        batch = self._truth_batch
        if batch is None or not 0 <= self.k - batch[0] < len(batch[1]):
            batch = self._truth_batch = (self.k, self._score_ahead())
        return batch[1][self.k - batch[0]]

    def _score_ahead(self) -> list[tuple[float, float, float, int, list[float]]]:
        passes = self._passes if self.p["predictor"] else self._passes[-1:]
        P = np.array([p for p, _ in passes])  # (m, k, 3): the actual robot at steps k, k + 1, ..
        vel = np.array([v for _, v in passes])
        t = (self.k + np.arange(len(passes))) * self.p["dt"]  # each step's self.t
        j = np.minimum((t / self._truth_step).astype(int), len(self._truth_t) - 1)
        p_true, v_true = self._truth_p[j], self._truth_v[j]
        true = self.barrier.values(P, vel, p_true[:, None, :], v_true[:, None, :])
        i = true.d.argmin(axis=1)
        at = np.arange(len(i))
        seen = np.concatenate((p_true, P[:, -1]), axis=1).tolist()
        return list(zip(true.d[at, i].tolist(), true.h.min(axis=1).tolist(),
                        true.ddot[at, i].tolist(), i.tolist(), seen, strict=True))

    # -- drawing ---------------------------------------------------------------------------------
    def trail(self) -> np.ndarray:
        return self.history.points("ee_x", "ee_y", "ee_z")

    def _lag_rms(self) -> tuple[float, float]:
        """Fig. 14's comparison in mm rms: the actual end-effector path against the commanded
        one at the same instant, and against the command τ earlier (what the delay predicts):
        the gap between the two curves is the delay, not a tracking error."""
        t, actual, cmd = self.history["t"], self._path("ee"), self._path("ee_cmd")
        late = t >= t[0] + self.p["delay"]
        if not late.any():
            return math.nan, math.nan
        shifted = np.column_stack([np.interp(t - self.p["delay"], t, cmd[:, i])
                                   for i in range(3)])
        now = np.sqrt(np.mean(np.sum((actual - cmd) ** 2, axis=1)))
        then = np.sqrt(np.mean(np.sum((actual[late] - shifted[late]) ** 2, axis=1)))
        return 1e3 * float(now), 1e3 * float(then)

    def _path(self, prefix: str) -> np.ndarray:
        return self.history.points(f"{prefix}_x", f"{prefix}_y", f"{prefix}_z")

    def scene(self, comparison: list[Comparison] | None = None) -> Scene:
        q_a, _ = self._actual()
        P, _ = self._actual_points()
        colors = np.array([_h_color(h) for h in self.h_points], dtype=np.uint8)
        p_true, _ = self._truth(self.t)
        j = max(0, min(self._next_sample - 1, len(self.rec_t) - 1))
        seen = self.recording.p[: j + 1]
        urdf, root = render(self._robot_name())
        els = [
            Robot("cobot", (200, 200, 210), urdf=urdf, q=q_a.copy(), package_root=root),
            Points("control_points", BLUE, points=P, size=0.04, colors=colors),
            Sphere("box_corner", ORANGE, center=p_true.copy(), radius=0.03,
                   label="tracked box corner"),
            carried_box("person", p_true, label="person and 30 × 20 × 20 cm box (drawn "
                        "only: the filter guards the tracked corner)"),
            Polyline("obstacle_path", LIGHT_BLUE, points=seen, width=1.5, dashed=True,
                     trail=True),
            Polyline("ee_nominal", BLACK, points=self._path("ee_ref"), width=1.5, trail=True),
            Polyline("ee_commanded", BLUE, points=self._path("ee_cmd"), width=2.5, trail=True),
            Polyline("ee_actual", PALETTE[1], points=self._path("ee"), width=2.0, dashed=True,
                     trail=True),
            Point("ee_now", PALETTE[1], position=self._path("ee")[-1] if len(self.history)
                  else P[-1], size=0.02),
        ]
        els += comparison_trails(comparison, first_color=2, width=1.5, live=self.live_compare())
        return Scene(els, view="3d", center=(0.45, 0.0, 0.3), extent=1.4)

    def safe_set_boundary(self, ddot_min: float = -2.0, n: int = 81) -> tuple[np.ndarray,
                                                                               np.ndarray]:
        """Figure 12: the boundary d(ḋ) of {h >= 0} in the (ḋ, d) plane."""
        ddot = np.linspace(ddot_min, -ddot_min / 2, n)
        return ddot, np.where(ddot > 0, 0.0, ddot**2 / (2 * self.p["a_max"]))

    def xy_plots(self) -> list[XYPlot]:
        """Figure 12: the safe set's boundary in the (ḋ, d) plane, with the closest control
        point's live (ḋ, d) and its recent trail."""
        lim = max(2.0, 1.2 * float(np.abs(self.history["ddot"][-500:]).max())
                  if len(self.history) else 2.0)
        ddot, d = self.safe_set_boundary(-lim, 161)
        live = np.full_like(ddot, np.nan)
        trail = np.full_like(ddot, np.nan)
        if len(self.history):
            h = self.history
            for x, y in zip(h["ddot"][-400::20], h["d_min"][-400::20], strict=True):
                trail[int(np.argmin(np.abs(ddot - x)))] = y
            live[int(np.argmin(np.abs(ddot - h["ddot"][-1])))] = h["d_min"][-1]
        return [XYPlot("safe set (Fig. 12)", "ḋ [m/s]", "d [m]", ddot,
                       {"boundary h = 0": d, "recent (ḋ, d)": trail, "now": live})]

    def metrics(self) -> dict[str, float]:
        out = super().metrics()
        h = self.history
        if len(h):
            out["h_min"] = float(h["h_min"].min())
            out["d_min"] = float(h["d_min"].min())
            # Figure 13's "distance kept": the mean clearance, counting up to 0.5 m only, so the
            # seconds with the person far away do not dominate.
            out["clearance_mean"] = float(np.mean(np.minimum(h["d_min"], 0.5)))
            out["gap_min_mm"] = 1e3 * out["d_min"]
            # Fig. 13's contrast in seconds: how long the arm stays within NEAR_M of the box.
            out["time_near_s"] = float(np.count_nonzero(h["d_min"] < NEAR_M) * self.p["dt"])
            ref = self._path("ee_ref")
            out["tracking_rms"] = float(np.sqrt(np.mean(np.sum((self._path("ee") - ref) ** 2,
                                                               axis=1))))
            out["cmd_vs_actual_rms_mm"], out["cmd_vs_actual_late_rms_mm"] = self._lag_rms()
            reason = h["reason"]
            out["infeasible_no_authority"] = float((reason == NO_AUTHORITY).sum())
            out["infeasible_conflict"] = float((reason == CONFLICT).sum())
            out["uncontrolled_steps"] = float((h["uncontrolled"] > 0).sum())
        return self.judged(out)


def _recording(ref: str) -> Recording:
    try:
        return recordings.resolve(ref)
    except RecordingError as err:
        raise ParamError("recording", str(err)) from None


def _h_color(h: float) -> tuple[int, int, int]:
    """Green when far, through yellow, to red at h <= 0."""
    s = min(max(h / 0.3, 0.0), 1.0)
    return (int(230 * (1 - s) + 40 * s), int(60 * (1 - s) + 180 * s), 60)


