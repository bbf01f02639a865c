"""Lesson 4: full PUMA 560 dynamics; the kinematic CBF breaks, the energy CBF holds (eqs. 13-14,
Figures 8-9), under the continuous condition or the discrete one (a second-order cone).

The simulated robot runs D(q)q̈ + C(q,q̇)q̇ + G(q) = τ (rotor inertia included) with the
embedded velocity loop τ = -K_vel (q̇ - q̇_d) [+ G(q) with gravity compensation], and is
integrated with semi-implicit Euler (v first, then q with the new v). The solid robot and its
two ghosts are one stacked Pinocchio model (``robots/puma_team.py``): one pass per step gives
every arm's kinematics, inertia and nonlinear effects. The barriers are objects
(``core/barriers.py``: the clearance of eq. 9; ``core/energy_barrier.py``: eq. 14 as a row or a
cone); the filter assembles and solves.
"""

from __future__ import annotations

import math

import numpy as np

from .claims import text as claims_text
from .claims.arms import ENERGY_CBF as CLAIMS
from .core.barriers import SquaredDistance
from .core.chatter import variation_per_s
from .core.conditions import CONDITIONS, CONTINUOUS, Condition
from .core.energy_barrier import ArmState, EnergyBarrier
from .core.lesson import Comparison, Plot
from .core.params import Param, ParamError
from .core.safety_filter import FilterResult, SafetyFilter
from .core.scene import BLUE, GREEN, RED, Polyline, Robot, Scene, Sphere, comparison_trails
from .core.verdict import Tolerance
from .puma_wrist import WRIST_SCENE
from .robots import catalog
from .robots.choice import (
    JOINT_SIZES,
    RobotLesson,
    box,
    check_joints,
    joint_count,
    make_arm,
    make_team,
    render,
    robot_param,
)

MODES = ("none", "kinematic", "energy")
MODE_COLORS = {"none": (150, 150, 150), "kinematic": RED, "energy": GREEN}
# A sampled loop at 1 ms leaves the discrete energy condition a few 10⁻⁶ m² below zero at worst
# (D and h are linearised over one step); a wrist sphere entering the obstacle by more than
# this counts as a collision.
GAP_TOL_MM = 0.02

