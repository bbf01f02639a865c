"""Guides for lessons 3 (PUMA wrist, kinematic CBF) and 4 (energy CBF on the dynamic arm)."""

from __future__ import annotations

import numpy as np

from ..claims import by_id, sentence
from ..core.verdict import against
from ..energy_cbf import EnergyCBF
from ..puma_wrist import PumaWrist
from .model import (
    MM_BANDS,
    Exercise,
    Guide,
    Notice,
    Outcome,
    band,
    band_margin,
    choice,
    first_failure,
    table,
)

# What counts as a collision is the energy lesson's own stated tolerance (an overlap of the
# two spheres beyond EnergyCBF.tolerance.value mm), so guide, sweep and tests agree.
TOLERANCE = EnergyCBF.tolerance


def _gap_at(gamma: float) -> float:
    lesson = PumaWrist(gamma=gamma)
    lesson.run()
    return lesson.metrics()["gap_min_mm"]


def _wrist_gap(prediction: str) -> Outcome:
    gap, article = _gap_at(50.0), _gap_at(5.0)
    return choice(prediction, band(gap),
                  f"At γ = 50 the smallest gap between the spheres is {gap:.3g} mm (at γ = 5 "
                  f"it is {article:.2g} mm): the filter lets the wrist approach faster, and "
                  "while the barrier row is active h itself decays like e^(−γt).",
                  band_margin(gap, "smallest gap at γ = 50 [mm]"))


CHANGED = 1e-6  # rad/s: a joint whose command moved by more than this was changed


def _joints_changed(prediction: str) -> Outcome:
    lesson = PumaWrist()
    lesson.run()
    h = lesson.history
    rows = [(j, float(np.max(np.abs(h[f"u{j}"] - h[f"qdot_des{j}"])))) for j in range(1, 7)]
    changed = [j for j, change in rows if change > CHANGED]
    truth = {(1,): "joint 1 only", (1, 2, 3): "joints 1–3"}.get(tuple(changed), "all six")
    return choice(prediction, truth, table(rows, ("joint", "largest |u − q̇_des| [rad/s]"))
                  + "\n\nThe wrist center does not move with joints 4–6, so their columns of "
                  "J_h are zero and the filter cannot use them (Fig. 7 plots joints 1–3).",
                  *(against(change, CHANGED, f"joint {j}'s largest change [rad/s]")
                    for j, change in rows))


PUMA_WRIST = Guide(
    notices=(
        Notice("The barrier lives in Cartesian space, the input in joint space: J_h = "
               "2(p − p_obs)ᵀJ(q) carries one into the other, and the QP changes the joint "
               "velocities as little as possible.", "eqs. (9)–(12)", "drag the obstacle"),
        Notice("Only joints 1–3 are ever changed: the wrist center does not depend on the "
               "wrist joints.", "Fig. 7", "joint-velocity plot"),
        Notice("h = ‖p − p_obs‖² − (R + R_w)² is not a distance; the gap in millimetres is "
               "√(h + (R + R_w)²) − (R + R_w). " + sentence(by_id(PumaWrist.claims, "pw-fig7")),
               "eq. (9)", "surface-gap plot"),
    ),
    exercises=(
        Exercise("gap", "Raise γ from 5 to 50 in the article's scene. How small does the gap "
                 "between the wrist sphere and the obstacle get?", "Fig. 6", "choice",
                 _wrist_gap, choices=MM_BANDS),
        Exercise("joints", "The nominal motion turns joint 1 only. Which joints does the filter "
                 "change to avoid the obstacle?", "Fig. 7", "choice", _joints_changed,
                 choices=("joint 1 only", "joints 1–3", "all six")),
    ),
)

SWEEP = (1.0, 2.0, 3.0, 5.0, 10.0, 20.0)


def _gap_min(mode: str, gamma: float, **values: object) -> float:
    """The smallest surface gap in mm (negative: overlap), the metric the verdict judges."""
    lesson = EnergyCBF(mode=mode, ghosts=False, gamma=gamma, **values)
    lesson.run()
    return lesson.metrics()[TOLERANCE.metric]


def _kinematic_breaks(prediction: float) -> Outcome:
    gaps = [_gap_min("kinematic", g) for g in SWEEP]
    rows = [(g, gap, "collides" if TOLERANCE.violated(gap) else "clear")
            for g, gap in zip(SWEEP, gaps, strict=True)]
    return first_failure(prediction, SWEEP, gaps, TOLERANCE, "1/s",
                         table(rows, ("γ [1/s]", "smallest gap [mm]", "wrist sphere")))


