"""Lesson 1: the bounded double integrator (eqs. 4-5, Figs. 2-3)."""

from __future__ import annotations

import numpy as np

from .claims import text as claims_text
from .claims.hocbf import HOCBF as HOCBF_CLAIMS
from .claims.planar import PHASE_PLANE as CLAIMS
from .core.barriers import (
    AxisLower,
    AxisUpper,
    LowerPositionBraking,
    Row,
    UpperPositionBraking,
)
from .core.chatter import variation_per_s
from .core.conditions import ALPHAS, CONDITIONS, Condition
from .core.diagnosis import infeasible_reason
from .core.hocbf import (
    LowerPositionHOCBF,
    UpperPositionHOCBF,
    infeasible_polygons,
    safe_polygon,
)
from .core.lesson import Comparison, Lesson, Plot
from .core.params import Param
from .core.safety_filter import BAD, SafetyFilter
from .core.scene import (
    BLACK,
    BLUE,
    GREEN,
    ORANGE,
    RED,
    Label,
    Point,
    Points,
    Polyline,
    Region,
    Scene,
    comparison_trails,
    lift,
)
from .core.systems import DoubleIntegrator
from .core.verdict import Tolerance

BARRIERS = ("braking", "hocbf")

TEXT = r"""
A cart on a rail obeys $\ddot p = u$: the input is an acceleration. We want its position and
its velocity to stay inside bounds, but the input is bounded too, so not every state inside the
box is safe. A cart close to $p_M$ and still moving right cannot stop in time: the states it
can still save are those from which full braking $u_m$ ends at rest before the wall.

That gives four barriers (eq. 5). The braking ones bend the box corners into parabolas through
$p_D = p_M + v_M^2/(2u_m)$ and $p_d = p_m + v_m^2/(2u_M)$, the safe set of Figure 2.
{{claim:pp-fig2}} Each braking barrier has two branches, joined without a kink at $v = 0$:

$$h_1 = \begin{cases} p_M - p + \dfrac{v^2}{2 u_m}, & v > 0 \\ p_M - p, & v \le 0
\end{cases} \qquad h_2 = \begin{cases} p - p_m, & v > 0 \\ p - p_m - \dfrac{v^2}{2 u_M},
& v \le 0 \end{cases}$$

$$h_3 = v_M - v, \qquad h_4 = v - v_m$$

Each one becomes a row of a small QP that changes the desired input $u_{des}$ as little as
possible (eq. 3), here with the linear class-K function $\alpha(h) = \gamma h$ (the `alpha`
control offers a cubic and an arctangent shape, for which $\gamma$ only scales the curve):

$$u^\ast = \underset{u_m \le u \le u_M}{\mathrm{arg\,min}}\; (u - u_{des})^2 \quad
\text{s.t.} \quad \dot h_i = \frac{\partial h_i}{\partial x}\big(f(x) + g(x)u\big) \ge
-\alpha(h_i), \; i = 1..4$$

**What the guarantee promises, and where sampling breaks it.** In continuous time the four
conditions keep every $h_i \ge 0$ for ever. Here the filter decides $u$ once per step and holds
it for $\mathrm{d}t$; the cart itself is integrated exactly over the step (zero-order hold:
$p' = p + v\,\mathrm{d}t + u\,\mathrm{d}t^2/2$, $v' = v + u\,\mathrm{d}t$), so any dip is the
condition's own. Two things go wrong at a wall. The braking barrier is concave: the condition
sees only its slope at the sample, the held input then carries the cart a little further than
the slope predicted. Worse, at rest on the wall $h_1 = p_M - p$ and its row $\partial h_1/
\partial x\, g = v/u_m$ vanishes: no input changes $\dot h_1$, so once $h_1$ has slipped below
zero the QP has no admissible input. With the article's scene ($u_{des} = -1$) this never
happens. {{claim:pp-leak}}

**The discrete condition** (ref. [10], lesson 6) asks the held step itself to stay safe:
$h_i(x_{k+1}) \ge (1 - \lambda)\, h_i(x_k)$ with $\lambda = \min(\gamma\,\mathrm{d}t, 1)$, $x_{k+1}$
the exact next state. Through $p'$ the input acts on $h_1$ even at $v = 0$, and because $h_1$,
$h_2$ are concave the admissible inputs are an interval, which the barrier computes exactly
(including the instant inside the step where the cart may stop). {{claim:pp-discrete}} The same
holds pushing into either wall, on any bounds with $\gamma\,|v_m| \ge |u_m|$ and
$\gamma\, v_M \ge u_M$ (tested for $\gamma$ from 1 to 25).

That last proviso is the article's warning about several barriers at once: $h_4$ lets $v$ fall
no faster than $\gamma (v - v_m)$, so braking at full $u_m$ near $v = 0$ needs
$\gamma |v_m| \ge |u_m|$; below that, $h_1$ and $h_4$ can ask for inputs that exclude each
other, under either condition. The red marks show where a step was infeasible, and the Live
QP panel's *why infeasible* line says which case it was.

**Chattering at the wall.** {{claim:pp-chatter}} The cause is the row of $h_2$: on its $v > 0$
branch $h_2 = p - p_m$ does not contain the input at all, and on the $v \le 0$ branch its input
coefficient $-v/u_M$ shrinks to zero as the cart slows. So the filter lets $u_{des} = -1$
through until a sample finds the cart creeping toward the wall, then brakes hard enough to push
$v$ back above zero, where the row is blind again: a cycle of a few steps (the input plot shows
it as a band). The held step is what the continuous row cannot see; the discrete row asks for
$h_2$ at the end of the step, where the input always acts through $p'$.

**A high-order alternative** (`barrier = hocbf`). The plain position bound $h = p_M - p$
has relative degree two: $\dot h = -v$ holds no input. Xiao and Belta (2019) chain two class-K
terms instead, $\psi_1 = \dot h + \alpha_1 h$ and $\psi_2 = \dot\psi_1 + \alpha_2\psi_1 \ge 0$; on
the cart $\psi_1 = \alpha_1 (p_M - p) - v$ is affine, so it is imposed as a barrier of its own
with gain $\alpha_2$, under either condition. {{claim:pp-hocbf}} What it ignores is the input
bound: the row asks for $u \le -\alpha_1 v + \alpha_2 \psi_1$, which lies below $u_m$ wherever
$(\alpha_1 + \alpha_2)\, v - \alpha_1 \alpha_2 (p_M - p) > |u_m|$. Inside $\psi_1 \ge 0$ such
states exist farther than $|u_m|/\alpha_1^2$ from the wall, where the line
$v = \alpha_1 (p_M - p)$ allows more speed than full braking can remove. The braking barrier
of eq. (5) was built from that bound, so its row always admits $u_m$ while $h_1 \ge 0$.
{{claim:pp-hocbf-lost}}

**Try it.** Drag the white start marker in the phase plane. Raise $\gamma$ and watch the state
ride closer to the boundary before the filter steps in; lower it and the filter brakes early
(Figure 3 shows three values at once): {{claim:pp-fig3}} Shrink $u_M$ and the lower-left
parabola widens. Set $u_{des} = 5$ and compare the two conditions.
"""