TEXT = r"""
Lesson 3 assumed that the robot follows the filtered joint velocity exactly. A real arm does
not: its embedded controller turns a velocity command $\dot q_d$ into torque, here
$\tau = -K_{vel}(\dot q - \dot q_d)$, and the links answer through their inertia (eq. 13):

$$D(q)\ddot q + C(q, \dot q)\dot q + G(q) = \tau$$

The kinematic filter still solves QP (12) for $\dot q_d$, but the arm lags behind the command.
With a small $\gamma$ the filter brakes early and the lag does no harm; with a large $\gamma$
it brakes late, the arm coasts on, and the wrist sphere enters the obstacle (Figure 8).
{{claim:ec-fig8}}

The energy-based barrier of eq. (14) puts the kinetic energy into the safe set:

$$h_D(q, \dot q) = -\tfrac{1}{2}\dot q^\top D(q) \dot q + \gamma_e h(q)$$

Because the kinetic energy is never negative, $h_D \ge 0$ implies $h \ge 0$. Its derivative
contains the torque, hence the command, so the condition can be imposed on $\dot q_d$ directly:

$$\gamma_e J_h \dot q + \dot q^\top K_{vel} \dot q - \dot q^\top K_{vel} \dot q_d + G^\top \dot q
\quad \ge \quad -\gamma\, h_D$$

That is the article's constraint, derived for the torque law above. With gravity compensation
($\tau = G - K_{vel}(\dot q - \dot q_d)$) the $G^\top \dot q$ term drops out; this lesson uses
the form that matches the controller you select.

**What the continuous guarantee promises, and where sampling breaks it.** For the continuous
system the condition keeps $h_D \ge 0$, so the wrist stays clear for every $\gamma$ (Figure 9).
{{claim:ec-fig9}}
Here the filter runs every 1 ms and holds its command for the whole step, as every digital
controller does, and the row is exact only at the instant it was evaluated. How much the step
loses depends on how fast $h_D$ changes within it: it grows with $\gamma\,\mathrm{d}t$ and as
$\gamma_e$ shrinks (the kinetic term is then a larger share of $h_D$, and braking near the
obstacle is abrupt). With the article's $\gamma_e = 1500$: {{claim:ec-dips}} A dip of a
hundredth of a millimetre is of the order of the lesson's stated tolerance (0.02 mm), so its
verdict says little either way; the larger ones are collisions. A smaller $\mathrm{d}t$ shrinks
every dip: it is the sampling, not the physics.

**Why the arm stalls, and why its command chatters.** {{claim:ec-stall}} At the obstacle the
energy barrier is close to zero, so each row allows the arm almost no kinetic energy toward it:
the filter commands a hard stop, the velocity loop brakes within the step, the next sample finds
the arm nearly still and admits the nominal motion again, and so on, one step at a time. That is
how a sampled filter holds a state on a boundary; the velocity plot shows it as a band. The
discrete condition asks the next step's $h_D$ itself, so the command it picks already accounts
for what the held step will do, and it stays steady.

**The discrete condition** asks the next step itself to stay safe:
$h_D(x_{k+1}) \ge (1 - \lambda)\,h_D(x_k)$ with $\lambda = \min(\gamma\,\mathrm{d}t, 1)$. The next
velocity is exactly affine in the command, $\dot q' = w + B\dot q_d$ with
$B = \mathrm{d}t\, D^{-1}K_{vel}$ and $w$ the velocity the step reaches with $\dot q_d = 0$. With
$D$ and $h$ linearised over the step, $q' = q + \mathrm{d}t\,\dot q'$ and $D = LL^\top$:

$$\tfrac{1}{2}\left\| L^\top (w + B \dot q_d) \right\|^2 \quad \le \quad
\gamma_e \big(h + \mathrm{d}t\, J_h (w + B\dot q_d)\big) - (1 - \lambda)\,h_D$$

A convex quadratic below an affine function: with $y = L^\top \dot q'$ and $s$ the right-hand
side, $\tfrac12\left\| y \right\|^2 \le s$ is the same as
$\left\| (y,\, s - \tfrac12) \right\| \le s + \tfrac12$, a second-order cone. The filter solves
it with clarabel's cone beside the input box. It costs a model of the next step (the inertia,
the nonlinear torques and the factor of $D$) and a cone instead of a half-plane.
{{claim:ec-discrete}}

**Try it.** The solid robot, in the arm's own colours, runs the selected mode; the translucent
ghosts run the other two on the same scene, tinted by mode (grey: no filter, red: kinematic,
green: energy). With the default mode (energy) the solid arm is the energy filter and the ghosts
are the unfiltered and the kinematic arms: raise $\gamma$ until the red ghost hits the obstacle
while the solid arm stays clear (with `mode = kinematic` the green ghost is the energy filter),
or let the sweep find where each filter breaks; then switch the condition to *discrete*. The
chart "h for several γ" runs the solid robot's mode:
set the mode to *kinematic* to see Figure 8, *energy* for Figure 9. The equation panel
evaluates each term of the energy condition live.

**Another arm.** With the `robot` parameter the lesson simulates that arm with its own link
inertias (and rotor inertia where its model has some). The models of example-robot-data have
none, so their light wrists couple strongly to the heavier links, the velocity loop gets
modes far faster than its gains suggest, and the held step costs the continuous condition
more; those arms start under the discrete condition.
"""