def _energy_holds(prediction: str) -> Outcome:
    gap = _gap_min("energy", 20.0)
    truth = "it collides" if TOLERANCE.violated(gap) else "it stays clear"
    return choice(prediction, truth, table([(20.0, gap)], ("γ [1/s]", "smallest gap [mm]"))
                  + "\n\nThe energy barrier h_D = −½q̇ᵀDq̇ + γ_e h builds the arm's kinetic "
                  "energy into the safe set, and its condition is written for the torque law "
                  "the arm really runs.", TOLERANCE.margin(gap, "smallest gap at γ = 20 [mm]"))


CONDITION_CHOICES = ("both", "only the discrete one", "only the continuous one", "neither")


# The scene of the condition exercise: γ·dt = 1, where holding a command for a whole step
# matters most (at the default dt = 1 ms the continuous condition's dips stay within the
# tolerance for every γ, too close to its edge to ask about).
CONDITION_SCENE = {"gamma": 200.0, "dt": 0.005}
CONDITION_EXPLAINED = {
    "only the discrete one": "The continuous condition constrains ḣ_D at the instant the "
    "command is chosen; the command is then held for the whole step while the arm moves on, "
    "and at γ·dt = 1 that step is long enough to carry the wrist into the obstacle. The "
    "discrete condition constrains the state the step itself reaches, so nothing between two "
    "decisions escapes it.",
    "both": "Both stay clear: the steps are short enough here that the instant the "
    "continuous condition looks at speaks for the whole step.",
    "only the continuous one": "The discrete condition's one-step model of the arm (D and h "
    "linearised over the step) erred more than the held command of the continuous one.",
    "neither": "Both leak: the step is too long even for the discrete condition's "
    "linearised one-step model.",
}


def _condition_holds(prediction: str) -> Outcome:
    rows = [(c, _gap_min("energy", **CONDITION_SCENE, condition=c))
            for c in ("continuous", "discrete")]
    ok = [not TOLERANCE.violated(gap) for _, gap in rows]
    truth = CONDITION_CHOICES[{(True, True): 0, (False, True): 1, (True, False): 2,
                               (False, False): 3}[(ok[0], ok[1])]]
    return choice(prediction, truth, table(rows, ("condition", "smallest gap [mm]"))
                  + f"\n\nA collision is an overlap beyond {TOLERANCE.value:g} mm. "
                  + CONDITION_EXPLAINED[truth],
                  *(TOLERANCE.margin(gap, f"smallest gap, {c} condition [mm]")
                    for c, gap in rows))


ENERGY_CBF = Guide(
    notices=(
        Notice("The arm no longer does what the filter commands: a velocity loop turns the "
               "command into torque, and the links answer with their inertia. "
               + sentence(by_id(EnergyCBF.claims, "ec-fig8")), "Fig. 8, eq. (13)", "gamma"),
        Notice("h_D ≥ 0 implies h ≥ 0 because the kinetic energy is never negative, and its "
               "derivative contains the command, so the condition is one linear row in q̇_d.",
               "eq. (14)", "mode"),
        Notice("The ghosts run the other two filters on the same scene; the sweep finds where "
               "the kinematic one breaks.", "Figs. 8–9", "Find where it breaks"),
        Notice(sentence(by_id(EnergyCBF.claims, "ec-stall")), "sampling",
               "joint-velocity plot, condition"),
    ),
    exercises=(
        Exercise("breaks", "With the kinematic filter on the dynamic arm, what is the smallest "
                 "γ (from 1, 2, 3, 5, 10, 20) at which the wrist sphere enters the obstacle?",
                 "Fig. 8", "number", _kinematic_breaks, unit="1/s", low=0.0, high=2000.0),
        Exercise("energy", "Switch to the energy CBF and use γ = 20, four times the value at "
                 "which the kinematic filter fails. Does the wrist stay clear?", "Fig. 9",
                 "choice", _energy_holds, choices=("it stays clear", "it collides")),
        Exercise("condition", "Use the energy CBF with γ = 200 and a control period dt of "
                 "5 ms (γ·dt = 1). Under which barrier condition does the wrist stay clear?",
                 "eq. (14), ref. [10]", "choice",
                 _condition_holds, choices=CONDITION_CHOICES),
    ),
)
