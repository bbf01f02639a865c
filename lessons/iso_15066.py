"""Lesson 9: ISO/TS 15066 beside the CBF. Lesson 5's cobot and replayed person under three
safety rules, each judged by its own: speed and separation monitoring (``core/iso_ssm.py``),
the CBF of eq. (17) at the same protective distance, and power and force limiting as eq. (17)
on the permitted contact speed (``core/iso_pfl.py``).

Why a subclass of lesson 5: the scene, the robot, the recording, the estimator, the delay with
its predictor and QP (18) are lesson 5's; only the rule that guards the person and the task's
clock differ. The task is a phase that advances only while the robot keeps up with it (within
``E_GO``..``E_STOP`` of its point), so ``progress`` counts line cycles the robot really traced,
whatever held it back: a protective stop, or a barrier in its way.
"""

from __future__ import annotations

import math

import numpy as np

from .claims import text as claims_text
from .claims.iso import ISO_15066 as CLAIMS
from .core.conditions import Condition
from .core.distance_barrier import BrakingDistance
from .core.iso_pfl import BODY_REGIONS, braking_room, moving_mass, permitted_speed
from .core.iso_ssm import Separation, directed_speed
from .core.lesson import Lesson, Plot
from .core.params import Param
from .core.safety_filter import SafetyFilter
from .core.scene import BLACK, ORANGE, PALETTE
from .core.verdict import Tolerance
from .human_replay import HumanReplay
from .iso_15066_text import TEXT

MODES = ("ssm", "cbf", "pfl")
E_GO, E_STOP = 0.03, 0.10  # m: the task's phase runs at full rate below E_GO, halts at E_STOP
MOVING = 1e-3  # m/s: a robot point faster than this is moving (SSM's rule applies)
_REPLACED = {"safety_radius"}  # lesson 5's margin; here each mode derives its own distance
# The tracker's 100 Hz (lesson 9 compares rules, not sampling), and the braking of SSM's own
# stop (the tool's 0.31 m/s to rest in T_s = 0.1 s is 3.1 m/s²) rather than lesson 5's 6 m/s².
_DEFAULTS = {"dt": 0.01, "a_max": 4.0}


def _inherited() -> tuple[Param, ...]:
    """Lesson 5's parameters, less the ones this lesson derives, with its own defaults."""
    from dataclasses import replace

    return tuple(replace(q, default=_DEFAULTS[q.name]) if q.name in _DEFAULTS else q
                 for q in HumanReplay.PARAMS if q.name not in _REPLACED)