class EnergyCBF(RobotLesson):
    id = "energy-cbf"
    title = "4 · Energy CBF: when the kinematic filter breaks"
    summary = ("Full Lagrangian PUMA 560 dynamics with a velocity-tracking controller: the "
               "kinematic CBF fails for large γ, the energy-based CBF of eq. (14) holds; under "
               "the discrete condition (a second-order cone) for every γ (Figures 8-9).")
    text = claims_text(TEXT, CLAIMS)
    claims = CLAIMS
    robot_presets = ("q0", "qdot_des", "obstacle", "k_vel", "condition")
    PARAMS = (
        robot_param(catalog.PUMA),
        Param("mode", "energy", "filter of the solid robot", kind="choice", choices=MODES),
        Param("condition", CONTINUOUS, "barrier condition of both filters: the article's "
              "ḣ ≥ −γh (continuous), or h(x_{k+1}) ≥ (1 − min(γ·dt, 1))·h(x_k) over the held "
              "step (discrete; the energy barrier's is a second-order cone)", kind="choice",
              choices=CONDITIONS),
        Param("gamma", 20.0, "CBF gain γ (both filters)", "1/s", min=0.01, max=2000.0,
              label="γ"),
        Param("gamma_e", 1500.0, "energy barrier scale γ_e", "J/m²", min=1.0, max=1e5,
              label="γ_e"),
        Param("k_vel", (20.0, 40.0, 15.0, 4.0, 4.0, 4.0), "velocity-loop gains K_vel",
              "N·m·s/rad", kind="vector", size=6, sizes=JOINT_SIZES, min=0.001, max=2000.0,
              label="K_vel"),
        Param("gravity_compensation", True, "embedded controller adds G(q)", kind="bool",
              label="gravity comp."),
        *WRIST_SCENE,
        Param("qdot_des", (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), "nominal joint velocity", "rad/s",
              kind="vector", size=6, sizes=JOINT_SIZES, min=-3.0, max=3.0, label="q̇_des"),
        Param("qdot_max", 1.0, "bound on the kinematic filter's command", "rad/s", min=0.05,
              max=5.0, label="q̇_max"),
        Param("cmd_max", 100.0, "bound on the energy filter's command; with K_vel it caps the "
              "torque the filter may ask for", "rad/s", min=1.0, max=1000.0),
        Param("ghosts", True, "also simulate the other two modes as ghosts", kind="bool",
              resets=True),
        Param("dt", 0.001, "control period and integration step (semi-implicit Euler)", "s",
              min=1e-4, max=0.005, resets=True),
        Param("duration", 3.0, "simulated time", "s", min=0.01, max=30.0, resets=True),
    )
    plots = (
        Plot("h(q) per mode (Figs. 8-9)", ("h_none", "h_kinematic", "h_energy"), "m²",
             colors=tuple(MODE_COLORS[m] for m in MODES), symlog=1e-3),
        Plot("surface gap per mode", ("gap_mm_none", "gap_mm_kinematic", "gap_mm_energy"), "mm",
             colors=tuple(MODE_COLORS[m] for m in MODES), symlog=1.0),
        Plot("energy barrier h_D", ("h_D",), "J", symlog=0.1),
        Plot("kinetic energy", ("kinetic",), "J"),
        Plot("velocity tracking error", ("track_err",), "rad/s"),
        # Log axis: a loaded machine's 4-15 ms spikes would flatten the 20-50 µs steps.
        Plot("QP time", ("filter_us", "filter_us_median"), "µs", log_y=True),
    )
    compare_values = (2.0, 20.0, 200.0)
    compare_signal = "h"  # Figure 8: h(q) over time for several γ
    sweep_values = (1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0)
    sweep_metric = "gap_min_mm"
    sweep_variants = {"kinematic CBF": {"mode": "kinematic", "ghosts": False},
                      "energy CBF": {"mode": "energy", "ghosts": False,
                                     "condition": "continuous"},
                      "energy CBF, discrete": {"mode": "energy", "ghosts": False,
                                               "condition": "discrete"}}
    tolerance = Tolerance(
        "gap_min_mm", GAP_TOL_MM, "mm", "the filter runs every 1 ms and linearises the arm over "
        "that step; an overlap beyond this is a collision", gap_mm=GAP_TOL_MM,
        columns=("gap_mm",))

    def columns(self) -> tuple[str, ...]:
        joints = range(1, joint_count(self.p["robot"]) + 1)
        return ("t", *(f"q{i}" for i in joints), *(f"qdot{i}" for i in joints),
                *(f"qdot_cmd{i}" for i in joints), "h", "h_D", "kinetic", "gap", "gap_mm",
                "track_err", "h_none", "h_kinematic", "h_energy", "gap_mm_none",
                "gap_mm_kinematic", "gap_mm_energy", "px", "py", "pz", "filter_us",
                "filter_us_median")

    # -- setup -----------------------------------------------------------------------------
    def _setup(self) -> None:
        self.modes = MODES if self.p["ghosts"] else (self.p["mode"],)
        self._columns = [MODES.index(m) for m in self.modes]  # each arm's History columns
        p = self.p
        self.puma = p["robot"] == catalog.PUMA
        self.nv = nv = joint_count(p["robot"])
        check_joints(p, ("q0", "qdot_des", "k_vel"), nv)
        self.robot = make_arm(p["robot"], with_armature=True)  # stability checks; shared model
        self.team = make_team(p["robot"], len(self.modes))
        q0 = np.array(self.p["q0"], dtype=float)
        self.Q = np.tile(q0, (len(self.modes), 1))
        self.V = np.zeros_like(self.Q)
        self.U = np.zeros_like(self.Q)  # each arm's last command
        self.filters = {m: SafetyFilter(nv, 1 if m == "kinematic" else 0, -1.0, 1.0)
                        for m in self.modes if m != "none"}
        self.team.update(self.Q, self.V)
        self.P = self.team.wrists()
        self.h = np.zeros(len(self.modes))
        self._hs = self.h.tolist()
        self.results: dict[str, FilterResult | None] = dict.fromkeys(self.modes)
        self._times: list[float] = []
        self._median = 0.0
        self.h_D = self.kinetic = 0.0
        self._arm: ArmState | None = None  # the solid arm's state, for its live terms

    def _configure(self) -> None:
        p = self.p
        if p["mode"] not in self.modes:  # switching mode with ghosts off: start that arm
            self._setup()
        check_joints(p, ("qdot_des", "k_vel"), self.nv)  # live edits of another length
        self.K = np.array(p["k_vel"], dtype=float)
        self._check_stable()
        self.p_obs = np.array(p["obstacle"], dtype=float)
        self.r_sum = p["obstacle_radius"] + p["wrist_radius"]
        self.qdot_des = np.array(p["qdot_des"], dtype=float)
        self.clearance = SquaredDistance(self.p_obs, self.r_sum)
        self.energy = EnergyBarrier(self.clearance, p["gamma_e"], self.K,
                                    p["gravity_compensation"], p["dt"])
        self.condition = Condition.make(p["condition"], "linear", p["gamma"], p["dt"])
        # The energy filter's rows: a row (continuous) or none beside its cone (discrete).
        rows = 0 if self.condition.discrete else 1
        if "energy" in self.filters and self.filters["energy"].k != rows:
            self.filters["energy"] = SafetyFilter(self.nv, rows, -1.0, 1.0)
        for mode, filt in self.filters.items():
            if mode == "energy":  # braking needs authority: the command is bounded only
                filt.set_box(-p["cmd_max"], p["cmd_max"])
            else:  # the PUMA's box is the article's; another arm's also its own limits
                filt.set_box(*((-p["qdot_max"], p["qdot_max"]) if self.puma
                               else box(self.robot, p["qdot_max"])))

    def _check_stable(self) -> None:
        """Semi-implicit Euler on the velocity loop v' = -K v / D_ii diverges once
        K·dt / D_ii exceeds 2; refuse gains past 1 (with margin for coupling) up front instead
        of letting the arm blow up to NaN."""
        q0 = np.array(self.p["q0"], dtype=float)
        ratio = self.K * self.p["dt"] / np.diag(self.robot.mass_matrix(q0))
        if np.any(ratio > 1.0):
            j = int(np.argmax(ratio))
            limit = np.diag(self.robot.mass_matrix(q0))[j] / self.p["dt"]
            raise ParamError("k_vel", f"gain {self.K[j]:g} on joint {j + 1} is unstable with "
                             f"dt = {self.p['dt']:g} s: keep it below {limit:.0f} N·m·s/rad "
                             "(or reduce dt)")

    # -- the filters ------------------------------------------------------------------------
    def arm_state(self, i: int, factor: bool) -> ArmState:
        """Arm i as the last pass left it; ``factor`` adds D⁻¹ and D's factor (discrete), and
        then the kinetic energy comes from the factor (½‖diag(d)^½ Uᵀq̇‖²) instead of D."""
        v = self.V[i]
        if not factor:
            return ArmState(self.Q[i], v, self.P[i], self.J[i], self.team.mass_block(i),
                            self.nle[i], self.G[i], h=self._hs[i], J_h=self.J_h[i])
        U, d = self.team.factor_parts()
        D_inv = self.D_inv
        if len(self.modes) > 1:  # else the whole model is this arm: no slicing
            b = slice(self.nv * i, self.nv * i + self.nv)
            D_inv, U, d = D_inv[b, b], U[b, b], d[b]
        y = v @ U
        y *= y
        return ArmState(self.Q[i], v, self.P[i], self.J[i], None, self.nle[i], self.G[i],
                        D_inv, U, d, h=self._hs[i], J_h=self.J_h[i], kinetic=0.5 * float(y @ d))

    def command(self, i: int, mode: str, report: bool) -> np.ndarray:
        """The velocity command this arm's filter sends to its embedded controller.
        ``report``: also evaluate h_D, the kinetic energy and the terms (the solid robot)."""
        if mode == "none":
            self.results[mode] = None
            if report:
                self._report(self.arm_state(i, False))
            return self.qdot_des
        filt = self.filters[mode]
        if mode == "kinematic":
            # The row J_h u >= -α(h) (``clearance.row_at``) straight into the filter: its A
            # is this arm's J_h, b one number; the Row object only for the equation panel.
            h, cond = self._hs[i], self.condition
            res = filt.solve(self.qdot_des, self.J_h[i:i + 1], np.array([-cond.allowance(h)]))
            if report:
                self._report(self.arm_state(i, False))
                J_h = self.J_h[i]
                self.live.defer_rows(lambda: [self.clearance.row_at(h, J_h, cond)])
        else:
            arm = self.arm_state(i, self.condition.discrete)
            if self.condition.discrete:
                cone = self.energy.cone(arm, self.condition)
                res = filt.enforce(self.qdot_des, [], cone=cone)
                if report:  # the cone's tangent row, built when the equation panel reads it
                    self.live.defer_rows(self._tangent(cone, self.energy.values(arm)[0], res.u))
            else:  # the row straight into the filter (what ``enforce`` would stack)
                row = self.energy.row(arm, self.condition)
                res = filt.solve(self.qdot_des, row.lg_h[None], np.array([row.b]))
                if report:
                    self.live.rows = [row]
            if report:
                self._report(arm)
        self.results[mode] = res
        return res.u

    def _tangent(self, cone, h_D: float, u: np.ndarray):
        """The discrete energy condition's row for the equation panel, built on demand."""
        energy, cond = self.energy, self.condition
        return lambda: [energy.cone_row(cone, h_D, u, cond)]

    def _report(self, arm: ArmState) -> None:
        """h_D and the kinetic energy now (the history records them); the terms only when the
        equation panel reads them (``_extra``), except Gᵀq̇, read now: G is a view into the
        pass's data, which the next pass overwrites."""
        self.h_D, self.kinetic = self.energy.values(arm)[:2]
        if not self.energy.gravity_compensation:
            self.energy.terms(arm)
        self._arm = arm

    # -- stepping ------------------------------------------------------------------------------
    def _pass(self) -> None:
        """One Pinocchio pass for every arm: wrists, Jacobians, inertia, nonlinear effects,
        gravity, D's factor (for the dynamics, the kinetic energies and the discrete cone),
        and every arm's clearance h and its gradient J_h at once."""
        team = self.team
        team.update(self.Q, self.V)
        team.factor()
        self.P = team.wrists()
        self.J = team.jacobians()
        self.nle = team.nonlinear()
        self.G = team.gravity()
        self.D_inv = (team.inverse_mass()
                      if self.condition.discrete and "energy" in self.modes else None)
        self.h, self.J_h = self.clearance.through_many(self.P, self.J)
        self._hs = self.h.tolist()

    def _step(self) -> None:
        self._pass()
        mode = self.p["mode"]
        main = self.modes.index(mode)
        U = [self.command(i, m, i == main) for i, m in enumerate(self.modes)]
        res = self.results[mode]
        cost = res.time_us if res is not None else 0.0
        if res is not None:
            self._times.append(cost)
            self.live.result = res
        if self.k % 100 == 0 and self._times:  # a running median is not worth a sort per step
            self._median = float(np.median(self._times[-1000:]))
        u, v = U[main].tolist(), self.V[main].tolist()
        hs = self._hs
        self.live.defer_extra(self._extra(hs[main], u, v))
        r, r2 = self.r_sum, self.r_sum**2
        gaps = [1e3 * (math.sqrt(max(h + r2, 0.0)) - r) for h in hs]
        by_mode_h, by_mode_gap = [math.nan] * 3, [math.nan] * 3
        for col, h, gap in zip(self._columns, hs, gaps, strict=True):
            by_mode_h[col], by_mode_gap[col] = h, gap
        row = [self.t, *self.Q[main].tolist(), *v, *u, hs[main], self.h_D, self.kinetic,
               1e-3 * gaps[main], gaps[main], math.dist(v, u), *by_mode_h, *by_mode_gap,
               *self.P[main].tolist(), cost, self._median]
        self.history.append(row, res.status if res is not None else "off")
        self.U = np.array(U)
        self._advance()

    def _extra(self, h: float, u: list[float], v: list[float]):
        """Each term of the energy condition (the QP after eq. 14) at this step, evaluated only
        when a face reads it."""
        h_D, kinetic, arm, K, gamma = self.h_D, self.kinetic, self._arm, self.K, self.p["gamma"]
        energy = self.energy

        def terms() -> dict[str, float]:
            uk = K * np.array(u)
            return {"h": h, "h_D": h_D, "kinetic energy": kinetic,
                    **(energy.terms(arm) if arm is not None else {}),
                    "−q̇ᵀK q̇_d": -float(np.array(v) @ uk), "−γ h_D": -gamma * h_D}
        return terms

    def _advance(self) -> None:
        """Semi-implicit Euler on the full dynamics of every arm, from the pass's terms."""
        tau = self.U - self.V
        tau *= self.K
        if self.p["gravity_compensation"]:
            tau += self.G
        dt = self.p["dt"]
        # in place on the fresh arrays (the last V and Q stay as they were: views may remain)
        V = self.team.accelerations(tau, factored=True, overwrite=True)
        V *= dt
        V += self.V
        Q = V * dt
        Q += self.Q
        self.V, self.Q = V, Q

    # -- drawing -------------------------------------------------------------------------------
    def trail(self) -> np.ndarray:
        h = self.history
        return np.column_stack([h["px"], h["py"], h["pz"]])

    def scene(self, comparison: list[Comparison] | None = None) -> Scene:
        p = self.p
        els: list = [Sphere("obstacle", RED, opacity=0.85, center=self.p_obs.copy(),
                            radius=p["obstacle_radius"], drag="obstacle",
                            drag_axes=(True, True, True), label="obstacle (drag)"),
                     Polyline("wrist_path", BLUE, points=self.trail(), width=3.0)]
        reach = p["obstacle_radius"] + p["wrist_radius"]
        urdf, root = render(p["robot"])
        for i, m in enumerate(self.modes):
            solid = m == p["mode"]
            # Red only where the lesson's verdict says collision (its Tolerance), not h < 0.
            gap_mm = 1e3 * (float(np.linalg.norm(self.P[i] - self.p_obs)) - reach)
            els.append(Robot(f"robot_{m}", MODE_COLORS[m], opacity=1.0 if solid else 0.35,
                             urdf=urdf, q=self.Q[i].copy(), label=m, package_root=root))
            els.append(Sphere(f"wrist_{m}", MODE_COLORS[m] if not solid else GREEN,
                              opacity=0.45 if solid else 0.25, center=self.P[i].copy(),
                              radius=max(p["wrist_radius"], 0.005),
                              alarm=self.tolerance.violated(gap_mm)))
        els += comparison_trails(comparison, live=self.live_compare())
        return Scene(els, view="3d", center=(0.2, 0.3, 0.35), extent=1.6)

    def metrics(self) -> dict[str, float]:
        out = {**super().metrics(), **self.minima(h_min="h", h_D_min="h_D", gap_min="gap",
                                                  gap_min_mm="gap_mm")}
        h = self.history
        if len(h):
            for m in MODES:
                col = h[f"h_{m}"]
                if np.all(np.isfinite(col)):
                    out[f"h_min_{m}"] = float(col.min())
                    out[f"gap_min_mm_{m}"] = float(h[f"gap_mm_{m}"].min())
            # Chattering of the solid robot's command over the last second (every joint).
            cmd = np.column_stack([h[f"qdot_cmd{i}"] for i in range(1, self.nv + 1)])
            out["cmd_variation_per_s"] = variation_per_s(h["t"], cmd)
            out["q1_final"] = float(h["q1"][-1])
        return self.judged(out)
