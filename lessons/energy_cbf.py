"""Lesson 4: full PUMA 560 dynamics; the kinematic CBF breaks, the energy CBF holds (eqs. 13-14,
Figures 8-9).

The simulated robot runs D(q)q̈ + C(q,q̇)q̇ + G(q) = τ (Pinocchio's ABA, rotor inertia included)
with the embedded velocity loop τ = -K_vel (q̇ - q̇_d) [+ G(q) with gravity compensation], and is
integrated with semi-implicit Euler (v first, then q with the new v).

Energy barrier: h_D = -½ q̇ᵀD q̇ + γ_e h(q). Power balance gives d/dt(½q̇ᵀDq̇) = q̇ᵀ(τ - G), so
    ḣ_D = γ_e J_h q̇ + q̇ᵀK q̇ - q̇ᵀK q̇_d + G(q)ᵀq̇   without gravity compensation (the article's),
    ḣ_D = γ_e J_h q̇ + q̇ᵀK q̇ - q̇ᵀK q̇_d             with it (G cancels).
It is linear in the command q̇_d: one QP row a·q̇_d >= b with a = -K q̇.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .core.barriers import Row, class_k
from .core.lesson import Comparison, Lesson, Plot
from .core.params import Param, ParamError
from .core.safety_filter import SafetyFilter
from .core.scene import BLUE, GREEN, RED, Polyline, Robot, Scene, Sphere, comparison_trails
from .puma_wrist import WRIST_SCENE
from .robots.puma560 import URDF_PATH, Puma560

MODES = ("none", "kinematic", "energy")
MODE_COLORS = {"none": (150, 150, 150), "kinematic": RED, "energy": GREEN}

TEXT = r"""
Lesson 3 assumed that the robot follows the filtered joint velocity exactly. A real arm does
not: its embedded controller turns a velocity command $\dot q_d$ into torque, here
$\tau = -K_{vel}(\dot q - \dot q_d)$, and the links answer through their inertia (eq. 13):

$$D(q)\ddot q + C(q, \dot q)\dot q + G(q) = \tau$$

The kinematic filter still solves QP (12) for $\dot q_d$, but the arm lags behind the command.
With a small $\gamma$ the filter brakes early and the lag does no harm; with a large $\gamma$
it brakes late, the arm coasts on, and the wrist sphere enters the obstacle (Figure 8).

The energy-based barrier of eq. (14) puts the kinetic energy into the safe set:

$$h_D(q, \dot q) = -\tfrac{1}{2}\dot q^\top D(q) \dot q + \gamma_e h(q)$$

Because the kinetic energy is never negative, $h_D \ge 0$ implies $h \ge 0$. Its derivative
contains the torque, hence the command, so the condition can be imposed on $\dot q_d$ directly:

$$\gamma_e J_h \dot q + \dot q^\top K_{vel} \dot q - \dot q^\top K_{vel} \dot q_d + G^\top \dot q
\quad \ge \quad -\gamma\, h_D$$

That is the article's constraint, derived for the torque law above. With gravity compensation
($\tau = G - K_{vel}(\dot q - \dot q_d)$) the $G^\top \dot q$ term drops out; this lesson uses
the form that matches the controller you select. With it the true dynamic system stays safe for
every $\gamma$ (Figure 9); what remains at very large $\gamma$ is a sub-millimetre dip from the
1 ms integration step, which shrinks as you reduce dt.

**Try it.** The solid robot runs the selected mode; the translucent ghosts run the other two on
the same scene (grey: no filter, red: kinematic, green: energy). Raise $\gamma$ until the red
ghost hits the obstacle while the green one stays clear, or let the sweep find where the
kinematic filter breaks. The equation panel evaluates each term of the energy condition live.
"""


@dataclass
class ArmSim:
    """One simulated arm running one filter mode: its state, filter and last step's numbers."""

    mode: str
    q: np.ndarray
    v: np.ndarray
    filter: SafetyFilter
    p_wrist: np.ndarray
    h: float = 0.0
    h_D: float = 0.0
    kinetic: float = 0.0
    u_cmd: np.ndarray | None = None
    row: Row | None = None
    result: object = None
    terms: dict[str, float] = field(default_factory=dict)


