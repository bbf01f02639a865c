"""Lesson 8: when the model is wrong. Lesson 1's cart (or lesson 2's disk robot) with a bounded
input disturbance, an actuator gain the filter does not know, measurement noise and a delay the
predictor misjudges; the nominal CBF leaks, a robust margin on the row restores safety
(``core/robust.py``: worst case ‖L_g h‖·d_max, or the input-to-state-safe ‖L_g h‖²/ε).

cart: p'' = k·u + d, |u| <= u_M, wall at p_M, barrier h = p_M - p - v₊²/(2b) with
  b = 0.9·u_M - d_max: eq. (5)'s braking room with the braking the disturbance may take away
  budgeted in (else no input could meet the worst-case row at h = 0) and a tenth of u_M in
  reserve (else at rest on the wall, where the row has no authority, a held step's leak could
  never be recovered); the same barrier for every margin.
disk: x' = k·u + d in the plane, |u_i| <= u_M, h = ‖x - c‖ - R around a disk whose near side is
  at p_M, on the line to the target (the P controller pushes into it, head on).
"""

from __future__ import annotations

import numpy as np

from .claims import text as claims_text
from .claims.robust import ROBUST_MARGINS as CLAIMS
from .core import scene as sc
from .core.barriers import Distance, Row, UpperPositionBraking
from .core.conditions import CONDITIONS, CONTINUOUS, Condition
from .core.diagnosis import infeasible_reason
from .core.lesson import Comparison, Lesson, Plot
from .core.params import Param, ParamError, whole_steps
from .core.robust import ISSF, KINDS, MARGINS, WORST_CASE, Disturbance, RobustMargin
from .core.safety_filter import BAD, SafetyFilter
from .core.systems import DoubleIntegrator, SingleIntegrator
from .core.verdict import Tolerance
from .robust_text import TEXT

ROBOTS = ("cart", "disk")
RESERVE = 0.1  # of the cart's braking, kept out of its barrier
V_TOP = 1.8  # m/s: the cart's phase plane is framed to ±V_TOP (the wall is drawn that tall)