class Iso15066(HumanReplay):
    id = "iso-15066"
    title = "9 · ISO/TS 15066: separation monitoring, force limiting and the CBF"
    summary = ("Lesson 5's cobot and person under ISO/TS 15066's speed and separation "
               "monitoring, the CBF of eq. (17) at the same protective distance, and power and "
               "force limiting as a CBF on the contact speed: as safe, and how much task done.")
    text = claims_text(TEXT, CLAIMS)
    claims = CLAIMS
    PARAMS = (
        Param("mode", "cbf", "the rule that guards the person: speed and separation "
              "monitoring (ssm), the CBF of eq. (17) at SSM's protective distance (cbf), or "
              "power and force limiting as a CBF on the contact speed (pfl)", kind="choice",
              choices=MODES, resets=True),
        Param("ssm_response", "stop", "what SSM does with the room it has: stop below S_p "
              "(stop), or also scale the task's speed down so that S_p at that speed fits the "
              "separation (scale)", kind="choice", choices=("stop", "scale")),
        Param("v_h", 1.6, "human speed toward the robot assumed in S_h (ISO 13855's walking "
              "speed)", "m/s", min=0.0, max=3.0, label="v_h"),
        Param("T_r", 0.15, "reaction time: from a separation below S_p to the robot starting "
              "to brake (at least the delay τ and one control period)", "s", min=0.0,
              max=1.0, label="T_r"),
        Param("T_s", 0.1, "stopping time: the protective stop brakes every joint to rest in "
              "T_s", "s", min=0.02, max=1.0, label="T_s"),
        Param("C", 0.05, "intrusion distance: how far a hand may reach past the tracked "
              "point", "m", min=0.0, max=1.0),
        Param("Z_d", 0.02, "position uncertainty of the person (tracking, estimation)", "m",
              min=0.0, max=0.2, label="Z_d"),
        Param("Z_r", 0.01, "position uncertainty of the robot", "m", min=0.0, max=0.2,
              label="Z_r"),
        Param("body_region", "hand", "the body region a contact would hit (pfl; ISO/TS "
              "15066 Annex A)", kind="choice", choices=tuple(BODY_REGIONS)),
        Param("robot_mass", 0.0, "effective robot mass m_R; 0: half the moving mass of the "
              "arm's model (8.5 kg for the UR5), no payload", "kg", min=0.0, max=100.0,
              label="m_R"),
        *_inherited(),
    )
    plots = (
        Plot("separation and S_p", ("sep", "s_p"), "m", colors=(PALETTE[0], ORANGE),
             symlog=0.01),
        Plot("the mode's rule (≥ 0 holds)", ("rule",), "m", symlog=0.01),
        Plot("task progress", ("progress",), "cycles", colors=(BLACK,)),
        Plot("task speed scale", ("scale",), ""),
    )
    compare_param = "speed"
    compare_values = (0.5, 1.0, 1.5)
    compare_signal = "sep"  # the separation at each pace of the person
    sweep_values = (0.5, 0.75, 1.0, 1.5)
    sweep_metric = "rule_margin"  # "find where it breaks": each rule over the pace
    sweep_variants = {"SSM": {"mode": "ssm"}, "CBF": {"mode": "cbf"}}
    tolerance = Tolerance(
        "rule_margin", 1e-3, "m", "each mode's rule in metres (SSM: separation from a moving "
        "robot above C + Z_d + Z_r; CBF: h of eq. (17); PFL: the braking room left at contact, "
        "(v_max² − w²)/(2a_max)); the person's path comes from markers with 1 mm noise",
        gap_mm=1.0, columns=("rule",))

    def columns(self) -> tuple[str, ...]:
        return ("t", "sep", "s_p", "h", "rule", "scale", "progress", "stopped", "moving", "ddot",
                "d_min", "closest", "obstacle_x", "obstacle_y", "obstacle_z", "ee_x", "ee_y",
                "ee_z", "ee_cmd_x", "ee_cmd_y", "ee_cmd_z", "ee_ref_x", "ee_ref_y",
                "ee_ref_z", *(f"q{i}" for i in range(1, self._joints() + 1)), "uncontrolled",
                "reason", "filter_us")

    # -- setup --------------------------------------------------------------------------------
    def _setup(self) -> None:
        super()._setup()
        self.phase = 0.0  # rad of the line's back and forth
        self.scale = 1.0  # the phase's rate as a fraction of the nominal
        self.stopping: np.ndarray | None = None  # SSM: joint braking rates while stopped
        self.stops = 0
        self.slow = 1.0  # SSM's speed scaling of the task (1: none)
        self._ref_key: tuple[float, ...] | None = None
        self._prev_sep = math.inf
        self.free = SafetyFilter(self.nv, 0, -1.0, 1.0)  # SSM: QP (18), joint bounds only
        self._model_m_r = moving_mass(self.robot.model) / 2

    def _configure(self) -> None:
        p = self.p
        self.omega = 2 * math.pi / p["line_period"]
        self.v_task = p["line_half_length"] * self.omega
        self.sep = Separation(p["v_h"], p["T_r"], p["T_s"], p["C"], p["Z_d"], p["Z_r"])
        self.m_r = p["robot_mass"] or self._model_m_r
        self.v_permitted = permitted_speed(p["body_region"], self.m_r)
        names = tuple(c.name for c in self.robot.control_points)
        radii = self.robot.radii
        self.d_s = self.sep.matched_distance(self.v_task, p["a_max"])
        offset = (self.sep.Z_d + self.sep.Z_r - braking_room(self.v_permitted, p["a_max"])
                  if p["mode"] == "pfl" else self.d_s)
        self.barrier = BrakingDistance(names, radii + offset, p["a_max"])
        self.surface = BrakingDistance(names, radii, p["a_max"])
        self._shift, self._half_over_a = offset, 0.5 / p["a_max"]  # the mode's h from the gap
        self.condition = Condition.make(p["condition"], "linear", p["gamma"], p["dt"])

    # -- the task's clock -----------------------------------------------------------------------
    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The line at the phase the task will have reached at t (at its present rate)."""
        key = (t, self.t, self.phase, self.scale)  # a step asks twice for the same instant
        if key != self._ref_key:
            w = self.omega * self.scale
            ph = self.phase + (t - self.t) * w
            A = self.p["line_half_length"]
            s, c = math.sin(ph), math.cos(ph)
            x, y, z = self._center
            self._ref_key, self._ref = key, (np.array([x, y + A * s, z]),
                                             np.array([0.0, A * w * c, 0.0]),
                                             np.array([0.0, -A * w * w * s, 0.0]))
        return self._ref

    def _advance(self, ee: np.ndarray, t_eff: float) -> None:
        """The phase waits for a robot held back; it halts in a protective stop."""
        e = float(np.linalg.norm(ee - self.reference(t_eff)[0]))
        keep_up = min(max((E_STOP - e) / (E_STOP - E_GO), 0.0), 1.0)
        self.scale = 0.0 if self.stopping is not None else keep_up * self.slow
        self.phase += self.p["dt"] * self.omega * self.scale

    # -- one control step -------------------------------------------------------------------------
    def _step(self) -> None:
        p = self.p
        self._observe()
        q_f, v_f, t_eff = self._filter_state()
        kinematics = self.robot.points(q_f, v_f)
        P, J, drift, vel = kinematics
        H, u_ref = self._objective(q_f, v_f, t_eff, kinematics)
        dt = p["dt"]
        vmax = np.minimum(p["qdot_max"], self.qdot_limit)
        lo = np.maximum(-p["qddot_max"], (-vmax - self.v_cmd) / dt)
        hi = np.minimum(p["qddot_max"], (vmax - self.v_cmd) / dt)
        self.filter.set_box(np.minimum(lo, hi), np.maximum(lo, hi))
        self.free.set_box(np.minimum(lo, hi), np.maximum(lo, hi))
        if p["mode"] == "ssm":
            res, terms = self._monitor(u_ref, H), None
        else:
            o = (self.estimator.predict(self.t + p["delay"]) if p["predictor"]
                 else self.estimator.estimate())
            terms = self.barrier.rows(P, J, drift, vel, *o, self.condition, p["margin"])
            res = self.filter.enforce(u_ref, [terms.rows], H=H)
            self.h_points = terms.h
            self.live.defer_rows(lambda: self.rows(terms))
        self.live.result = res
        self._advance(P[-1], t_eff)
        self._passes.pop(0)
        self._passes.append((P, vel))
        self._score(res, terms, P[-1])
        self.v_cmd = self.v_cmd + dt * res.u
        self.q_cmd = self.q_cmd + dt * self.v_cmd
        self._q_hist[self.k + 1], self._v_hist[self.k + 1] = self.q_cmd, self.v_cmd

    def _monitor(self, u_ref: np.ndarray, H: np.ndarray):
        """SSM: measure the separation of the robot as it is now from the person's latest
        estimate; below S_p, a protective stop (every joint braked to rest in T_s); resume
        once at rest and the separation exceeds S_p at the task's speed."""
        P_a, vel_a = self._actual_points()
        p_o = self.estimator.estimate()[0]
        d, _, n, _, _ = self.surface.gaps(P_a, vel_a, p_o, np.zeros(3))
        v_r = directed_speed(-n, vel_a)
        s_p = self.sep.protective(v_r)
        self.h_points = d - s_p
        i = int(np.argmin(self.h_points))  # the point nearest to triggering a stop
        scaling = self.p["ssm_response"] == "scale"
        if scaling:  # the speed whose S_p still fits: S_p(v) = S at v = (S - S_p(0))/(T_r + T_s/2)
            room = float((d.min() - self.sep.at_rest) / (self.sep.T_r + 0.5 * self.sep.T_s))
            self.slow = min(max(room / self.v_task, 0.0), 1.0) if self.v_task > 0 else 1.0
        if self.stopping is None and np.any(d < s_p):
            self.stopping = np.abs(self.v_cmd) / self.p["T_s"]
            self.stops += 1
        elif self.stopping is not None and not self.v_cmd.any() \
                and np.all(d > self.sep.protective(0.0 if scaling else self.v_task)):
            self.stopping = None
        self.live.extra = {"separation [m]": float(d[i]), "S_p [m]": float(s_p[i]),
                           **{f"{k} [m]": v for k, v in self.sep.parts(v_r[i]).items()}}
        if self.stopping is None:
            return self.free.enforce(u_ref, [], H=H)
        dt = self.p["dt"]
        brake = np.clip(-self.v_cmd / dt, -self.stopping, self.stopping)
        return self.free.enforce(brake, [])

    # -- scoring against the truth ----------------------------------------------------------------
    def _score(self, res, terms, ee_filter: np.ndarray) -> None:
        q_a, _ = self._actual()
        P_a, vel_a = self._actual_points()
        p_true, v_true = self._truth(self.t)
        d, ddot, n, _, _ = self.surface.gaps(P_a, vel_a, p_true, v_true)
        i = int(np.argmin(d))
        w = max(-float(ddot[i]), 0.0)  # closing speed at the closest point
        s_p = float(self.sep.protective(-float(n[i] @ vel_a[i])))
        h = float(np.min(d - self._shift - np.minimum(ddot, 0.0) ** 2 * self._half_over_a))
        sep = float(d[i])
        moving = float(np.einsum("ij,ij->i", vel_a, vel_a).max()) > MOVING * MOVING
        rule = self._rule(sep, h, w, moving)
        self._prev_sep = sep
        ee_ref = self.reference(self.t)[0]
        uncontrolled = terms.uncontrolled if terms is not None else 0
        stopped = float(self.stopping is not None)
        self.history.append([self.t, sep, s_p, h, rule, self.scale, self.phase / (2 * math.pi),
                             stopped, float(moving), float(ddot[i]), sep, i,
                             *p_true.tolist(), *P_a[-1].tolist(), *ee_filter.tolist(),
                             *ee_ref.tolist(), *q_a.tolist(), uncontrolled, 0, res.time_us],
                            res.status)

    def _rule(self, sep: float, h: float, w: float, moving: bool) -> float:
        """This step's rule margin [m], NaN where the mode's rule does not apply."""
        mode = self.p["mode"]
        if mode == "ssm":
            return sep - self.sep.allowance if moving else math.nan
        if mode == "cbf":
            return h
        onset = sep <= 0.0 < self._prev_sep
        return (self.v_permitted**2 - w * w) / (2 * self.p["a_max"]) if onset else math.nan

    def metrics(self) -> dict[str, float]:
        out = Lesson.metrics(self)
        h = self.history
        if not len(h):
            return out
        dt = self.p["dt"]
        rule = h["rule"]
        judged = rule[np.isfinite(rule)]
        room = braking_room(self.v_permitted, self.p["a_max"])
        out["progress"] = float(h["progress"][-1])
        out["efficiency"] = out["progress"] / (self.t / self.p["line_period"])
        out["time_stopped"] = float(np.count_nonzero(h["scale"] <= 0.0) * dt)
        out["protective_stops"] = float(self.stops)
        out["d_min"] = float(h["sep"].min())
        out["h_min"] = float(h["h"].min())
        out["v_permitted"] = self.v_permitted
        out["robot_mass"] = self.m_r
        out["S_p_at_rest"] = self.sep.at_rest
        out["d_s"] = self.d_s
        onsets = judged if self.p["mode"] == "pfl" else np.zeros(0)
        out["contacts"] = float(len(onsets))
        out["contact_speed"] = float(np.sqrt(max(self.v_permitted**2 - 2 * self.p["a_max"]
                                                 * onsets.min(), 0.0))) if len(onsets) else 0.0
        # Nothing judged (no contact began; the arm never moved): the rule's whole room, or
        # for SSM the separation's excess over C + Z_d + Z_r, never below 0 (a standing arm
        # keeps the rule by standing). Finite, so every face can print and serialize it.
        out["rule_margin"] = float(judged.min()) if len(judged) else (
            room if self.p["mode"] == "pfl" else max(out["d_min"] - self.sep.allowance, 0.0))
        return self.judged(out)