class PhasePlane(Lesson):
    id = "phase-plane"
    title = "1 · Phase plane: bounded double integrator"
    summary = ("A double integrator kept inside position, velocity and input bounds by four "
               "CBFs (eq. 5); the safe set of Figure 2 and trajectories for several γ (Figure 3).")
    text = claims_text(TEXT, CLAIMS + HOCBF_CLAIMS)
    claims = CLAIMS + HOCBF_CLAIMS
    PARAMS = (
        Param("gamma", 5.0, "CBF gain: larger lets the state approach the boundary faster "
              "(unit 1/s for α = γh; with the cubic γh³ or γ·atan(h) it only scales α, and its "
              "unit follows h's)", "1/s", min=0.01, max=200.0, label="γ"),
        Param("p_min", -1.0, "lower position bound p_m", "m", min=-5.0, max=-0.05,
              label="p_m"),
        Param("p_max", 1.0, "upper position bound p_M", "m", min=0.05, max=5.0,
              label="p_M"),
        Param("v_min", -1.0, "lower velocity bound v_m", "m/s", min=-5.0, max=-0.05,
              label="v_m"),
        Param("v_max", 1.0, "upper velocity bound v_M", "m/s", min=0.05, max=5.0,
              label="v_M"),
        Param("u_min", -5.0, "largest deceleration u_m", "m/s²", min=-50.0, max=-0.1,
              label="u_m"),
        Param("u_max", 5.0, "largest acceleration u_M", "m/s²", min=0.1, max=50.0,
              label="u_M"),
        Param("u_des", -1.0, "constant desired input of the nominal controller", "m/s²",
              min=-50.0, max=50.0, label="u_des"),
        Param("p0", 0.0, "initial position", "m", min=-5.0, max=5.0, resets=True, label="p₀"),
        Param("v0", 0.0, "initial velocity", "m/s", min=-5.0, max=5.0, resets=True, label="v₀"),
        Param("alpha", "linear", "class-K function α(h)", kind="choice", choices=ALPHAS,
              label="α"),
        Param("condition", "continuous", "barrier condition: the article's ḣ ≥ −α(h) at each "
              "sample (continuous), or h(x_{k+1}) ≥ h(x_k) − dt·α(h) over the held step "
              "(discrete, ref. [10])", kind="choice", choices=CONDITIONS),
        Param("barrier", "braking", "position barriers: eq. (5)'s braking room (braking), or "
              "the position-only h = p_M − p as a high-order CBF, ψ₁ = ḣ + α₁h, ψ₂ = ψ̇₁ + α₂ψ₁ "
              "(hocbf, Xiao & Belta 2019)", kind="choice", choices=BARRIERS),
        Param("alpha1", 2.0, "HOCBF gain α₁ of ψ₁ = ḣ + α₁h", "1/s", min=0.05, max=100.0,
              label="α₁"),
        Param("alpha2", 5.0, "HOCBF gain α₂ of ψ₂ = ψ̇₁ + α₂ψ₁ (in place of γ for h1, h2)",
              "1/s", min=0.05, max=200.0, label="α₂"),
        Param("dt", 0.001, "control period; the plant is integrated exactly over it (u held "
              "constant: zero-order hold)", "s", min=1e-4, max=0.05, resets=True),
        Param("duration", 5.0, "simulated time", "s", min=0.01, max=120.0, resets=True),
    )
    plots = (
        Plot("state", ("p", "v"), "m, m/s"),
        Plot("input", ("u_des", "u"), "m/s²"),
        Plot("barriers", ("h1", "h2", "h3", "h4"), "m, m/s", symlog=0.01),
    )
    compare_values = (1.0, 5.0, 25.0)
    tolerance = Tolerance(
        "h_min", 1e-9, "m or m/s", "the plant is integrated exactly (zero-order hold), so "
        "anything below round-off is the condition's own leak, not integration noise",
        columns=("h1", "h2", "h3", "h4"))  # no overlap in mm: h2 and h4 are speeds

    _safe_set: tuple[tuple, np.ndarray] | None = None  # the bounds and their safe set

    def columns(self) -> tuple[str, ...]:
        return ("t", "p", "v", "u_des", "u", "h1", "h2", "h3", "h4", "gap_mm", "reason",
                "filter_us")

    def _setup(self) -> None:
        self.system = DoubleIntegrator()
        self.x = np.array([self.p["p0"], self.p["v0"]], dtype=float)
        self.bad_states: list[tuple[float, float]] = []

    def _configure(self) -> None:
        p = self.p
        hocbf = p["barrier"] == "hocbf"
        self.barriers = (
            UpperPositionHOCBF(p["p_max"], p["alpha1"]) if hocbf else
            UpperPositionBraking(p["p_max"], p["u_min"]),
            LowerPositionHOCBF(p["p_min"], p["alpha1"]) if hocbf else
            LowerPositionBraking(p["p_min"], p["u_max"]),
            AxisUpper(1, p["v_max"], name="h3"),
            AxisLower(1, p["v_min"], name="h4"),
        )
        self.condition = Condition.make(p["condition"], p["alpha"], p["gamma"], p["dt"])
        # the HOCBF's position rows take α₂ as their gain; the velocity rows keep γ
        position = Condition.make(p["condition"], p["alpha"], p["alpha2"], p["dt"])
        self.conditions = (*(2 * (position if hocbf else self.condition,)),
                           self.condition, self.condition)
        self.filter = SafetyFilter(1, 4, p["u_min"], p["u_max"])
        self._u_des = np.array([p["u_des"]])

    def rows(self) -> list[Row]:
        return [b.row(self.system, self.x, c) for b, c in zip(self.barriers, self.conditions,
                                                              strict=True)]

    def _step(self) -> None:
        rows = self.rows()
        res = self.filter.enforce(self._u_des, rows)
        self.live.rows, self.live.result = rows, res
        reason = 0
        if res.status in BAD:
            self.bad_states.append((self.x[0], self.x[1]))
            reason = infeasible_reason(np.array([[r.lg_h[0]] for r in rows]), res)
        u = float(res.u[0])
        hs = [r.h for r in rows]
        self.history.append((self.t, self.x[0], self.x[1], self._u_des[0], u, *hs,
                             1e3 * min(hs[0], hs[1]), reason, res.time_us), res.status)
        self.x = self.system.step(self.x, res.u, self.p["dt"])

    # -- geometry -------------------------------------------------------------------------------
    def safe_set_polygon(self, samples: int = 80) -> np.ndarray:
        """Boundary of Figure 2's safe set from the current bounds, counter-clockwise; empty
        when the bounds leave no state that can be saved. Kept while the bounds stay as
        they are: the scene asks for it every frame."""
        p = self.p
        key = (samples, *(float(p[k]) for k in ("p_min", "p_max", "v_min", "v_max", "u_min",
                                                 "u_max")))
        if self._safe_set is None or self._safe_set[0] != key:
            self._safe_set = (key, self._safe_set_polygon(samples))
        return self._safe_set[1].copy()

    def _safe_set_polygon(self, samples: int) -> np.ndarray:
        p = self.p
        v = np.linspace(p["v_min"], p["v_max"], samples)
        hi = p["p_max"] + np.where(v > 0, v**2 / (2 * p["u_min"]), 0.0)
        lo = p["p_min"] + np.where(v <= 0, v**2 / (2 * p["u_max"]), 0.0)
        ok = lo <= hi
        if ok.sum() < 2:
            return np.zeros((0, 2))
        v, hi, lo = v[ok], hi[ok], lo[ok]
        return np.vstack([np.column_stack([hi, v]), np.column_stack([lo[::-1], v[::-1]])])

    def braking_points(self) -> tuple[float, float]:
        """p_D and p_d of the article: where full braking from v_M (v_m) just reaches the wall."""
        p = self.p
        return (p["p_max"] + p["v_max"] ** 2 / (2 * p["u_min"]),
                p["p_min"] + p["v_min"] ** 2 / (2 * p["u_max"]))

    def trail(self) -> np.ndarray:
        return self.history.points("p", "v")

    def scene(self, comparison: list[Comparison] | None = None) -> Scene:
        p = self.p
        box = np.array([[p["p_min"], p["v_min"]], [p["p_max"], p["v_min"]],
                        [p["p_max"], p["v_max"]], [p["p_min"], p["v_max"]],
                        [p["p_min"], p["v_min"]]])
        p_D, p_d = self.braking_points()
        hocbf = p["barrier"] == "hocbf"
        bounds = (p["p_min"], p["p_max"], p["v_min"], p["v_max"])
        safe = safe_polygon(*bounds, p["alpha1"]) if hocbf else self.safe_set_polygon()
        lost = (infeasible_polygons(*bounds, p["u_min"], p["u_max"], p["alpha1"], p["alpha2"])
                if hocbf else [])
        lost += [np.zeros((0, 2))] * (2 - len(lost))
        els = [
            Region("safe_set", GREEN, opacity=0.35, polygon=safe, z=-0.002),
            *(Region(f"hocbf_infeasible_{i}", RED, opacity=0.3, polygon=poly, z=-0.001,
                     label=("HOCBF row infeasible (continuous)"  # once, and only if drawn
                            if len(poly) and not any(len(q) for q in lost[:i]) else ""))
              for i, poly in enumerate(lost)),
            Polyline("bounds", BLACK, points=lift(box), width=1.5, dashed=True),
            Label("p_D", BLACK, position=np.array([p_D, p["v_max"] + 0.08, 0]), text="p_D"),
            Label("p_d", BLACK, position=np.array([p_d, p["v_min"] - 0.08, 0]), text="p_d"),
            Polyline("trail", BLUE, points=self.trail(), width=3.0),
            Point("state", BLUE, position=np.array([self.x[0], self.x[1], 0.0]), size=0.05),
            Point("start", (250, 250, 250), position=np.array([p["p0"], p["v0"], 0.0]),
                  size=0.06, drag=("p0", "v0"), label="start (drag)"),
            Points("infeasible", RED, points=lift(np.array(self.bad_states).reshape(-1, 2)),
                   size=0.03, label="infeasible step" if self.bad_states else ""),
        ]
        els += comparison_trails(comparison, live=self.live_compare())
        els.append(Label("axes", ORANGE, position=np.array([p["p_max"] + 0.15, 0, 0]),
                         text="p →"))
        span = max(p["p_max"] - p["p_min"], p["v_max"] - p["v_min"])
        center = (0.5 * (p["p_min"] + p["p_max"]), 0.5 * (p["v_min"] + p["v_max"]), 0.0)
        return Scene(els, view="2d", center=center, extent=1.3 * span,
                     axis_labels=("p [m]", "v [m/s]"))

    def metrics(self) -> dict[str, float]:
        out = super().metrics()
        h = self.history
        if len(h):
            hs = np.column_stack([h[c] for c in ("h1", "h2", "h3", "h4")])
            out["h_min"] = float(hs.min())
            out["p_min_reached"] = float(h["p"].min())
            out["margin_to_p_min"] = float(h["p"].min() - self.p["p_min"])
            out["margin_to_p_max"] = float(self.p["p_max"] - h["p"].max())
            out["gap_min_mm"] = float(h["gap_mm"].min())
            # Chattering: how much the held input still jumps over the last second.
            out["u_variation_per_s"] = variation_per_s(h["t"], h["u"])
            out["p_D"], out["p_d"] = self.braking_points()
        return self.judged(out)