class RobustMargins(Lesson):
    id = "robust-margins"
    title = "8 · Robust margins: disturbances, mismatch, noise and delay"
    summary = ("Lesson 1's cart or lesson 2's disk robot with a bounded input disturbance, a "
               "wrong actuator gain, noisy measurements and a misjudged delay: the nominal CBF "
               "leaks; the worst-case margin ‖L_g h‖·d_max or the input-to-state-safe term "
               "‖L_g h‖²/ε restores safety, at a price in distance kept.")
    text = claims_text(TEXT, CLAIMS)
    claims = CLAIMS
    PARAMS = (
        Param("robot", "cart", "lesson 1's cart on a rail (a wall at p_M) or lesson 2's disk "
              "robot (a disk obstacle whose near side is at p_M)", kind="choice",
              choices=ROBOTS, resets=True),
        Param("margin", WORST_CASE, "robust margin on the row: none (the nominal CBF), "
              "worst-case ‖L_g h‖·d_max, or issf ‖L_g h‖²/ε (Kolathaya & Ames 2019)",
              kind="choice", choices=MARGINS),
        Param("condition", CONTINUOUS, "the article's ḣ ≥ −γh at each sample (continuous), or "
              "h(x_{k+1}) ≥ (1 − γ·dt)·h(x_k) over the held step (discrete, ref. [10]); the "
              "margin shifts either row", kind="choice", choices=CONDITIONS),
        Param("d_max", 1.0, "disturbance bound the filter is designed for (cart: m/s², "
              "disk: m/s)", "m/s² or m/s", min=0.0, max=10.0, label="d_max"),
        Param("disturbance", 1.0, "amplitude of the real disturbance as a fraction of d_max "
              "(1: at the bound; above 1: beyond what the filter was told; negative: the other "
              "way)", "× d_max", min=-3.0, max=3.0),
        Param("disturbance_kind", "constant", "constant (pushing toward the wall), sinusoid "
              "at the frequency, or random (a seeded uniform draw every 1/frequency s)",
              kind="choice", choices=KINDS, label="kind of d"),
        Param("frequency", 2.0, "sinusoid frequency, or draws per second (random)", "Hz",
              min=0.01, max=100.0),
        Param("seed", 0, "seed of the random disturbance and of the noise", kind="int",
              min=0, max=10_000, resets=True),
        Param("epsilon", 0.002, "ε of the ISSf term ‖L_g h‖²/ε: smaller is more cautious; "
              "the run stays above h = −ε·d²/(4γ); on the disk the term is the constant 1/ε (try "
              "ε ≈ 1)", "s³/m (cart), s/m (disk)", min=1e-5, max=10.0,
              label="ε"),
        Param("gain", 1.0, "actual actuator gain k (the filter assumes 1): a model mismatch",
              min=0.5, max=1.5),
        Param("noise", 0.0, "measurement noise: the filter sees the position off by a seeded "
              "uniform amount up to this", "m", min=0.0, max=0.05),
        Param("delay", 0.0, "actual actuation delay τ (a multiple of dt)", "s", min=0.0,
              max=0.1, step=0.001),
        Param("delay_assumed", 0.0, "the delay the predictor assumes: it predicts the state "
              "when a command lands, with the nominal model", "s", min=0.0, max=0.1,
              step=0.001),
        Param("predict_push", False, "the predictor adds the worst push d_max toward the "
              "wall over the delay (else it uses the nominal model, no disturbance)",
              kind="bool"),
        Param("gamma", 10.0, "CBF gain γ (α = γh)", "1/s", min=0.1, max=200.0, label="γ"),
        Param("p_max", 1.0, "wall position p_M (disk: the obstacle's near side)", "m",
              min=0.2, max=5.0, label="p_M"),
        Param("radius", 0.3, "disk obstacle radius R", "m", min=0.05, max=2.0, label="R"),
        Param("u_max", 5.0, "input bound |u| <= u_M (cart: m/s², disk: m/s per axis)",
              "m/s² or m/s", min=0.1, max=50.0, label="u_M"),
        Param("target", 1.3, "target of the nominal controller, behind the wall (pushes)",
              "m", min=-5.0, max=10.0),
        Param("kp", 4.0, "gain on the position error (the disk's P gain)", "1/s² or 1/s",
              min=0.0, max=100.0),
        Param("kd", 2.0, "gain on the velocity (cart)", "1/s", min=0.0, max=50.0),
        Param("dt", 0.001, "control period; the plant is integrated exactly over it, input "
              "and disturbance held", "s", min=0.0005, max=0.005, resets=True),
        Param("duration", 4.0, "simulated time", "s", min=0.01, max=60.0, resets=True),
    )
    plots = (
        Plot("barrier h (true state)", ("h",), "m", symlog=0.001),
        Plot("gap to the wall or disk", ("gap_mm",), "mm", symlog=1.0),
        Plot("input and disturbance (along the line)", ("u_des", "u", "d"), "m/s² or m/s"),
        Plot("robust margin in the row", ("margin",), "m/s"),
    )
    compare_param = "d_max"
    compare_values = (0.5, 1.0, 2.0)
    compare_signal = "h"
    sweep_values = (0.25, 0.5, 1.0, 1.5, 2.0, 3.0)
    # Names read in the sweep blurb ("for the nominal row, worst-case margin and ISSf term").
    sweep_variants = {"nominal row": {"margin": "none"},
                      "worst-case margin": {"margin": "worst-case"},
                      "ISSf term": {"margin": "issf"}}
    tolerance = Tolerance(
        "h_min", 1e-4, "m", "the filter decides once per millisecond and holds its input and "
        "the disturbance for the step; where the row has no authority (the cart at rest on "
        "the wall) a held step can carry it a few µm past what the condition sees",
        gap_mm=0.1, columns=("h",))

    def columns(self) -> tuple[str, ...]:
        return ("t", "x", "y", "u_des", "u", "u_y", "d", "h", "margin", "gap_mm", "reason",
                "filter_us")

    # -- setup --------------------------------------------------------------------------------
    def _ticks(self, name: str) -> int:
        """A period or delay in simulation steps; it must be a whole number of them."""
        return whole_steps(self.p, name)

    @property
    def cart(self) -> bool:
        return self.p["robot"] == "cart"

    def _setup(self) -> None:
        p = self.p
        if self.cart:
            self.system = DoubleIntegrator()
            self.x = np.zeros(2)
        else:
            self.system = SingleIntegrator(2)
            self.x = np.zeros(2)
        m = self.system.m
        self.filter = SafetyFilter(m, 1, -p["u_max"], p["u_max"])
        t = self.p["dt"] * np.arange(self.n_steps + 1)
        rng = np.random.default_rng(p["seed"] + 1)
        self.noise = rng.uniform(-1.0, 1.0, len(t))
        self._t = t
        self.sent: list[np.ndarray] = []  # the command sent at each step

    def _configure(self) -> None:
        p = self.p
        if self.cart and p["d_max"] >= (1.0 - 2 * RESERVE) * p["u_max"]:
            raise ParamError("d_max", f"{p['d_max']:g} leaves the cart less than a tenth of "
                             f"its braking u_M = {p['u_max']:g}; lower d_max or raise u_M")
        self.n_delay, self.n_assumed = self._ticks("delay"), self._ticks("delay_assumed")
        if self.cart:
            self.barrier = UpperPositionBraking(p["p_max"], -self.braking(),
                                                name="h")
        else:
            self.barrier = Distance(np.array([p["p_max"] + p["radius"], 0.0]), p["radius"])
        self.condition = Condition.make(p["condition"], "linear", p["gamma"], p["dt"])
        self.margin = RobustMargin(p["margin"], p["d_max"], p["epsilon"])
        e = (1.0,) if self.cart else (1.0, 0.0)
        self._toward = np.array(e)  # the direction of the wall (the disk) in input space
        self.disturbance = Disturbance(p["disturbance_kind"], p["disturbance"] * p["d_max"], e,
                                       p["frequency"], p["seed"])
        self.d = self.disturbance.samples(self._t)
        self.filter.set_box(-p["u_max"], p["u_max"])

    def braking(self) -> float:
        """The cart's braking the barrier counts on: u_M less the disturbance bound and a
        reserve, so that a sampled row always has an input to spare."""
        return (1.0 - RESERVE) * self.p["u_max"] - self.p["d_max"]

    # -- the loop -----------------------------------------------------------------------------
    def applied(self, j: int, lag: int) -> np.ndarray:
        """The command acting at step j if commands land ``lag`` steps after they are sent."""
        i = j - lag
        return self.sent[i] if 0 <= i < len(self.sent) else np.zeros(self.system.m)

    def measured(self) -> np.ndarray:
        x = self.x.copy()
        x[0] += self.p["noise"] * self.noise[self.k]
        return x

    def predicted(self) -> np.ndarray:
        """The state when a command sent now lands, as the filter believes: from the measured
        state, with the nominal model (gain 1, no disturbance, or the worst push toward the
        wall with ``predict_push``) and the assumed delay."""
        x = self.measured()
        push = self.p["d_max"] * self._toward if self.p["predict_push"] else 0.0
        for j in range(self.k, self.k + self.n_assumed):
            x = self.system.step(x, self.applied(j, self.n_assumed) + push, self.p["dt"])
        return x

    def u_desired(self, x: np.ndarray) -> np.ndarray:
        p = self.p
        if self.cart:
            return np.array([p["kp"] * (p["target"] - x[0]) - p["kd"] * x[1]])
        return p["kp"] * (np.array([p["target"], 0.0]) - x)

    def live_note(self) -> str:
        """The panel's α(h) column carries the margin: say which (issue 23's read-through)."""
        what = {WORST_CASE: "the worst-case margin ‖L_g h‖·d_max",
                ISSF: "the ISSf term ‖L_g h‖²/ε"}.get(self.p["margin"])
        return (f"Here the α(h) column also subtracts {what}: each row asks for that much "
                "more than the nominal CBF." if what else "")

    def row(self) -> tuple[Row, float]:
        """The filter's row at the state it believes in, with the margin; and that margin."""
        nominal = self.barrier.row(self.system, self.predicted(), self.condition)
        return self.margin.apply(nominal), self.margin.of(nominal.lg)

    def _step(self) -> None:
        p = self.p
        u_des = self.u_desired(self.measured())
        row, margin = self.row()
        res = self.filter.enforce(u_des, [row])
        self.live.rows, self.live.result = [row], res
        self.sent.append(np.array(res.u, float))
        reason = infeasible_reason(np.array([row.lg_h]), res) if res.status in BAD else 0
        u = self.applied(self.k, self.n_delay)
        d = self.d[self.k]
        h = self.barrier.value(self.x)
        gap = p["p_max"] - self.x[0] if self.cart else h
        u_y = float(res.u[1]) if not self.cart else 0.0
        self.history.append((self.t, self.x[0], self.x[1], u_des[0], float(res.u[0]), u_y,
                             d[0], h, margin, 1e3 * gap, reason, res.time_us), res.status)
        self.x = self.system.step(self.x, p["gain"] * u + d, p["dt"])

    # -- results ------------------------------------------------------------------------------
    def metrics(self) -> dict[str, float]:
        out = super().metrics()
        h = self.history
        if len(h):
            out["h_min"] = float(h["h"].min())
            out["gap_min_mm"] = float(h["gap_mm"].min())
            out["overshoot_mm"] = max(0.0, -out["gap_min_mm"])
            out["gap_end_mm"] = float(h["gap_mm"][-1])
            out["d_peak"] = float(np.abs(h["d"]).max())
        return self.judged(out)

    def trail(self) -> np.ndarray:
        return self.history.points("x", "y")

    def scene(self, comparison: list[Comparison] | None = None) -> sc.Scene:
        p = self.p
        h = self.history
        bad = (np.column_stack([h["x"], h["y"]])[h["h"] < -self.tolerance.value]
               if len(h) else np.zeros((0, 2)))
        els: list[sc.Element] = [
            sc.Polyline("trail", sc.BLUE, points=self.trail(), width=2.5),
            sc.Points("violations", sc.RED, points=sc.lift(bad[-2000:]), size=0.025),
            sc.Point("state", sc.BLUE, position=sc.as3(self.x), size=0.04),
        ]
        extent = 1.5 * p["p_max"] + 1.0
        if self.cart:
            # The default PD push peaks near 1.6 m/s: frame ±V_TOP so the whole arc and the
            # wall's label stay on the canvas (a 2.5 m view cut both at 1400 x 900).
            wall = np.array([[p["p_max"], -V_TOP], [p["p_max"], V_TOP]])
            els += [sc.Polyline("wall", sc.BLACK, points=sc.lift(wall), width=2.0),
                    sc.Label("wall_label", sc.BLACK, text="wall p_M",
                             position=np.array([p["p_max"], V_TOP + 0.1, 0.0]))]
            axes = ("p [m]", "v [m/s]")
            extent = max(extent, 2 * (V_TOP + 0.3) / 1.25)
        else:
            els.append(sc.Sphere("obstacle", sc.RED, center=sc.as3(self.barrier.center),
                                 radius=p["radius"], opacity=0.6, alarm=bool(len(bad))))
            axes = ("x [m]", "y [m]")
        els += sc.comparison_trails(comparison, live=self.live_compare(), param="d_max")
        return sc.Scene(els, view="2d", center=(0.5 * p["p_max"], 0.0, 0.0),
                        extent=extent, axis_labels=axes)
