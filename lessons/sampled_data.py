"""Lesson 6: sampled data and actuation delay; the continuous condition in a digital loop, and
the discrete-time condition that holds at every period (the article's sidebar, refs. [10], [11]).

The plant is lesson 1's cart, p'' = u, simulated finely (every ``dt``, exactly: the input is
piecewise constant). A digital controller samples the state every ``control_period`` T, filters
a PD command toward a target behind a wall, and sends it; the actuator applies it ``delay`` τ
later and holds it (zero-order hold) until the next command lands. The barrier is eq. (5)'s
h1 = p_M - p - v₊²/(2|u_m|), the room left to brake at full deceleration.

* continuous: the article's ḣ(x_k, u) >= -γ h(x_k) at the sampled state, as lessons 1-5 do.
* discrete: h(x(t)) >= (1 - min(γT, 1)) h(x̂) for every t of the period the command will be
  held, where x̂ is the state when it lands, predicted exactly from the sample and the commands
  already sent. By induction h >= 0 at every instant, for every T and τ.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from .claims import text as claims_text
from .claims.sampled import SAMPLED_DATA as CLAIMS
from .core import scene as sc
from .core.barriers import Row, UpperPositionBraking
from .core.conditions import CONDITIONS, CONTINUOUS, Condition
from .core.diagnosis import infeasible_reason
from .core.lesson import Comparison, Lesson, Plot
from .core.params import Param, whole_steps
from .core.safety_filter import BAD, SafetyFilter
from .core.systems import DoubleIntegrator
from .core.verdict import Tolerance

TEXT = r"""
Every lesson so far ran its filter at 1 kHz and applied the answer at once. A real controller
samples the state every $T$ seconds, computes, sends a command that the drive applies $\tau$
later, and holds it until the next one arrives (a zero-order hold). The article's condition
(eq. 2) is a statement about one instant,

$$\dot h(x(t_k), u) \ge -\gamma\, h(x(t_k)),$$

so it promises $h \ge 0$ only as $T \to 0$: nothing in it knows that $u$ stays on for a whole
period, or that it lands late. {{claim:sd-defaults}} {{claim:sd-no-delay}} The article's
sidebar points to two remedies, discrete-time CBFs (ref. [10], Agrawal and Sreenath, 2017) and
sampled-data CBFs with input delays (ref. [11], Singletary, Chen and Ames, 2020); this lesson
builds a version of each on lesson 1's cart ($\ddot p = u$, $|u| \le u_M$) heading for a wall
at $p_M$, with the braking barrier of eq. (5), $h = p_M - p - v_+^2/(2|u_m|)$.

**Discrete condition.** Ref. [10] asks the next *sample* to keep a fraction of the present
one, $h(x_{k+1}) \ge (1 - \gamma T)\,h(x_k)$ with $0 < \gamma T \le 1$; between samples it says
nothing. This lesson asks for more: over the whole period the new command will be held,

$$h(x(t)) \ge (1 - \lambda)\, h(\hat x), \qquad \lambda = \min(\gamma T, 1),$$

for every $t$ in it, where $\hat x$ is the state when the command lands, computed from the
sample and the commands already sent. For this linear plant the held input gives
$p(s) = \hat p + \hat v s + u s^2/2$, $v(s) = \hat v + u s$ exactly, $h$ is concave in the state, so
the admissible inputs form an interval $u \le U$: the lowest $h$ of the period is at its end, or
where the cart stops if it stops inside it, and both give $U$ in closed form. Capping $\lambda$
at 1 keeps [10]'s requirement $\gamma T \le 1$ at any period: with $\gamma T > 1$ the plain
$1 - \gamma T$ would ask the next sample for a negative $h$.

*Why it holds, by induction.* Suppose $h(\hat x) \ge 0$ where a command lands. The condition
keeps $h(x(t)) \ge (1 - \lambda)\,h(\hat x) \ge 0$ at every instant of the held period, so in
particular where the next command lands; the start state has $h \ge 0$, so $h \ge 0$ at every
instant of the run. The induction also needs each step to be solvable (recursive feasibility):
full braking $u = u_m$ never lowers this barrier (while $v > 0$ the cart runs along its braking
parabola, once $v \le 0$ it moves away from the wall), so it always meets the condition and the
interval is never empty. The prediction $\hat x$ over the delay is [11]'s idea; [11] then covers
the behaviour between samples with a robustness margin on the condition, where this lesson,
whose plant is linear and known, computes the held period exactly and needs no margin.
{{claim:sd-discrete}}