class EnergyCBF(Lesson):
    id = "energy-cbf"
    title = "4 · Energy CBF: when the kinematic filter breaks"
    summary = ("Full Lagrangian PUMA 560 dynamics with a velocity-tracking controller: the "
               "kinematic CBF fails for large γ, the energy-based CBF of eq. (14) holds for "
               "every γ (Figures 8-9).")
    text = TEXT
    PARAMS = (
        Param("mode", "energy", "filter of the solid robot", kind="choice", choices=MODES),
        Param("gamma", 20.0, "CBF gain γ (both filters)", "1/s", min=0.01, max=2000.0,
              label="γ"),
        Param("gamma_e", 1500.0, "energy barrier scale γ_e", "J/m²", min=1.0, max=1e5,
              label="γ_e"),
        Param("k_vel", (20.0, 40.0, 15.0, 4.0, 4.0, 4.0), "velocity-loop gains K_vel",
              "N·m·s/rad", kind="vector", size=6, min=0.5, max=2000.0, label="K_vel"),
        Param("gravity_compensation", True, "embedded controller adds G(q)", kind="bool",
              label="gravity comp."),
        *WRIST_SCENE,
        Param("qdot_des", (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), "nominal joint velocity", "rad/s",
              kind="vector", size=6, min=-3.0, max=3.0, label="q̇_des"),
        Param("qdot_max", 1.0, "bound on the kinematic filter's command", "rad/s", min=0.05,
              max=5.0, label="q̇_max"),
        Param("cmd_max", 100.0, "bound on the energy filter's command; with K_vel it caps the "
              "torque the filter may ask for", "rad/s", min=1.0, max=1000.0),
        Param("ghosts", True, "also simulate the other two modes as ghosts", kind="bool",
              resets=True),
        Param("dt", 0.001, "integration step (semi-implicit Euler)", "s", min=1e-4,
              max=0.005, resets=True),
        Param("duration", 3.0, "simulated time", "s", min=0.01, max=30.0, resets=True),
    )
    plots = (
        Plot("h(q) per mode (Figs. 8-9)", ("h_none", "h_kinematic", "h_energy"), "m²",
             colors=tuple(MODE_COLORS[m] for m in MODES), symlog=1e-3),
        Plot("energy barrier h_D", ("h_D",), "J", symlog=0.1),
        Plot("kinetic energy", ("kinetic",), "J"),
        Plot("velocity tracking error", ("track_err",), "rad/s"),
        Plot("QP time", ("filter_us", "filter_us_median"), "µs"),
    )
    compare_values = (2.0, 20.0, 200.0)
    compare_signal = "h"  # Figure 8: h(q) over time for several γ
    sweep_values = (1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0)
    sweep_variants = {"kinematic CBF": {"mode": "kinematic", "ghosts": False},
                      "energy CBF": {"mode": "energy", "ghosts": False}}

    def columns(self) -> tuple[str, ...]:
        return ("t", *(f"q{i}" for i in range(1, 7)), *(f"qdot{i}" for i in range(1, 7)),
                *(f"qdot_cmd{i}" for i in range(1, 7)), "h", "h_D", "kinetic", "gap",
                "track_err", "h_none", "h_kinematic", "h_energy", "px", "py", "pz",
                "filter_us", "filter_us_median")

    # -- setup -----------------------------------------------------------------------------
    def _setup(self) -> None:
        self.robot = Puma560(with_armature=True)  # the model is parsed once per process
        modes = MODES if self.p["ghosts"] else (self.p["mode"],)
        q0 = np.array(self.p["q0"], dtype=float)
        self.sims = {m: ArmSim(m, q0.copy(), np.zeros(6), SafetyFilter(6, 1, -1.0, 1.0),
                               self.robot.wrist_position(q0)) for m in modes}
        self._times: list[float] = []
        self._median = 0.0

    def _configure(self) -> None:
        p = self.p
        if p["mode"] not in self.sims:  # switching mode with ghosts off: start that arm
            self._setup()
        self.alpha = class_k("linear", p["gamma"])
        self.K = np.array(p["k_vel"], dtype=float)
        self._check_stable()
        self.p_obs = np.array(p["obstacle"], dtype=float)
        self.r_sum = p["obstacle_radius"] + p["wrist_radius"]
        self.qdot_des = np.array(p["qdot_des"], dtype=float)
        for sim in self.sims.values():
            bound = p["cmd_max"] if sim.mode == "energy" else p["qdot_max"]
            sim.filter.set_box(-bound, bound)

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

    # -- the two filters ---------------------------------------------------------------------
    def barrier(self, p_wrist: np.ndarray, J: np.ndarray) -> tuple[float, np.ndarray]:
        """h(q) of eq. (9) and J_h of eq. (11)."""
        d = p_wrist - self.p_obs
        return float(d @ d) - self.r_sum**2, 2.0 * d @ J

    def energy_row(self, q: np.ndarray, v: np.ndarray, h: float, J_h: np.ndarray,
                   D: np.ndarray) -> tuple[Row, float, float, dict[str, float]]:
        """The energy condition as a row in q̇_d, for the torque law being simulated."""
        kinetic = 0.5 * float(v @ D @ v)
        h_D = -kinetic + self.p["gamma_e"] * h
        Kv = self.K * v
        terms = {"γ_e J_h q̇": self.p["gamma_e"] * float(J_h @ v),
                      "q̇ᵀK q̇": float(v @ Kv),
                      "Gᵀq̇": 0.0 if self.p["gravity_compensation"]
                      else float(self.robot.gravity(q) @ v)}
        return Row("h_D", h_D, sum(terms.values()), -Kv, self.p["gamma"] * h_D), h_D, kinetic, terms

    def command(self, sim: ArmSim, report: bool) -> np.ndarray:
        """The velocity command q̇_d this arm's filter sends to its embedded controller.
        ``report``: also evaluate h_D and the kinetic energy (the solid robot's panel)."""
        p_wrist, J = self.robot.wrist_kinematics(sim.q)
        sim.p_wrist = p_wrist
        sim.h, J_h = self.barrier(p_wrist, J)
        if sim.mode == "energy" or report:
            D = self.robot.mass_matrix(sim.q)
            row, sim.h_D, sim.kinetic, sim.terms = self.energy_row(sim.q, sim.v, sim.h, J_h, D)
        if sim.mode == "kinematic":
            row = Row("h", sim.h, 0.0, J_h, self.alpha(sim.h))
        if sim.mode == "none":
            sim.row, sim.result = None, None
            return self.qdot_des
        res = sim.filter.solve(self.qdot_des, row.lg_h.reshape(1, 6), np.array([row.b]))
        sim.row, sim.result = row, res
        return res.u

    def torque(self, sim: ArmSim, qdot_cmd: np.ndarray) -> np.ndarray:
        tau = -self.K * (sim.v - qdot_cmd)
        if self.p["gravity_compensation"]:
            tau = tau + self.robot.gravity(sim.q)
        return tau

    def advance(self, sim: ArmSim, qdot_cmd: np.ndarray) -> None:
        """Semi-implicit Euler on the full dynamics."""
        dt = self.p["dt"]
        a = self.robot.forward_dynamics(sim.q, sim.v, self.torque(sim, qdot_cmd))
        sim.v = sim.v + dt * a
        sim.q = sim.q + dt * sim.v

    # -- stepping ------------------------------------------------------------------------------
    def _step(self) -> None:
        mode = self.p["mode"]
        cmds = {m: self.command(s, m == mode) for m, s in self.sims.items()}
        main = self.sims[mode]
        res = main.result
        cost = res.time_us if res is not None else 0.0
        if res is not None:
            self._times.append(cost)
        if self.k % 100 == 0 and self._times:  # a running median is not worth a sort per step
            self._median = float(np.median(self._times[-1000:]))
        median = self._median
        if main.row is not None:
            self.live.rows, self.live.result = [main.row], res
        # Each term of the energy condition (the QP after eq. 14) at the current state.
        u = cmds[mode]
        self.live.extra = {"h": main.h, "h_D": main.h_D, "kinetic energy": main.kinetic,
                           **main.terms, "−q̇ᵀK q̇_d": -float(main.v @ (self.K * u)),
                           "−γ h_D": -self.p["gamma"] * main.h_D}
        hs = [self.sims[m].h if m in self.sims else math.nan for m in MODES]
        gap = math.sqrt(max(main.h + self.r_sum**2, 0.0)) - self.r_sum
        err = float(np.linalg.norm(main.v - cmds[main.mode]))
        self.history.append((self.t, *main.q, *main.v, *cmds[main.mode], main.h, main.h_D,
                             main.kinetic, gap, err, *hs, *main.p_wrist, cost, median),
                            res.status if res is not None else "off")
        for m, s in self.sims.items():
            self.advance(s, cmds[m])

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
        for m, sim in self.sims.items():
            solid = m == p["mode"]
            els.append(Robot(f"robot_{m}", MODE_COLORS[m], opacity=1.0 if solid else 0.35,
                             urdf=URDF_PATH, q=sim.q.copy(), label=m))
            els.append(Sphere(f"wrist_{m}", MODE_COLORS[m] if not solid else GREEN,
                              opacity=0.45 if solid else 0.25, center=sim.p_wrist.copy(),
                              radius=max(p["wrist_radius"], 0.005), alarm=sim.h < 0))
        els += comparison_trails(comparison)
        return Scene(els, view="3d", center=(0.2, 0.3, 0.35), extent=1.6)

    def metrics(self) -> dict[str, float]:
        out = {**super().metrics(), **self.minima(h_min="h", h_D_min="h_D", gap_min="gap")}
        h = self.history
        if len(h):
            for m in MODES:
                col = h[f"h_{m}"]
                if np.all(np.isfinite(col)):
                    out[f"h_min_{m}"] = float(col.min())
        return out