**What each costs.** The continuous row needs only the current state and is cheap, but long
periods and delays break it. {{claim:sd-delay}} The discrete row needs a model of the plant
over one period and of the delay (a predictor). It brakes for the worst instant of a period
that has not happened yet, yet it is not the more cautious of the two at the end:
{{claim:sd-closer}} For one input its admissible set is an interval; for an arm (lesson 4's energy
barrier with many joints) the same exact condition is a second-order cone, which the filter
solves with clarabel's cone instead of a half-plane.

**Try it.** Sweep the control period and read the verdicts: the continuous condition fails at
the long periods, the discrete one holds at every period. Raise the delay, switch the condition, and
compare how close each run gets (dots: the samples; red: the steps the lesson's verdict calls
violated, below its tolerance of $10^{-9}$ m).
"""


class SampledData(Lesson):
    id = "sampled-data"
    title = "6 · Sampled data: period, delay and the discrete-time CBF"
    summary = ("Lesson 1's cart under a digital filter that samples every T and acts τ late "
               "with a zero-order hold: the continuous condition runs into the wall at long "
               "periods, the discrete-time condition (ref. [10]) holds at every period.")
    text = claims_text(TEXT, CLAIMS)
    claims = CLAIMS
    PARAMS = (
        Param("condition", CONTINUOUS, "barrier condition: the article's ḣ ≥ −γh at each sample "
              "(continuous), or h ≥ (1 − min(γT, 1))·h(x̂) over the whole held period, x̂ "
              "predicted over the delay (discrete)", kind="choice", choices=CONDITIONS),
        Param("control_period", 0.05, "control period T: the filter samples and sends a command "
              "every T (a multiple of dt)", "s", min=0.001, max=0.2, step=0.001),
        Param("delay", 0.02, "actuation delay τ: a command acts τ after its sample (a multiple "
              "of dt)", "s", min=0.0, max=0.1, step=0.001),
        Param("gamma", 10.0, "CBF gain γ", "1/s", min=0.1, max=200.0, label="γ"),
        Param("p_max", 1.0, "wall position p_M", "m", min=0.2, max=5.0),
        Param("u_min", -5.0, "largest deceleration u_m (full braking)", "m/s²", min=-50.0,
              max=-0.1),
        Param("u_max", 5.0, "largest acceleration u_M", "m/s²", min=0.1, max=50.0),
        Param("target", 1.3, "target of the PD controller (behind the wall, so it pushes)",
              "m", min=-5.0, max=10.0),
        Param("kp", 4.0, "PD gain on the position error", "1/s²", min=0.0, max=100.0),
        Param("kd", 2.0, "PD gain on the velocity", "1/s", min=0.0, max=50.0),
        Param("p0", 0.0, "initial position", "m", min=-5.0, max=5.0, resets=True),
        Param("v0", 0.0, "initial velocity", "m/s", min=-5.0, max=5.0, resets=True),
        Param("dt", 0.001, "simulation step: the plant is integrated exactly (piecewise "
              "constant input); h is recorded at every step, between samples too", "s",
              min=0.0005, max=0.005, resets=True),
        Param("duration", 4.0, "simulated time", "s", min=0.01, max=60.0, resets=True),
    )
    plots = (
        # Symmetric-log: a millimetre's overshoot stays visible next to a metre of room.
        Plot("barrier h (braking room)", ("h",), "m", symlog=1e-4),
        Plot("gap to the wall", ("gap_mm",), "mm", symlog=0.1),
        Plot("input: desired, commanded, applied", ("u_des", "u_cmd", "u"), "m/s²"),
    )
    compare_param = "control_period"
    compare_values = (0.005, 0.05, 0.1)
    compare_signal = "h"
    sweep_values = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
    sweep_variants = {"continuous condition": {"condition": "continuous"},
                      "discrete condition": {"condition": "discrete"}}
    tolerance = Tolerance(
        "h_min", 1e-9, "m", "the plant is integrated exactly, so any dip below round-off "
        "is the sampled condition's own", gap_mm=1e-6, columns=("h",))

    def columns(self) -> tuple[str, ...]:
        return ("t", "p", "v", "u_des", "u_cmd", "u", "h", "gap_mm", "sample", "reason",
                "filter_us")

    # -- setup ------------------------------------------------------------------------------
    def _ticks(self, name: str) -> int:
        """A period or delay in simulation steps; it must be a whole number of them."""
        return whole_steps(self.p, name)

    def _setup(self) -> None:
        self.system = DoubleIntegrator()
        self.x = np.array([self.p["p0"], self.p["v0"]], dtype=float)
        self.u = 0.0  # held by the actuator until the first command lands
        self.u_cmd = 0.0
        self.u_des = 0.0
        self.pending: deque[tuple[int, float]] = deque()  # (step it lands, command)
        self.samples: list[tuple[float, float]] = []
        self.filter = SafetyFilter(1, 1, self.p["u_min"], self.p["u_max"])

    def _configure(self) -> None:
        p = self.p
        self.n_period = self._ticks("control_period")
        self.n_delay = self._ticks("delay")
        self.barrier = UpperPositionBraking(p["p_max"], p["u_min"], name="h")
        self.condition = Condition.make(p["condition"], "linear", p["gamma"],
                                        p["control_period"])
        self.filter.set_box(p["u_min"], p["u_max"])
        self._v_nominal = self._nominal_peak()

    def _nominal_peak(self) -> float:
        """The largest speed of the unfiltered PD run (input clipped to its bounds) up to the
        wall, known before the run: the filter takes speed away (its held commands may add a
        little, hence the room in ``_v_extent``), so a view framed for it at the start holds
        the whole run and need not grow (a view that grew with the run cut off
        the wall label in a camera framed at its start)."""
        p = self.p
        x, v_peak = np.array([p["p0"], p["v0"]], float), abs(p["v0"])
        dt = max(p["dt"], p["duration"] / 2000.0)  # the peak to a few per cent
        for _ in range(math.ceil(p["duration"] / dt)):
            u = min(max(p["kp"] * (p["target"] - x[0]) - p["kd"] * x[1], p["u_min"]),
                    p["u_max"])
            x = self.system.step(x, (u,), dt)
            if x[0] >= p["p_max"]:  # the filtered run stops before the wall: so does this
                break
            v_peak = max(v_peak, abs(float(x[1])))
        return v_peak

    # -- the digital controller -------------------------------------------------------------------
    def predicted(self) -> np.ndarray:
        """The state when a command sent now lands: the sample moved through the commands
        already on their way (exact, as the plant is)."""
        x, u = self.x, self.u
        dt = self.p["dt"]
        queue = list(self.pending)
        for j in range(self.k, self.k + self.n_delay):
            while queue and queue[0][0] <= j:
                u = queue.pop(0)[1]
            x = self.system.step(x, (u,), dt)
        return x

    def row(self) -> Row:
        """The barrier's row for the command computed at this sample."""
        if self.condition.discrete:
            return self.barrier.row(self.system, self.predicted(), self.condition)
        return self.barrier.row(self.system, self.x, self.condition)

    def _sample(self) -> tuple[float, str, int]:
        p = self.p
        self.u_des = p["kp"] * (p["target"] - self.x[0]) - p["kd"] * self.x[1]
        row = self.row()
        res = self.filter.enforce(np.array([self.u_des]), [row])
        self.live.rows, self.live.result = [row], res
        self.u_cmd = float(res.u[0])
        self.pending.append((self.k + self.n_delay, self.u_cmd))
        self.samples.append((self.x[0], self.x[1]))
        reason = 0
        if res.status in BAD:
            reason = infeasible_reason(np.array([row.lg_h]), res)
        return res.time_us, res.status, reason

    def _step(self) -> None:
        sample = self.k % self.n_period == 0
        cost, status, reason = self._sample() if sample else (0.0, "held", 0)
        while self.pending and self.pending[0][0] <= self.k:
            self.u = self.pending.popleft()[1]
        h = self.barrier.value(self.x)
        self.history.append((self.t, self.x[0], self.x[1], self.u_des, self.u_cmd, self.u, h,
                             1e3 * (self.p["p_max"] - self.x[0]), float(sample), reason, cost),
                            status)
        self.x = self.system.step(self.x, (self.u,), self.p["dt"])

    # -- results --------------------------------------------------------------------------------
    def filter_times(self) -> np.ndarray:
        h = self.history
        return h["filter_us"][h["sample"] > 0] if len(h) else np.zeros(0)

    def metrics(self) -> dict[str, float]:
        out = super().metrics()
        h = self.history
        if len(h):
            out["h_min"] = float(h["h"].min())
            out["gap_min_mm"] = float(h["gap_mm"].min())
            out["overshoot_mm"] = max(0.0, -out["gap_min_mm"])
            out["samples"] = float(h["sample"].sum())
            near = np.flatnonzero(h["gap_mm"] <= 10.0)
            out["time_to_10mm"] = float(h["t"][near[0]]) if len(near) else math.nan
        return self.judged(out)

    def trail(self) -> np.ndarray:
        return self.history.points("p", "v")

    def safe_set_polygon(self, samples: int = 60) -> np.ndarray:
        """{h >= 0} in the (p, v) window drawn: left of the wall, below the braking parabola."""
        p = self.p
        v_top = self._v_extent()
        v = np.linspace(0.0, v_top, samples)
        edge = p["p_max"] + v**2 / (2 * p["u_min"])
        left = min(p["p0"], edge.min()) - 0.3
        return np.vstack([[left, -v_top], [p["p_max"], -v_top], np.column_stack([edge, v]),
                          [left, v_top]])

    def _v_extent(self) -> float:
        h = self.history
        seen = float(np.abs(h["v"]).max()) if len(h) else 0.0
        return max(1.2 * seen, 1.5 * self._v_nominal, abs(self.p["v0"]) + 0.2, 0.6)

    def scene(self, comparison: list[Comparison] | None = None) -> sc.Scene:
        p = self.p
        v_top = self._v_extent()
        h = self.history
        bad = (np.column_stack([h["p"], h["v"]])[self.tolerance.below(h)] if len(h)
               else np.zeros((0, 2)))  # red: the steps the lesson's verdict calls violated
        wall = np.array([[p["p_max"], -v_top], [p["p_max"], v_top]])
        samples = np.array(self.samples).reshape(-1, 2)
        els = [
            sc.Region("safe_set", sc.GREEN, opacity=0.3, polygon=self.safe_set_polygon(),
                      z=-0.002),
            sc.Polyline("wall", sc.BLACK, points=sc.lift(wall), width=2.0),
            sc.Label("wall_label", sc.BLACK, text="wall p_M",
                     position=np.array([p["p_max"], v_top + 0.05, 0.0])),
            sc.Polyline("trail", sc.BLUE, points=self.trail(), width=2.5),
            sc.Points("samples", sc.ORANGE, points=sc.lift(samples), size=0.02,
                      label="filter samples"),
            sc.Points("violations", sc.RED, points=sc.lift(bad[-2000:]), size=0.025,
                      label="violated (below tolerance)" if len(bad) else ""),
            sc.Point("state", sc.BLUE, position=np.array([*self.x, 0.0]), size=0.04),
            sc.Point("start", (250, 250, 250), position=np.array([p["p0"], p["v0"], 0.0]),
                     size=0.05, drag=("p0", "v0"), label="start (drag)"),
        ]
        els += sc.comparison_trails(comparison, live=self.live_compare(), param="T",
                                    first_color=2)  # orange: the samples
        left = min(p["p0"], p["p_max"] - 1.2)
        span = max(p["p_max"] - left + 0.4, 2 * v_top)
        return sc.Scene(els, view="2d", center=(0.5 * (left + p["p_max"] + 0.3), 0.0, 0.0),
                        extent=1.2 * span, axis_labels=("p [m]", "v [m/s]"))
